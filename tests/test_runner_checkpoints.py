"""A learn stage's checkpoints outlive an interrupted run (Ctrl-C, a crash, a kill) and a resumed run learns what an
uninterrupted one learns, byte for byte (the real punch learner, short episodes, a checkpoint every 2)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pipeline.checkpoints import KEY_FILE, StageInterrupted
from pipeline.cli import main
from pipeline.config import parse_config
from pipeline.errors import RunExistsError, StageError
from pipeline.plugins import get_registry
from pipeline.runner import Runner, clean_stale_temps
from pipeline.store import load_artifact, read_meta
from plugins.punch.training import LearnState

LEARN = {"plugin": "punch", "episodes": 6, "checkpoint_every": 2, "eval_every": 2, "plot": False, "keep_best": False,
         "env": {"duration": 1.7, "reward_bias": 0.0, "motion": {"start": 1.0}}}
"""Three PGPE pairs (checkpoints after episodes 2, 4 and 6) of the punch 2.5 s early, so that it hits the ball in
1.7 s of simulation (as tests/plugins/punch's EARLY_PUNCH) and every pair moves θ; the last mean policy is kept."""
REPO = Path(__file__).resolve().parents[1]
REAL_SAVE = LearnState.save


def plan(output: Path, name: str, seed: int = 3, **learn: object):
    return parse_config({"run": {"name": name, "output": str(output), "seed": seed}, "learn": {**LEARN, **learn}},
                        get_registry())


def saves(monkeypatch: pytest.MonkeyPatch, stop_after: int = 0, exc: BaseException | None = None) -> list[int]:
    """Record the episodes at which the learner saves a checkpoint; raise ``exc`` right after save ``stop_after``
    (the checkpoint is on disk: an interruption between two episodes)."""
    done: list[int] = []

    def save(self: LearnState, path: Path) -> None:
        REAL_SAVE(self, path)
        done.append(len(self.curve))
        if exc is not None and len(done) == stop_after:
            raise exc

    monkeypatch.setattr(LearnState, "save", save)
    return done


@pytest.fixture(scope="module")
def straight(tmp_path_factory: pytest.TempPathFactory):
    """The uninterrupted run: its policy and its stage folder's files."""
    output = tmp_path_factory.mktemp("straight")
    policy = Runner(plan(output, "a"), show_progress=False, log=lambda line: None).run().artifact("learn")
    assert np.count_nonzero(policy.theta[:100]) == 100  # every pair moved it: a resume that lost one shows
    return policy, output / "a" / "05_learn"


def same_policy(folder: Path, straight_policy) -> None:
    policy = load_artifact(folder)
    assert policy.theta.tobytes() == straight_policy.theta.tobytes()
    assert policy.learning_curve.tobytes() == straight_policy.learning_curve.tobytes()
    assert policy.config == straight_policy.config


def test_ctrl_c_keeps_the_checkpoint_and_resume_learns_the_uninterrupted_policy(tmp_path, monkeypatch, straight):
    policy_a, folder_a = straight
    assert not (folder_a.parent / "05_learn.checkpoint").exists()  # a finished stage leaves no checkpoint folder
    assert (folder_a / "checkpoint.npz").is_file()  # ... its last one is in the stage folder (`resume = ...` reads it)
    done = saves(monkeypatch, stop_after=2, exc=KeyboardInterrupt())
    with pytest.raises(StageInterrupted) as caught:
        Runner(plan(tmp_path, "b"), show_progress=False, log=lambda line: None).run()
    run_dir = tmp_path / "b"
    ckpt = run_dir / "05_learn.checkpoint"
    assert caught.value.folder == ckpt and caught.value.stage == "learn" and done == [2, 4]
    assert sorted(p.name for p in run_dir.iterdir()) == ["05_learn.checkpoint", "config.toml"]
    key = json.loads((ckpt / KEY_FILE).read_text())
    assert key["config_hash"] == read_meta(folder_a)["config_hash"] and key["stage"] == "learn"
    with np.load(ckpt / "checkpoint.npz") as z:
        assert len(z["curve"]) == 4

    with pytest.raises(RunExistsError, match=r"holds the checkpoint 05_learn.checkpoint .* --resume"):
        Runner(plan(tmp_path, "b"), show_progress=False).run()
    done.clear()
    lines: list[str] = []
    Runner(plan(tmp_path, "b"), resume=True, show_progress=False, log=lines.append).run()
    assert done == [6]  # continued after episode 4: one more pair, not the whole run again
    assert lines[0] == f"learn: continuing from the checkpoint in {ckpt}"
    same_policy(run_dir / "05_learn", policy_a)
    assert read_meta(run_dir / "05_learn")["content_hash"] == read_meta(folder_a)["content_hash"]
    assert read_meta(run_dir / "05_learn")["extra"]["resumed_from_checkpoint"] is True
    assert not ckpt.exists()
    assert (run_dir / "05_learn" / "checkpoint.npz").read_bytes() == (folder_a / "checkpoint.npz").read_bytes()


def test_a_changed_config_or_force_never_uses_a_checkpoint_and_keeps_it_aside(tmp_path, monkeypatch):
    done = saves(monkeypatch, stop_after=1, exc=KeyboardInterrupt())
    with pytest.raises(StageInterrupted):
        Runner(plan(tmp_path, "c"), show_progress=False, log=lambda line: None).run()
    run_dir = tmp_path / "c"
    ckpt = run_dir / "05_learn.checkpoint"
    first = (ckpt / "checkpoint.npz").read_bytes()
    old_hash = json.loads((ckpt / KEY_FILE).read_text())["config_hash"]

    done.clear()
    lines: list[str] = []
    changed = plan(tmp_path, "c", seed=4)  # another seed: another config hash
    with pytest.raises(StageInterrupted):
        Runner(changed, resume=True, show_progress=False, log=lines.append).run()
    aside = run_dir / f"05_learn.checkpoint-{old_hash[:12]}"
    assert lines[0] == f"learn: checkpoint {ckpt} not used (another config or input); kept as {aside}"
    assert done == [2]  # learnt from the start
    assert (aside / "checkpoint.npz").read_bytes() == first

    seed4_hash = json.loads((ckpt / KEY_FILE).read_text())["config_hash"]
    done = saves(monkeypatch)
    lines.clear()
    Runner(changed, force=True, show_progress=False, log=lines.append).run()
    assert done == [2, 4, 6]  # --force: from the start again, the seed-4 checkpoint kept aside as well
    aside4 = run_dir / f"05_learn.checkpoint-{seed4_hash[:12]}"
    assert lines[0] == f"learn: checkpoint {ckpt} not used (no --resume); kept as {aside4}"
    assert (aside / "checkpoint.npz").read_bytes() == first and (aside4 / "checkpoint.npz").is_file()
    assert "resumed_from_checkpoint" not in read_meta(run_dir / "05_learn")["extra"]
    assert sorted(p.name for p in run_dir.glob("05_learn.checkpoint*")) == sorted([aside.name, aside4.name])


def test_a_crash_after_a_checkpoint_says_where_it_is_and_resume_continues(tmp_path, monkeypatch, straight):
    saves(monkeypatch, stop_after=1, exc=RuntimeError("the simulation blew up"))
    with pytest.raises(StageError, match=r"blew up; earlier stages are kept; its checkpoint is kept in .*"
                                         r"05_learn\.checkpoint: --resume continues from it"):
        Runner(plan(tmp_path, "d"), show_progress=False, log=lambda line: None).run()
    done = saves(monkeypatch)
    Runner(plan(tmp_path, "d"), resume=True, show_progress=False, log=lambda line: None).run()
    assert done == [4, 6]
    same_policy(tmp_path / "d" / "05_learn", straight[0])


def test_an_interruption_before_the_first_checkpoint_leaves_nothing(tmp_path, monkeypatch):
    def stop(self, path):
        raise KeyboardInterrupt

    monkeypatch.setattr(LearnState, "save", stop)
    with pytest.raises(KeyboardInterrupt) as caught:
        Runner(plan(tmp_path, "e"), show_progress=False, log=lambda line: None).run()
    assert not isinstance(caught.value, StageInterrupted)  # nothing saved: nothing to resume
    assert not (tmp_path / "e").exists()  # a new run that produced nothing leaves nothing, as before


KILL_AFTER_TWO_SAVES = """
import json, os, signal, sys
from pathlib import Path
from pipeline.config import parse_config
from pipeline.plugins import get_registry
from pipeline.runner import Runner
from plugins.punch.training import LearnState

real, done = LearnState.save, []

def save(self, path):
    real(self, path)
    done.append(1)
    if len(done) == 2:
        os.kill(os.getpid(), signal.SIGKILL)

LearnState.save = save
Runner(parse_config(json.loads(sys.argv[1]), get_registry()), show_progress=False).run()
"""


def test_a_killed_run_keeps_its_checkpoint_through_the_next_runs_stale_temp_cleaning(tmp_path, straight):
    raw = {"run": {"name": "k", "output": str(tmp_path), "seed": 3}, "learn": LEARN}
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.run([sys.executable, "-c", KILL_AFTER_TWO_SAVES, json.dumps(raw)], cwd=REPO, env=env,
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == -9, proc.stderr
    run_dir = tmp_path / "k"
    temps = [p.name for p in run_dir.iterdir() if p.name.startswith(".05_learn.tmp-")]
    assert len(temps) == 1  # the killed writer's temporary folder, which the next run removes
    assert clean_stale_temps(run_dir) == temps
    with np.load(run_dir / "05_learn.checkpoint" / "checkpoint.npz") as z:
        assert len(z["curve"]) == 4
    Runner(plan(tmp_path, "k"), resume=True, show_progress=False, log=lambda line: None).run()
    same_policy(run_dir / "05_learn", straight[0])


def test_the_cli_prints_where_the_checkpoint_is_and_the_command_that_resumes_it(tmp_path, monkeypatch, capsys,
                                                                                straight):
    out = tmp_path / "runs" / "punch"
    argv = ["learn", "--task", "punch", "--seed", "3", "--out", str(out),
            *(f"--set={k}={v}" for k, v in {"episodes": 6, "checkpoint_every": 2, "eval_every": 2, "plot": "false",
                                             "keep_best": "false", "env.duration": 1.7, "env.reward_bias": 0.0,
                                             "env.motion.start": 1.0}.items())]
    saves(monkeypatch, stop_after=2, exc=KeyboardInterrupt())
    assert main(argv) == 130
    last = capsys.readouterr().err.strip().splitlines()[-1]
    command = " ".join(["synergy", *argv, "--resume"])
    assert last == (f"synergy: interrupted; finished stages are kept, learn's checkpoint is in "
                    f"{out / '05_learn.checkpoint'}; continue it with: {command}")
    done = saves(monkeypatch)
    assert main([*argv, "--resume"]) == 0
    assert done == [6]
    same_policy(out / "05_learn", straight[0])


TERMINATE_AFTER_TWO_SAVES = """
import os, signal, sys
from pipeline.cli import main
from plugins.punch.training import LearnState

real, done = LearnState.save, []

def save(self, path):
    real(self, path)
    done.append(1)
    if len(done) == 2:
        os.kill(os.getpid(), signal.SIGTERM)

LearnState.save = save
sys.exit(main(sys.argv[1:]))
"""


def test_kill_with_sigterm_stops_the_cli_as_ctrl_c_does(tmp_path, straight):
    out = tmp_path / "runs" / "t"
    argv = ["learn", "--task", "punch", "--seed", "3", "--out", str(out),
            *(f"--set={k}={v}" for k, v in {"episodes": 6, "checkpoint_every": 2, "eval_every": 2, "plot": "false",
                                             "keep_best": "false", "env.duration": 1.7, "env.reward_bias": 0.0,
                                             "env.motion.start": 1.0}.items())]
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.run([sys.executable, "-c", TERMINATE_AFTER_TWO_SAVES, *argv], cwd=REPO, env=env,
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 130, proc.stderr
    assert proc.stderr.strip().splitlines()[-1].startswith(
        f"synergy: interrupted; finished stages are kept, learn's checkpoint is in {out / '05_learn.checkpoint'}; ")
    assert sorted(p.name for p in out.iterdir()) == ["05_learn.checkpoint", "config.toml"]  # no temporary left
    assert main([*argv, "--resume"]) == 0
    same_policy(out / "05_learn", straight[0])


TERMINATE_IN_THE_DEMOS_RETARGET = """
import os, signal, sys
from pipeline.cli import main
from plugins.riley import RileyRetargeter

def retarget(self, motion, ctx):
    os.kill(os.getpid(), signal.SIGTERM)
    raise AssertionError("SIGTERM did not stop the demo")

RileyRetargeter.retarget = retarget
sys.exit(main(sys.argv[1:]))
"""


def test_kill_with_sigterm_stops_the_demo_as_ctrl_c_does(tmp_path):
    """``synergy demo`` killed in its first run's retarget: exit 130, the interrupted line, the finished ingest kept and
    no temporary folder left behind."""
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.run([sys.executable, "-c", TERMINATE_IN_THE_DEMOS_RETARGET, "demo", "--out", str(tmp_path)],
                          cwd=REPO, env=env, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 130, proc.stderr
    assert proc.stderr.strip().splitlines()[-1] == "synergy: interrupted; finished stages are kept"
    runs = [p for p in (tmp_path / "demo").iterdir() if p.is_dir()]
    assert len(runs) == 1 and (runs[0] / "01_ingest" / "meta.json").is_file()
    assert not [p for p in tmp_path.rglob("*") if ".tmp" in p.name]
