"""Issue 18's junk on the real service and plant (python-can ``virtual``, lockstep): 10
junk frames a cycle (500/s) for 15 s of a mission — random ids, bad CRCs, replays,
wrong lengths, spoofed WHEEL_STATUS / IMU, remote and 29-bit frames. The mission
completes at its goal, the pilot reports the junk (``can.junk``: journal, STATUSTEXT,
zenoh; rejections by reason in ``telemetry/state``), and every frame a plant node
received falls under exactly one outcome."""

from __future__ import annotations

import itertools
import logging
from collections import deque
from pathlib import Path

import can
import pytest

from gateway.cycle_clock import Tick
from pilot.outputs import CycleOutput
from tests.support.fault_campaign import campaign, fly, reached
from tests.support.junk import junk_frames
from vcan_sim.harness.ground_station import waypoints
from vcan_sim.scenarios.reader import scenario_dir

pytestmark = pytest.mark.sim

PER_CYCLE = 10
JUNK_START_S = 1.0
JUNK_END_S = 16.0


def test_junk_is_reported_counted_by_reason_and_never_acted_on(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    caplog.set_level(logging.INFO, logger="gateway.runtime")
    goal = (2.5, 0.0)
    with campaign(
        str(scenario_dir() / "fig11.toml"), overrides=["pilot.cruise_speed_m_s=0.15"]
    ) as c:
        injector = can.Bus(interface="virtual", channel=c.rig.channel)
        heard = can.Bus(interface="virtual", channel=c.rig.channel)
        frames = iter(junk_frames(c.codec, 20_000, seed=18))
        sent, replays = itertools.count(), itertools.count()
        recent: deque[can.Message] = deque(maxlen=200)
        recorder = c.rig.service.on_cycle
        assert recorder is not None

        def on_cycle(tick: Tick, out: CycleOutput) -> None:
            recorder(tick, out)
            while (msg := heard.recv(timeout=0.0)) is not None:
                recent.append(msg)
            if JUNK_START_S <= c.log[-1].sim_time_s < JUNK_END_S:
                for i in range(PER_CYCLE):
                    if i % 5 == 0 and recent:  # a replay of a frame heard lately
                        old = recent[(next(replays) * 7) % len(recent)]
                        injector.send(
                            can.Message(
                                arbitration_id=old.arbitration_id,
                                data=old.data,
                                is_extended_id=False,
                            )
                        )
                    else:
                        injector.send(next(frames))
                    next(sent)

        c.rig.service.on_cycle = on_cycle
        try:
            fly(c, waypoints(goal))
            error_m = reached(c, goal, timeout_s=120.0)
        finally:
            injector.shutdown()
            heard.shutdown()
        junk = next(sent)
        assert junk > 5_000
        assert error_m < 0.15
        assert not c.has("recovery.safe_stop")
        # In the journal, rate-limited: once, then at most every 10 s while the junk
        # lasts, as a WARNING; cleared after.
        journal = [r for r in caplog.records if r.name == "gateway.runtime"]
        raised = [r for r in journal if r.getMessage().startswith("can.junk:")]
        assert 1 <= len(raised) <= 1 + (JUNK_END_S - JUNK_START_S) // 10
        assert all(r.levelno == logging.WARNING for r in raised)
        assert any(r.getMessage().startswith("can.junk_cleared:") for r in journal)
        texts = c.statustexts()
        assert any(t.startswith("can.junk") for t in texts), texts
        by_reason = c.rig.service.rover.statistics().rejected_by_reason
        assert {"bad_crc", "wrong_length", "unknown_id", "unsupported_frame"} <= set(by_reason)
        state = c.rig.service.status
        assert state["bus"]["rejected_by_reason"] == dict(sorted(by_reason.items()))
        nodes = c.rig.plant.node_outcomes()
        for node, (received, outcomes) in nodes.items():
            assert sum(outcomes.values()) == received, (node, outcomes)
        print(
            f"{junk} junk frames in {JUNK_END_S - JUNK_START_S:.0f} s: goal reached within "
            f"{error_m * 1000:.0f} mm; pilot rejected {sum(by_reason.values())} "
            f"({by_reason}); can.junk raised {len(raised)}x; WD_LF's outcomes {nodes['WD_LF']}"
        )
