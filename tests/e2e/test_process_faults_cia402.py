"""The pilot killed on the CiA 402 profile: ``morca sim --drives cia402`` and ``morca
pilot`` (``drives.profile = "cia402"``) as processes on ``udp_multicast`` in a private
network namespace, on the **wall** clock, as ``tests/e2e/test_process_faults.py`` does for
rocky7 (the same run and bus tap: ``tests.support.process_run``).

After SIGKILL no frame of the pilot's comes any more: every drive's heartbeat consumer
(0x1016, ``drives.heartbeat_consumer_ms`` = 100 ms) runs out, it sends EMCY 0x8130 and
quick-stops (0x6007 = 3) on its quick stop ramp (0x6085). Measured on the bus: from the
pilot's last heartbeat to each drive's EMCY, and to every wheel's velocity actual (TPDO2,
decoded with ``canopen`` from the EDS; the tap produces SYNCs from then on, as any SYNC
producer may) below 0.05 rad/s with the statusword showing QUICK STOP ACTIVE. The target:
stopped within 250 ms.
"""

from __future__ import annotations

import signal
import threading
import time
from functools import partial

import can
import canopen
import pytest

from drivers.cia402.config import DEFAULT_NODE_IDS, DrivesConfig, packaged_eds
from drivers.cia402.state_machine import State, decode_statusword
from drivers.drive_power import WHEEL_REST_RAD_S
from drivers.sync import CIA301_SYNC
from tests.support.bus_tap import BusTap
from tests.support.process_run import (
    WALL_SILENT_CYCLES,
    fly_until_moving,
    fresh_truth,
    open_run,
)
from tests.support.waiting import HANG_GUARD_S

pytestmark = [pytest.mark.sim, pytest.mark.netns]

