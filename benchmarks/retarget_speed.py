"""Retarget speed against a baseline revision, in one run (issue #24): the riley retargeter on the karate clip with
this checkout's code and with a ``git worktree`` of ``--baseline`` (default ``cf2b1a1``, the solver before the
compiled step), alternately in fresh processes, and the plain damped-least-squares IK of :mod:`benchmarks.retarget`
on the same targets; then every shared human clip (``../shared/data/mocap``, or the repository's copies) retargeted
by both, with the largest joint difference [rad] between their trajectories (#24: ≤ 1e-6).

    python -m benchmarks.retarget_speed [--baseline REV] [--new PATH] [--robot hoap2] [--repeat 2] [--speed-only]
                                        [--equality-only] [--perturb 1e-15] [--options JSON] [--mink]

``--options '{"active_set": "exact"}'`` times a third series, this checkout with those riley options, beside its
defaults (ratios of each over the baseline, per round too); ``--mink`` times mink-style IK (2 it/frame, daqp) on the
targets riley solved in the new tree's processes, and prints riley's frames/s over it (#19's goal: 1.5x).

``--new PATH`` times another checkout instead of this one (e.g. a worktree with only the solver's files changed).
``--perturb 1e-15`` also retargets each clip with the baseline on markers scaled by 1 + 1e-15 and prints how far
that moves the baseline's own trajectory (how far a rounding-level change carries on that clip).
Each process retargets its clip twice and times the second (numba's compiled functions are loaded by the first);
frames/s by wall clock and by the process's CPU time (steadier on a shared machine), the best of ``--repeat``
processes each; the machine's load (``os.getloadavg``) beside them. One JSON line per row.

Figures (rows in ``docs/results/retarget_speed_*.jsonl``, discussed in ``docs/results/README.md``; the 2-core
machine was shared all session, load 3-10, so ratios between processes of one run, not times). HOAP-2 at 7b1f6b5
(``--repeat 3``): CPU 2.94x cf2b1a1's frames/s at load 9.4-10.4 (7.21 -> 2.45 s), 2.33x at load 5.1-6.5 (5.50 ->
2.35 s), short of 3x: riley's report and loop gained about 0.5 s since a051ac3 (``joint_limit_human``, limb reach).
a051ac3 with #24's second pass (IK setup, vectorised LU, batched contact torques): 3.43x at load 2.9-5.4 (5.10 ->
1.49 s), 0.71x the plain DLS IK (stretch goal 0.8x, not met). G1 at 7b1f6b5: 2.44x (load 4.4-5.1). The pass is
bit-identical on every shared clip (``--baseline`` HEAD with its files reverted: max joint difference 0.0 rad).
At b0db367 (d708fa1's solver overhead cut in, ``--repeat 3``, load 2.7-3.5): CPU 3.10x cf2b1a1 (4.81 -> 1.55 s;
per round 3.26, 3.18, 3.10), 0.66x the plain DLS IK; d708fa1 alone is 1.05x its parent's whole retarget in one
process (the two solver modules alternated, 5 rounds each, load 4; 0.0 rad on the 7 clips and G1 karate).
At 398d327 (the KKT assembly folded, ``compiled_step.kkt_system``; ``--repeat 3``, load 4.6-6.0, 2 cores shared):
CPU 3.53x cf2b1a1 (best of 3; per round 4.16, 2.46, 3.00), 0.67x the plain DLS IK; 0.0 rad against 9d4e87e on the 7
clips and G1 karate. At a064cc3 ``--options '{"held_line_search": 5}'`` (load 3.8-4.9): the line search 0.90x the
defaults' frames/s on the karate clip at time scale 1 (best of 3; per round 1.14, 0.91, 0.53), the defaults 2.67x
cf2b1a1 in that run (``docs/results/retarget_speed_*_398d327.jsonl``, ``*_a064cc3.jsonl``).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared" / "data" / "mocap"
KARATE = "cmu_135_02_karate_empi.c3d"
BASELINE = "cf2b1a1"
"""The revision before the compiled step (issue #24's 'today')."""


def _clip_path(name: str) -> Path:
    """A shared clip by file name: ``../shared/data/mocap`` first, then the repository's copy."""
    found = sorted(SHARED.rglob(name)) if SHARED.is_dir() else []
    if found:
        return found[0]
    from benchmarks._data import clip

    return clip(name)


def _worker(path: str, robot: str, out: str, plain: bool, once: bool, perturb: float = 0.0,
            options: dict[str, Any] | None = None, mink: bool = False) -> None:
    """In a fresh process of the checkout on ``sys.path``: retarget twice, time the second (``once``: once, timed),
    save the trajectory; ``perturb``: the markers scaled by ``1 + perturb`` first; ``options``: riley's options;
    ``mink``: also mink-style IK on the targets riley solved (:func:`benchmarks.retarget.mink_ik`, 2 it/frame)."""
    from threadpoolctl import threadpool_limits

    from benchmarks.retarget_quality import _ingest
    from pipeline.stages import StageContext
    from plugins.riley import RileyConfig, RileyRetargeter

    motion = _ingest(Path(path))
    if perturb:
        import dataclasses

        motion = dataclasses.replace(motion, markers=motion.markers * (1.0 + perturb))
    row: dict[str, Any] = {"frames": int(motion.markers.shape[0])}
    with threadpool_limits(1):
        retargeter = RileyRetargeter(RileyConfig(plot=False, **(options or {})))
        ctx = StageContext(robot_name=robot, show_progress=False)
        if not once:
            retargeter.retarget(motion, ctx)
        wall, cpu = time.perf_counter(), time.process_time()
        traj = retargeter.retarget(motion, ctx)
        row.update(wall_s=time.perf_counter() - wall, cpu_s=time.process_time() - cpu)
        if plain:
            row.update(_plain(motion, robot))
        if mink:
            row.update(_mink(motion, robot))
    np.save(out, traj.joint_pos)
    print(json.dumps(row))


def _plain(motion: Any, robot_name: str) -> dict[str, float]:
    """The plain DLS IK of :mod:`benchmarks.retarget` on the clip's scaled keypoints (2 it/frame), wall and CPU."""
    from benchmarks.retarget import _plain_ik
    from pipeline.robot import load_robot
    from plugins.riley.markerset import choose_markerset, compute_keypoints
    from plugins.riley.scaling import human_lengths, robot_lengths, scale_keypoints

    robot = load_robot(robot_name)
    human, ok = compute_keypoints(motion, choose_markerset(motion, "auto"))
    targets, _, _ = scale_keypoints(human, human_lengths(human, ok), robot_lengths(robot, robot.pose_q("stand")))
    cpu = time.process_time()
    wall = _plain_ik(robot, targets)
    return {"plain_wall_s": wall, "plain_cpu_s": time.process_time() - cpu}


def _mink(motion: Any, robot_name: str) -> dict[str, float]:
    """mink's per-frame IK (:func:`benchmarks.retarget.mink_ik`, daqp, 2 it/frame) on riley's recorded targets of
    the clip: its wall and CPU seconds for the frames after the first (as :mod:`benchmarks.retarget` times it)."""
    from benchmarks.retarget import mink_ik, record
    from pipeline.robot import feasibility, load_robot

    robot = load_robot(robot_name)
    rec = record(motion, robot_name)
    cpu = time.process_time()
    wall, qs, _ = mink_ik(robot, rec, feasibility.planning_velocity(robot.description.velocity_limit), 2)
    return {"mink_wall_s": wall, "mink_cpu_s": time.process_time() - cpu, "mink_frames": len(qs) - 1}


def _run(tree: Path, clip: Path, robot: str, out: Path, plain: bool = False, once: bool = False,
         perturb: float = 0.0, options: dict[str, Any] | None = None, mink: bool = False) -> dict[str, Any]:
    """One worker process: this file's :func:`_worker`, with checkout ``tree``'s packages first on the path."""
    env = {**os.environ, "PYTHONPATH": str(tree)}
    cmd = [sys.executable, str(Path(__file__).resolve()), "--worker", str(clip), robot, str(out),
           *(["--plain"] if plain else []), *(["--once"] if once else []), "--perturb", repr(perturb),
           *(["--options", json.dumps(options)] if options else []), *(["--mink"] if mink else [])]
    done = subprocess.run(cmd, cwd=tree, env=env, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise RuntimeError(f"{tree}: the worker failed on {clip.name}:\n{done.stderr[-2000:]}")
    row: dict[str, Any] = json.loads(done.stdout.strip().splitlines()[-1])
    return row


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.retarget_speed")
    parser.add_argument("--baseline", default=BASELINE)
    parser.add_argument("--new", type=Path, default=REPO)
    parser.add_argument("--robot", default="hoap2")
    parser.add_argument("--repeat", type=int, default=2)
    parser.add_argument("--speed-only", action="store_true")
    parser.add_argument("--worker", nargs=3, metavar=("CLIP", "ROBOT", "OUT"))
    parser.add_argument("--plain", action="store_true")
    parser.add_argument("--once", action="store_true")
    parser.add_argument("--equality-only", action="store_true")
    parser.add_argument("--perturb", type=float, default=0.0)
    parser.add_argument("--options", default="", help="riley options for a third series of this checkout, as JSON "
                        "(e.g. '{\"active_set\": \"exact\"}'); its frames/s beside the defaults'")
    parser.add_argument("--mink", action="store_true", help="also time mink-style IK (2 it/frame) on the recorded "
                        "targets, in the new tree's processes (the ratio of each series over it)")
    args = parser.parse_args(argv)
    if args.worker:
        path, robot, out = args.worker
        _worker(path, robot, out, plain=args.plain, once=args.once, perturb=args.perturb,
                options=json.loads(args.options) if args.options else None, mink=args.mink)
        return
    from benchmarks._data import HUMAN_CLIPS

    with tempfile.TemporaryDirectory() as tmp:
        base = Path(tmp) / "baseline"
        subprocess.run(["git", "worktree", "add", "--detach", str(base), args.baseline], cwd=REPO, check=True,
                       capture_output=True)
        try:
            _compare(base, args.new.resolve(), args, Path(tmp), HUMAN_CLIPS)
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(base)], cwd=REPO, check=False,
                           capture_output=True)


