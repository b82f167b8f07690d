"""Authenticated mode (``can.authentication = "secoc"``) on the real service and plant
(python-can ``virtual`` carries CAN FD): while the rover drives a mission, every cycle
brings a forged classic command (valid CRC, next counter, -8 rad/s: issue 18's spoof),
a forged FD frame (the MAC of another payload), a replay of a secured frame heard five
cycles before and one heard the cycle before (reordered). The drives refuse each for
its reason, none is acted on, the mission completes at its goal."""

from __future__ import annotations

import secrets
from collections import deque
from pathlib import Path

import can
import pytest

from drivers.secoc import SECURED_LENGTH
from gateway.cycle_clock import Tick
from pilot.outputs import CycleOutput
from tests.support.fault_campaign import campaign, fly, reached
from vcan_sim.harness.ground_station import waypoints
from vcan_sim.scenarios.reader import scenario_dir

pytestmark = pytest.mark.sim

ATTACK_START_S = 1.0


def test_spoofed_replayed_and_reordered_commands_are_refused_by_the_drives(
    tmp_path: Path,
) -> None:
    goal = (1.5, 0.0)
    with campaign(
        str(scenario_dir() / "fig11.toml"),
        overrides=["pilot.cruise_speed_m_s=0.2"],
        can_key=secrets.token_bytes(32),
    ) as c:
        codec = c.codec
        wheel_cmd_lf = codec.info("WHEEL_CMD_LF").frame_id
        injector = can.Bus(interface="virtual", channel=c.rig.channel)
        heard = can.Bus(interface="virtual", channel=c.rig.channel)
        secured: deque[can.Message] = deque(maxlen=6)
        recorder = c.rig.service.on_cycle
        assert recorder is not None

        def inject(msg: can.Message) -> None:
            injector.send(msg)

        def on_cycle(tick: Tick, out: CycleOutput) -> None:
            recorder(tick, out)
            while (msg := heard.recv(timeout=0.0)) is not None:
                if msg.arbitration_id == wheel_cmd_lf and msg.is_fd:
                    secured.append(msg)
            if c.log[-1].sim_time_s < ATTACK_START_S or len(secured) < 6:
                return
            last = secured[-1]
            counter = (last.data[1] & 0x0F) + 1
            spoof = codec.encode(
                "WHEEL_CMD_LF", {"mode": 1, "velocity_target": -8.0}, sequence=counter
            )
            inject(spoof)  # classic: unauthenticated
            forged = bytes(spoof.data) + bytes(last.data[8:])  # a fresh-looking FV, old MAC
            inject(
                can.Message(
                    arbitration_id=wheel_cmd_lf, data=forged, is_fd=True, is_extended_id=False
                )
            )
            for old in (secured[0], secured[-2]):  # replayed; reordered
                inject(
                    can.Message(
                        arbitration_id=wheel_cmd_lf, data=old.data, is_fd=True, is_extended_id=False
                    )
                )

        c.rig.service.on_cycle = on_cycle
        try:
            fly(c, waypoints(goal))
            error_m = reached(c, goal, timeout_s=60.0)
        finally:
            injector.shutdown()
            heard.shutdown()
        assert error_m < 0.15
        assert not c.has("drive.disobeyed")
        assert not c.has("recovery.safe_stop")
        assert len(secured[-1].data) == SECURED_LENGTH
        received, outcomes = c.rig.plant.node_outcomes()["WD_LF"]
        assert sum(outcomes.values()) == received
        for reason in ("unauthenticated", "bad_mac", "stale_freshness"):
            assert outcomes.get(reason, 0) > 100, outcomes
        print(f"WD_LF under attack, authenticated: {outcomes}; goal within {error_m:.3f} m")