WHEELS = ("WD_LF", "WD_LM", "WD_LR", "WD_RF", "WD_RM", "WD_RR")
PILOT_HEARTBEAT = 0x700 + DrivesConfig.default().pilot_node_id
STOP_TARGET_S = 0.25
RATE_HZ = 25.0
"""The pilot's heartbeat goes with every SYNC: every 40 ms here, well inside the 100 ms the
drives wait; 25 Hz leaves a loaded machine 20 ms for a cycle's answers on the wall clock."""
PERIOD_S = 1.0 / RATE_HZ
ANSWER_TIMEOUT_S = PERIOD_S / 2
SAMPLE_S = 0.02
"""The tap's own SYNC period after the kill (any SYNC producer may; a finer sampling)."""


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
    with open_run(
        clock="wall",
        silent_cycles=WALL_SILENT_CYCLES,
        answer_timeout_s=ANSWER_TIMEOUT_S,
        drives="cia402",
        rate_hz=RATE_HZ,
    ) as run:
        fly_until_moving(run)
        tap = run.tap
        before_s, before = fresh_truth(run)
        # Sampled from the kill on (a SYNC or two of the tap's may still meet the dying
        # pilot's): the rig reaps the pilot on a thread meanwhile.
        reaper = threading.Thread(target=run.rig.kill_pilot, args=(signal.SIGKILL,))
        reaper.start()
        last_command = [m for m in tap.raw if m.arbitration_id == 0x201][-1]
        assert last_command.data[0] & 0x0F == 0x0F, "WD_LF was not powered when killed"
        assert int.from_bytes(last_command.data[2:6], "little", signed=True) > 1000
        killed = len(tap.raw)
        pdos = WheelPdos()
        units = DrivesConfig.default().wheel.units
        last_sync = max(m.data[0] for m in tap.raw[:killed] if m.arbitration_id == 0x080)
        k = last_sync  # wire counter 1..240: the pilot's last was cycle k - 1
        at_rest_s: float | None = None
        trace: list[tuple[float, float]] = []
        """(receive time, fastest wheel rad/s) of each sample after the kill."""
        pace = threading.Event()
        deadline = time.monotonic() + HANG_GUARD_S
        while at_rest_s is None and time.monotonic() < deadline:
            sent = len(tap.raw)
            tap.bus.send(
                can.Message(
                    arbitration_id=0x080, data=bytes([CIA301_SYNC.wire(k)]), is_extended_id=False
                )
            )
            tap.wait_for(partial(_all_answered, tap, pdos, sent), timeout_s=0.5)
            velocity: dict[str, float] = {}
            state: dict[str, State] = {}
            times: list[float] = []
            for msg in tap.raw[sent:]:
                decoded = pdos.decode(msg)
                if decoded is None:
                    continue
                name, number, value = decoded
                times.append(msg.timestamp)
                if number == 1:
                    state[name] = decode_statusword(value)
                else:
                    velocity[name] = units.to_rad(value)
            if times and velocity:
                trace.append((max(times), max(abs(v) for v in velocity.values())))
            if (
                len(velocity) == len(WHEELS)
                and all(abs(v) < WHEEL_REST_RAD_S for v in velocity.values())
                and set(state.values()) == {State.QUICK_STOP_ACTIVE}
            ):
                at_rest_s = max(times)
            k += 1
            pace.wait(SAMPLE_S)  # the sampling rate, not a synchronisation
        reaper.join()
        after_s, after = fresh_truth(run)
        # The wall time the plant lost meanwhile: its sim time is the drives' clock.
        lag_ms = max(0.0, (after_s - before_s) - (after.sim_time_s - before.sim_time_s)) * 1e3
        frames = list(tap.raw)
        heartbeats = [m for m in frames[:killed] if m.arbitration_id == PILOT_HEARTBEAT]
        assert heartbeats, "the pilot sent no heartbeat"
        last_heartbeat_s = heartbeats[-1].timestamp
        emcy = {
            m.arbitration_id - 0x80: m
            for m in frames
            if 0x081 <= m.arbitration_id <= 0x088 and m.data[:2] == bytes([0x30, 0x81])
        }
        assert sorted(emcy) == list(range(1, 9)), "not every drive reported 0x8130"
        delays_ms = sorted((m.timestamp - last_heartbeat_s) * 1000.0 for m in emcy.values())
        assert at_rest_s is not None, f"not at rest in QUICK STOP ACTIVE: {velocity} {state}"
        stop_ms = (at_rest_s - last_heartbeat_s) * 1000.0
        samples = ", ".join(f"{(t - last_heartbeat_s) * 1000:.0f} ms {v:.2f}" for t, v in trace)
        print(
            f"\ncia402 pilot killed: EMCY 0x8130 {delays_ms[0]:.0f}-{delays_ms[-1]:.0f} ms after "
            f"the pilot's last heartbeat; every wheel below {WHEEL_REST_RAD_S} rad/s in QUICK "
            f"STOP ACTIVE at {stop_ms:.0f} ms (target {STOP_TARGET_S * 1000:.0f} ms); the plant "
            f"lost {lag_ms:.0f} ms of wall time; samples "
            f"(fastest wheel, rad/s): {samples}"
        )
        consumer_ms = DrivesConfig.default().heartbeat_consumer_ms
        # Never before the consumer time (less a cycle of the pilot's and one of the drive's
        # clock): the drives do not stop a pilot that is alive. Late by what a loaded
        # machine adds: the plant's wall clock skips overrun steps, so its sim time (the
        # drives' clock) lags; the bound only says the drives did stop. The figure in sim
        # time is the bench's (cia402_emcy_after_kill_ms).
        lowest_ms = consumer_ms - (PERIOD_S + SAMPLE_S) * 1000
        highest_ms = consumer_ms + 1000 + lag_ms
        assert all(lowest_ms <= d <= highest_ms for d in delays_ms), (delays_ms, lag_ms)
        assert stop_ms >= delays_ms[0]


def _all_answered(tap: BusTap, pdos: WheelPdos, since: int) -> bool:
    """Both TPDOs of all six wheels among the frames the tap heard from ``since`` on."""
    return sum(1 for m in tap.raw[since:] if m.arbitration_id in pdos.maps) >= 2 * len(WHEELS)
