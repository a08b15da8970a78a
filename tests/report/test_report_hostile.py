"""`synergy report` on a run folder whose arrays.npz is hostile: bounded memory, the report still written."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from pipeline.store import Provenance, save_artifact

from ..conftest import REPO, sample_artifacts
from ..test_store import write_zip_bomb

# Peak memory of the child itself: VmHWM belongs to the process's own address space (new at exec), whereas
# getrusage's ru_maxrss keeps the high-water mark of the pytest process it was forked from.
MEASURE = ("import re, sys\nfrom pipeline.cli import main\nrc = main(sys.argv[1:])\n"
           "hwm = re.search(r'VmHWM:\\s+(\\d+) kB', open('/proc/self/status').read()).group(1)\n"
           "print('maxrss_kb', hwm, file=sys.stderr)\nsys.exit(rc)\n")


def test_a_zip_bomb_in_a_stage_folder_is_skipped_not_inflated(tmp_path: Path) -> None:
    run = tmp_path / "run"
    basis = sample_artifacts()[2]  # a FeatureBasis: its small recon_error array is what the report would list
    save_artifact(basis, run / "03_features", Provenance(stage="features", plugin="pca", plugin_version="1"))
    npz = run / "03_features" / "arrays.npz"
    npz.unlink()
    write_zip_bomb(npz)  # declares 1.1 GB; the report's reader must refuse it from the declared size
    out = tmp_path / "report.html"
    proc = subprocess.run([sys.executable, "-c", MEASURE, "report", str(run), "--out", str(out)],
                          capture_output=True, text=True, cwd=REPO)
    assert proc.returncode == 0, proc.stderr
    rss_kb = int(next(line for line in proc.stderr.splitlines() if line.startswith("maxrss_kb")).split()[1])
    assert rss_kb / 1024 < 800, f"{rss_kb / 1024:.0f} MB: the report inflated the hostile array"
    html = out.read_text()
    assert "03_features" in html and "feature_basis" in html  # the stage is still reported
    offset = f"{basis.offset[0]:.4f}"
    assert offset not in html  # but none of the bombed file's arrays were read
