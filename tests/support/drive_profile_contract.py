"""The drive-profile contract: what the pilot needs of its rover bus, whichever the profile.

One class of tests, run for the rocky7 profile (``RoverBus``) and the CiA 402 profile
(``Cia402RoverBus``) on every bus backend. Only the interface the runtime uses appears
here (configure, start, activate, SYNC / collect / setpoints, deactivate, samples, node
health, events, statistics), so passing it is what "the pilot above the drivers does not
change with the profile" means. The node side is the plant's own electronics
(``vcan_sim.plant.kinematic_rover``). A backend subclasses ``DriveProfileContract`` and
provides the fixture ``profile_pair`` (a ``ProfilePair``), parametrized over the profiles.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import ClassVar

import can
import pytest

from drivers.codec import Codec
from drivers.lifecycle import LifecycleState, NotActiveError
from drivers.protocol import ALL_NODES
from drivers.rover_config import RoverBusConfig
from gateway.config import DrivesSection
from gateway.drive_profile import AnyRoverBus, build_rover_bus
from pilot.types import NodeHealth, Samples, Setpoints
from tests.support import bus_cycles
from vcan_sim.plant.faults import NodeFaults
from vcan_sim.plant.kinematic_rover import PlantThread, Profile
from vcan_sim.scenarios.model import FaultKind, FaultSpec


@dataclass
class ProfilePair:
    """The pilot's bus, the profile, and the node side's hooks (None in another process)."""

    pilot: can.BusABC
    profile: Profile
    kill_node: Callable[[str, bool], None] | None = None
    """``kill_node(name, dead)``: the plant's dead-node fault hook for ``name``."""
    heat_wheel: Callable[[int, float], None] | None = None
    """``heat_wheel(index, temperature_c)``: set a wheel drive's winding temperature."""


ENCODER_NEAR_WRAP = (2**31 - 600, 2**32 - 600, 0, 0, 0, 0)
"""WD_LF crosses the signed 32-bit wrap (CiA 402 0x6064), WD_LM the unsigned one (rocky7)."""


def fault_hooks(
    nodes: PlantThread,
) -> tuple[Callable[[str, bool], None], Callable[[int, float], None]]:
    """The node side's fault hooks: a dead node (the plant's node-fault plan), a winding
    temperature (set between the plant's cycles)."""
    plant = nodes.plant

    def kill(name: str, dead: bool) -> None:
        specs = [FaultSpec(FaultKind.DEAD_NODE, name, 0.0, None)] if dead else []
        with plant._lock:
            plant.faults.nodes = NodeFaults(specs)
            plant.faults.nodes.apply(plant.nodes, now_s=plant.sim_time_s)

    def heat(index: int, temperature_c: float) -> None:
        with plant._lock:
            plant.nodes.wheels[index].thermal.temperature_c = temperature_c

    return kill, heat


ZERO = Setpoints((0.0,) * 6, (0.0,) * 2, drive_enabled=True)
DRIVE = Setpoints((1.0, 1.0, 1.0, 1.2, 1.2, 1.2), (0.2, 0.15), drive_enabled=True)


def all_valid(samples: Samples) -> bool:
    return all(w.valid for w in samples.wheels) and all(s.valid for s in samples.steers)


