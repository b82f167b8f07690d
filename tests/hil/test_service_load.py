"""``morca pilot`` under load, on the wall clock at 50 Hz against the plant:
ten telemetry subscribers and a flood of 10,000 garbage MAVLink datagrams a second while
a ground station's mission is driven.

Everything is real: the plant is ``morca sim`` in a process of its own on python-can
``udp_multicast`` inside a private network namespace (root: skipped elsewhere, saying
why), the service runs on a thread of this process (both paced by the monotonic clock);
the ground station is pymavlink, signed, on loopback UDP; the subscribers are ten zenoh
sessions and the flood is random bytes and mutated MAVLink messages, each in a process
of its own (``vcan_sim.harness.zenoh_subscribers``, ``mavlink_flood``). The rig is the
load benchmark's (``vcan_sim.harness.load``), which measures what this test must not
assert: overruns and timing. Here only behaviour is asserted: the mission is still
driven to its end, every command among the flood is answered, every subscriber gets
every telemetry sample the service publishes at its rate (every 5th cycle: 10 Hz of a
50 Hz cycle), the overrun counter is reported, and the garbage is counted.

The goal is checked at the pilot's reference point (the bogie pivot, 0.15 m behind the
body's origin) within a limit from the waypoint's tolerance and the cruise speed.
The node silence monitor is given 1 s (``cycle.silent_cycles = 50``) instead of 60 ms:
on a shared machine the plant's process can be descheduled for a few hundred ms, and a
safe stop for that is the monitor's own business (its tests), not this one's. Should a
safe stop happen anyway, the ground station re-arms as an operator would.
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any

import pytest
from pymavlink.dialects.v20 import common as mavlink

from pilot.commands import MoveTo
from pilot.geometry import ROCKY7
from vcan_sim.harness.load import PROBE_COMMAND, LoadProcess, LoadRig, load, load_rig, unit_nice

pytestmark = [pytest.mark.sim, pytest.mark.netns]

UNIT = Path(__file__).resolve().parents[2] / "scripts" / "morca-pilot.service"


GOAL = (1.8, 0.0)
"""About 20 s at the paper's 0.1 m/s, straight ahead on fig11's flat ground."""
SPEED_M_S = 0.1
SILENT_CYCLES = 50
PERIOD_S = 0.02
GOAL_LIMIT_M = MoveTo(*GOAL).tolerance_m + SPEED_M_S * SILENT_CYCLES * PERIOD_S
"""Where the pilot's reference point may be once the goal is reached: within the
waypoint's tolerance when the pilot decides, plus what the rover rolls on at cruise speed
during the longest stall the service rides out without a safe stop (50 cycles, 1 s)."""
SUBSCRIBERS = 10
FLOOD_RATE_PER_S = 10_000.0
EVERY = 5
"""Telemetry every 5th cycle: ``zenoh.telemetry_rate_hz`` 10 of a 50 Hz cycle."""
EVERY_SAMPLE = ("telemetry/pose", "telemetry/wheels", "telemetry/state")
"""Published every due cycle; ``telemetry/imu`` only when the IMU answered that cycle."""


def telemetry_cycle(rig: LoadRig) -> int:
    out = rig.service.last_output
    assert out is not None
    return out.telemetry.cycle


def caught_up(subs: LoadProcess, rig: LoadRig, cycle: int) -> list[dict[str, Any]]:
    """The subscribers' summaries once every session has the pose of ``cycle`` or later."""
    deadline = time.monotonic() + 20.0
    while True:
        summaries: list[dict[str, Any]] = subs.ask("report", 10.0, pump=rig.gcs.step)
        last = [s["topics"].get("telemetry/pose", {}).get("last_cycle") or -1 for s in summaries]
        if min(last) >= cycle:
            return summaries
        assert time.monotonic() < deadline, f"subscribers stuck at pose cycles {last}"
        rig.gcs.step()


def test_under_load_the_mission_is_driven_commands_answered_and_telemetry_flows() -> None:
    overrides = [f"cycle.silent_cycles={SILENT_CYCLES}"]
    with load_rig(nice=unit_nice(UNIT), overrides=overrides) as rig:
        rig.fly(GOAL, speed_m_s=SPEED_M_S)
        with load(rig, subscribers=SUBSCRIBERS, flood_rate_per_s=FLOOD_RATE_PER_S) as (
            subs,
            flood,
        ):
            stats = rig.service.mavlink.stats
            datagrams, bad, errors = stats.datagrams, stats.bad_packets, stats.handler_errors
            subscribed_by = telemetry_cycle(rig)
            first = rig.command(PROBE_COMMAND, mavlink.MAVLINK_MSG_ID_ATTITUDE)
            # ~20 s of driving; the wall limit only guards against a hang (a loaded
            # machine may add safe stops and re-arms, see above).
            driven = rig.window(0.0, until=lambda: 0 in rig.gcs.reached, more_s=200.0)
            last = rig.rig.recording.truth[-1]
            end = (  # the pilot's reference point, under the bogie pivot
                last.x_m + ROCKY7.pivot_x_m * math.cos(last.yaw_rad),
                last.y_m + ROCKY7.pivot_x_m * math.sin(last.yaw_rad),
            )
            summaries = caught_up(subs, rig, telemetry_cycle(rig) - EVERY)
            flooded = flood.finish()
            rig.check()
            read, bad = stats.datagrams - datagrams, stats.bad_packets - bad
            handler_errors = stats.handler_errors - errors
            overruns = rig.service.clock.overruns

    # The mission was driven to its end under the load.
    assert 0 in rig.gcs.reached, f"not reached; at ({end[0]:.2f}, {end[1]:.2f})"
    assert math.hypot(end[0] - GOAL[0], end[1] - GOAL[1]) < GOAL_LIMIT_M
    # Every command among the flood was answered (a ground station resends until then).
    for probe in [first, *driven.probes]:
        assert probe.ack is not None, "a COMMAND_LONG was never answered under the flood"
        assert probe.ack.result == mavlink.MAV_RESULT_ACCEPTED
    assert len(driven.probes) >= 3
    # The garbage was read, counted and handled without a handler error.
    assert flooded["sent"] > 10_000
    assert 1_000 < read <= flooded["sent"] + 1_000
    assert bad >= 0.8 * read
    assert handler_errors == 0
    # Every subscriber got every telemetry sample at its rate, from when it subscribed.
    assert len(summaries) == SUBSCRIBERS
    for session in summaries:
        topics = session["topics"]
        assert session["bad_json"] == 0
        for key in EVERY_SAMPLE:
            got = topics[key]
            assert got["first_cycle"] <= subscribed_by + EVERY, (key, got["first_cycle"])
            assert got["steps"] == {str(EVERY): got["count"] - 1}, (key, got["steps"])
        assert all(int(step) % EVERY == 0 for step in topics["telemetry/imu"]["steps"])
        # The overrun counter is reported (its value is the benchmark's business).
        reported = topics["telemetry/state"]["last"]["cycle_overruns"]
        assert isinstance(reported, int)
        assert 0 <= reported <= overruns
