"""The run's stage graph, checked before the first stage runs: every stage gets the artifact it needs.

Each stage makes one artifact kind (:data:`pipeline.stages.MAKES`) and each plugin says which kinds it needs for
its options (:meth:`pipeline.stages.StagePlugin.needs`; any one of them). A stage with an ``input`` folder is
fed from it (the runner checks the folder's kind when it loads it); any other stage is fed by the earlier stage
of the run that makes a kind it needs. A stage left without one is a :class:`~pipeline.errors.ConfigError`
naming the stage that makes the missing artifact, raised while the config is parsed, so nothing is written.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from pipeline.errors import ConfigError
from pipeline.stages import MAKES, STAGE_DIRS, STAGES


def _a(kind: str) -> str:
    return f"an {kind}" if kind[0] in "aeiou" else f"a {kind}"


def check_stage_graph(stages: Mapping[str, Any]) -> None:
    """Raise a ConfigError for the first stage (in run order) whose needed artifact no earlier stage makes.

    ``stages`` maps stage names to :class:`pipeline.config.StageConfig` (anything with ``plugin.cls``,
    ``plugin.name``, ``options`` and ``inputs``).
    """
    made: dict[str, str] = {}
    for stage in STAGES:
        if stage not in stages:
            continue
        sc = stages[stage]
        needs = tuple(sc.plugin.cls.needs(sc.options))
        if needs and not sc.inputs and not any(kind in made for kind in needs):
            makers = [s for s in STAGES if MAKES[s] in needs]
            kinds = " or ".join(needs)
            by = " or ".join(f"[{s}]" for s in makers) or "no stage"
            add = " or ".join(f"a [{s}] table" for s in makers)
            folder = STAGE_DIRS[makers[0]] if makers else "NN_stage"
            raise ConfigError(
                f"[{stage}] plugin {sc.plugin.name!r} needs {_a(kinds)}, made by {by}, and this run has none "
                f"before it: add {add} to the config, or set `input = \"runs/<run>/{folder}\"` in [{stage}] "
                "(nothing was run or written)", table=stage, needs=list(needs), made_by=makers)
        made[MAKES[stage]] = stage
