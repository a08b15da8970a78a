"""Nested configs: a dataclass-typed option is a TOML sub-table, filled and checked when the config is read."""

from __future__ import annotations

import dataclasses
import tomllib
from dataclasses import dataclass, field
from typing import ClassVar

import pytest
import tomli_w

from pipeline.config import (
    ALLOW_NONFINITE,
    apply_overrides,
    build_options,
    coerce,
    option_error,
    options_table,
    table_path,
)
from pipeline.errors import ConfigError
from pipeline.options import describe_options


@dataclass(frozen=True)
class Inner:
    sigma: float = 0.05
    """[m/s] the perturbation's std."""
    rate: float = 0.1
    """[1] step size."""
    limit: float = field(default=1.0, metadata={ALLOW_NONFINITE: True})
    """[m] may be infinite."""

    def __post_init__(self) -> None:
        if not self.sigma > 0:
            raise option_error("sigma", self.sigma, "must be > 0 (the std of a Gaussian)")
        if self.rate > 1:
            raise ValueError(f"rate {self.rate} is above 1")


@dataclass(frozen=True)
class Middle:
    gain: float = 2.0
    inner: Inner = field(default_factory=Inner)


@dataclass(frozen=True)
class Outer:
    episodes: int = 10
    middle: Middle = field(default_factory=Middle)
    pgpe: Inner = field(default_factory=lambda: Inner(sigma=0.01))
    """The parent's default sigma (0.01) differs from Inner's own (0.05)."""
    maybe: Inner | None = None

    moved_options: ClassVar[dict[str, str]] = {"pgpe_sigma": "pgpe.sigma", "deep_gain": "middle.gain"}


def build(table):
    return build_options(Outer, table, "learn", "x")


def test_sub_tables_fill_nested_dataclasses_with_defaults_for_missing_keys():
    cfg = build({"episodes": 4, "pgpe": {"rate": 0.2}, "middle": {"inner": {"sigma": 0.3}}})
    assert cfg.pgpe == Inner(sigma=0.01, rate=0.2)  # sigma: the parent's default for this sub-table
    assert cfg.middle.gain == 2.0 and cfg.middle.inner == Inner(sigma=0.3)
    assert build({}) == Outer()
    assert build({"maybe": {"sigma": 0.2}}).maybe == Inner(sigma=0.2)
    assert build({"maybe": {}}).maybe == Inner()


def test_a_missing_key_of_a_given_sub_table_keeps_the_default_that_is_listed():
    """``synergy plugins`` lists pgpe.sigma = 0.01 (the parent's default), so a [learn.pgpe] table without sigma
    keeps 0.01, not Inner's own 0.05; an optional sub-table without a default starts from the dataclass's."""
    assert build({"pgpe": {"rate": 0.2}}).pgpe.sigma == 0.01 != Inner().sigma
    assert build({"maybe": {"rate": 0.2}}).maybe == Inner(rate=0.2)


@pytest.mark.parametrize(("table", "message"), [
    ({"pgpe": {"sigmaa": 1.0}}, r"^\[learn\.pgpe\] unknown key 'sigmaa' \(did you mean 'sigma'\?\); allowed keys: "
                                r"limit, rate, sigma$"),
    ({"pgpe": {"sigma": "big"}}, r"^\[learn\.pgpe\] sigma must be float, got str 'big'$"),
    ({"pgpe": {"sigma": -1}}, r"^\[learn\.pgpe\] sigma = -1\.0: must be > 0 \(the std of a Gaussian\)$"),
    ({"middle": {"inner": {"sigma": 0.0}}}, r"^\[learn\.middle\.inner\] sigma = 0\.0: must be > 0"),
    ({"pgpe": {"rate": 3.0}}, r"^\[learn\.pgpe\] invalid options: rate 3\.0 is above 1$"),
    ({"pgpe": 0.5}, r"^\[learn\] pgpe must be a table \(\[learn\.pgpe\] or pgpe = \{\.\.\.\}\) of sigma, rate, "
                    r"limit, got float 0\.5$"),
    ({"pgpe": {"sigma": float("nan")}}, r"^\[learn\.pgpe\] sigma is nan; NaN and infinity are not allowed here"),
    ({"maybe": {"sigma": -2.0}}, r"^\[learn\.maybe\] sigma = -2\.0: must be > 0"),
    ({"pgpe_sigma": 0.02}, r"^\[learn\] pgpe_sigma moved to \[learn\.pgpe\] sigma; write it there"),
    ({"deep_gain": 1.0}, r"^\[learn\] deep_gain moved to \[learn\.middle\] gain"),
])
def test_a_bad_value_in_a_sub_table_fails_naming_its_table_path(table, message):
    with pytest.raises(ConfigError, match=message) as info:
        build(table)
    assert "\n" not in str(info.value)


