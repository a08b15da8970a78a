"""The run's stage graph (pipeline.run_graph): a stage that needs an artifact no earlier stage makes is refused
before anything runs, in one line naming the stage that makes it and the two fixes.

The plugins are the built-in ones from the real registry; a stage table is given as the documented minimum
(``plugin.cls``, ``plugin.name``, ``options``, ``inputs``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import pytest

from pipeline.errors import ConfigError
from pipeline.plugins import PluginInfo, get_registry
from pipeline.run_graph import check_stage_graph


@dataclass(frozen=True)
class Table:
    plugin: PluginInfo
    options: Any
    inputs: tuple[str, ...] = ()


def table(stage: str, name: str, inputs: tuple[str, ...] = (), **options: Any) -> Table:
    """The stage table of a built-in plugin with its default options (and ``options`` changed)."""
    plugin = get_registry().get(stage, name)
    return Table(plugin=plugin, options=plugin.cls.Config(**options), inputs=inputs)


def test_a_full_chain_passes() -> None:
    check_stage_graph({"ingest": table("ingest", "c3d"), "retarget": table("retarget", "riley"),
                       "features": table("features", "pca"), "select": table("select", "manipulability"),
                       "execute": table("execute", "squat")})


def test_stages_that_need_nothing_pass_alone() -> None:
    check_stage_graph({"ingest": table("ingest", "c3d")})
    check_stage_graph({"execute": table("execute", "mujoco")})  # holds a named pose without an input
    check_stage_graph({})


def test_an_input_folder_feeds_a_stage() -> None:
    check_stage_graph({"select": table("select", "manipulability", inputs=("runs/a/03_features",)),
                       "execute": table("execute", "punch", inputs=("runs/b/05_learn",))})


def test_a_missing_upstream_stage_is_named_with_both_fixes() -> None:
    with pytest.raises(ConfigError) as info:
        check_stage_graph({"ingest": table("ingest", "c3d"), "features": table("features", "pca")})
    assert str(info.value) == (
        "[features] plugin 'pca' needs a robot_trajectory, made by [retarget], and this run has none before it: "
        "add a [retarget] table to the config, or set `input = \"runs/<run>/02_retarget\"` in [features] "
        "(nothing was run or written)")
    assert info.value.evidence["table"] == "features" and info.value.evidence["made_by"] == ["retarget"]


def test_the_first_stage_in_run_order_is_reported() -> None:
    with pytest.raises(ConfigError, match=r"^\[select\] plugin 'manipulability' needs a feature_basis"):
        check_stage_graph({"execute": table("execute", "punch"), "select": table("select", "manipulability")})


def test_an_executor_that_needs_one_of_several_kinds_lists_them() -> None:
    with pytest.raises(ConfigError) as info:
        check_stage_graph({"ingest": table("ingest", "c3d"), "execute": table("execute", "hardware")})
    assert str(info.value).startswith("[execute] plugin 'hardware' needs a robot_trajectory, made by [retarget]")


def test_a_stage_made_later_in_the_run_does_not_count() -> None:
    """The graph follows run order: a learn stage does not feed the select stage that precedes it."""
    with pytest.raises(ConfigError, match=r"^\[execute\] plugin 'punch' needs a policy, made by \[learn\]"):
        check_stage_graph({"ingest": table("ingest", "c3d"), "execute": table("execute", "punch")})
    check_stage_graph({"learn": table("learn", "punch"), "execute": table("execute", "punch")})
