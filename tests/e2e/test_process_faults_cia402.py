"""The pilot killed on the CiA 402 profile: ``morca sim --drives cia402`` and ``morca
pilot`` (``drives.profile = "cia402"``) as processes on ``udp_multicast`` in a private
network namespace, in lockstep, as ``tests/e2e/test_process_faults.py`` does for rocky7
(the same run and bus tap: ``tests.support.process_run``).

After SIGKILL no frame of the pilot's comes any more and the tap becomes the SYNC producer
(any may be), one SYNC at a time, each a physics cycle of the plant. Every drive's
heartbeat consumer (0x1016, ``drives.heartbeat_consumer_ms`` = 100 ms of the drive's clock,
the plant's sim time) runs out with the 5th SYNC after the pilot's last heartbeat: it sends
EMCY 0x8130 and quick-stops (0x6007 = 3) on its quick stop ramp (0x6085), and every wheel's
velocity actual (TPDO2, decoded with ``canopen`` from the EDS) falls below 0.05 rad/s with
the statusword showing QUICK STOP ACTIVE after the cycles the ramp takes. Judged in SYNCs
(cycles), so a loaded machine cannot change the outcome.
"""

from __future__ import annotations

import math
import signal
from functools import partial

import can
import canopen
import pytest

from drivers.cia402.config import DEFAULT_NODE_IDS, DrivesConfig, packaged_eds
from drivers.cia402.state_machine import State, decode_statusword
from drivers.drive_power import WHEEL_REST_RAD_S
from drivers.sync import CIA301_SYNC
from tests.support.bus_tap import BusTap
from tests.support.process_run import fly_until_moving, open_run, ramp_cycles
from vcan_sim.plant.params import DEFAULT_PARAMS

pytestmark = [pytest.mark.sim, pytest.mark.netns]

WHEELS = ("WD_LF", "WD_LM", "WD_LR", "WD_RF", "WD_RM", "WD_RR")
RPDO_WHEEL = {0x200 + DEFAULT_NODE_IDS[name]: name for name in WHEELS}
"""The wheels' RPDO1 (controlword, target velocity), by COB-ID."""
PILOT_HEARTBEAT = 0x700 + DrivesConfig.default().pilot_node_id
PERIOD_S = 0.02
"""The run's 50 Hz: the plant's physics period, by which each SYNC steps sim time."""
CONSUMER_CYCLES = math.ceil(DrivesConfig.default().heartbeat_consumer_ms / 1000 / PERIOD_S - 1e-6)
"""The drives' 100 ms in physics cycles (5 at 50 Hz; the consumer's 1 µs tolerance)."""
QUICK_STOP_RAD_S2 = DrivesConfig.default().wheel.quick_stop_deceleration_rad_s2
"""0x6085 as the pilot configures it."""
SPEED_LIMIT_RAD_S = min(
    DrivesConfig.default().wheel.max_velocity_rad_s,
    DEFAULT_PARAMS.wheel_drive.max_wheel_speed_rad_s,
)
"""The drive clamps a target to 0x607F and to its motor's speed."""
KILLED_CYCLES = 100
"""The tap produces at most this many SYNCs (2 s of sim time) after the kill."""


class WheelPdos:
    """The wheels' TPDO1 (statusword, position, mode) and TPDO2 (velocity actual), decoded
    with the library's PDO maps from the EDS, as the pilot maps them."""

    def __init__(self) -> None:
        eds = str(packaged_eds("morca_wheel_drive.eds"))
        self.maps: dict[int, tuple[str, int, canopen.pdo.PdoMap]] = {}
        for name in WHEELS:
            node_id = DEFAULT_NODE_IDS[name]
            node = canopen.RemoteNode(node_id, eds)
            for number, objects in ((1, (0x6041, 0x6064, 0x6061)), (2, (0x606C,))):
                pdo = node.tpdo[number]
                pdo.cob_id = 0x180 + 0x100 * (number - 1) + node_id
                pdo.clear()
                for index in objects:
                    pdo.add_variable(index)
                self.maps[0x180 + 0x100 * (number - 1) + node_id] = (name, number, pdo)

    def decode(self, msg: can.Message) -> tuple[str, int, int] | None:
        """(wheel, TPDO number, its first value) of a wheel TPDO, else None."""
        found = self.maps.get(msg.arbitration_id)
        if found is None or msg.is_extended_id:
            return None
        name, number, pdo = found
        pdo.on_message(msg.arbitration_id, bytearray(msg.data), msg.timestamp)
        value = pdo[0].raw
        assert isinstance(value, int)
        return name, number, value


