"""Files a plugin reads beyond its input artifacts (pipeline.stages.StagePlugin.reads) enter its stage's config hash,
so ``--resume`` and a batch's reuse of a clip rerun the stage when one changes: the punch executor's shipped policy
(models/<robot>/punch_policy/) and riley's marker set (a user's TOML file, or the shipped sets under "auto")."""

from __future__ import annotations

import shutil
from pathlib import Path

from pipeline.batch import BatchOptions, run_batch
from pipeline.config import parse_config
from pipeline.plugins import get_registry
from pipeline.runner import Runner
from plugins.riley import RileyConfig, RileyRetargeter
from plugins.riley.markerset import MARKERSET_DIR, markerset_files

from .batch.conftest import cheap_config
from .conftest import clip
from .robot._edited import edited_robot_folder

CLIP = "cmu_basketball_dribble_shoot.c3d"


def test_resume_reruns_the_punch_executor_after_its_shipped_policy_changes(tmp_path):
    robot = edited_robot_folder(tmp_path, "hoap2", "[limits]", "[limits]")
    policy = robot / "punch_policy"

    def config():
        raw = {"run": {"name": "p", "output": str(tmp_path / "runs"), "robot": str(robot)},
               "execute": {"plugin": "punch", "input": str(policy), "shipped_policy": True, "plot": False}}
        return parse_config(raw, get_registry())

    assert not Runner(config()).run().stages[0].skipped
    assert Runner(config(), resume=True).run().stages[0].skipped
    (policy / "README.md").write_text("notes edited\n")  # not read by the stage
    assert Runner(config(), resume=True).run().stages[0].skipped
    provenance = policy / "provenance.json"
    provenance.write_text(provenance.read_text().rstrip().rstrip("}") + ', "retrained": true}\n')
    assert not Runner(config(), resume=True).run().stages[0].skipped
    assert Runner(config(), resume=True).run().stages[0].skipped


def test_riley_reads_its_marker_set():
    assert markerset_files("auto") == tuple(sorted(MARKERSET_DIR.glob("*.toml")))
    assert markerset_files("cmu41") == (MARKERSET_DIR / "cmu41.toml",)
    assert RileyRetargeter.reads(RileyConfig(marker_set="cmu41"), "hoap2") == (MARKERSET_DIR / "cmu41.toml",)


def test_a_batch_redoes_a_clip_after_its_marker_set_file_is_edited(tmp_path: Path) -> None:
    marker_set = tmp_path / "my_set.toml"
    shutil.copy(MARKERSET_DIR / "cmu41.toml", marker_set)
    config = cheap_config()
    config["retarget"] = {**config["retarget"], "marker_set": str(marker_set)}
    out, options = tmp_path / "batch", BatchOptions(workers=1, progress=False)
    first = run_batch([str(clip(CLIP))], config, out, options)
    assert [r["status"] for r in first.rows] == ["ok"]
    assert run_batch([str(clip(CLIP))], config, out, options).rows[0]["reused"]
    marker_set.write_text(marker_set.read_text() + "\n# a keypoint's markers retuned by the user\n")
    again = run_batch([str(clip(CLIP))], config, out, options).rows[0]
    assert again["status"] == "ok" and not again["reused"]
