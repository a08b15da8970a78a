"""The shipped punch policy (plugins.punch.shipped): the executor runs it instead of its input and says so; a missing
or damaged one is one InputError naming the path; the demo uses it where the robot ships one."""

from __future__ import annotations

import json
import shutil

import pytest

from pipeline.errors import InputError
from pipeline.robot import load_robot
from pipeline.stages import StageContext
from pipeline.store import Provenance, save_artifact
from plugins.punch import PunchExecutor, PunchLearner, PunchLearnerConfig
from plugins.punch.options import PunchEnvConfig, PunchMotionConfig
from plugins.punch.shipped import FOLDER, PROVENANCE, load_shipped

from ...conftest import REPO

EARLY_PUNCH = PunchEnvConfig(duration=1.7, motion=PunchMotionConfig(start=1.0), reward_bias=0.0)
"""The default task with the punch 2.5 s earlier (as in test_punch.py): a hit in 1.7 s of simulation."""


def _learn(seed: int, episodes: int = 2):
    cfg = PunchLearnerConfig(episodes=episodes, env=EARLY_PUNCH, plot=False, checkpoint_every=0, eval_every=0)
    return PunchLearner(cfg).learn(None, StageContext(seed=seed, show_progress=False))


@pytest.fixture(scope="module")
def robot_with_policy(tmp_path_factory):
    """A copy of HOAP-2's description with a policy learnt here shipped in it (4 PGPE episodes, seed 11)."""
    folder = tmp_path_factory.mktemp("robot") / "hoap2"
    shutil.copytree(REPO / "models" / "hoap2", folder, ignore=shutil.ignore_patterns(FOLDER))
    policy = _learn(11, episodes=4)
    save_artifact(policy, folder / FOLDER, Provenance("learn", "punch", PunchLearner.version))
    (folder / FOLDER / PROVENANCE).write_text(json.dumps({
        "command": "a test", "seed": 11, "episodes": 4, "versions": {},
        "baseline_momentum_kg_m_s": policy.config["baseline_momentum"],
        "learned_momentum_kg_m_s": policy.config["learned_momentum"]}))
    return load_robot(folder), policy


def test_the_executor_runs_the_shipped_policy_instead_of_its_input_and_says_so(robot_with_policy):
    robot, shipped = robot_with_policy
    ctx = StageContext(robot_name=str(robot.description.folder), show_progress=False)
    short_run = _learn(5)  # what the demo's short learning run hands over
    execute = PunchExecutor(PunchExecutor.Config(plot=False, video=False, shipped_policy=True))
    stats = execute.execute(short_run, ctx).summary_stats
    assert stats["ball_momentum_kg_m_s"] == shipped.config["learned_momentum"]  # the shipped one, replayed
    ratio = shipped.config["learned_momentum"] / shipped.config["baseline_momentum"]
    assert stats["executed"] == f"shipped policy learned by `a test` (seed 11, 4 episodes): ×{ratio:.2f}"
    assert stats["input_policy_momentum_kg_m_s"] == short_run.config["learned_momentum"]
    own = PunchExecutor(PunchExecutor.Config(plot=False, video=False)).execute(short_run, ctx).summary_stats
    assert own["ball_momentum_kg_m_s"] == short_run.config["learned_momentum"]
    assert own["executed"] == "the input policy: pgpe_symmetric, 2 episodes, seed 5"
    assert own["ball_momentum_kg_m_s"] != stats["ball_momentum_kg_m_s"]


def test_a_missing_or_damaged_shipped_policy_is_one_line_naming_the_path(robot_with_policy, tmp_path):
    robot, _ = robot_with_policy
    bare = tmp_path / "bare"
    shutil.copytree(robot.description.folder, bare, ignore=shutil.ignore_patterns(FOLDER))
    with pytest.raises(InputError, match=r"^\[execute\] punch: robot 'hoap2' ships no punch policy \(.*punch_policy "
                                         r"has no meta\.json\); or set \[execute\] shipped_policy = false"):
        load_shipped(load_robot(bare))
    broken = tmp_path / "broken"
    shutil.copytree(robot.description.folder, broken)
    prov = broken / FOLDER / PROVENANCE
    prov.write_text(json.dumps({k: v for k, v in json.loads(prov.read_text()).items() if k != "command"}))
    with pytest.raises(InputError, match=r"provenance\.json lacks command; restore it") as info:
        load_shipped(load_robot(broken))
    assert "\n" not in str(info.value) and info.value.evidence["key"] == "command"
    meta = broken / FOLDER / "meta.json"
    meta.write_text(meta.read_text().replace('"seed": 11', '"seed": 12'))
    with pytest.raises(InputError, match="was modified after it was written"):
        load_shipped(load_robot(broken))


def test_the_demo_executes_the_shipped_policy_only_where_the_robot_ships_one(tmp_path):
    from pipeline.cli import demo_configs

    assert demo_configs(tmp_path, "hoap2")["punch"]["execute"]["shipped_policy"] is True
    assert demo_configs(tmp_path, "kid")["punch"]["execute"]["shipped_policy"] is False


def test_hoap2_s_shipped_policy_was_learned_at_the_defaults_and_replays_its_recorded_punch():
    """models/hoap2/punch_policy: learned by the study at the learner's defaults (the closed ZMP loop, PGPE σ =
    0.01); executed, it gives the momentum its learner recorded, and provenance.json's figures are the policy's."""
    robot = load_robot("hoap2")
    shipped = load_shipped(robot)
    p, c = shipped.provenance, shipped.policy.config
    defaults = PunchLearnerConfig()
    assert p["com_control"] == c["env"]["com_control"] == defaults.env.com_control
    assert p["pgpe_sigma"] == c["pgpe"]["sigma"] == defaults.pgpe.sigma
    assert p["seed"] == shipped.policy.seed and p["episodes"] == len(shipped.policy.learning_curve)
    assert p["learned_momentum_kg_m_s"] == c["learned_momentum"]
    assert p["baseline_momentum_kg_m_s"] == c["baseline_momentum"]
    rollout = PunchExecutor(PunchExecutor.Config(plot=False, video=False)).execute(
        shipped.policy, StageContext(show_progress=False))
    stats = rollout.summary_stats
    print(f"\nshipped: {shipped.describe(stats['ball_momentum_kg_m_s'])}")
    assert stats["ball_momentum_kg_m_s"] == pytest.approx(c["learned_momentum"], rel=1e-6)
    assert not rollout.fell and not stats["jumped"]
    assert stats["ball_momentum_kg_m_s"] / c["baseline_momentum"] == pytest.approx(p["ratio"], rel=1e-6)