class DriveProfileContract(bus_cycles.BusCycles):
    collect_timeout_s: ClassVar[float] = 2.0
    answer_timeout_s: ClassVar[float] = 0.15
    max_cycles: ClassVar[int] = 60
    sdo_timeout_s: ClassVar[float] = 2.0
    """The emulated CiA 402 drives answer SDOs from another thread or process: on a loaded
    machine that takes far longer than a real drive's milliseconds, never a failure here."""
    configure_timeout_s: ClassVar[float] = 120.0
    config: ClassVar[RoverBusConfig] = RoverBusConfig()

    # -- helpers --------------------------------------------------------------------

    def rover(self, pair: ProfilePair) -> AnyRoverBus:
        section = DrivesSection(
            profile=pair.profile,
            sdo_timeout_s=self.sdo_timeout_s,
            configure_timeout_s=self.configure_timeout_s,
        )
        return build_rover_bus(
            pair.pilot, section, codec=Codec.load(), config=self.config, bitrate_bit_s=1_000_000
        )

    def started(self, pair: ProfilePair) -> AnyRoverBus:
        rover = self.rover(pair)
        rover.configure()
        rover.start_nodes()
        self.run_until(rover, all_valid)
        return rover

    # -- the contract ---------------------------------------------------------------

    def test_started_nodes_answer_every_sync(self, profile_pair: ProfilePair) -> None:
        rover = self.started(profile_pair)
        for _ in range(12):
            samples = self.cycle(rover)
            assert all_valid(samples)
            assert samples.imu is not None
            assert samples.imu.valid
            assert set(samples.node_health) == set(ALL_NODES)
            assert set(samples.node_health.values()) == {NodeHealth.OK}, samples.node_faults
        stats = rover.statistics()
        assert stats.rejected == 0, stats.rejected_by_reason
        assert stats.tx_by_id[0x080] == samples.cycle + 1  # every SYNC went out
        assert not any(w.enabled for w in samples.wheels)  # configured, not energised
        rover.finalize()

    def test_motion_is_refused_until_active(self, profile_pair: ProfilePair) -> None:
        rover = self.started(profile_pair)
        assert rover.state is LifecycleState.INACTIVE
        sent = sum(rover.statistics().tx_by_id.values())
        with pytest.raises(NotActiveError):
            rover.send_setpoints(DRIVE)
        assert sum(rover.statistics().tx_by_id.values()) == sent  # nothing went out
        first = self.cycle(rover)
        for _ in range(5):
            samples = self.cycle(rover)
        assert [w.position_rad for w in samples.wheels] == [w.position_rad for w in first.wheels]
        rover.finalize()

    def test_active_wheels_follow_their_velocity_and_steering_its_angle(
        self, profile_pair: ProfilePair
    ) -> None:
        rover = self.started(profile_pair)
        rover.activate()
        samples = self.run_until(
            rover,
            lambda s: (
                all(
                    abs(w.velocity_rad_s - v) < 0.05
                    for w, v in zip(s.wheels, DRIVE.wheel_velocity_rad_s, strict=True)
                )
                and all(
                    abs(st.angle_rad - a) < 0.01
                    for st, a in zip(s.steers, DRIVE.steer_angle_rad, strict=True)
                )
            ),
            setpoints=DRIVE,
        )
        assert all(w.enabled and not w.fault for w in samples.wheels)
        before = [w.position_rad for w in samples.wheels]
        for _ in range(25):  # 0.5 s at 50 Hz
            samples = self.cycle(rover, DRIVE)
        turned = [w.position_rad - b for w, b in zip(samples.wheels, before, strict=True)]
        expected = [v * 25 / self.config.cycle_rate_hz for v in DRIVE.wheel_velocity_rad_s]
        assert turned == pytest.approx(expected, abs=0.02)
        rover.deactivate()
        samples = self.run_until(rover, lambda s: not any(w.enabled for w in s.wheels))
        assert all(not s.enabled for s in samples.steers)
        rover.finalize()

    def test_a_dead_node_is_silent_and_answers_again(self, profile_pair: ProfilePair) -> None:
        if profile_pair.kill_node is None:
            pytest.skip("the node side runs in another process")
        rover = self.started(profile_pair)
        rover.drain_events()
        profile_pair.kill_node("WD_LM", True)
        samples = self.run_until(
            rover,
            lambda s: s.node_health["WD_LM"] is NodeHealth.SILENT,
            timeout_s=self.answer_timeout_s,
        )
        assert not samples.wheels[1].valid
        assert samples.node_health["WD_LF"] is NodeHealth.OK
        counters = rover.node_counters["WD_LM"]
        assert counters.stale_cycles == self.config.silent_after_cycles
        kinds = [e.kind for e in rover.drain_events()]
        assert any(k.endswith("node_silent") for k in kinds), kinds
        profile_pair.kill_node("WD_LM", False)
        self.run_until(rover, lambda s: s.node_health["WD_LM"] is NodeHealth.OK)
        rover.finalize()

    def test_a_drive_fault_stops_it_and_a_re_arm_after_cooling_restores_it(
        self, profile_pair: ProfilePair
    ) -> None:
        if profile_pair.heat_wheel is None:
            pytest.skip("the node side runs in another process")
        rover = self.started(profile_pair)
        rover.activate()
        self.run_until(rover, lambda s: all(w.enabled for w in s.wheels), setpoints=ZERO)
        rover.drain_events()
        profile_pair.heat_wheel(0, 150.0)  # far past the drive's over-temperature trip
        samples = self.run_until(
            rover, lambda s: s.node_health["WD_LF"] is NodeHealth.FAULT, setpoints=ZERO
        )
        assert not samples.wheels[0].enabled
        assert samples.wheels[1].enabled  # one drive's fault, not the rover's
        assert "WD_LF" in samples.node_faults
        kinds = [e.kind for e in rover.drain_events()]
        assert any("emcy" in k for k in kinds), kinds
        rover.deactivate()
        profile_pair.heat_wheel(0, 20.0)  # cooled
        rover.activate()  # the operator's re-arm
        self.run_until(
            rover,
            lambda s: s.wheels[0].enabled and s.node_health["WD_LF"] is NodeHealth.OK,
            setpoints=ZERO,
        )
        rover.finalize()

    def test_an_encoder_across_its_wrap_gives_a_continuous_angle(
        self, profile_pair: ProfilePair
    ) -> None:
        rover = self.started(profile_pair)
        rover.activate()
        angles: list[float] = []
        fast = Setpoints((4.0,) * 6, (0.0,) * 2, drive_enabled=True)
        for _ in range(40):
            angles.append(self.cycle(rover, fast).wheels[0].position_rad)
        steps = [b - a for a, b in itertools.pairwise(angles)]
        assert max(abs(s) for s in steps) < 4.0 * 2 / self.config.cycle_rate_hz
        assert angles[-1] - angles[0] > 1.0
        assert all(math.isfinite(a) for a in angles)
        rover.finalize()