def test_a_field_of_a_sub_table_may_allow_infinity():
    assert build({"pgpe": {"limit": float("inf")}}).pgpe.limit == float("inf")


def test_a_sub_config_error_keeps_its_evidence():
    with pytest.raises(ConfigError) as info:
        build({"pgpe": {"sigma": -1.0}})
    assert info.value.evidence["table"] == "learn.pgpe" and info.value.evidence["key"] == "sigma"
    assert info.value.evidence["value"] == -1.0


def test_coerce_accepts_a_built_instance_and_names_paths():
    assert coerce(Inner(sigma=0.2), Inner, "[learn] pgpe") == Inner(sigma=0.2)
    assert table_path("[learn] pgpe") == "learn.pgpe" and table_path("[learn.a] b") == "learn.a.b"


def test_dotted_overrides_set_keys_of_sub_tables_without_touching_the_input():
    raw = {"learn": {"plugin": "x", "pgpe": {"rate": 0.3}}}
    out = apply_overrides(raw, ["learn.pgpe.sigma=0.02", "learn.middle.inner.rate=0.5", "learn.episodes=6"])
    assert out["learn"] == {"plugin": "x", "episodes": 6, "pgpe": {"rate": 0.3, "sigma": 0.02},
                            "middle": {"inner": {"rate": 0.5}}}
    assert raw == {"learn": {"plugin": "x", "pgpe": {"rate": 0.3}}}
    table = {k: v for k, v in out["learn"].items() if k != "plugin"}
    assert build(table) == Outer(episodes=6, pgpe=Inner(sigma=0.02, rate=0.3),
                                 middle=Middle(inner=Inner(rate=0.5)))
    with pytest.raises(ConfigError, match=r"\[learn\.episodes\] is not a table"):
        apply_overrides(out, ["learn.episodes.x=1"])


def test_the_resolved_table_round_trips_through_toml_as_sub_tables():
    cfg = build({"episodes": 4, "pgpe": {"sigma": 0.2}, "maybe": {"rate": 0.5}})
    text = tomli_w.dumps({"learn": options_table(cfg)})
    assert "[learn.pgpe]" in text and "[learn.middle.inner]" in text and "[learn.maybe]" in text
    assert build(tomllib.loads(text)["learn"]) == cfg
    assert "maybe" not in options_table(Outer())  # an unset optional sub-table is left out


def test_describe_options_lists_sub_table_options_with_the_parents_defaults():
    options = {o.name: o for o in describe_options(Outer)}
    assert list(options) == ["episodes", "middle.gain", "middle.inner.sigma", "middle.inner.rate",
                             "middle.inner.limit", "pgpe.sigma", "pgpe.rate", "pgpe.limit", "maybe"]
    assert options["pgpe.sigma"].default == 0.01 and options["middle.inner.sigma"].default == 0.05
    assert options["pgpe.sigma"].unit == "m/s" and options["pgpe.sigma"].doc == "the perturbation's std."
    assert options["pgpe.sigma"].type == "float" and not options["pgpe.sigma"].required
    assert dataclasses.is_dataclass(Outer().middle)


def test_dotted_option_names_nest_into_sub_tables():
    from pipeline.config import nest_dotted

    table = nest_dotted({"episodes": 6, "pgpe.sigma": 0.02, "middle.inner.rate": 0.5})
    assert table == {"episodes": 6, "pgpe": {"sigma": 0.02}, "middle": {"inner": {"rate": 0.5}}}
    assert build(table) == Outer(episodes=6, pgpe=Inner(sigma=0.02), middle=Middle(inner=Inner(rate=0.5)))
    with pytest.raises(ConfigError, match=r"^option 'episodes\.x': \[episodes\] is not a table$"):
        nest_dotted({"episodes": 6, "episodes.x": 1})
