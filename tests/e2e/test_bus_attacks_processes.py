"""Issue 18's spoof and junk across processes: ``morca sim`` and ``morca pilot`` on
python-can ``udp_multicast`` in a private network namespace (``ProcessRig``, lockstep,
fig11 without stereo), the attacker a bus of this process in the same namespace.

- spoof: after each pilot WHEEL_CMD the same id with a valid CRC, the next counter and
  -8 rad/s. The pilot raises ``drive.disobeyed`` and releases the drives; measured on
  the bus (SYNCs from the first forged frame to NMT DISABLE_DRIVES) and in the plant's
  truth (the rover at rest), both within 0.5 s.
- junk: up to 5,000 frames (random ids, bad CRCs, wrong lengths, replays, remote and 29-bit)
  while the rover drives; the pilot says so (``can.junk`` on zenoh and STATUSTEXT) and
  the mission completes at its goal.

The in-process versions (``tests/hil/test_bus_spoof.py``, ``test_bus_junk.py``) check
the same with the plant's counters; these show the processes and the multicast bus do.
"""

from __future__ import annotations

import itertools
import math
import threading
import time

import pytest

from drivers.protocol import NmtCommand
from pilot.commands import MoveTo
from tests.support.junk import junk_frames
from tests.support.process_run import Run, open_run
from tests.support.spoofer import WheelSpoofer

pytestmark = [pytest.mark.sim, pytest.mark.netns]

PERIOD_S = 0.02
BOUND_S = 0.5
STOPPED_M_S = 0.01
GOAL_X_M = 0.4


def kinds(run: Run) -> list[str]:
    return [e.kind for e in run.recording.events]


def test_a_valid_crc_spoof_across_processes_is_detected_and_the_rover_stopped() -> None:
    with open_run(clock="lockstep") as run:
        spoofer = WheelSpoofer(run.rig.open_bus())
        try:
            run.gcs.fly([MoveTo(8.0, 0.0)], speed_m_s=0.1)
            run.step_until(lambda: run.moved_m() > 0.3, what="the rover to move 0.3 m")
            before = run.recording.truth[-1]
            spoofer.active.set()
            run.step_until(lambda: "drive.disobeyed" in kinds(run), what="drive.disobeyed")
            run.gcs.run_for(1.5)
        finally:
            spoofer.active.clear()
            spoofer.close()
            spoofer.bus.shutdown()
        assert "recovery.safe_stop" in kinds(run)
        heard = run.tap.heard
        syncs = [i for i, h in enumerate(heard) if h.frame.name == "SYNC"]
        first = next(
            i
            for i, h in enumerate(heard)
            if h.frame.name.startswith("WHEEL_CMD")
            and float(h.frame.signals["velocity_target"]) < -7.9
        )
        disable = next(
            i
            for i, h in enumerate(heard)
            if i > first
            and h.frame.name == "NMT"
            and h.frame.signals["command"] == NmtCommand.DISABLE_DRIVES
        )
        bus_s = sum(1 for s in syncs if first < s < disable) * PERIOD_S
        # The truth (10 Hz) from the forged frame's SYNC on: when it is at rest for good.
        sync_k = heard[max(s for s in syncs if s < first)].frame.sequence
        forged_cycle = before.cycle + (sync_k - before.cycle) % 256
        truth = [t for t in run.recording.truth if t.cycle >= forged_cycle]
        forged_s = truth[0].sim_time_s - (truth[0].cycle - forged_cycle) * PERIOD_S
        moving = [
            b.sim_time_s
            for a, b in itertools.pairwise(truth)
            if math.hypot(b.x_m - a.x_m, b.y_m - a.y_m) / (b.sim_time_s - a.sim_time_s)
            >= STOPPED_M_S
        ]
        at_rest_s = moving[-1] if moving else forged_s
        assert truth[-1].sim_time_s - at_rest_s > 0.5, "still moving"
        stop_s = at_rest_s - forged_s
        print(
            f"udp_multicast, processes: forged WHEEL_CMD -> NMT DISABLE_DRIVES {bus_s:.2f} s; "
            f"truth at rest after {stop_s:.2f} s (10 Hz truth); {spoofer.sent} forged frames"
        )
        assert bus_s <= BOUND_S
        assert stop_s <= BOUND_S


def test_junk_across_processes_is_reported_and_the_mission_completes() -> None:
    with open_run(clock="lockstep") as run:
        injector = run.rig.open_bus()
        frames = junk_frames(run.tap.codec, 5_000, seed=18)
        stop = threading.Event()

        def inject() -> None:
            for i, msg in enumerate(frames):
                if stop.is_set():
                    return
                injector.send(msg)
                if i % 20 == 19:
                    time.sleep(0.01)  # bursts of 20: pacing the attacker, nothing waits on it

        thread = threading.Thread(target=inject, name="junk")
        try:
            run.gcs.fly([MoveTo(GOAL_X_M, 0.0)], speed_m_s=0.1)
            thread.start()
            run.step_until(lambda: 0 in run.gcs.reached, what="the goal")
        finally:
            stop.set()
            if thread.ident is not None:  # started: a failure before it leaves none to join
                thread.join()
            injector.shutdown()
        assert "can.junk" in kinds(run)
        assert "recovery.safe_stop" not in kinds(run)
        assert any(t.text.startswith("can.junk") for t in run.gcs.texts)
        last = run.recording.truth[-1]
        error_m = math.hypot(last.x_m - GOAL_X_M, last.y_m)
        assert error_m < 0.15
        print(f"udp_multicast, processes: {len(frames)} junk frames; goal within {error_m:.3f} m")
