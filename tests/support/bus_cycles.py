"""SYNC cycles run in lockstep on a rover bus of either profile (the contract tests')."""

from __future__ import annotations

from collections.abc import Callable
from typing import ClassVar

import pytest

from drivers.rover_interface import RoverBusInterface
from pilot.types import Samples, Setpoints


def cycle(
    rover: RoverBusInterface, setpoints: Setpoints | None = None, *, timeout_s: float
) -> Samples:
    """One cycle: SYNC, its answers (waiting at most ``timeout_s``), then ``setpoints``
    (None: stop)."""
    k = rover.send_sync()
    samples = rover.collect(k, timeout_s=timeout_s)
    rover.send_setpoints(setpoints or Setpoints.stop())
    return samples


def run_until(
    rover: RoverBusInterface,
    done: Callable[[Samples], bool],
    *,
    max_cycles: int,
    timeout_s: float,
    setpoints: Setpoints | None = None,
) -> Samples:
    """Run cycles until ``done(samples)``; fail after ``max_cycles``."""
    for _ in range(max_cycles):
        samples = cycle(rover, setpoints, timeout_s=timeout_s)
        if done(samples):
            return samples
    pytest.fail(f"condition not met within {max_cycles} cycles; last: {samples}")


class BusCycles:
    """``cycle`` and ``run_until`` as methods, with the contract class's bounds."""

    collect_timeout_s: ClassVar[float] = 2.0
    max_cycles: ClassVar[int] = 40

    def cycle(
        self,
        rover: RoverBusInterface,
        setpoints: Setpoints | None = None,
        *,
        timeout_s: float | None = None,
    ) -> Samples:
        return cycle(rover, setpoints, timeout_s=timeout_s or self.collect_timeout_s)

    def run_until(
        self,
        rover: RoverBusInterface,
        done: Callable[[Samples], bool],
        *,
        setpoints: Setpoints | None = None,
        timeout_s: float | None = None,
    ) -> Samples:
        """Run cycles until ``done(samples)``; fail after ``max_cycles``."""
        return run_until(
            rover,
            done,
            max_cycles=self.max_cycles,
            timeout_s=timeout_s or self.collect_timeout_s,
            setpoints=setpoints,
        )
