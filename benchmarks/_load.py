"""What else the machine ran during a measurement: the 1-minute load average before and after, and the cores'
worth of CPU that other processes used meanwhile (all CPU time in ``/proc/stat``, hypervisor steal included, less
this process's own and its descendants': ``resource.getrusage`` for itself and its reaped children, and
``/proc/<pid>/stat`` for every live descendant with the children it reaped, so that workers forked by a forkserver,
which the forkserver and not this process reaps, count as this measurement's own work).

A measurement is called quiet (:func:`is_quiet`) only when the load average before it was at most
:data:`QUIET_PER_CORE` per core and other processes used at most :data:`QUIET_OTHERS_PER_CORE` of the cores during
it; the load average after a measurement holds the measurement's own processes, so it is printed but not judged.
"""

from __future__ import annotations

import os
import resource
import time
from dataclasses import dataclass
from pathlib import Path

QUIET_PER_CORE = 0.5
"""Above this 1-minute load average per core before a measurement, it is not a quiet machine's."""
QUIET_OTHERS_PER_CORE = 0.1
"""Above this share of the cores busy with other processes during a measurement, it is not a quiet machine's (other
work on one core in ten already slows a batch on every core by about a tenth)."""


def _busy_seconds() -> float | None:
    """CPU seconds the whole machine has been busy (all cores; steal counted as busy), or None off Linux."""
    try:
        fields = Path("/proc/stat").read_text().splitlines()[0].split()
    except (OSError, IndexError):
        return None
    user, nice, system, _idle, _iowait, irq, softirq, steal = (int(v) for v in fields[1:9])
    return (user + nice + system + irq + softirq + steal) / os.sysconf("SC_CLK_TCK")


def _descendant_seconds() -> float:
    """CPU seconds of this process's live descendants (and of the children each of them reaped); 0 off Linux."""
    parents: dict[int, int] = {}
    ticks: dict[int, int] = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            text = stat.read_text()
        except OSError:  # the process ended meanwhile
            continue
        fields = text[text.rindex(")") + 2:].split()  # after "pid (comm) ": state, ppid, ...
        pid = int(stat.parent.name)
        parents[pid] = int(fields[1])
        ticks[pid] = sum(int(v) for v in fields[11:15])  # utime, stime, cutime, cstime
    own, total, frontier = os.getpid(), 0, [os.getpid()]
    children: dict[int, list[int]] = {}
    for pid, ppid in parents.items():
        children.setdefault(ppid, []).append(pid)
    while frontier:
        for child in children.get(frontier.pop(), []):
            if child != own:
                total += ticks[child]
                frontier.append(child)
    return total / os.sysconf("SC_CLK_TCK")


def _own_seconds() -> float:
    me, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + children.ru_utime + children.ru_stime + _descendant_seconds()


def cores() -> int:
    affinity = getattr(os, "sched_getaffinity", None)
    return len(affinity(0)) if affinity is not None else (os.cpu_count() or 1)


@dataclass
class Window:
    """Open it before a measurement (:func:`open_window`) and :meth:`close` it after."""

    load_before: float
    wall: float
    busy: float | None
    own: float

    def close(self) -> dict[str, object]:
        """``load_before``, ``load_after``, ``others_cores`` (None off Linux) and ``quiet``."""
        wall, busy, own = time.perf_counter(), _busy_seconds(), _own_seconds()
        others = None if busy is None or self.busy is None else \
            max(0.0, (busy - self.busy) - (own - self.own)) / max(wall - self.wall, 1e-9)
        return {"load_before": self.load_before, "load_after": round(os.getloadavg()[0], 2),
                "others_cores": None if others is None else round(others, 2),
                "quiet": is_quiet(self.load_before, others, cores())}


SETTLE_S = 120.0
"""[s] At most this long :func:`settle` waits."""


def settle(max_s: float = SETTLE_S, poll_s: float = 2.0) -> float:
    """Wait until the 1-minute load average is at most :data:`QUIET_PER_CORE` per core (the load a benchmark's own
    previous run leaves decays by e every minute), at most ``max_s``; the seconds waited. A measurement that follows
    another then starts from a load its predecessor no longer holds, so ``load_before`` judges other work."""
    start = time.perf_counter()
    while os.getloadavg()[0] > QUIET_PER_CORE * cores() and time.perf_counter() - start < max_s:
        time.sleep(poll_s)
    return round(time.perf_counter() - start, 1)


def open_window() -> Window:
    return Window(load_before=round(os.getloadavg()[0], 2), wall=time.perf_counter(), busy=_busy_seconds(),
                  own=_own_seconds())


def is_quiet(load_before: float, others_cores: float | None, n_cores: int) -> bool:
    """See the module docstring; unknown ``others_cores`` (no /proc/stat) judges by the load average alone."""
    return load_before <= QUIET_PER_CORE * n_cores and \
        (others_cores is None or others_cores <= QUIET_OTHERS_PER_CORE * n_cores)
