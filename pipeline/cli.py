"""``synergy`` command line: demo | run | plugins | bench | <stage>.

Every command accepts ``--json`` and then prints exactly one JSON document on stdout. Errors are one
line on stderr (``synergy: error: ...``) with exit code 2 for bad input and for an operating-system
error (read-only or full disk: the message names the path); no traceback unless ``SYNERGY_DEBUG=1``.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import shlex
import sys
import typing
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

from pipeline import __version__
from pipeline.cli_plugins import add_plugins_command
from pipeline.config import apply_overrides, load_toml, parse_config
from pipeline.errors import ConfigError, OutputError, PluginError, SynergyError
from pipeline.plugins import NO_EXTERNAL_ENV, get_registry
from pipeline.resources import DATA, DEFAULT_ROBOT, MODELS, bundled
from pipeline.stages import STAGES

# Start-up: this module imports only light modules (no NumPy, SciPy, MuJoCo, ...); the runner, the artifacts and
# the plugins are imported by the commands that use them (benchmarks/cli_startup.py measures it).
DEMO_CLIPS = {"clip": "cmu_basketball_dribble_shoot.c3d", "squat": "addbiomech_subject4_squats1.trc",
              "punch": "cmu_135_02_karate_empi.c3d"}
"""The demo's clips, in the bundled data folder (data/ in a checkout, synergy_assets/data in a wheel)."""
DEMO_PUNCH_EPISODES = 30
"""A short learning run: the demo shows the chain, a full run takes thousands (`synergy learn --task punch`); the
demo executes the robot's shipped policy, learned by the 5-seed study, where it has one (models/ROBOT/punch_policy)."""


def _emit(args: argparse.Namespace, payload: dict[str, Any], text: str) -> None:
    if getattr(args, "json", False):
        print(json.dumps(payload, indent=2, default=str))
    else:
        print(text)


def _run_raw(args: argparse.Namespace, raw: dict[str, Any], path: str | None) -> int:
    from pipeline.runner import Runner

    config = parse_config(raw, get_registry(), path)
    runner = Runner(config, force=args.force, resume=getattr(args, "resume", False))
    with terminate_as_interrupt():
        result = runner.run()
    _emit(args, run_payload(result, config), _result_text(result, config))
    return 0


