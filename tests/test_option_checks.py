"""Range checks for plugin Configs (pipeline.option_checks): the first option outside its range is refused, in
``__post_init__``, and a config file reports it with the table path."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import pytest

from pipeline.config import build_options
from pipeline.errors import ConfigError
from pipeline.option_checks import check_ranges


@dataclass(frozen=True)
class ZmpConfig:
    margin: float = 0.01

    def __post_init__(self) -> None:
        check_ranges(self, nonnegative=("margin",))


@dataclass(frozen=True)
class WalkConfig:
    duration: float = 2.0
    rate: float = 100.0
    lead_in: float = 0.0
    share: float = 0.5
    steps: int = 4
    zmp: ZmpConfig = field(default_factory=ZmpConfig)

    def __post_init__(self) -> None:
        check_ranges(self, positive=("duration", "rate"), nonnegative=("lead_in",), fraction=("share",),
                     at_least_one=("steps",))


def test_values_inside_their_ranges_pass() -> None:
    WalkConfig()
    WalkConfig(duration=1e-6, lead_in=0.0, share=1.0, steps=1)


@pytest.mark.parametrize(("options", "message"), [
    ({"duration": 0.0}, "duration = 0.0: must be > 0"),
    ({"rate": -5.0}, "rate = -5.0: must be > 0"),
    ({"lead_in": -0.1}, "lead_in = -0.1: must be >= 0"),
    ({"share": 0.0}, "share = 0.0: must be in (0, 1]"),
    ({"share": 1.5}, "share = 1.5: must be in (0, 1]"),
    ({"steps": 0}, "steps = 0: must be >= 1"),
])
def test_a_value_outside_its_range_names_the_key_the_value_and_the_rule(options: dict[str, float],
                                                                         message: str) -> None:
    with pytest.raises(ConfigError) as info:
        WalkConfig(**options)  # type: ignore[arg-type]
    assert str(info.value) == message
    assert info.value.evidence["key"] == next(iter(options)) and info.value.exit_code == 2


def test_nan_is_outside_every_range() -> None:
    for name in ("duration", "lead_in", "share", "steps"):
        with pytest.raises(ConfigError, match=rf"^{name} = "):
            WalkConfig(**{name: math.nan})  # type: ignore[arg-type]


def test_the_first_bad_option_is_reported() -> None:
    with pytest.raises(ConfigError, match=r"^duration = "):
        WalkConfig(duration=-1.0, rate=-1.0, lead_in=-1.0)


def test_a_config_table_reports_the_table_path() -> None:
    with pytest.raises(ConfigError, match=r"\[execute\] rate = -5\.0: must be > 0"):
        build_options(WalkConfig, {"rate": -5.0}, "execute", "walker")
    with pytest.raises(ConfigError, match=r"\[execute\.zmp\] margin = -0\.01: must be >= 0"):
        build_options(WalkConfig, {"zmp": {"margin": -0.01}}, "execute", "walker")
