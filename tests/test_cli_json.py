"""``--json`` carries each stage's summary figures (units in the key names) and the notable defaults used;
``synergy bench --json`` and argparse errors print one JSON document too."""

from __future__ import annotations

import json
import subprocess
import sys

from pipeline.cli import main

from .conftest import REPO, clip


def _meta(folder) -> dict:
    return json.loads((folder / "meta.json").read_text())


def test_execute_json_has_the_rollout_figures_and_the_defaults_used(tmp_path, capsys):
    out = tmp_path / "stand"
    assert main(["execute", "--on", "mujoco", "--set", "duration=0.2", "--set", "plot=false", "--out", str(out),
                 "--json"]) == 0
    entry = json.loads(capsys.readouterr().out)["stages"][0]
    stats = _meta(out / "06_execute")["fields"]["summary_stats"]
    assert entry["figures"]["fell"] is stats["fell"] is False
    assert entry["figures"]["duration_s"] == stats["duration_s"]
    assert set(entry["figures"]) <= set(stats)
    assert entry["defaults_used"] == {"mode": "dynamic", "balance": "off"}
    assert main(["execute", "--on", "mujoco", "--set", "duration=0.2", "--set", "plot=false", "--set", "mode='dynamic'",
                 "--out", str(tmp_path / "set")]) == 0
    text = capsys.readouterr().out
    assert 'defaults used: balance = "off" (set them in [execute]' in text and "mode = " not in text


def test_the_chain_reports_rms_chosen_dims_and_the_select_task_default(tmp_path, capsys):
    out = tmp_path / "runs"
    cfg = tmp_path / "run.toml"
    cfg.write_text(f'[run]\nname = "chain"\noutput = "{out}"\n'
                   f'[ingest]\nplugin = "c3d"\nsource = "{clip("cmu_basketball_dribble_shoot.c3d")}"\n'
                   '[retarget]\nplugin = "riley"\nplot = false\n[features]\nplugin = "pca"\n'
                   '[select]\nplugin = "manipulability"\nplot = false\nframes = 10\n')
    assert main(["run", str(cfg), "--json"]) == 0
    stages = {s["stage"]: s for s in json.loads(capsys.readouterr().out)["stages"]}
    run = out / "chain"
    assert stages["ingest"]["figures"] == {"points": 41, "frames": 494, "rate_hz": 120.0,
                                           "duration_s": 494 / 120.0}
    report = _meta(run / "02_retarget")["fields"]["report"]
    assert stages["retarget"]["figures"]["keypoint_rms_m"] == report["keypoint_rms_m"]
    assert stages["retarget"]["figures"]["joint_limit_violations"] == report["joint_limit_violations"]
    assert stages["features"]["figures"]["features"] == 21
    assert stages["select"]["figures"]["chosen_dims"] == _meta(run / "04_select")["fields"]["dims"]
    assert stages["select"]["defaults_used"] == {"task": "squat", "rule": "task"}  # the task's own: plateau
    assert stages["retarget"]["defaults_used"] == {}
    run_json = json.loads((run / "run.json").read_text())
    assert [s["stage"] for s in run_json["stages"]] == list(stages)


def test_bench_json_is_one_document_with_ok(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "pipeline.cli", "bench", "ingest", "--json"], cwd=REPO,
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(proc.stdout)
    assert doc["ok"] is True and doc["benchmarks"] == ["ingest"]
    assert doc["results"][0]["benchmark"] == "machine" and len(doc["results"]) > 1
    assert all("versions" in row for row in doc["results"])


def test_unknown_benchmark_and_usage_errors_are_json_under_json(capsys):
    assert main(["bench", "nope", "--json"]) == 2
    doc = json.loads(capsys.readouterr().out)
    assert doc == {"ok": False, "error": doc["error"], "type": "ConfigError"} and "unknown benchmarks nope" in \
        doc["error"]
    proc = subprocess.run([sys.executable, "-m", "pipeline.cli", "plugins", "--json", "--bogus"], capture_output=True,
                          text=True)
    assert proc.returncode == 2
    doc = json.loads(proc.stdout)
    assert doc["ok"] is False and doc["type"] == "UsageError" and "--bogus" in doc["error"]
    assert "usage:" in proc.stderr and "Traceback" not in proc.stderr
    plain = subprocess.run([sys.executable, "-m", "pipeline.cli", "run", "--bogus"], capture_output=True, text=True)
    assert plain.returncode == 2 and plain.stdout == ""
