"""The HTML report of a run folder and of a batch folder: self-contained, rendered by Chromium."""

from __future__ import annotations

import argparse
import re
from pathlib import Path

import pytest

from pipeline.batch import BatchOptions, run_batch
from pipeline.batch.cli import add_commands
from pipeline.config import parse_config
from pipeline.errors import ConfigError
from pipeline.plugins import get_registry
from pipeline.report import render_report, write_report
from pipeline.runner import Runner

from ..batch.conftest import cheap_config
from ..conftest import clip
from ._chromium import open_page
from .test_demo_figures import check_reads_well

CLIP = clip("cmu_basketball_dribble_shoot.c3d")


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("runs")
    raw = {"run": {"name": "short", "output": str(out)},
           "ingest": {"plugin": "c3d", "source": str(CLIP), "plot": True},
           "retarget": {"plugin": "riley", "iterations": 1}}
    return Runner(parse_config(raw, get_registry()), show_progress=False, log=lambda line: None).run().run_dir


@pytest.fixture(scope="module")
def batch_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("batch") / "b"
    bad = out.parent / "broken.c3d"
    bad.write_bytes(b"\x00junk" * 100)
    config = cheap_config()
    config["retarget"] = {**config["retarget"], "plot": True}
    clips = [clip("addbiomech_subject4_squats1.trc"), clip("cmu_12_01_walk.bvh"), bad]
    run_batch(clips, config, out, BatchOptions(workers=2, progress=False))
    return out


def check_self_contained(text: str) -> None:
    assert not re.search(r"""(src|href)\s*=\s*["']?(https?:)?//""", text), "the report refers to the network"
    assert "http://" not in text and "https://" not in text
    for src in re.findall(r"""<img[^>]*src="([^"]{0,30})""", text):
        assert src.startswith("data:image/"), src


def test_run_report_renders_with_its_images(run_dir: Path, tmp_path: Path) -> None:
    path = write_report(run_dir)
    assert path == run_dir / "report.html"
    text = path.read_text()
    check_self_contained(text)
    for needle in ("01_ingest", "02_retarget", "markers.png", "retarget_quality.png", "keypoint_rms_m", "riley"):
        assert needle in text
    page = open_page(path, tmp_path / "profile")
    assert 'data-images="2/2"' in page.dom, page.log[-2000:]
    assert page.console == [], page.console
    assert "Failed to load" not in page.log and "ERR_" not in page.log
    check_reads_well(path, tmp_path / "profile-2")
    assert "keypoint RMS [cm]" in text and "frames in the source clip" not in text  # no max_frames cut here


def test_batch_report_has_the_table_and_a_section_per_clip(batch_dir: Path, tmp_path: Path) -> None:
    out = tmp_path / "elsewhere" / "batch.html"
    write_report(batch_dir, out)
    text = out.read_text()
    check_self_contained(text)
    for name in ("addbiomech_subject4_squats1", "cmu_12_01_walk", "broken"):
        assert f'href="#clip-{name}"' in text and f'id="clip-{name}"' in text
    assert "not a readable C3D file" in text and 'class="failed"' in text
    assert "Dataset features" in text and "03_features" in text
    page = open_page(out, tmp_path / "profile")
    images = text.count("<img ")
    assert images >= 2  # at least retarget_quality.png of both good clips (+ the dataset features' plot)
    assert f'data-images="{images}/{images}"' in page.dom
    assert page.console == [], page.console
    check_reads_well(out, tmp_path / "profile-2")  # the clip table fits 1280 px (it scrolls inside if need be)
    assert "<th title=\"keypoint_rms_m\">keypoint RMS [cm]</th>" in text
    assert "<tr><th>frames in the source clip</th>" in text and "<tr><th>of</th>" not in text  # max_frames = 60
    narrow = open_page(out, tmp_path / "profile-3", width=800)
    width = re.search(r'data-scroll-width="(\d+)"', narrow.dom)
    assert width is not None and int(width.group(1)) <= 800, "even at 800 px only the table scrolls"


def test_console_errors_are_caught(tmp_path: Path) -> None:
    """The console check above really sees errors: a page whose script throws."""
    bad = tmp_path / "bad.html"
    bad.write_text("<!DOCTYPE html><html><body><script>undefinedFunction();</script></body></html>")
    page = open_page(bad, tmp_path / "profile")
    assert any("undefinedFunction" in line for line in page.console), page.log[-2000:]


def test_report_cli_and_errors(run_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    parser = argparse.ArgumentParser(prog="synergy")
    add_commands(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(["report", str(run_dir), "--out", str(tmp_path / "r.html")])
    assert args.func(args) == 0
    assert (tmp_path / "r.html").is_file() and "report:" in capsys.readouterr().out
    with pytest.raises(ConfigError, match="neither a run folder"):
        render_report(tmp_path)
    with pytest.raises(ConfigError, match="does not exist"):
        render_report(tmp_path / "missing")
