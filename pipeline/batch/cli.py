"""``synergy batch`` and ``synergy report``; added to the main parser by :func:`add_commands`.

``synergy batch`` exits 0 when every clip (and the dataset step) succeeded, 1 when some failed (they are
listed, with their one-line errors, in the table and in ``summary.csv``), 2 for bad input.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from pipeline.config import load_toml


def cmd_batch(args: argparse.Namespace) -> int:
    """``synergy batch``; with the local pool its forkserver starts (and warms up) as soon as the config is read,
    before this process imports the batch's modules (:mod:`pipeline.batch.forkserver`); the process ends without
    its final garbage collections (:func:`pipeline.batch.teardown.freeze_at_exit`)."""
    from pipeline.batch.teardown import freeze_at_exit

    freeze_at_exit()
    config: dict[str, Any] = load_toml(Path(args.config))
    if args.max_frames is not None:
        config["batch"] = {**config.get("batch", {}), "max_frames": args.max_frames}
    if args.executor == "local" and args.workers >= 1:
        from pipeline.batch.forkserver import start_forkserver

        start_forkserver(config, args.sources)

    from pipeline.batch.driver import BatchOptions, run_batch
    from pipeline.batch.forkserver import stop_forkserver
    from pipeline.batch.summary import format_table
    from pipeline.batch.worker import batch_table

    try:
        batch_table(config)
    except BaseException:
        stop_forkserver()  # bad input: end now, not after the forkserver's warm-up
        raise
    out = Path(args.out) if args.out else Path(config.get("run", {}).get("output", "runs")) / "batch"
    options = BatchOptions(executor=args.executor, workers=args.workers, scheduler=args.scheduler,
                           limit=args.limit, progress=not args.json, end_forkserver=True)
    result = run_batch(args.sources, config, out, options)
    payload = result.as_dict()
    if args.json:
        print(json.dumps(payload, indent=2, default=str))
    else:
        ds = result.dataset
        counts = payload["counts"]
        print(format_table(result.rows))
        print(f"{len(result.rows)} clips: {counts['ok']} ok ({payload['reused']} reused), {counts['failed']} failed, "
              f"{counts['not run']} not run, in {result.seconds:.1f} s")
        print("time: " + ", ".join(f"{name.replace('_', ' ')} {seconds:.1f} s" for name, seconds in
                                    payload["phases_s"].items()))
        print(f"dataset features: {ds.get('status')} {ds.get('folder', ds.get('error', ''))}")
        print(f"summary: {out / 'summary.csv'}, {out / 'summary.parquet'}")
    return 0 if payload["ok"] else 1


def cmd_report(args: argparse.Namespace) -> int:
    from pipeline.report import write_report

    path = write_report(Path(args.folder), Path(args.out) if args.out else None)
    if args.json:
        print(json.dumps({"ok": True, "report": str(path)}))
    else:
        print(f"report: {path}")
    return 0


def add_commands(subparsers: Any) -> None:
    """Add ``batch`` and ``report`` to the ``synergy`` subparsers (``argparse._SubParsersAction``)."""
    p = subparsers.add_parser("batch", help="process every clip of a dataset, locally or on Dask")
    p.add_argument("sources", nargs="+", metavar="DIR_OR_GLOB",
                   help="folders (searched recursively), files or quoted glob patterns of clips")
    p.add_argument("--config", required=True, help="run config TOML ([ingest] source is set per clip)")
    p.add_argument("--executor", choices=("local", "dask"), default="local",
                   help="local process pool (default) or dask.distributed")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="Dask scheduler address (default: start a LocalCluster)")
    p.add_argument("--workers", type=int, default=2, help="worker processes (1 thread each; default 2)")
    p.add_argument("--out", default=None, help="batch folder (default: <[run] output>/batch)")
    p.add_argument("--max-frames", type=int, default=None,
                   help="keep only the first N frames of each motion before retargeting (0 = all)")
    p.add_argument("--limit", type=int, default=None, help="process at most N of the clips still to do")
    p.add_argument("--json", action="store_true", help="print one machine-readable summary")
    p.set_defaults(func=cmd_batch)

    p = subparsers.add_parser("report", help="write a self-contained HTML report of a run or batch folder")
    p.add_argument("folder", metavar="RUN_OR_BATCH_DIR")
    p.add_argument("--out", default=None, help="HTML file (default: <folder>/report.html)")
    p.add_argument("--json", action="store_true", help="print one machine-readable summary")
    p.set_defaults(func=cmd_report)
