"""The plant says when it is late: SYNCs answered after their deadline, physics steps
that overran, counted and reported at most every ``report_every_s``.

A starved simulator (a loaded machine) answers late; the pilot then sees late or
missing answers. This makes the plant's own log say so, so that it is not mistaken for
dead hardware (the pilot's node events say *late* vs *silent*: ``drivers.cycle``).

>>> late = Lateness(deadline_s=0.01, report_every_s=10.0)
>>> late.note_sync(lag_s=0.002, now_s=0.0), late.note_sync(lag_s=0.03, now_s=0.5)
(None, None)
>>> print(late.note_overrun(now_s=11.0))  # doctest: +NORMALIZE_WHITESPACE
plant late: 1 SYNC answered more than 10 ms after being sent (worst 30 ms), 1 physics
step overran, in the last 11 s: the machine is starved, not the nodes dead
>>> late.missed_syncs, late.overruns
(1, 1)
"""

from __future__ import annotations


class Lateness:
    """Counts of the plant's missed deadlines, with a rate-limited report line."""

    def __init__(self, *, deadline_s: float, report_every_s: float = 10.0) -> None:
        if deadline_s <= 0 or report_every_s <= 0:
            raise ValueError("deadline_s and report_every_s must be > 0")
        self.deadline_s = deadline_s
        self.report_every_s = report_every_s
        self.missed_syncs = 0
        """SYNCs answered more than ``deadline_s`` after they were sent (since start)."""
        self.overruns = 0
        """Physics steps that started more than a period late (wall clock, since start)."""
        self._since_s: float | None = None
        self._missed = 0
        self._overran = 0
        self._worst_s = 0.0

    def note_sync(self, *, lag_s: float, now_s: float) -> str | None:
        """A SYNC answered ``lag_s`` after it was sent; a report line when one is due."""
        if lag_s > self.deadline_s:
            self.missed_syncs += 1
            self._missed += 1
            self._worst_s = max(self._worst_s, lag_s)
        return self._due(now_s)

    def note_overrun(self, *, now_s: float) -> str | None:
        """A physics step overran; a report line when one is due."""
        self.overruns += 1
        self._overran += 1
        return self._due(now_s)

    def _due(self, now_s: float) -> str | None:
        if self._since_s is None:
            self._since_s = now_s
        if not (self._missed or self._overran) or now_s - self._since_s < self.report_every_s:
            return None
        syncs = "SYNC" if self._missed == 1 else "SYNCs"
        steps = "step" if self._overran == 1 else "steps"
        line = (
            f"plant late: {self._missed} {syncs} answered more than "
            f"{self.deadline_s * 1000:.0f} ms after being sent (worst "
            f"{self._worst_s * 1000:.0f} ms), {self._overran} physics {steps} overran, "
            f"in the last {now_s - self._since_s:.0f} s: the machine is starved, not the "
            "nodes dead"
        )
        self._since_s, self._missed, self._overran, self._worst_s = now_s, 0, 0, 0.0
        return line
