"""The hardware executor's options are checked when the config is parsed; its token never reaches a file."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import tomllib

import pytest

from pipeline.config import parse_config
from pipeline.errors import ConfigError
from pipeline.plugins import get_registry
from pipeline.redaction import REDACTED
from pipeline.report import write_report
from pipeline.runner import Runner
from pipeline.store import Provenance, save_artifact
from plugins.hardware_execute import HardwareExecutorConfig

from .conftest import TOKEN, wave

SECRET_TOKEN = "Zq8-not-in-any-file-4rTy"  # a test token, strong enough for the rule


def parse(**execute: object) -> object:
    # an input folder: the hardware executor needs a trajectory (the run's stage graph is checked when parsing)
    return parse_config({"execute": {"plugin": "hardware", "input": "runs/r/02_retarget", **execute}}, get_registry())


@pytest.mark.parametrize(("key", "value", "allowed"), [
    ("velocity_limit", math.nan, "finite number >= 0.0 and <= 100.0"),
    ("effort_limit", math.nan, "finite number >= 0.0 and <= 1000.0"),
    ("watchdog_timeout", math.inf, "finite number > 0.0 and <= 5.0"),
    ("watchdog_timeout", 0.0, "finite number > 0.0"),
    ("heartbeat_period", -0.01, "finite number > 0.0"),
    ("rate", math.nan, "finite number >= 0.0"),
    ("connect_timeout", math.inf, "> 0.0"),
    ("zmp_margin", -math.inf, ">= 0.0"),
    ("start_tolerance", math.nan, "> 0.0 and <= 0.5"),
    ("max_ack_loss", 1.5, ">= 0.0 and <= 1.0"),
    ("ack_loss_window", 0, ">= 1"),
    ("port", 70000, "<= 65535"),
])
def test_numeric_options_must_be_finite_and_in_range(key, value, allowed):
    # the plugin's own check, whatever the config parser does before it
    with pytest.raises(ConfigError) as info:
        HardwareExecutorConfig(**{key: value})  # type: ignore[arg-type]
    msg = str(info.value)
    assert msg.startswith(f"{key} = {value!r} is out of range: it must be a ")
    assert allowed in msg and f"fix {key} in the [execute] table" in msg and "\n" not in msg
    # and at parse time: one line naming the table and the key (the generic non-finite rule of
    # pipeline/config.py may answer first for NaN and infinity)
    with pytest.raises(ConfigError) as parsed:
        parse(**{key: value})
    assert str(parsed.value).startswith("[execute] ") and key in str(parsed.value) and "\n" not in str(parsed.value)


def test_heartbeat_must_be_shorter_than_the_watchdog():
    with pytest.raises(ConfigError, match=r"heartbeat_period = 0\.3 must be shorter than watchdog_timeout = 0\.2"):
        parse(heartbeat_period=0.3)
    assert parse(heartbeat_period=0.3, watchdog_timeout=0.5) is not None


def test_nan_in_a_toml_file_is_one_line_exit_2(tmp_path):
    cfg = tmp_path / "bad.toml"
    cfg.write_text(f'[run]\nname = "x"\noutput = "{tmp_path / "runs"}"\n[execute]\nplugin = "hardware"\n'
                   "velocity_limit = nan\n")
    proc = subprocess.run([sys.executable, "-m", "pipeline.cli", "run", str(cfg)], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert proc.stderr.strip().count("\n") == 0 and "velocity_limit" in proc.stderr and "nan" in proc.stderr
    assert not (tmp_path / "runs").exists()


def test_weak_or_redacted_token_in_the_config_is_refused():
    with pytest.raises(ConfigError, match=r"token is too weak \(4 characters") as info:
        parse(token="abcd")
    assert "abcd" not in str(info.value)
    with pytest.raises(ConfigError, match="saved configs never hold the token; set the environment variable "
                                          "SYNERGY_BRIDGE_TOKEN"):
        parse(token=REDACTED)
    assert "token" not in repr(HardwareExecutorConfig(token=TOKEN)).replace("token_env", "")


def test_the_token_is_never_written_to_config_meta_or_report(tmp_path):
    traj_dir = tmp_path / "traj"
    save_artifact(wave(seconds=0.3, amplitude=0.2), traj_dir, Provenance("retarget", "test", "0"))
    raw = {"run": {"name": "secret", "output": str(tmp_path / "runs")},
           "execute": {"plugin": "hardware", "input": str(traj_dir), "token": SECRET_TOKEN}}
    config = parse_config(raw, get_registry())
    assert config.stages["execute"].options.token == SECRET_TOKEN  # the run itself still has it
    result = Runner(config).run()
    run_dir = tmp_path / "runs" / "secret"
    report = write_report(run_dir)
    files = [p for p in run_dir.rglob("*") if p.is_file()]
    assert {"config.toml", "meta.json", "report.html"} <= {p.name for p in files}
    for path in files:
        assert SECRET_TOKEN.encode() not in path.read_bytes(), path
    saved = tomllib.loads((run_dir / "config.toml").read_text())
    assert saved["execute"]["token"] == REDACTED and saved["execute"]["token_env"] == "SYNERGY_BRIDGE_TOKEN"
    meta = json.loads(next(run_dir.glob("*_execute/meta.json")).read_text())
    assert meta["extra"]["options"]["token"] == REDACTED
    assert REDACTED in report.read_text().replace("&lt;", "<").replace("&gt;", ">")
    # the config hash does not depend on the token: it cannot be used to test guesses either
    other = parse_config({**raw, "execute": {**raw["execute"], "token": TOKEN}}, get_registry())
    assert other.stages["execute"].config_hash(other.settings) == meta["config_hash"]
    assert result.stages[-1].artifact.backend == "hardware-dry-run"
