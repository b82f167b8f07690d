"""The driver contract: one test class, re-run on every bus backend.

A backend subclasses ``DriverContract`` and provides one fixture, ``bus_pair``, yielding a
``tests.support.bus_pairs.BusPair`` (python-can's own back-to-back tests are organised
the same way). For example, SocketCAN on vcan0::

    @pytest.mark.socketcan
    class TestDriverContractSocketcan(DriverContract):
        answer_timeout_s = 0.5          # optional: a slow VM

        @pytest.fixture
        def bus_pair(self) -> Iterator[BusPair]:
            with thread_bus_pair(BusConfig.parse("socketcan:vcan0")) as pair:
                yield pair

The node side is the fake of ``vcan_sim.harness.responder`` (it honours the protocol; see
its docstring). Tests run SYNC cycles in lockstep: ``collect`` returns as soon as all
answers are in, so ``collect_timeout_s`` only bounds a failure, and ``answer_timeout_s``
is the wait in the cycles where some node is expected not to answer.
"""

from __future__ import annotations

import itertools
import math
from typing import ClassVar

import pytest

from drivers.lifecycle import LifecycleState, NotActiveError
from drivers.protocol import ALL_NODES, STEER_NODES, WHEEL_NODES, NmtState
from drivers.rover_bus import RoverBus
from drivers.rover_config import RoverBusConfig
from pilot.types import NodeHealth, Samples, Setpoints
from tests.support import bus_cycles
from tests.support.bus_pairs import BusPair
from vcan_sim.harness.responder import ENCODER_MODULUS, ResponderSpec

ZERO = Setpoints((0.0,) * 6, (0.0,) * 2, drive_enabled=True)


