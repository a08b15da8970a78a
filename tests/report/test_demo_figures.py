"""The figures and reports of the demo's three runs (clip, squat, punch; cheaper settings): every legend entry
has data, and each report reads well in headless Chromium at 1280 px (no overflow, no figure twice, labels
and numbers for people)."""

from __future__ import annotations

import re
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from pipeline.cli import demo_configs
from pipeline.config import parse_config
from pipeline.plots import LegendWithoutDataWarning, read_legend_check
from pipeline.plugins import get_registry
from pipeline.report import write_report
from pipeline.runner import Runner

from ._chromium import open_page

FIGURES = {"clip": {"markers.png", "retarget_quality.png", "com_zmp.png"},
           "squat": {"markers.png", "retarget_quality.png", "recon_error.png", "manipulability.png", "squat.png"},
           "punch": {"retarget_quality.png", "recon_error.png", "manipulability.png", "learning_curve.png",
                     "policy.png", "com_reference.png"}}
RAW_KEY = re.compile(r"^[a-z0-9]+(_[a-z0-9]+)+$")  # keypoint_rms_m: a machine name, not a label
E_NOTATION = re.compile(r"^[-+]?\d+(\.\d+)?e[-+]\d+$")
"""6.9e-10, 1e+31: Python writes an exponent's sign always, so a hash of digits and one e (6e39783, 147280547e31, a
config hash's prefix in the batch table) is not a number."""


@pytest.fixture(scope="module")
def demo(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict[str, Path], list[warnings.WarningMessage]]:
    """The demo's runs with a 1-iteration retarget (no video), 2 punch episodes of 2 s, a small punch video."""
    out = tmp_path_factory.mktemp("demo")
    configs: dict[str, dict[str, Any]] = demo_configs(out)
    assert set(configs) == set(FIGURES), "the demo's runs changed: update FIGURES"
    for raw in configs.values():
        raw["retarget"].update(iterations=1, video=False)
    configs["punch"]["learn"].update(episodes=2, env={"duration": 2.0}, eval_every=1, checkpoint_every=0)
    configs["punch"]["execute"].update(video=True, video_width=160, video_height=120, video_fps=10.0)
    runs = {}
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", LegendWithoutDataWarning)
        for name, raw in configs.items():
            runs[name] = Runner(parse_config(raw, get_registry()), show_progress=False,
                                log=lambda line: None).run().run_dir
    return runs, list(caught)


def test_every_legend_entry_of_the_demo_figures_has_data(
        demo: tuple[dict[str, Path], list[warnings.WarningMessage]]) -> None:
    runs, caught = demo
    for name, folder in runs.items():
        pngs = sorted(folder.glob("*/*.png"))
        assert FIGURES[name] <= {p.name for p in pngs}, (name, [p.name for p in pngs])
        for png in pngs:
            check = read_legend_check(png)
            assert check is not None, f"{png} was not saved through pipeline.plots.save_figure (legends unchecked)"
            assert check == "ok", f"{png}: {check}"
    assert not [w for w in caught if issubclass(w.category, LegendWithoutDataWarning)]


def _cells(html: str, tag: str) -> list[str]:
    """Texts of every <tag> cell, tags inside stripped, the raw-key <code> hints removed."""
    html = re.sub(r'<code class="key">.*?</code>', "", html)
    html = re.sub(r"<details>.*?</details>", "", html, flags=re.S)  # the folded "all numbers" keep raw values
    return [re.sub(r"<[^>]+>", "", c).strip() for c in re.findall(rf"<{tag}[^>]*>(.*?)</{tag}>", html, re.S)]


def check_reads_well(html: Path, profile: Path) -> str:
    """Chromium at 1280 px: no horizontal overflow, every image decodes, no console error; no figure twice;
    headline labels are words, numbers without e-notation. Returns the page text."""
    text = html.read_text()
    page = open_page(html, profile, width=1280)
    scroll = re.search(r'data-scroll-width="(\d+)"', page.dom)
    viewport = re.search(r'data-viewport-width="(\d+)"', page.dom)
    assert scroll and viewport, page.log[-2000:]
    assert int(scroll.group(1)) <= int(viewport.group(1)), f"{html}: the page is {scroll.group(1)} px wide"
    images = re.findall(r'<img[^>]*src="data:image/[^;]+;base64,([^"]+)"', text)
    assert f'data-images="{len(images)}/{len(images)}"' in page.dom and page.console == [], page.console
    assert len(images) == len(set(images)), f"{html}: a figure is shown twice"
    raw = [c for c in _cells(text, "th") if RAW_KEY.match(c)]
    assert raw == [], f"{html}: machine names as labels: {raw}"
    enotation = [c for c in _cells(text, "td") if any(E_NOTATION.match(v) for v in c.split(", "))]
    assert enotation == [], f"{html}: numbers in e-notation: {enotation[:5]}"
    return text


def test_demo_reports_read_well_in_chromium(demo: tuple[dict[str, Path], list[warnings.WarningMessage]],
                                            tmp_path: Path) -> None:
    runs, _ = demo
    for name, folder in runs.items():
        text = check_reads_well(write_report(folder), tmp_path / f"profile-{name}")
        assert "keypoint RMS [cm]" in text and "floor penetration, max [mm]" in text
    punch = (runs["punch"] / "report.html").read_text()
    # the execute stage runs HOAP-2's shipped policy (not the 2-episode one): its CoM figure differs from 05_learn's
    assert punch.count('alt="com_reference.png"') == 2 and "shipped policy learned by" in punch
    assert punch.count("<video ") == 1


def test_the_punch_video_has_the_configured_size_and_rate(
        demo: tuple[dict[str, Path], list[warnings.WarningMessage]]) -> None:
    import imageio.v2 as iio

    reader: Any = iio.get_reader(demo[0]["punch"] / "06_execute" / "punch.mp4", format="FFMPEG")
    with reader:
        fps = float(reader.get_meta_data()["fps"])
        first = np.asarray(reader.get_data(0))
    assert first.shape == (120, 160, 3) and 5.0 < fps <= 10.0 + 1e-6, (first.shape, fps)


def test_bad_punch_video_options_are_config_errors() -> None:
    from pipeline.errors import ConfigError
    from plugins.punch.executor import PunchExecutorConfig

    with pytest.raises(ConfigError, match=r"\[execute\] video_height = 121; it must be an even number"):
        PunchExecutorConfig(video_height=121)
    with pytest.raises(ConfigError, match=r"video_fps = -1.0; it must be a positive frame rate"):
        PunchExecutorConfig(video_fps=-1.0)
