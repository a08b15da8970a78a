"""Range checks for a plugin ``Config``'s ``__post_init__``, so that a bad value fails when the config is read.

::

    def __post_init__(self) -> None:
        check_ranges(self, positive=("duration", "record_rate"), nonnegative=("lead_in",))

Each check raises :func:`pipeline.config.option_error` for the first option outside its range (``record_rate =
0.0: must be > 0``), which :func:`pipeline.config.build_options` reports with the table path
(``[execute] record_rate = 0.0: must be > 0``).
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

from pipeline.config import option_error


def check_ranges(options: Any, *, positive: Iterable[str] = (), nonnegative: Iterable[str] = (),
                 fraction: Iterable[str] = (), at_least_one: Iterable[str] = ()) -> None:
    """Raise for the first named option of ``options`` that is not > 0 (``positive``), not >= 0 (``nonnegative``),
    not in (0, 1] (``fraction``) or not >= 1 (``at_least_one``, counts)."""
    rules = (("must be > 0", positive, lambda v: v > 0), ("must be >= 0", nonnegative, lambda v: v >= 0),
             ("must be in (0, 1]", fraction, lambda v: 0 < v <= 1), ("must be >= 1", at_least_one, lambda v: v >= 1))
    for rule, names, ok in rules:
        for name in names:
            value = getattr(options, name)
            if not ok(value):
                raise option_error(name, value, rule)
