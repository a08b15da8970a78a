from __future__ import annotations

import json
import subprocess
import sys

from pipeline.cli import main

from ._bags import drive, write_bag
from .conftest import clip


def test_plugins_text_and_json(capsys):
    assert main(["plugins"]) == 0
    text = capsys.readouterr().out
    assert "ingest" in text and "c3d" in text and "mujoco" in text
    assert main(["plugins", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)["plugins"]
    assert {"stage", "name", "version", "source"} <= set(rows[0])


def test_demo_runs_end_to_end_and_never_overwrites(tmp_path):
    cmd = [sys.executable, "-m", "pipeline.cli", "demo", "--out", str(tmp_path), "--json"]
    first = subprocess.run(cmd, capture_output=True, text=True)
    assert first.returncode == 0, first.stderr
    doc = json.loads(first.stdout)
    assert doc["demo_dir"].endswith("demo") and len(doc["reports"]) == 3
    clip, squat, punch = ({s["stage"]: s for s in run["stages"]} for run in doc["runs"])
    assert clip["ingest"]["artifact"]["markers"] == [494, 41, 3]
    assert "markers.png" in clip["ingest"]["extras"] and "com_zmp.png" in clip["execute"]["extras"]
    assert "retarget_quality.png" in clip["retarget"]["extras"] and "retarget.mp4" in clip["retarget"]["extras"]
    assert clip["retarget"]["artifact"]["joint_pos"] == [494, 21]
    meta = json.loads((tmp_path / "demo" / "clip" / "06_execute" / "meta.json").read_text())
    stats = meta["fields"]["summary_stats"]
    assert stats["mode"] == "kinematic" and stats["feet_on_ground_fraction"] == 1.0
    assert stats["penetration_max_mm"] <= 2.0
    # chapter 5: squat demonstration -> retarget -> PCA -> selection -> feature-space squat
    assert [s for s in squat] == ["ingest", "retarget", "features", "select", "execute"]
    squat_meta = json.loads((tmp_path / "demo" / "squat" / "06_execute" / "meta.json").read_text())
    squat_stats = squat_meta["fields"]["summary_stats"]
    assert squat_stats["fell"] is False and squat_stats["com_lowering_pct"] >= 25.0
    assert (tmp_path / "demo" / "squat" / "report.html").is_file()
    # chapter 4 in chapter 5's space: karate clip -> retarget -> PCA -> selection -> punch learning -> MuJoCo
    assert [s for s in punch] == ["ingest", "retarget", "features", "select", "learn", "execute"]
    assert punch["ingest"]["artifact"]["markers"] == [5202, 41, 3]
    learn_meta = json.loads((tmp_path / "demo" / "punch" / "05_learn" / "meta.json").read_text())
    assert learn_meta["fields"]["config"]["use_space"] is True and learn_meta["fields"]["config"]["space"]
    punch_stats = json.loads((tmp_path / "demo" / "punch" / "06_execute" / "meta.json").read_text()
                             )["fields"]["summary_stats"]
    assert "punch.mp4" in punch["execute"]["extras"] and "learning_curve.png" in punch["learn"]["extras"]
    assert punch_stats["ball_momentum_kg_m_s"] > 0.02 and not punch_stats["jumped"] and not punch_stats["fell"]
    second = subprocess.run(cmd, capture_output=True, text=True)
    assert json.loads(second.stdout)["demo_dir"].endswith("demo-2")


def test_single_stage_commands(tmp_path, capsys):
    out = tmp_path / "stand"
    assert main(["execute", "--on", "mujoco", "--set", "duration=0.2", "--set", "plot=false",
                 "--out", str(out), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["stages"][0]["artifact"]["time"] == [21]
    assert main(["execute", "--on", "mujoco", "--out", str(out)]) == 2
    assert "exists" in capsys.readouterr().err
    assert main(["execute", "--on", "mujoco", "--set", "durration=1", "--out", str(tmp_path / "x")]) == 2
    assert "unknown key 'durration'" in capsys.readouterr().err
    assert main(["ingest", str(tmp_path / "clip.xyz")]) == 2
    assert "no ingest plugin reads '.xyz' files" in capsys.readouterr().err


def test_ingest_bad_input_exits_2_without_traceback_and_writes_nothing(tmp_path):
    bag = write_bag(tmp_path / "drive.bag", drive().topics, "ros1")
    cases = [
        ([str(bag), "--set", "topics=['/nope']"], "/nope"),
        ([str(bag), "--set", "frames=['ghost']"], "ghost"),
        ([str(tmp_path), "--plugin", "rosbag"], "not a ROS 2 bag"),
        ([str(clip("cmu_basketball_dribble_shoot.c3d")), "--set", "units='furlong'"], "units"),
    ]
    for i, (args, needle) in enumerate(cases):
        out = tmp_path / "runs" / f"case{i}"
        proc = subprocess.run([sys.executable, "-m", "pipeline.cli", "ingest", *args, "--out", str(out)],
                              capture_output=True, text=True)
        assert proc.returncode == 2, (args, proc.stderr)
        assert "Traceback" not in proc.stderr and proc.stderr.startswith("synergy: error: ")
        assert proc.stderr.count("\n") == 1 and needle in proc.stderr, proc.stderr
        assert not out.exists()


def test_ingest_plot_flag_and_summary(tmp_path, capsys):
    out = tmp_path / "bvh"
    assert main(["ingest", str(clip("cmu_12_01_walk.bvh")), "--plot", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "38 points, 524 frames @ 120 Hz" in text and "up axis y" in text and "gaps: none" in text
    assert (out / "01_ingest" / "markers.png").is_file()


def test_retarget_command_on_an_ingested_clip(tmp_path, capsys):
    source = clip("cmu_basketball_dribble_shoot.c3d")
    assert main(["ingest", str(source), "--out", str(tmp_path / "clip"), "--json"]) == 0
    capsys.readouterr()
    assert main(["retarget", str(tmp_path / "clip" / "01_ingest"), "--robot", "hoap2", "--set", "plot=false",
                 "--out", str(tmp_path / "hoap2"), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["stages"][0]["artifact"]["joint_pos"] == [494, 21]
    meta = json.loads((tmp_path / "hoap2" / "02_retarget" / "meta.json").read_text())
    assert meta["fields"]["report"]["joint_limit_violations"] == 0
    assert meta["input_hashes"]["motion"]