@contextlib.contextmanager
def terminate_as_interrupt() -> Iterator[None]:
    """While a run runs, SIGTERM (``kill PID``) stops it as Ctrl-C does: the stage's temporary folder is removed and
    the interrupted line says where its checkpoint is (in the main thread only; the old handler comes back after)."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def interrupt(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt(f"signal {signum}")

    previous = signal.signal(signal.SIGTERM, interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def run_payload(result: Any, config: Any) -> dict[str, Any]:
    """A run's ``--json`` document: run.json's, each stage with its summary ``figures`` (units in the key names,
    :mod:`pipeline.summary_figures`) and the notable ``defaults_used``."""
    from pipeline.summary_figures import figures

    payload: dict[str, Any] = result.as_dict()
    for entry, stage in zip(payload["stages"], result.stages, strict=True):
        entry["figures"] = figures(stage.artifact)
        entry["defaults_used"] = config.stages[stage.stage].defaults_used()
    return payload


def _result_text(result: Any, config: Any) -> str:
    from pipeline.options import format_value
    from pipeline.summary_figures import figures, figures_line

    lines = [f"run folder: {result.run_dir}"]
    for s in result.stages:
        entry = s.as_dict()
        extras = entry["extras"]
        lines.append(f"  {s.stage:9} {s.plugin:10} {s.folder}" + (f"  ({', '.join(extras)})" if extras else ""))
        detail = figures_line(s.artifact.KIND, figures(s.artifact))
        if detail:
            lines.append(f"    {detail}")
        if "motion" in entry:
            m = entry["motion"]
            gaps = m["gaps_per_marker"]
            lines.append(f"    {m['points']} points, {m['frames']} frames @ {m['rate_hz']:g} Hz = "
                         f"{m['duration_s']:.3f} s, "
                         f"first frame {m['first_frame']}, units {m['units']}, up axis {m['up_axis']}"
                         + (f" ({m['up_axis_rule']})" if m.get("up_axis_rule") else "") + "; "
                         f"gaps: {', '.join(f'{k} {v}' for k, v in gaps.items()) if gaps else 'none'}")
            if m.get("repaired"):
                lines.append(f"    repaired: {'; '.join(m['repaired'])}")
            lines += [f"    warning: {w}" for w in m.get("warnings", [])]
        used = config.stages[s.stage].defaults_used()
        if used:
            lines.append(f"    defaults used: {', '.join(f'{k} = {format_value(v)}' for k, v in used.items())} "
                         f"(set them in [{s.stage}] or with --set to choose)")
    return "\n".join(lines)


def cmd_run(args: argparse.Namespace) -> int:
    raw = apply_overrides(load_toml(Path(args.config)), args.set)
    return _run_raw(args, raw, args.config)


def _free_name(output: Path, base: str) -> str:
    name, i = base, 1
    while (output / name).exists():
        i += 1
        name = f"{base}-{i}"
    return name


def _ships_punch_policy(robot: str) -> bool:
    """Whether the bundled robot ``robot`` has a shipped punch policy (plugins/punch/shipped.py)."""
    try:
        return (bundled(MODELS, robot) / "punch_policy" / "meta.json").is_file()
    except SynergyError:
        return False


def demo_configs(output: Path, robot: str = DEFAULT_ROBOT) -> dict[str, dict[str, Any]]:
    """The demo runs on ``robot`` (a bundled robot's name), with every stage that is installed: a CMU clip, the
    squat of chapter 5, and the karate clip → feature space → a short punch learning run in it (ch. 4.5 with
    ch. 5.5's space) → MuJoCo, which runs the robot's shipped punch policy where it has one (the summary says so)."""
    registry = get_registry()
    data = bundled(DATA)
    demo_clip, demo_squat, demo_punch = (data / DEMO_CLIPS[k] for k in ("clip", "squat", "punch"))
    has = {stage: set(registry.names(stage)) for stage in STAGES}
    runs: dict[str, dict[str, Any]] = {}
    clip: dict[str, Any] = {"run": {"name": "clip", "output": str(output), "robot": robot, "seed": 0}}
    if "c3d" in has["ingest"]:
        clip["ingest"] = {"plugin": "c3d", "source": str(demo_clip), "plot": True}
    if "riley" in has["retarget"]:
        clip["retarget"] = {"plugin": "riley", "video": True}
    if "mujoco" in has["execute"]:
        # replay the retargeted motion kinematically (feet, penetration, static balance); with no
        # retargeter, hold the stand pose for 10 s under physics
        clip["execute"] = {"plugin": "mujoco", "mode": "kinematic"} if "retarget" in clip else \
            {"plugin": "mujoco", "duration": 10.0}
    runs["clip"] = clip
    if {"trc"} <= has["ingest"] and "riley" in has["retarget"] and "pca" in has["features"] \
            and "manipulability" in has["select"] and "squat" in has["execute"]:
        runs["squat"] = {
            "run": {"name": "squat", "output": str(output), "robot": robot, "seed": 0},
            "ingest": {"plugin": "trc", "source": str(demo_squat), "plot": True},
            "retarget": {"plugin": "riley"},
            "features": {"plugin": "pca"},
            "select": {"plugin": "manipulability", "task": "squat"},
            "execute": {"plugin": "squat", "demonstration": str(output / "squat" / "02_retarget")},
        }
    if "c3d" in has["ingest"] and "riley" in has["retarget"] and "pca" in has["features"] \
            and "manipulability" in has["select"] and "punch" in has["learn"] and "punch" in has["execute"]:
        runs["punch"] = {
            "run": {"name": "punch", "output": str(output), "robot": robot, "seed": 0},
            "ingest": {"plugin": "c3d", "source": str(demo_punch)},
            "retarget": {"plugin": "riley"},
            "features": {"plugin": "pca"},
            "select": {"plugin": "manipulability", "task": "punch"},
            "learn": {"plugin": "punch", "use_space": True, "episodes": DEMO_PUNCH_EPISODES, "eval_every": 10},
            "execute": {"plugin": "punch", "shipped_policy": _ships_punch_policy(robot)},
        }
    return runs


def cmd_demo(args: argparse.Namespace) -> int:
    base = Path(args.out)
    folder = base / ("demo" if args.force else _free_name(base, "demo"))
    from pipeline.runner import Runner

    configs = demo_configs(folder, args.robot)
    results, parsed = [], []
    for raw in configs.values():
        config = parse_config(raw, get_registry(), None)
        parsed.append(config)
        with terminate_as_interrupt():
            results.append(Runner(config, force=args.force).run())
    reports = []
    try:
        from pipeline.report import write_report

        reports = [str(write_report(r.run_dir)) for r in results]
    except ImportError:
        pass
    used = {stage for raw in configs.values() for stage in raw if stage != "run"}
    missing = [s for s in STAGES if s not in used]
    if args.json:
        runs = [run_payload(r, c) for r, c in zip(results, parsed, strict=True)]
        print(json.dumps({"ok": True, "demo_dir": str(folder), "runs": runs, "reports": reports,
                          "stages_not_installed": missing}, indent=2, default=str))
        return 0
    for r, c in zip(results, parsed, strict=True):
        print(_result_text(r, c))
    if reports:
        print("reports: " + ", ".join(reports))
    if missing:
        print(f"stages the demo does not run yet: {', '.join(missing)} (see `synergy plugins`)")
    print(f"demo folder: {folder}")
    return 0


def cmd_stage(args: argparse.Namespace) -> int:
    stage = args.command
    registry = get_registry()
    plugin = args.plugin
    inputs = list(args.inputs)
    table: dict[str, Any] = {}
    if stage == "ingest":
        if len(inputs) != 1:
            raise ConfigError("synergy ingest takes exactly one FILE")
        if plugin is None:
            source = Path(inputs[0])
            suffix = ".db3" if source.is_dir() and any(source.glob("*.db3")) else source.suffix.lower()
            matches = registry.ingesters_for(suffix)
            if not matches:
                what = f"{suffix!r} files" if suffix else f"the folder {source}"
                raise ConfigError(f"no ingest plugin reads {what}; pass --plugin "
                                  f"({', '.join(registry.names('ingest'))})")
            plugin = matches[0]
        table["source"] = inputs[0]
        if args.plot:
            table["plot"] = True
    else:
        if plugin is None:
            plugin = _default_plugin(stage, inputs, registry.names(stage))
        if stage == "select" and len(inputs) == 1:  # the features folder alone: add what it was fitted on
            from pipeline.upstream import fitted_on

            found = [str(p) for p in fitted_on(Path(inputs[0]))]
            if found:
                print(f"select: the features were fitted on {', '.join(found)} (used as the demonstration)",
                      file=sys.stderr)
            inputs += found
        if inputs:
            table["input"] = inputs if len(inputs) > 1 else inputs[0]
    table["plugin"] = plugin
    out = Path(args.out) if args.out else Path("runs") / f"{stage}-{_input_name(inputs) or plugin}"
    raw: dict[str, Any] = {"run": {"name": out.name, "output": str(out.parent), "robot": args.robot,
                                   "seed": args.seed}, stage: table}
    raw = apply_overrides(raw, [f"{stage}.{item}" for item in args.set])
    return _run_raw(args, raw, None)


def _input_name(inputs: list[str]) -> str:
    """A run name from the first input: the file's stem, or the run folder holding an artifact folder."""
    if not inputs:
        return ""
    first = Path(inputs[0])
    return first.resolve().parent.name if (first / "meta.json").is_file() else first.stem


INPUT_HELP = {
    "ingest": "the mocap file (or ROS 2 bag folder) to read",
    "retarget": "an ingest folder (NN_ingest)",
    "features": "one or more retarget folders (NN_retarget)",
    "select": "a features folder, then the retarget folder(s) it was fitted on; given the features folder alone, "
              "they are found from its meta.json (its inputs, or 02_retarget beside it)",
    "learn": "a select folder (feature space), optional",
    "execute": "a retarget, select or learn folder, as the executor accepts",
}
DEFAULT_PLUGINS = {"features": "pca", "select": "manipulability", "execute": "mujoco"}


def _default_plugin(stage: str, inputs: list[str], names: list[str]) -> str:
    """The plugin a single-stage command uses without --plugin: the only one, or the usual one."""
    if len(names) == 1:
        return names[0]
    if stage == "retarget" and inputs:
        from pipeline.store import read_meta

        joint_space = "joint_pos" in read_meta(Path(inputs[0])).get("arrays", {})
        choice = "joints" if joint_space else "riley"
    else:
        choice = DEFAULT_PLUGINS.get(stage, "")
    if choice in names:
        return choice
    raise ConfigError(f"pass --plugin for {stage}; installed: {', '.join(names) or '(none)'}")


def cmd_bench(args: argparse.Namespace) -> int:
    """Run the benchmarks: ``python -m benchmarks NAME ...`` in the source tree that holds this ``pipeline`` (the
    benchmarks are not installed with it), its JSON lines passed through, or with ``--json`` one document
    holding them all."""
    import subprocess

    root, names = _benchmarks_tree()
    unknown = sorted(set(args.names) - set(names))
    if unknown:
        raise ConfigError(f"unknown benchmarks {', '.join(unknown)}; choose from {', '.join(names)}",
                          names=unknown)
    command = [sys.executable, "-m", "benchmarks", *args.names]
    if not args.json:
        return subprocess.run(command, cwd=root, check=False).returncode
    proc = subprocess.run(command, cwd=root, check=False, stdout=subprocess.PIPE, text=True)
    results = [json.loads(line) for line in proc.stdout.splitlines() if line.strip()]
    print(json.dumps({"ok": proc.returncode == 0, "benchmarks": list(args.names) or list(names),
                      "results": results}, indent=2, default=str))
    return proc.returncode


def _benchmarks_tree() -> tuple[Path, tuple[str, ...]]:
    """The source tree beside this ``pipeline`` package that holds ``benchmarks/`` and the benchmark names its
    ``benchmarks/__main__.py`` declares (read, not imported); ConfigError from an installation without them."""
    import ast

    root = Path(__file__).resolve().parents[1]
    main_py = root / "benchmarks" / "__main__.py"
    if not (root / "pyproject.toml").is_file() or not main_py.is_file():
        raise ConfigError(f"no benchmarks beside {Path(__file__).resolve().parent}: the benchmarks ship with the "
                          "source tree, not the installed package; run `synergy bench` from a checkout "
                          "(git clone, then pip install -e .)", path=str(root))
    for node in ast.parse(main_py.read_text(encoding="utf-8")).body:
        if isinstance(node, ast.Assign) and any(isinstance(t, ast.Name) and t.id == "BENCHMARKS" for t in node.targets):
            return root, tuple(ast.literal_eval(node.value))
    raise ConfigError(f"{main_py} declares no BENCHMARKS tuple; the source tree is incomplete", path=str(main_py))


def cmd_markerset_draft(args: argparse.Namespace) -> int:
    """Read the clip with the ingester for its suffix and write the retargeter's draft marker set (atomically,
    never over the clip or an existing file unless --force)."""
    from pipeline.errors import DataError
    from pipeline.stages import Ingester, Retargeter, StageContext
    from pipeline.store import atomic_file

    path, out = Path(args.file), Path(args.out)
    if not path.is_file():
        raise DataError(f"{path}: no such file; give the mocap clip (C3D, TRC or BVH) to draft a marker set for",
                        path=str(path))
    if out.exists() and out.resolve() == path.resolve():
        raise DataError(f"{out}: is the input clip; choose another --out", path=str(out))
    if out.exists() and not args.force:
        raise DataError(f"{out}: exists; choose another --out or pass --force to replace it", path=str(out))
    registry = get_registry()
    retargeter = registry.get("retarget", args.retargeter).cls
    names = registry.ingesters_for(path.suffix.lower())
    if not names:
        raise DataError(f"{path}: no ingester reads {path.suffix!r} files; give a C3D, TRC or BVH clip",
                        path=str(path))
    cls = registry.get("ingest", names[0]).cls
    ingester = cls(cls.Config(plot=False))
    if not isinstance(ingester, Ingester) or not issubclass(retargeter, Retargeter):
        raise PluginError(f"plugins {names[0]!r} / {args.retargeter!r} are not an ingester and a retargeter")
    result = retargeter.draft_markerset(ingester.read(path, StageContext(show_progress=False)))
    with atomic_file(out) as fh:
        fh.write(result.text.encode())
    _emit(args, {"ok": True, "out": args.out, "template": result.template, "todo": list(result.todo)},
          f"wrote {args.out} (template {result.template}; TODO: {', '.join(result.todo) or 'none'}); check it, "
          f"then retarget with --set marker_set={args.out}")
    return 0


class Parser(argparse.ArgumentParser):
    """argparse with usage errors as one JSON document on stdout too when the command line has ``--json``
    (exit code 2 either way); its subcommand parsers are of this class as well."""

    json_errors = False

    def error(self, message: str) -> typing.NoReturn:
        if Parser.json_errors:
            print(json.dumps({"ok": False, "error": f"{self.prog}: {message}", "type": "UsageError"}))
        super().error(message)


NO_EXTERNAL_HELP = ("load only the plugins of the synergy distribution itself (sets SYNERGY_NO_EXTERNAL_PLUGINS=1; "
                    "a broken third-party plugin is then not even imported)")


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="synergy", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"synergy {__version__}")
    parser.add_argument("--no-external-plugins", action="store_true", help=NO_EXTERNAL_HELP)
    sub = parser.add_subparsers(dest="command", required=True)

    def common(p: argparse.ArgumentParser) -> argparse.ArgumentParser:
        p.add_argument("--json", action="store_true", help="print one machine-readable summary")
        p.add_argument("--no-external-plugins", action="store_true", default=argparse.SUPPRESS, help=NO_EXTERNAL_HELP)
        return p

    add_plugins_command(sub, common)

    p = common(sub.add_parser("run", help="run every stage of a TOML run config"))
    p.add_argument("config")
    group = p.add_mutually_exclusive_group()
    group.add_argument("--force", action="store_true", help="rerun and replace an existing run folder")
    group.add_argument("--resume", action="store_true", help="skip stages whose config and inputs are unchanged "
                       "(an interrupted stage continues from its checkpoint)")
    p.add_argument("--set", action="append", default=[], metavar="TABLE.KEY=VALUE", help="override a key")
    p.set_defaults(func=cmd_run)

    p = common(sub.add_parser("demo", help="run the pipeline on the bundled sample"))
    p.add_argument("--out", default="runs", help="output folder (default: runs)")
    p.add_argument("--force", action="store_true", help="replace runs/demo instead of making demo-2, ...")
    p.add_argument("--robot", default=DEFAULT_ROBOT,
                   help=f"bundled robot to run the demo on (models/<robot>/robot.toml; default: {DEFAULT_ROBOT})")
    p.set_defaults(func=cmd_demo)

    for stage in STAGES:
        p = common(sub.add_parser(stage, help=f"run the {stage} stage alone"))
        p.add_argument("inputs", nargs="*", help=INPUT_HELP.get(stage, "artifact folder(s)"))
        aliases = {"execute": ["--on"], "ingest": ["--format"], "learn": ["--task"]}.get(stage, [])
        p.add_argument("--plugin", *aliases, default=None, help="plugin name (see `synergy plugins`)")
        p.add_argument("--out", default=None, help="run folder to write (default: runs/<stage>-<input>)")
        p.add_argument("--robot", default=DEFAULT_ROBOT)
        p.add_argument("--seed", type=int, default=0)
        p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="plugin option")
        group = p.add_mutually_exclusive_group()
        group.add_argument("--force", action="store_true", help="rerun and replace an existing run folder")
        group.add_argument("--resume", action="store_true",
                           help="continue an existing run folder (an interrupted stage from its checkpoint)")
        if stage == "ingest":
            p.add_argument("--plot", action="store_true", help="write markers.png (marker trajectories)")
        p.set_defaults(func=cmd_stage)

    p = common(sub.add_parser("bench", help="run the benchmarks (one JSON line per figure)"))
    p.add_argument("names", nargs="*", help="benchmark names (default: all)")
    p.set_defaults(func=cmd_bench)

    p = sub.add_parser("markerset", help="marker-set tools (draft a marker set for a clip)")
    draft = common(p.add_subparsers(dest="markerset_command", required=True).add_parser(
        "draft", help="propose a marker-set TOML for a clip's labels"))
    draft.add_argument("file", help="mocap clip (C3D, TRC, BVH)")
    draft.add_argument("--out", required=True, help="marker-set TOML to write")
    draft.add_argument("--retargeter", default="riley", help="the retarget plugin whose marker sets to draft")
    draft.add_argument("--force", action="store_true", help="replace an existing --out file")
    draft.set_defaults(func=cmd_markerset_draft)

    from pipeline.bridge.cli import add_commands as add_bridge_commands

    add_bridge_commands(sub)
    from pipeline.batch.cli import add_commands as add_batch_commands

    add_batch_commands(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    Parser.json_errors = "--json" in argv
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.no_external_plugins and os.environ.get(NO_EXTERNAL_ENV) != "1":
        os.environ[NO_EXTERNAL_ENV] = "1"  # before the registry is built (it is cached per process)
        get_registry.cache_clear()
    try:
        return int(args.func(args))
    except (SynergyError, OSError) as caught:
        if os.environ.get("SYNERGY_DEBUG"):
            raise
        exc = caught if isinstance(caught, SynergyError) else OutputError.from_os(caught, "a file", "use")
        if getattr(args, "json", False):
            print(json.dumps({"ok": False, "error": str(exc), "type": type(exc).__name__}))
        print(f"synergy: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt as caught:
        print(interrupted_line(caught, argv), file=sys.stderr)
        return 130


def interrupted_line(caught: KeyboardInterrupt, argv: Sequence[str]) -> str:
    """The one line printed on Ctrl-C: what is kept and, when a stage left a checkpoint, where it is and the command
    that continues from it (this command with --resume; a demo's run through its config.toml)."""
    from pipeline.checkpoints import StageInterrupted

    if not isinstance(caught, StageInterrupted):
        return "synergy: interrupted; finished stages are kept"
    args = [a for a in argv if a != "--force"]
    if next((a for a in args if not a.startswith("-")), "") in ("run", *STAGES):
        command = ["synergy", *args, *([] if "--resume" in args else ["--resume"])]
    else:
        command = ["synergy", "run", str(caught.folder.parent / "config.toml"), "--resume"]
    return (f"synergy: interrupted; finished stages are kept, {caught.stage}'s checkpoint is in {caught.folder}; "
            f"continue it with: {shlex.join(command)}")


if __name__ == "__main__":
    sys.exit(main())
