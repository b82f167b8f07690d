"""The plant's own missed deadlines, counted and reported at most every 10 s."""

from __future__ import annotations

import doctest

from vcan_sim.plant import lateness
from vcan_sim.plant.lateness import Lateness


def test_the_examples_run() -> None:
    assert doctest.testmod(lateness).failed == 0


def test_reports_are_rate_limited_and_say_the_machine_is_starved() -> None:
    late = Lateness(deadline_s=0.01, report_every_s=10.0)
    lines = [late.note_sync(lag_s=0.05, now_s=t * 0.02) for t in range(1500)]  # 30 s late
    said = [line for line in lines if line is not None]
    assert len(said) == 2  # at 10 s and 20 s
    assert all("the machine is starved, not the nodes dead" in line for line in said)
    assert late.missed_syncs == 1500
    assert late.note_sync(lag_s=0.001, now_s=40.0) is not None  # what was left, then quiet
    assert late.note_sync(lag_s=0.001, now_s=60.0) is None
