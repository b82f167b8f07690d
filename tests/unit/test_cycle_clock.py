"""The service clock: lockstep time is exact; wall time paces, counts overruns and never
bursts. The wall clock is driven by a fake monotonic source (it honours the contract of
time.monotonic: non-decreasing seconds) so overruns can be produced deterministically."""

from __future__ import annotations

import pytest

from gateway.cycle_clock import LockstepClock, WallClock


class FakeTime:
    def __init__(self) -> None:
        self.now = 100.0
        self.slept: list[float] = []

    def monotonic(self) -> float:
        return self.now

    def sleep(self, seconds: float) -> None:
        assert seconds >= 0
        self.slept.append(seconds)
        self.now += seconds


def test_lockstep_time_is_cycle_times_period() -> None:
    clock = LockstepClock(50.0)
    ticks = [clock.next_tick() for _ in range(1000)]
    assert ticks[0].now_s == 0.0
    assert ticks[999].cycle == 999
    assert ticks[999].now_s == pytest.approx(999 * 0.02, abs=1e-12)
    assert all(t.dt_s == 0.02 for t in ticks)


def test_wall_clock_paces_to_the_period() -> None:
    fake = FakeTime()
    clock = WallClock(50.0, monotonic=fake.monotonic, sleep=fake.sleep)
    ticks = []
    for _ in range(5):
        ticks.append(clock.next_tick())
        fake.now += 0.005  # the cycle's work
    assert [t.cycle for t in ticks] == [0, 1, 2, 3, 4]
    assert ticks[4].now_s == pytest.approx(0.08)
    assert [t.dt_s for t in ticks] == pytest.approx([0.02] * 5)
    assert fake.slept[1:] == pytest.approx([0.015] * 4)
    assert clock.overruns == 0


def test_an_overrun_is_counted_and_the_schedule_skips_ahead() -> None:
    fake = FakeTime()
    clock = WallClock(50.0, monotonic=fake.monotonic, sleep=fake.sleep)
    clock.next_tick()
    fake.now += 0.065  # a cycle that took more than three periods
    tick = clock.next_tick()
    assert clock.overruns == 1
    assert tick.cycle == 3
    assert tick.now_s == pytest.approx(0.065)
    assert tick.dt_s == pytest.approx(0.065)
    fake.now += 0.001
    resumed = clock.next_tick()
    assert resumed.cycle == 4
    assert resumed.now_s == pytest.approx(0.08)
    assert clock.overruns == 1


def test_work_just_past_the_boundary_is_an_overrun_that_skips_nothing() -> None:
    fake = FakeTime()
    clock = WallClock(50.0, monotonic=fake.monotonic, sleep=fake.sleep)
    clock.next_tick()
    fake.now += 0.025  # past the boundary of cycle 1 but before cycle 2's
    assert clock.next_tick().cycle == 1
    assert clock.overruns == 1
