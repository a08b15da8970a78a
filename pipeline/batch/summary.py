"""The batch summary table: one row per clip, written as ``summary.csv`` and ``summary.parquet``."""

from __future__ import annotations

import csv
import io
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from pipeline.errors import ConfigError
from pipeline.store import atomic_file, write_text_atomic

# (column, type) — "clip, format, frames, duration, retarget quality metrics, status, error, seconds"
COLUMNS: tuple[tuple[str, str], ...] = (
    ("clip", "str"), ("format", "str"), ("frames", "int"), ("frames_source", "int"), ("duration_s", "float"),
    ("keypoint_rms_m", "float"), ("worst_keypoint", "str"), ("worst_keypoint_rms_m", "float"),
    ("foot_skate_mean_mm", "float"), ("penetration_max_mm", "float"), ("joint_limit_violations", "int"),
    ("status", "str"), ("error", "str"), ("seconds", "float"), ("reused", "bool"), ("source", "str"),
)


def table_rows(rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Rows restricted to :data:`COLUMNS`, missing values as None, sorted by clip."""
    out = [{name: row.get(name) for name, _ in COLUMNS} for row in rows]
    return sorted(out, key=lambda r: str(r["clip"]))


def write_csv(rows: Sequence[Mapping[str, Any]], path: Path) -> None:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=[c for c, _ in COLUMNS], lineterminator="\n")
    writer.writeheader()
    for row in table_rows(rows):
        writer.writerow({k: "" if v is None else v for k, v in row.items()})
    write_text_atomic(path, buf.getvalue())


def write_parquet(rows: Sequence[Mapping[str, Any]], path: Path) -> None:
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError as exc:
        raise ConfigError(f"writing {path.name} needs pyarrow: pip install pyarrow ({exc})") from None
    types = {"str": pa.string(), "int": pa.int64(), "float": pa.float64(), "bool": pa.bool_()}
    schema = pa.schema([(name, types[kind]) for name, kind in COLUMNS])
    table = pa.Table.from_pylist(table_rows(rows), schema=schema)
    with atomic_file(path) as fh:
        pq.write_table(table, fh)


def format_table(rows: Sequence[Mapping[str, Any]]) -> str:
    """A plain-text table for the terminal."""
    lines = [f"{'clip':36} {'status':7} {'frames':>6} {'rms cm':>7} {'skate mm':>8} {'secs':>6}  error"]
    for r in table_rows(rows):
        rms = f"{r['keypoint_rms_m'] * 100:7.2f}" if r["keypoint_rms_m"] is not None else f"{'':7}"
        skate = f"{r['foot_skate_mean_mm']:8.2f}" if r["foot_skate_mean_mm"] is not None else f"{'':8}"
        frames = f"{r['frames']:6d}" if r["frames"] is not None else f"{'':6}"
        secs = f"{r['seconds']:6.1f}" if r["seconds"] is not None else f"{'':6}"
        status = "reused" if r["reused"] and r["status"] == "ok" else str(r["status"])
        lines.append(f"{r['clip'][:36]:36} {status:7} {frames} {rms} {skate} {secs}  {r['error'] or ''}")
    return "\n".join(lines)
