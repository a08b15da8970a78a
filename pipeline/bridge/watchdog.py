"""Link watchdog: the bridge stops streaming and commands a hold when acknowledgements stop."""

from __future__ import annotations

import math
import time

from pipeline.errors import ConfigError


class Watchdog:
    """Expires ``timeout`` seconds after the last :meth:`feed` (an acknowledgement from the robot).

    A timeout that is not a finite number > 0 s is a ConfigError naming ``watchdog_timeout`` (exit code 2).
    """

    def __init__(self, timeout: float, now: float | None = None) -> None:
        if not (timeout > 0 and math.isfinite(timeout)):
            raise ConfigError(f"watchdog timeout must be > 0 s and finite, got {timeout}; set [execute] "
                              "watchdog_timeout to a few control periods, e.g. 0.2", key="watchdog_timeout",
                              value=timeout)
        self.timeout = timeout
        self.last_feed = time.perf_counter() if now is None else now

    def feed(self, now: float | None = None) -> None:
        self.last_feed = time.perf_counter() if now is None else now

    def remaining(self, now: float | None = None) -> float:
        return self.last_feed + self.timeout - (time.perf_counter() if now is None else now)

    def expired(self, now: float | None = None) -> bool:
        return self.remaining(now) <= 0.0