def _compare(base: Path, new: Path, args: argparse.Namespace, tmp: Path, clips: tuple[str, ...]) -> None:
    if not args.equality_only:
        _speed(base, new, args, tmp)
    if args.speed_only:
        return
    for name in clips:
        path = _clip_path(name)
        if not path.is_file():
            print(json.dumps({"benchmark": "retarget_speed", "clip": name, "skipped": f"{path} not found"}))
            continue
        qs = {}
        for label, tree in (("baseline", base), ("new", new)):
            _run(tree, path, args.robot, tmp / f"{label}.npy", once=True)
            qs[label] = np.load(tmp / f"{label}.npy")
        diff = float(np.abs(qs["new"] - qs["baseline"]).max())
        row = {"benchmark": "retarget_speed", "robot": args.robot, "clip": name, "frames": len(qs["new"]),
               "max_joint_difference_rad": diff, "within_1e-6": diff <= 1e-6}
        if args.perturb:  # the baseline against itself on markers scaled by 1 + perturb: how far rounding carries
            _run(base, path, args.robot, tmp / "perturbed.npy", once=True, perturb=args.perturb)
            row["baseline_vs_itself_perturbed_rad"] = float(np.abs(np.load(tmp / "perturbed.npy")
                                                                   - qs["baseline"]).max())
        print(json.dumps(row), flush=True)


