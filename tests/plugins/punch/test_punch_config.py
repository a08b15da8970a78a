"""The punch learner's nested config: one dataclass per sub-table, listed by ``synergy plugins``, written into the
run folder as tables, kept in the policy and rebuilt by the executor through the run config's own reader."""

from __future__ import annotations

import dataclasses
import json
import tomllib
from functools import reduce

import pytest
import tomli_w

from pipeline.artifacts import Policy
from pipeline.cli import main
from pipeline.config import parse_config
from pipeline.errors import ConfigError, InputError
from pipeline.plugins import get_registry
from pipeline.stages import StageContext
from plugins.punch import PunchEnvConfig, PunchExecutor, PunchLearner, PunchLearnerConfig
from plugins.punch.learner import MOVED_OPTIONS, learner_config
from plugins.punch.options import BallConfig, PgpeConfig


def test_describe_names_the_default_algorithm():
    assert PunchLearnerConfig().algorithm == "pgpe"
    assert "PGPE" in PunchLearner.describe() and PunchLearner.describe().index("PGPE") < 60


def test_synergy_plugins_lists_the_nested_options_with_their_one_default(capsys):
    assert main(["plugins", "learn:punch", "--json"]) == 0
    options = {o["name"]: o for o in json.loads(capsys.readouterr().out)["plugin"]["options"]}
    assert options["env.ball.gap"]["default"] == BallConfig().gap and options["env.ball.gap"]["unit"] == "m"
    assert options["pgpe.sigma"] == {**options["pgpe.sigma"], "type": "float", "default": PgpeConfig().sigma,
                                     "unit": "m/s", "required": False}
    assert options["env.com_control"]["allowed"] == ["filter", "zmp"]
    assert {"episodes", "algorithm", "actor_critic.discount", "env.zmp_loop.pole_ratio", "env.motion.bias",
            "env.control.com_arm_cost"} <= set(options)
    assert "env" not in options and "pgpe" not in options  # a sub-table is listed as its options
    assert all(o["doc"] for o in options.values()), [k for k, o in options.items() if not o["doc"]]
    assert main(["plugins", "learn:punch"]) == 0
    text = capsys.readouterr().out
    assert "\nenv.ball.gap " in text
    assert text.rstrip().endswith("a dotted option is a key of a sub-table: env.physics_dt is `physics_dt = ...` in "
                                  "[learn.env] (--set env.physics_dt=...)")


def test_every_moved_flat_key_points_at_an_option_that_exists():
    cfg = PunchLearnerConfig()
    for old, new in MOVED_OPTIONS.items():
        value = reduce(getattr, new.split("."), cfg)
        assert isinstance(value, int | float | str), (old, new)
        assert old not in {f.name for f in dataclasses.fields(PunchLearnerConfig)}


def test_the_resolved_config_round_trips_through_the_run_folder_s_toml():
    raw = {"learn": {"plugin": "punch", "episodes": 4, "pgpe": {"sigma": 0.05},
                     "env": {"com_control": "filter", "ball": {"gap": 0.02}}}}
    first = parse_config(raw, get_registry())
    table = first.stages["learn"].as_table()
    assert table["env"]["ball"]["gap"] == 0.02 and table["env"]["control"]["com_arm_cost"] == 100.0
    text = tomli_w.dumps(first.as_toml_dict())
    assert "[learn.env.ball]" in text and "[learn.pgpe]" in text
    again = parse_config(tomllib.loads(text), get_registry())
    assert again.stages["learn"].options == first.stages["learn"].options
    assert again.stages["learn"].config_hash(again.settings) == first.stages["learn"].config_hash(first.settings)
    other = parse_config({"learn": {**raw["learn"], "env": {"ball": {"gap": 0.021}}}}, get_registry())
    assert other.stages["learn"].config_hash(other.settings) != first.stages["learn"].config_hash(first.settings)


@pytest.fixture(scope="module")
def policy():
    cfg = PunchLearnerConfig(episodes=2, env=PunchEnvConfig(duration=0.5), eval_every=0, checkpoint_every=0,
                             plot=False)
    return cfg, PunchLearner(cfg).learn(None, StageContext(seed=5, show_progress=False))


def test_the_policy_keeps_the_resolved_table_and_the_executor_rebuilds_it(policy):
    cfg, learnt = policy
    assert learnt.config["env"]["ball"]["gap"] == cfg.env.ball.gap
    # the defaults of issue #22: the closed ZMP loop of ch. 4.3 and the PGPE σ that learns through it
    assert learnt.config["env"]["com_control"] == "zmp" and learnt.config["pgpe"]["sigma"] == 0.01
    assert learner_config(learnt) == cfg
    rollout = PunchExecutor(PunchExecutor.Config(plot=False, video=False)).execute(
        learnt, StageContext(show_progress=False))
    assert rollout.summary_stats["ball_momentum_kg_m_s"] == learnt.config["learned_momentum"]
    assert rollout.time[-1] == pytest.approx(0.5)


def _edited(learnt: Policy, config: dict) -> Policy:
    return dataclasses.replace(learnt, config=config)


def test_a_policy_with_a_bad_value_fails_naming_its_key_path(policy):
    _, learnt = policy
    bad = json.loads(json.dumps(learnt.config))
    bad["env"]["ball"]["gap"] = -0.01
    with pytest.raises(InputError, match=r"^\[execute\] punch: the policy's learner config is invalid: "
                                         r"\[learn\.env\.ball\] gap = -0\.01: must be > 0 m") as info:
        PunchExecutor().execute(_edited(learnt, bad), StageContext(show_progress=False))
    assert not isinstance(info.value, ConfigError)  # a policy file is input, not the run's config
    assert info.value.evidence["table"] == "learn.env.ball" and info.value.evidence["key"] == "gap"
    typo = json.loads(json.dumps(learnt.config))
    typo["env"]["durration"] = 1.0
    with pytest.raises(InputError, match=r"\[learn\.env\] unknown key 'durration' \(did you mean 'duration'\?\)"):
        PunchExecutor().execute(_edited(learnt, typo), StageContext(show_progress=False))


def test_a_policy_of_learner_0_2_is_refused_with_the_fix(policy):
    _, learnt = policy
    old = {k: v for k, v in learnt.config.items() if k not in ("pgpe", "actor_critic")}
    old.update(pgpe_sigma=0.05, ball_gap=0.0175)
    with pytest.raises(InputError, match=r"flat options of punch learner 0\.2 \(ball_gap, pgpe_sigma\); relearn"):
        PunchExecutor().execute(_edited(learnt, old), StageContext(show_progress=False))
