"""Many learning seeds through the batch executors (local process pool or Dask): one run folder per seed.

``run_seeds({"plugin": "punch", "episodes": 300}, seeds=range(5), out_dir="runs/punch-seeds")`` runs the
learn stage once per seed with the same code path as a clip batch, and returns one summary row per seed.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from pipeline.batch.executors import Task, run_dask, run_local
from pipeline.resources import DEFAULT_ROBOT


def learn_seed(seed: str, config: Mapping[str, Any], out_dir: str, clip_id: str | None = None) -> dict[str, Any]:
    """One seed's learn stage in ``<out_dir>/<clip_id>``; a summary row (errors become a failed row)."""
    from pipeline.config import parse_config
    from pipeline.errors import SynergyError
    from pipeline.plugins import get_registry
    from pipeline.runner import Runner

    name = clip_id or f"seed-{seed}"
    raw = {"run": {"name": name, "output": out_dir, "robot": config.get("robot", DEFAULT_ROBOT), "seed": int(seed)},
           "learn": dict(config["learn"])}
    try:
        result = Runner(parse_config(raw, get_registry()), resume=True).run()
    except SynergyError as exc:
        return {"clip": name, "seed": int(seed), "status": "failed", "error": str(exc)}
    policy: Any = result.artifact("learn")
    curve = policy.learning_curve
    return {"clip": name, "seed": int(seed), "status": "ok", "episodes": len(curve),
            "first_return": float(curve[0]) if len(curve) else None,
            "last_return": float(curve[-1]) if len(curve) else None,
            "folder": str(Path(out_dir) / name / "05_learn")}


def run_seeds(learn: Mapping[str, Any], seeds: Iterable[int], out_dir: str | Path, *, executor: str = "local",
              workers: int = 2, robot: str = DEFAULT_ROBOT, scheduler: str | None = None) -> list[dict[str, Any]]:
    """Run the ``[learn]`` table once per seed on the chosen executor; rows sorted by seed."""
    config = {"learn": dict(learn), "robot": robot}
    tasks = [Task(clip_id=f"seed-{s}", clip_path=str(s), config=config, out_dir=str(out_dir)) for s in seeds]
    runs = run_dask(tasks, learn_seed, workers, scheduler) if executor == "dask" else \
        run_local(tasks, learn_seed, workers)
    return sorted(runs, key=lambda row: int(row.get("seed", -1)))