def test_pilot_killed_the_cia402_drives_quick_stop_on_their_heartbeat_consumer() -> None:
    with open_run(clock="lockstep", drives="cia402") as run:
        fly_until_moving(run)
        tap = run.tap
        run.rig.kill_pilot(signal.SIGKILL)  # returns once it has ended: it sends nothing more
        run.heard_all_sent_before()
        killed = len(tap.raw)
        before = tap.raw[:killed]
        units = DrivesConfig.default().wheel.units
        last_command = {m.arbitration_id: m for m in before if m.arbitration_id in RPDO_WHEEL}
        target: dict[str, float] = {}  # the last target per wheel, as the drive clamps it
        for cob_id, m in last_command.items():
            name = RPDO_WHEEL[cob_id]
            assert m.data[0] & 0x0F == 0x0F, f"{name} was not powered when the pilot died"
            value = int.from_bytes(m.data[2:6], "little", signed=True)
            target[name] = min(abs(units.to_rad(value)), SPEED_LIMIT_RAD_S)
        assert len(target) == len(WHEELS)
        assert max(target.values()) > 1.0, "not driving when killed"
        pdos = WheelPdos()
        k = CIA301_SYNC.cycle_of_first([m for m in before if m.arbitration_id == 0x080][-1].data[0])
        sync_at: list[int] = []
        """Where each of the tap's SYNCs starts in ``tap.raw``."""
        first_rest: dict[str, int] = {}
        """Per wheel, the first of the tap's SYNCs (its number) in which it reads at rest in
        QUICK STOP ACTIVE."""
        while len(first_rest) < len(WHEELS):
            assert len(sync_at) < KILLED_CYCLES, (
                f"{KILLED_CYCLES} SYNCs after the kill: at rest in QUICK STOP ACTIVE {first_rest}"
            )
            k += 1
            since = len(tap.raw)
            sync_at.append(since)
            message = can.Message(
                arbitration_id=0x080, data=bytes([CIA301_SYNC.wire(k)]), is_extended_id=False
            )
            run.sync(message, partial(_all_answered, tap, pdos, since), what=f"SYNC {k}")
            velocity: dict[str, float] = {}
            state: dict[str, State] = {}
            for msg in tap.raw[since:]:
                decoded = pdos.decode(msg)
                if decoded is None:
                    continue
                name, number, value = decoded
                if number == 1:
                    state[name] = decode_statusword(value)
                else:
                    velocity[name] = units.to_rad(value)
            for name, v in velocity.items():
                if abs(v) < WHEEL_REST_RAD_S and state.get(name) is State.QUICK_STOP_ACTIVE:
                    first_rest.setdefault(name, len(sync_at) - 1)
        frames = list(tap.raw)
        heartbeats = [
            i for i, m in enumerate(frames[:killed]) if m.arbitration_id == PILOT_HEARTBEAT
        ]
        assert heartbeats, "the pilot sent no heartbeat"
        syncs = [i for i, m in enumerate(frames) if m.arbitration_id == 0x080]
        emcy: dict[int, int] = {}  # the first 0x8130 per drive, by node id
        for i, m in enumerate(frames):
            if 0x081 <= m.arbitration_id <= 0x088 and m.data[:2] == bytes([0x30, 0x81]):
                emcy.setdefault(m.arbitration_id - 0x80, i)
        assert sorted(emcy) == list(range(1, 9)), "not every drive reported 0x8130"
        lost_after = {
            node: sum(1 for j in syncs if heartbeats[-1] < j < i) for node, i in emcy.items()
        }
        # The tap's SYNC whose cycle timed the consumers out (all in one: the same heartbeat).
        quick_stopped = max(n for n, at in enumerate(sync_at) if at < max(emcy.values()))
        rest_after = {name: first_rest[name] - quick_stopped for name in WHEELS}
        ramp = {
            name: ramp_cycles(target[name], QUICK_STOP_RAD_S2, period_s=PERIOD_S) for name in WHEELS
        }
        print(
            f"\ncia402 pilot killed: EMCY 0x8130 {sorted(set(lost_after.values()))} SYNCs after "
            f"the pilot's last heartbeat (the consumer time is {CONSUMER_CYCLES}); each wheel "
            f"below {WHEEL_REST_RAD_S} rad/s in QUICK STOP ACTIVE "
            f"{[rest_after[n] for n in WHEELS]} cycles later (its quick stop ramp: "
            f"{[ramp[n] for n in WHEELS]}); {len(sync_at)} SYNCs of the tap's"
        )
        # 100 ms of the drive's clock (the plant's sim time): the pilot's heartbeat is heard
        # at the sim time of the cycle it arrives in, each SYNC steps it by a period and the
        # consumer is checked after the step, so the drive gives up with the 5th SYNC.
        assert set(lost_after.values()) == {CONSUMER_CYCLES}, lost_after
        # Then the quick stop ramp (0x6085) from the last target (cyclic synchronous: the
        # setpoint was the target), from the next cycle on; the wheel follows it to within a
        # cycle (the encoder's velocity is the mean over a period, in ticks).
        assert all(abs(rest_after[n] - ramp[n]) <= 1 for n in WHEELS), (rest_after, ramp)


def _all_answered(tap: BusTap, pdos: WheelPdos, since: int) -> bool:
    """Both TPDOs of all six wheels among the frames the tap heard from ``since`` on."""
    return sum(1 for m in tap.raw[since:] if m.arbitration_id in pdos.maps) >= 2 * len(WHEELS)
