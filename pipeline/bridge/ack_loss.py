"""ACK-loss bound: the bridge stops (HOLD) when too many streamed frames go unacknowledged.

A frame sent at ``t`` is *lost* when no ACK of it has arrived by ``t + late_after`` or when the ACK of a
later frame arrived first (a late ACK does not undo it: a command the robot applied late is as bad as one it
never got). Frames are judged in the order they were sent. The bound trips when

* more than ``max_run`` frames in a row are lost, or
* more than ``max_fraction`` of the last ``window`` judged frames are lost (checked once ``window`` frames
  have been judged), or
* at the end of streaming (every frame judged), more than ``max_fraction`` of all the frames are lost.
"""

from __future__ import annotations

import collections
from dataclasses import dataclass, field


@dataclass(frozen=True)
class AckLossBound:
    max_fraction: float = 0.1
    """Lost frames allowed, as a fraction of the window (and of the whole stream); 1 disables it."""
    window: int = 50
    """[frames] sliding window of the fraction."""
    max_run: int = 10
    """[frames] lost frames allowed in a row."""
    late_after: float = 0.2
    """[s] an ACK later than this after its frame was sent counts as lost."""


@dataclass
class AckLossMeter:
    """Judges sent frames as acknowledged or lost and reports the first violation of ``bound``."""

    bound: AckLossBound
    sent_at: list[float] = field(default_factory=list)  # [s] send time of frame k
    acked: set[int] = field(default_factory=set)
    lost: int = 0
    judged: int = 0
    run: int = 0
    worst_run: int = 0
    _max_acked: int = -1
    _window: collections.deque[bool] = field(default_factory=collections.deque)

    def sent(self, frame: int, t: float) -> None:
        if frame != len(self.sent_at):
            raise ValueError(f"frames are sent in order: expected frame {len(self.sent_at)}, got {frame}")
        self.sent_at.append(t)

    def ack(self, frame: int) -> None:
        """An ACK of ``frame`` arrived (counts only while the frame is not yet judged)."""
        if frame >= len(self.sent_at):
            return
        if frame >= self.judged:
            self.acked.add(frame)
        self._max_acked = max(self._max_acked, frame)

    def update(self, now: float, final: bool = False) -> str | None:
        """Judge the frames that are due at ``now`` (all of them when ``final``); the violation, if any."""
        b = self.bound
        while self.judged < len(self.sent_at) and (final or self.judged < self._max_acked or
                                                    now - self.sent_at[self.judged] >= b.late_after):
            k = self.judged
            is_lost = k not in self.acked
            self.acked.discard(k)
            self.judged += 1
            self.lost += is_lost
            self.run = self.run + 1 if is_lost else 0
            self.worst_run = max(self.worst_run, self.run)
            self._window.append(is_lost)
            if len(self._window) > b.window:
                self._window.popleft()
            if self.run > b.max_run:
                return (f"{self.run} frames in a row (frames {k - self.run + 1}-{k}) had no acknowledgement "
                        f"within {b.late_after:.3f} s, over max_ack_lost_in_a_row = {b.max_run}")
            in_window = sum(self._window)
            if len(self._window) == b.window and in_window > b.max_fraction * b.window:
                return (f"{in_window} of the last {b.window} frames ({100 * in_window / b.window:.1f} %, frames "
                        f"{k - b.window + 1}-{k}) had no acknowledgement within {b.late_after:.3f} s, over "
                        f"max_ack_loss = {100 * b.max_fraction:.1f} %")
        if final and self.judged and self.lost > b.max_fraction * self.judged:
            return (f"{self.lost} of {self.judged} frames ({100 * self.lost / self.judged:.1f} %) had no "
                    f"acknowledgement within {b.late_after:.3f} s, over max_ack_loss = {100 * b.max_fraction:.1f} %")
        return None

    def as_dict(self) -> dict[str, float | int]:
        return {"frames_judged": self.judged, "frames_lost": self.lost, "worst_lost_run": self.worst_run,
                "lost_fraction": self.lost / self.judged if self.judged else 0.0}
