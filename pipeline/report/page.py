"""Rendering a run or batch folder as one self-contained HTML page (written atomically).

Images are embedded as base64 ``data:`` URIs; videos are embedded up to ``VIDEO_EMBED_LIMIT`` bytes and
linked by a relative path otherwise. The page loads nothing from the network.
"""

from __future__ import annotations

import base64
import csv
import hashlib
import html
import os
import time
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from pipeline.errors import ConfigError
from pipeline.report.collect import (
    IMAGE_TYPES,
    VIDEO_TYPES,
    RunInfo,
    StageInfo,
    is_batch_folder,
    is_run_folder,
    read_json,
    read_run,
)
from pipeline.report.labels import describe, show
from pipeline.runner import write_text_atomic

VIDEO_EMBED_LIMIT = 25 * 1024 * 1024
BATCH_COLUMNS = ("clip", "status", "format", "frames", "duration_s", "keypoint_rms_m", "worst_keypoint",
                 "foot_skate_mean_mm", "penetration_max_mm", "joint_limit_violations", "seconds", "error")

# The numbers shown first for each artifact kind (keys of StageInfo.numbers).
HEADLINE: dict[str, tuple[str, ...]] = {
    "motion": ("motion.frames", "motion.rate_hz", "motion.duration_s", "motion.points", "motion.valid_fraction",
               "repairs.max_frames.of"),
    "robot_trajectory": ("report.keypoint_rms_m", "report.worst_keypoint", "report.worst_keypoint_rms_m",
                         "report.foot_skate_mean_mm", "report.penetration_max_mm", "report.joint_limit_violations",
                         "report.frames"),
    "feature_basis": ("method", "array recon_error"),
    "feature_space": ("method", "task", "dims", "rule"),
    "rollout": ("backend", "summary_stats.mode", "summary_stats.fell", "summary_stats.fall_time_s",
                "summary_stats.ball_momentum_kg_m_s", "summary_stats.executed", "summary_stats.com_lowering_pct",
                "summary_stats.min_zmp_margin_mm", "summary_stats.demonstration_correlation",
                "summary_stats.min_support_margin_m", "summary_stats.com_over_support_fraction",
                "summary_stats.zmp_inside_fraction", "summary_stats.penetration_max_mm"),
    "policy": ("task", "algorithm", "seed"),
}

CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Roboto,sans-serif;margin:2em auto;max-width:1200px;color:#222;
padding:0 1em}
h1{font-size:1.6em}h2{border-bottom:2px solid #ddd;padding-bottom:.2em;margin-top:2em}h3{margin-top:1.5em}
table{border-collapse:collapse;margin:.5em 0;font-size:.9em}td,th{border:1px solid #ddd;padding:.25em .6em;
text-align:left;vertical-align:top}th{background:#f4f4f4;cursor:pointer}tr.failed td{background:#fdecea}
td.num{text-align:right;font-variant-numeric:tabular-nums;white-space:nowrap}.muted{color:#777}
td{overflow-wrap:anywhere}.scroll{max-width:100%;overflow-x:auto}td.error{min-width:14em;max-width:32em}
code.key{color:#999;font-size:.8em;margin-left:.5em}figure{margin:.5em 0;max-width:100%}img{max-width:100%;
border:1px solid #eee;margin:.5em 0}video{max-width:100%}pre{background:#f8f8f8;padding:.8em;overflow:auto}
.err{color:#b00020}details{margin:.5em 0}.grid{display:flex;flex-wrap:wrap;gap:1em}
"""

# Sorts a table by a clicked header; records how many images decoded and how wide the page lays out against the
# window (data-images, data-scroll-width, data-viewport-width: checked by the tests in headless Chromium).
SCRIPT = """
document.querySelectorAll('table.sortable th').forEach(function(th, i){th.addEventListener('click', function(){
 var tb=th.closest('table').tBodies[0], rows=Array.prototype.slice.call(tb.rows), asc=th.dataset.asc!=='1';
 rows.sort(function(a,b){var x=a.cells[i].textContent, y=b.cells[i].textContent, p=parseFloat(x), q=parseFloat(y);
  var c=(!isNaN(p)&&!isNaN(q))?p-q:x.localeCompare(y); return asc?c:-c;});
 th.dataset.asc=asc?'1':'0'; rows.forEach(function(r){tb.appendChild(r);});});});
window.addEventListener('load', function(){var imgs=document.images, ok=0;
 for(var i=0;i<imgs.length;i++){if(imgs[i].complete&&imgs[i].naturalWidth>0){ok++;}}
 document.body.setAttribute('data-images', ok+'/'+imgs.length);
 document.body.setAttribute('data-scroll-width', document.documentElement.scrollWidth);
 document.body.setAttribute('data-viewport-width', document.documentElement.clientWidth);});
"""


def esc(value: Any) -> str:
    return html.escape(str(value), quote=True)


def fmt(value: Any) -> str:
    """A value for people (see :func:`pipeline.report.labels.show`)."""
    return show(value)


def kv_table(items: Mapping[str, Any]) -> str:
    """Rows of already human-readable keys and their values."""
    rows = "".join(f"<tr><th>{esc(k)}</th><td>{esc(fmt(v))}</td></tr>" for k, v in items.items())
    return f"<table>{rows}</table>" if rows else ""


def numbers_table(numbers: Mapping[str, Any], keys: bool = False) -> str:
    """Rows of machine keys shown by their label and unit (values converted to it); ``keys`` adds the raw key."""
    rows = []
    for key, value in numbers.items():
        label = describe(key)
        raw = f'<code class="key">{esc(key)}</code>' if keys else ""
        rows.append(f"<tr><th>{esc(label.text)}{raw}</th><td>{esc(show(value, label.scale))}</td></tr>")
    return f"<table>{''.join(rows)}</table>" if rows else ""


def _is_number(value: Any) -> bool:
    if isinstance(value, bool):
        return False
    if isinstance(value, int | float):
        return True
    try:
        float(str(value))
    except ValueError:
        return False
    return True


def data_table(rows: Sequence[Mapping[str, Any]], columns: Sequence[str], link: str | None = None) -> str:
    """A sortable table; headers and numbers as :func:`numbers_table` shows them; scrolls rather than overflow."""
    labels = {c: describe(c) for c in columns}
    head = "".join(f'<th title="{esc(c)}">{esc(labels[c].text)}</th>' for c in columns)
    body = []
    for row in rows:
        cells = []
        for c in columns:
            value = row.get(c)
            text = esc(show(value, labels[c].scale) if _is_number(value) else fmt(value))
            if c == link:
                text = f'<a href="#{esc(anchor(str(value)))}">{text}</a>'
            cls = ' class="num"' if value not in (None, "") and _is_number(value) else \
                ' class="error"' if c == "error" else ""
            cells.append(f"<td{cls}>{text}</td>")
        cls = ' class="failed"' if row.get("status") == "failed" else ""
        body.append(f"<tr{cls}>{''.join(cells)}</tr>")
    return (f'<div class="scroll"><table class="sortable"><thead><tr>{head}</tr></thead>'
            f'<tbody>{"".join(body)}</tbody></table></div>')


def anchor(name: str) -> str:
    return "clip-" + "".join(ch if ch.isalnum() or ch in "-_" else "_" for ch in name)


def image_tag(path: Path) -> str:
    data = base64.b64encode(path.read_bytes()).decode()
    return (f'<figure><img alt="{esc(path.name)}" src="data:{IMAGE_TYPES[path.suffix.lower()]};base64,{data}">'
            f'<figcaption class="muted">{esc(path.name)}</figcaption></figure>')


def video_tag(path: Path, html_dir: Path) -> str:
    kind = VIDEO_TYPES[path.suffix.lower()]
    if path.stat().st_size <= VIDEO_EMBED_LIMIT:
        src = f"data:{kind};base64,{base64.b64encode(path.read_bytes()).decode()}"
    else:
        src = esc(Path(os.path.relpath(path, html_dir)).as_posix())
    return (f'<figure><video controls preload="metadata" src="{src}"></video>'
            f'<figcaption class="muted">{esc(path.name)}</figcaption></figure>')


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def stage_section(stage: StageInfo, html_dir: Path, level: int, seen: dict[str, str] | None = None) -> str:
    """One stage: plugin, hashes and headline numbers, its figures and videos, all its numbers folded.

    A figure byte-identical to one shown earlier (``seen``: digest -> "stage/name") is named, not shown again."""
    meta, entry = stage.meta, stage.run_entry
    seen = {} if seen is None else seen
    head = {"plugin": f"{meta.get('plugin', '?')} {meta.get('plugin_version', '')}".strip(),
            "artifact": meta.get("kind"), "seconds": entry.get("seconds"),
            "skipped (unchanged)": entry.get("skipped"), "content hash": str(meta.get("content_hash", ""))[:12],
            "config hash": str(meta.get("config_hash", ""))[:12]}
    head.update({describe(k).text: show(stage.numbers[k], describe(k).scale)
                 for k in HEADLINE.get(str(meta.get("kind")), ()) if k in stage.numbers})
    parts = [f"<h{level}>{esc(stage.folder.name)}</h{level}>",
             kv_table({k: v for k, v in head.items() if v is not None and v != ""})]
    media, same = [], []
    for image in stage.images:
        digest = _digest(image)
        if digest in seen:
            same.append(f"{esc(image.name)} is the same figure as {esc(seen[digest])} above")
            continue
        seen[digest] = f"{stage.folder.name}/{image.name}"
        media.append(image_tag(image))
    media += [video_tag(p, html_dir) for p in stage.videos]
    if media:
        parts.append(f'<div class="grid">{"".join(media)}</div>')
    parts += [f'<p class="muted same">{line}</p>' for line in same]
    if stage.numbers:
        parts.append(f"<details><summary>all numbers ({len(stage.numbers)})</summary>"
                     f"{numbers_table(stage.numbers, keys=True)}</details>")
    return "\n".join(parts)


def run_section(run: RunInfo, html_dir: Path, level: int = 2) -> str:
    parts: list[str] = []
    if run.manifest and run.manifest.get("status") == "failed":
        parts.append(f'<p class="err">failed: {esc(run.manifest.get("row", {}).get("error", ""))}</p>')
    if not run.stages and not parts:
        parts.append('<p class="muted">no stage folders</p>')
    seen: dict[str, str] = {}
    parts += [stage_section(s, html_dir, level, seen) for s in run.stages]
    if run.config_text:
        parts.append(f"<details><summary>config.toml</summary><pre>{esc(run.config_text)}</pre></details>")
    return "\n".join(parts)


def _page(title: str, body: Iterable[str]) -> str:
    stamp = time.strftime("%Y-%m-%d %H:%M")
    return (f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8"><title>{esc(title)}</title>'
            f'<meta name="viewport" content="width=device-width, initial-scale=1"><style>{CSS}</style></head>'
            f'<body><h1>{esc(title)}</h1><p class="muted">synergy report, {stamp}</p>\n' + "\n".join(body)
            + f"\n<script>{SCRIPT}</script></body></html>\n")


def _batch_rows(folder: Path, batch: Mapping[str, Any] | None) -> list[dict[str, Any]]:
    if batch and batch.get("rows"):
        return [dict(r) for r in batch["rows"]]
    with (folder / "summary.csv").open(newline="") as fh:
        return [dict(r) for r in csv.DictReader(fh)]


def render_batch(folder: Path, html_dir: Path) -> str:
    batch = read_json(folder / "batch.json")
    rows = _batch_rows(folder, batch)
    body: list[str] = []
    if batch:
        body.append(kv_table({"clips": batch.get("clips"), "ok": batch.get("counts", {}).get("ok"),
                              "failed": batch.get("counts", {}).get("failed"),
                              "not run": batch.get("counts", {}).get("not run"), "reused": batch.get("reused"),
                              "executor": batch.get("executor"), "workers": batch.get("workers"),
                              "seconds": batch.get("seconds")}))
    body += ["<h2>Clips</h2>", data_table(rows, BATCH_COLUMNS, link="clip")]
    dataset = folder / "dataset"
    body.append("<h2>Dataset features</h2>")
    if dataset.is_dir():
        body.append(run_section(read_run(dataset), html_dir, level=3))
    else:
        body.append(f'<p class="muted">{esc((batch or {}).get("dataset", {}).get("error", "none"))}</p>')
    for row in sorted(rows, key=lambda r: str(r.get("clip"))):
        clip_dir = folder / "clips" / str(row.get("clip"))
        body.append(f'<h2 id="{esc(anchor(str(row.get("clip"))))}">{esc(row.get("clip"))} '
                    f'<span class="muted">({esc(row.get("status"))})</span></h2>')
        if row.get("error"):
            body.append(f'<p class="err">{esc(row["error"])}</p>')
        if clip_dir.is_dir():
            body.append(run_section(read_run(clip_dir), html_dir, level=3))
    return _page(f"Batch {folder.name}", body)


def render_report(folder: Path, html_dir: Path | None = None) -> str:
    """The HTML text of the report of ``folder`` (a run folder or a batch folder)."""
    folder = Path(folder)
    html_dir = Path(html_dir) if html_dir is not None else folder
    if not folder.is_dir():
        raise ConfigError(f"report: {folder} does not exist or is not a folder; pass a run or batch folder",
                          path=str(folder))
    if is_batch_folder(folder):
        return render_batch(folder, html_dir)
    if is_run_folder(folder):
        run = read_run(folder)
        return _page(f"Run {folder.name}", [run_section(run, html_dir)])
    raise ConfigError(f"report: {folder} is neither a run folder (run.json, NN_<stage>/) nor a batch folder "
                      "(batch.json, clips/); pass one of those", path=str(folder))


def write_report(folder: Path, out: Path | None = None) -> Path:
    """Write the report of ``folder`` to ``out`` (default ``<folder>/report.html``) atomically; return it."""
    target = Path(out) if out is not None else Path(folder) / "report.html"
    target.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(target, render_report(Path(folder), target.parent.resolve()))
    return target
