"""Progress bars for long work: shown on a terminal, silent when output is piped or in CI. tqdm is imported only
for a bar that is shown (0.02-0.03 CPU s otherwise spent in every batch process's start-up, issue #24)."""

from __future__ import annotations

import os
import sys
from collections.abc import Iterable, Iterator
from typing import TYPE_CHECKING, TypeVar

if TYPE_CHECKING:
    from tqdm import tqdm

T = TypeVar("T")


def progress_enabled() -> bool:
    """True when stderr is a terminal and ``SYNERGY_NO_PROGRESS`` is not set."""
    return sys.stderr.isatty() and not os.environ.get("SYNERGY_NO_PROGRESS")


def progress(items: Iterable[T], total: int | None = None, desc: str = "",
             enabled: bool = True) -> Iterator[T]:
    """Iterate over ``items`` with a tqdm bar when enabled and on a terminal."""
    if not (enabled and progress_enabled()):
        yield from items
        return
    from tqdm import tqdm

    yield from tqdm(items, total=total, desc=desc, leave=False, dynamic_ncols=True, file=sys.stderr)


class _Silent:
    """The part of tqdm's interface that :func:`counter` users call, doing nothing."""

    n = 0

    def update(self, n: int = 1) -> None:
        self.n += n

    def __enter__(self) -> _Silent:
        return self

    def __exit__(self, *exc: object) -> None:
        return None


def counter(total: int, initial: int = 0, desc: str = "", enabled: bool = True) -> tqdm | _Silent:
    """A progress counter for work that is not one loop (``with counter(...) as bar: bar.update(k)``)."""
    if not (enabled and progress_enabled()):
        silent = _Silent()
        silent.n = initial
        return silent
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, desc=desc, leave=False, dynamic_ncols=True, file=sys.stderr)
