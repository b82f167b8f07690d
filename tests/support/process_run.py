"""``morca sim`` and ``morca pilot`` as processes (``ProcessRig``) on fig11 without stereo,
with a tap on their CAN: the process-fault tests' run, and the tap as the SYNC producer
once the pilot is gone (``Run.sync``)."""

from __future__ import annotations

import contextlib
import math
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Literal

import can

from drivers.drive_power import WHEEL_REST_RAD_S
from tests.support.bus_tap import BusTap
from tests.support.waiting import HANG_GUARD_S
from vcan_sim.harness.ground_station import GroundStation
from vcan_sim.harness.processes import ProcessRig, ProcessSettings
from vcan_sim.harness.recording import Recording
from vcan_sim.harness.rig import Clock
from vcan_sim.scenarios.reader import load_scenario, scenario_dir

SPEED_M_S = 0.3
BARRIER_ID = 0x1FFF_FFFF
"""The tap's barrier frame: an extended id, which no node of either profile uses."""
SIM_LIMIT_S = 30.0
"""How much of the plant's sim time a wait may take: fig11's 1.4 m at 0.3 m/s is ~5 s."""
WALL_LIMIT_S = 240.0
"""A hang guard only (below pytest's 300 s): a loaded machine may run lockstep far slower
than real time, which must not fail a test; a rig that stopped answering must."""


@dataclass
class Run:
    rig: ProcessRig
    gcs: GroundStation
    recording: Recording
    tap: BusTap

    def sim_time_s(self) -> float:
        """The plant's latest sim time (0 before its first truth sample)."""
        truth = self.recording.truth
        return truth[-1].sim_time_s if truth else 0.0

    def step_until(self, condition: Callable[[], bool], *, what: str) -> None:
        """Run the ground station until ``condition``, within ``SIM_LIMIT_S`` of the plant's
        sim time (``WALL_LIMIT_S`` of wall time only guards against a hang)."""
        sim_deadline_s = self.sim_time_s() + SIM_LIMIT_S
        deadline = time.monotonic() + WALL_LIMIT_S
        while not condition():
            in_time = self.sim_time_s() < sim_deadline_s and time.monotonic() < deadline
            assert in_time, (
                f"waited {SIM_LIMIT_S:g} s of sim time (or {WALL_LIMIT_S:g} s of wall time) "
                f"for {what}; sim time {self.sim_time_s():.1f} s, last events "
                f"{[(e.kind, e.message) for e in self.recording.events[-5:]]}, last pilot row "
                f"{self.recording.pilot[-1] if self.recording.pilot else None}"
            )
            self.gcs.step()

    def heard_all_sent_before(self) -> None:
        """Return once the tap has heard every frame sent before this call: it sends a
        frame no node uses (an extended id the codec rejects and every node ignores) and
        waits for its own copy (``udp_multicast`` loops it back behind what came first)."""
        tap = self.tap
        since = len(tap.raw)
        tap.bus.send(can.Message(arbitration_id=BARRIER_ID, data=b"", is_extended_id=True))
        assert tap.wait_for(
            lambda: any(m.arbitration_id == BARRIER_ID for m in tap.raw[since:]),
            timeout_s=HANG_GUARD_S,
        ), f"the tap did not hear its own frame within {HANG_GUARD_S:g} s (a hang guard)"

    def sync(self, message: can.Message, answered: Callable[[], bool], *, what: str) -> None:
        """Send the SYNC ``message`` from the tap (any SYNC producer may: in lockstep each
        SYNC is a physics cycle of the plant) and wait until ``answered()`` holds: a
        condition, with ``HANG_GUARD_S`` of wall time only guarding against a hang."""
        self.tap.bus.send(message)
        assert self.tap.wait_for(answered, timeout_s=HANG_GUARD_S), (
            f"no answer to the tap's SYNC within {HANG_GUARD_S:g} s (a hang guard): {what}"
        )

    def moved_m(self) -> float:
        truth = self.recording.truth
        return math.hypot(truth[-1].x_m - truth[0].x_m, truth[-1].y_m - truth[0].y_m)


@contextlib.contextmanager
def open_run(
    *,
    clock: Clock,
    silent_cycles: int = 3,
    answer_timeout_s: float | None = None,
    drives: Literal["rocky7", "cia402"] = "rocky7",
    rate_hz: float = 50.0,
) -> Iterator[Run]:
    """fig11 without stereo on ``clock``, the pilot counting a node silent after
    ``silent_cycles`` SYNCs not answered within ``answer_timeout_s`` (None: the rig's),
    plant and pilot on the drive protocol ``drives``, SYNC at ``rate_hz``."""
    settings = ProcessSettings(
        scenario=load_scenario("fig11"),
        scenario_file=scenario_dir() / "fig11.toml",
        clock=clock,
        rate_hz=rate_hz,
        stereo=False,
        answer_timeout_s=answer_timeout_s,
        pilot_overrides=(f"cycle.silent_cycles={silent_cycles}",),
        drives=drives,
    )
    with ProcessRig(settings) as rig:
        tap = BusTap(rig.open_bus())
        try:
            yield Run(rig, rig.gcs, rig.recording, tap)
        finally:
            tap.close()


def fly_until_moving(run: Run, *, metres: float = 0.2) -> None:
    scenario = load_scenario("fig11")
    run.gcs.hello(timeout_s=WALL_LIMIT_S)
    run.gcs.fly(tuple(scenario.mission), speed_m_s=SPEED_M_S)
    try:
        run.step_until(lambda: run.moved_m() > metres, what=f"the rover to move {metres} m")
    except AssertionError:
        print(
            [(e.kind, e.message) for e in run.recording.events],
            run.recording.truth[-1],
            run.recording.pilot[-1] if run.recording.pilot else None,
        )
        raise


def ramp_cycles(from_rad_s: float, rate_rad_s2: float, *, period_s: float) -> int:
    """The physics cycles a drive's setpoint ramp at ``rate_rad_s2`` takes from
    ``from_rad_s`` to below ``WHEEL_REST_RAD_S`` (where a wheel reads at rest)."""
    return max(0, math.ceil((abs(from_rad_s) - WHEEL_REST_RAD_S) / (rate_rad_s2 * period_s)))
