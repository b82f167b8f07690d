"""The stereo schedule the plant follows and the pilot expects (``gateway.stereo_schedule``)."""

from __future__ import annotations

import doctest

import pytest

from gateway import stereo_schedule
from gateway.stereo_schedule import frame_taken, frame_taken_at_sync, frames_taken


def test_docstring_examples() -> None:
    assert doctest.testmod(stereo_schedule).failed == 0


def test_the_first_step_takes_a_pair_and_nothing_before_it() -> None:
    assert frames_taken(0, dt_s=0.02, period_s=2.0) == 0
    assert frame_taken(1, dt_s=0.02, period_s=2.0)
    assert frame_taken_at_sync(0, dt_s=0.02, period_s=2.0)
    assert not frame_taken_at_sync(-1, dt_s=0.02, period_s=2.0)


@pytest.mark.parametrize(("rate_hz", "period_s"), [(50.0, 2.0), (50.0, 0.1), (30.0, 0.7)])
def test_one_pair_per_period_of_sim_time(rate_hz: float, period_s: float) -> None:
    dt_s = 1.0 / rate_hz
    steps = round(60.0 / dt_s)  # one minute of sim time
    taken = [n for n in range(1, steps + 1) if frame_taken(n, dt_s=dt_s, period_s=period_s)]
    assert len(taken) == frames_taken(steps, dt_s=dt_s, period_s=period_s)
    assert len(taken) == int(60.0 / period_s + 1e-9) + 1
    # each pair at the first step whose sim time reaches its multiple of the period
    for m, n in enumerate(taken[1:], start=1):
        assert (n - 1) * dt_s < m * period_s - 1e-9 <= n * dt_s


def test_a_period_between_two_steps_is_taken_at_the_later_one() -> None:
    taken = [n for n in range(1, 11) if frame_taken(n, dt_s=0.02, period_s=0.05)]
    assert taken == [1, 3, 5, 8, 10]