def _speed(base: Path, new: Path, args: argparse.Namespace, tmp: Path) -> None:
    """The karate clip, alternately on both checkouts, and the plain DLS IK: frames/s and their ratios."""
    karate = _clip_path(KARATE)
    options = json.loads(args.options) if args.options else None
    series = [("baseline", base, None), ("new", new, None), *([("new_options", new, options)] if options else [])]
    runs: dict[str, list[dict[str, Any]]] = {label: [] for label, _, _ in series}
    for k in range(args.repeat):
        for label, tree, opts in series:
            runs[label].append(_run(tree, karate, args.robot, tmp / f"{label}.npy", plain=label == "new",
                                    options=opts, mink=args.mink and label == "new"))
            print(json.dumps({"benchmark": "retarget_speed", "round": k, "tree": label, "options": opts,
                              **runs[label][-1], "load": os.getloadavg()}), flush=True)
    frames = runs["new"][0]["frames"]
    best = {label: {key: min(r[key] for r in rows) for key in ("wall_s", "cpu_s")} for label, rows in runs.items()}
    plain = {key: min(r[key] for r in runs["new"]) for key in ("plain_wall_s", "plain_cpu_s")}
    if options:
        print(json.dumps({"benchmark": "retarget_speed", "robot": args.robot, "options": options,
                          "ratio_options_over_baseline_cpu": best["baseline"]["cpu_s"] / best["new_options"]["cpu_s"],
                          "ratio_options_over_defaults_cpu": best["new"]["cpu_s"] / best["new_options"]["cpu_s"],
                          "per_round_options_over_baseline_cpu": [
                              b["cpu_s"] / o["cpu_s"] for b, o in zip(runs["baseline"], runs["new_options"],
                                                                       strict=True)]}), flush=True)
    if args.mink:  # riley's frames/s over mink's, each series (mink timed on frames 1.., riley on all)
        mink_fps = min(r["mink_frames"] / r["mink_cpu_s"] for r in runs["new"])
        print(json.dumps({"benchmark": "retarget_speed", "robot": args.robot, "mink_frames_per_s_cpu": mink_fps,
                          **{f"ratio_{label}_over_mink_cpu": frames / best[label]["cpu_s"] / mink_fps
                             for label in runs if label != "baseline"}, "goal": 1.5}), flush=True)
    print(json.dumps({
        "benchmark": "retarget_speed", "robot": args.robot, "clip": KARATE, "frames": frames,
        "baseline": args.baseline, "new": str(new),
        "frames_per_s_wall": {"baseline": frames / best["baseline"]["wall_s"], "new": frames / best["new"]["wall_s"],
                              "plain_dls": frames / plain["plain_wall_s"]},
        "frames_per_s_cpu": {"baseline": frames / best["baseline"]["cpu_s"], "new": frames / best["new"]["cpu_s"],
                             "plain_dls": frames / plain["plain_cpu_s"]},
        "ratio_new_over_baseline_wall": best["baseline"]["wall_s"] / best["new"]["wall_s"],
        "ratio_new_over_baseline_cpu": best["baseline"]["cpu_s"] / best["new"]["cpu_s"], "goal": 3.0,
        "ratio_new_over_plain_cpu": plain["plain_cpu_s"] / best["new"]["cpu_s"], "stretch_goal": 0.8,
        "load": os.getloadavg()}), flush=True)


if __name__ == "__main__":
    main()