class DriverContract(bus_cycles.BusCycles):
    collect_timeout_s: ClassVar[float] = 2.0
    answer_timeout_s: ClassVar[float] = 0.15
    max_cycles: ClassVar[int] = 40
    config: ClassVar[RoverBusConfig] = RoverBusConfig()

    # -- helpers --------------------------------------------------------------------

    @property
    def rad_per_tick(self) -> float:
        return 2 * math.pi / self.config.encoder_ticks_per_wheel_rev

    def rover(self, pair: BusPair, spec: ResponderSpec | None = None) -> RoverBus:
        pair.nodes.start(spec or ResponderSpec())
        return RoverBus(pair.pilot, config=self.config)

    def started(self, pair: BusPair, spec: ResponderSpec | None = None) -> RoverBus:
        """A RoverBus whose nodes are OPERATIONAL and answering every SYNC."""
        rover = self.rover(pair, spec)
        rover.configure()
        rover.start_nodes()
        self.run_until(rover, all_valid)
        return rover

    # -- the contract ---------------------------------------------------------------

    def test_started_nodes_answer_every_sync(self, bus_pair: BusPair) -> None:
        spec = ResponderSpec()
        rover = self.started(bus_pair, spec)
        before = {n: c.missing_answers for n, c in rover.node_counters.items()}
        for _ in range(12):  # includes a WHEEL_DIAG cycle
            samples = self.cycle(rover)
            assert all_valid(samples)
            assert set(samples.node_health.values()) == {NodeHealth.OK}
        assert {n: c.missing_answers for n, c in rover.node_counters.items()} == before
        imu = samples.imu
        assert imu is not None
        assert (imu.rate_x_rad_s, imu.rate_y_rad_s, imu.rate_z_rad_s) == pytest.approx(
            spec.imu_rate_rad_s, abs=1e-4
        )
        assert (imu.roll_rad, imu.pitch_rad) == pytest.approx(spec.tilt_rad, abs=1e-4)
        wheel = samples.wheels[0]
        assert wheel.current_a == pytest.approx(spec.diag_current_a, abs=1e-3)
        assert wheel.temperature_c == pytest.approx(spec.diag_temperature_c, abs=1e-2)
        stats = rover.statistics()
        assert stats.rejected == 0
        assert stats.tx_by_id[0x080] == samples.cycle + 1  # every SYNC went out
        assert stats.rx_by_id[0x181] == rover.node_counters["WD_LF"].answered_cycles

    def test_pre_operational_nodes_answer_but_do_not_move(self, bus_pair: BusPair) -> None:
        rover = self.rover(bus_pair)
        rover.configure()  # no NMT START: the nodes stay PRE_OPERATIONAL
        self.run_until(rover, all_valid)
        rover.activate()  # ENABLE_DRIVES is ignored outside OPERATIONAL
        drive = Setpoints((1.0,) * 6, (0.2,) * 2, drive_enabled=True)
        first = self.cycle(rover, drive)
        for _ in range(5):
            samples = self.cycle(rover, drive)
            assert all_valid(samples)
        assert [w.position_rad for w in samples.wheels] == [w.position_rad for w in first.wheels]
        assert not any(w.enabled for w in samples.wheels)
        assert all(s.angle_rad == 0.0 for s in samples.steers)
        self.run_until(  # the periodic heartbeats say why
            rover,
            lambda _: all(
                rover.nmt_master.nodes[n].nmt_state == NmtState.PRE_OPERATIONAL for n in ALL_NODES
            ),
            setpoints=drive,
        )

    def test_heartbeats_report_the_nmt_state(self, bus_pair: BusPair) -> None:
        rover = self.started(bus_pair)
        self.run_until(
            rover,
            lambda _: all(
                rover.nmt_master.nodes[n].nmt_state == NmtState.OPERATIONAL for n in ALL_NODES
            ),
        )
        assert not any(rover.nmt_master.nodes[n].drive_enabled for n in ALL_NODES)
        rover.activate()
        self.run_until(
            rover,
            lambda _: all(rover.nmt_master.nodes[n].drive_enabled for n in ALL_NODES),
            setpoints=ZERO,
        )

    def test_motion_is_refused_unless_active(self, bus_pair: BusPair) -> None:
        rover = self.started(bus_pair)
        moving = Setpoints((1.0,) * 6, (0.2,) * 2, drive_enabled=True)
        sent = rover.statistics().tx_frames
        with pytest.raises(NotActiveError, match="not active"):
            rover.send_setpoints(moving)
        assert rover.statistics().tx_frames == sent  # nothing left the pilot
        assert rover.state is LifecycleState.INACTIVE
        rover.send_setpoints(Setpoints.stop())  # safe commands are fine while INACTIVE
        assert rover.statistics().tx_frames == sent + 8
        start = [w.position_rad for w in self.cycle(rover).wheels]
        for _ in range(5):
            samples = self.cycle(rover)
        assert [w.position_rad for w in samples.wheels] == start

    def test_velocity_commands_turn_the_wheels(self, bus_pair: BusPair) -> None:
        rover = self.started(bus_pair)
        rover.activate()
        velocities = (0.5, 1.0, 1.5, -0.5, -1.0, -1.5)
        drive = Setpoints(velocities, (0.1, -0.1), drive_enabled=True)
        self.run_until(rover, lambda s: all(w.enabled for w in s.wheels), setpoints=drive)
        previous = self.cycle(rover, drive)
        period_s = 1.0 / self.config.cycle_rate_hz
        for _ in range(10):
            samples = self.cycle(rover, drive)
            for index, wheel in enumerate(samples.wheels):
                step = wheel.position_rad - previous.wheels[index].position_rad
                assert step == pytest.approx(velocities[index] * period_s, abs=self.rad_per_tick)
                assert wheel.velocity_rad_s == pytest.approx(velocities[index], abs=0.005)
            previous = samples
        assert [s.angle_rad for s in samples.steers] == pytest.approx([0.1, -0.1], abs=1e-4)

    def test_encoder_wrap_is_unwrapped(self, bus_pair: BusPair) -> None:
        period_s = 1.0 / self.config.cycle_rate_hz
        start = ENCODER_MODULUS - round(3.5 * period_s / self.rad_per_tick)
        rover = self.started(bus_pair, ResponderSpec(initial_ticks=start))
        rover.activate()
        drive = Setpoints((1.0,) * 6, (0.0,) * 2, drive_enabled=True)
        positions = []
        for _ in range(12):  # crosses 2^32 -> 0 after about four cycles of motion
            samples = self.cycle(rover, drive)
            positions.append(samples.wheels[0].position_rad)
        steps = [b - a for a, b in itertools.pairwise(positions)]
        assert all(0.0 <= step <= period_s + self.rad_per_tick for step in steps), steps
        assert rover.wheels[0].position_ticks > 0 > start - ENCODER_MODULUS
        assert max(steps) == pytest.approx(period_s, abs=self.rad_per_tick)

    def test_drive_disabled_setpoints_send_idle(self, bus_pair: BusPair) -> None:
        rover = self.started(bus_pair)
        rover.activate()
        idle = Setpoints((2.0,) * 6, (0.3,) * 2, drive_enabled=False)
        first = self.cycle(rover, idle)
        for _ in range(5):
            samples = self.cycle(rover, idle)
        assert [w.position_rad for w in samples.wheels] == [w.position_rad for w in first.wheels]
        assert all(s.angle_rad == 0.0 for s in samples.steers)

    def test_deactivate_stops_the_wheels(self, bus_pair: BusPair) -> None:
        rover = self.started(bus_pair)
        rover.activate()
        drive = Setpoints((1.0,) * 6, (0.0,) * 2, drive_enabled=True)
        self.run_until(rover, lambda s: s.wheels[0].velocity_rad_s > 0.9, setpoints=drive)
        rover.deactivate()
        samples = self.run_until(rover, lambda s: not any(w.enabled for w in s.wheels))
        assert all(w.velocity_rad_s == 0.0 for w in samples.wheels)
        rover.finalize()
        assert rover.state is LifecycleState.FINALIZED

    def test_silent_node_is_counted_per_node(self, bus_pair: BusPair) -> None:
        rover = self.rover(bus_pair, ResponderSpec(silent_nodes=("WD_RM",)))
        rover.configure()
        rover.start_nodes()
        samples = self.run_until(
            rover,
            lambda s: s.node_health["WD_RM"] is NodeHealth.SILENT and all_valid(s, but=("WD_RM",)),
            timeout_s=self.answer_timeout_s,
        )
        assert not samples.wheels[4].valid
        assert rover.node_counters["WD_RM"].missing_answers >= self.config.silent_after_cycles
        assert rover.node_counters["WD_RM"].stale_cycles >= self.config.silent_after_cycles
        assert rover.node_counters["WD_RM"].answered_cycles == 0
        events = [e for e in rover.drain_events() if e.kind == "can.node_silent"]
        assert [e.data["node"] for e in events] == ["WD_RM"]

    def test_late_answers_are_counted_and_not_used(self, bus_pair: BusPair) -> None:
        rover = self.rover(bus_pair, ResponderSpec(late_nodes=("SD_LF",)))
        rover.configure()
        rover.start_nodes()
        samples = self.run_until(
            rover,
            lambda s: (
                rover.node_counters["SD_LF"].late_answers >= 3 and all_valid(s, but=("SD_LF",))
            ),
            timeout_s=self.answer_timeout_s,
        )
        assert not samples.steers[0].valid
        assert rover.node_counters["SD_LF"].answered_cycles == 0
        assert rover.node_counters["SD_RF"].late_answers == 0

    def test_emergency_marks_the_node_faulty(self, bus_pair: BusPair) -> None:
        rover = self.rover(bus_pair, ResponderSpec(emcy=(("WD_LF", "OVER_TEMPERATURE"),)))
        rover.configure()
        rover.start_nodes()
        samples = self.run_until(rover, lambda s: s.node_health["WD_LF"] is NodeHealth.FAULT)
        assert "OVER_TEMPERATURE" in samples.node_faults["WD_LF"]
        assert samples.node_health["WD_LM"] is NodeHealth.OK
        emcy = [e for e in rover.drain_events() if e.kind == "can.emcy"]
        assert len(emcy) == 1
        assert emcy[0].data == {"node": "WD_LF", "code": 0x4210, "info": 1.5}

    def test_stopped_nodes_stop_answering(self, bus_pair: BusPair) -> None:
        rover = self.started(bus_pair)
        rover.stop_nodes(node="IMU")
        samples = self.run_until(
            rover,
            lambda s: s.node_health["IMU"] is NodeHealth.SILENT,
            timeout_s=self.answer_timeout_s,
        )
        assert samples.imu is not None
        assert not samples.imu.valid
        assert all_valid(samples, but=("IMU",))
        rover.stop_nodes()
        samples = self.run_until(
            rover,
            lambda s: set(s.node_health.values()) == {NodeHealth.SILENT},
            timeout_s=self.answer_timeout_s,
        )
        assert not any(w.valid for w in samples.wheels)
        assert all(rover.node_counters[n].missing_answers > 0 for n in ALL_NODES)
        kinds = [e.kind for e in rover.drain_events()]
        assert kinds.count("can.node_silent") == len(ALL_NODES)


def all_valid(samples: Samples, *, but: tuple[str, ...] = ()) -> bool:
    """Every node but ``but`` answered this cycle."""
    wheels = all(w.valid for n, w in zip(WHEEL_NODES, samples.wheels, strict=True) if n not in but)
    steers = all(s.valid for n, s in zip(STEER_NODES, samples.steers, strict=True) if n not in but)
    imu = "IMU" in but or (samples.imu is not None and samples.imu.valid)
    return wheels and steers and imu
