"""The batch summary table (pipeline.batch.summary): its columns, CSV and Parquet files, and the terminal table."""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

import pyarrow.parquet as pq

from pipeline.batch.summary import COLUMNS, format_table, table_rows, write_csv, write_parquet

NAMES = [name for name, _ in COLUMNS]


def rows() -> list[dict[str, Any]]:
    return [
        {"clip": "walk_02", "format": "c3d", "frames": 240, "keypoint_rms_m": 0.0234, "foot_skate_mean_mm": 1.5,
         "status": "ok", "seconds": 12.34, "reused": True, "not_a_column": "dropped"},
        {"clip": "jump_01", "format": "bvh", "status": "failed", "error": "jump_01.bvh: frame 3: bad channel count",
         "reused": False},
    ]


def test_rows_keep_exactly_the_columns_sorted_by_clip() -> None:
    table = table_rows(rows())
    assert [r["clip"] for r in table] == ["jump_01", "walk_02"]
    assert all(list(r) == NAMES for r in table)
    assert table[0]["frames"] is None and table[1]["frames"] == 240


def test_csv_has_the_header_and_empty_cells_for_missing_values(tmp_path: Path) -> None:
    path = tmp_path / "summary.csv"
    write_csv(rows(), path)
    with path.open(newline="") as fh:
        read = list(csv.DictReader(fh))
    assert list(read[0]) == NAMES
    assert read[0]["clip"] == "jump_01" and read[0]["frames"] == "" and read[0]["error"].startswith("jump_01.bvh")
    assert read[1]["keypoint_rms_m"] == "0.0234" and read[1]["reused"] == "True"
    assert [p.name for p in tmp_path.iterdir()] == ["summary.csv"]  # written atomically: no temporary left


def test_parquet_has_the_declared_types_and_nulls(tmp_path: Path) -> None:
    path = tmp_path / "summary.parquet"
    write_parquet(rows(), path)
    table = pq.read_table(path)
    types = {"str": "string", "int": "int64", "float": "double", "bool": "bool"}
    assert [(f.name, str(f.type)) for f in table.schema] == [(name, types[kind]) for name, kind in COLUMNS]
    data = table.to_pylist()
    assert data[0]["frames"] is None and data[1]["frames"] == 240 and data[1]["seconds"] == 12.34


def test_the_terminal_table_shows_reused_clips_rms_in_cm_and_errors() -> None:
    lines = format_table(rows()).splitlines()
    assert lines[0].split() == ["clip", "status", "frames", "rms", "cm", "skate", "mm", "secs", "error"]
    failed, reused = lines[1], lines[2]
    assert failed.split()[:2] == ["jump_01", "failed"] and failed.endswith("jump_01.bvh: frame 3: bad channel count")
    assert reused.split() == ["walk_02", "reused", "240", "2.34", "1.50", "12.3"]
