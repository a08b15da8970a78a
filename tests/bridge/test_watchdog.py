"""The link watchdog (pipeline.bridge.watchdog): it expires ``timeout`` after the last acknowledgement.

Times are given explicitly (``now``), so nothing here depends on the wall clock.
"""

from __future__ import annotations

import pytest

from pipeline.bridge.watchdog import Watchdog
from pipeline.errors import ConfigError


def test_it_expires_timeout_seconds_after_the_start() -> None:
    dog = Watchdog(0.25, now=10.0)
    assert dog.remaining(10.1) == pytest.approx(0.15)
    assert not dog.expired(10.2499)
    assert dog.expired(10.25) and dog.expired(11.0)


def test_feeding_it_restarts_the_timeout() -> None:
    dog = Watchdog(0.25, now=10.0)
    dog.feed(10.2)
    assert not dog.expired(10.4) and dog.remaining(10.4) == pytest.approx(0.05)
    assert dog.expired(10.45)


def test_without_now_it_runs_on_the_monotonic_clock() -> None:
    dog = Watchdog(3600.0)
    assert not dog.expired() and 0.0 < dog.remaining() <= 3600.0
    dog.feed()
    assert not dog.expired()


@pytest.mark.parametrize("timeout", [0.0, -1.0, float("nan"), float("inf")])
def test_a_timeout_that_is_not_positive_and_finite_is_a_config_error(timeout: float) -> None:
    with pytest.raises(ConfigError, match=r"watchdog timeout must be > 0 s and finite, got .*; set \[execute\] "
                       "watchdog_timeout to") as e:
        Watchdog(timeout)
    assert e.value.exit_code == 2 and "\n" not in str(e.value) and e.value.evidence["key"] == "watchdog_timeout"
