"""The running service as a map sees it (issue #19): GLOBAL_POSITION_INT at its rate, with
the estimator's error and nothing more; a global waypoint flown to its true place.

The rig of ``test_service_plant`` (plant and service in one process, lockstep, a pymavlink
ground station on loopback). The world frame's origin is configured 25 degrees off north.
Every GLOBAL_POSITION_INT is matched to the cycle that sent it (``time_boot_ms``), and
its latitude and longitude are turned back into the world frame with ``gateway.geodesy``:
against the pilot's own estimate that cycle this is the conversion's error (the wire's
1e-7 degree steps and nothing else), against the plant's truth the estimator's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import pytest
from pymavlink.dialects.v20 import common as mavlink

from gateway.cycle_clock import Tick
from gateway.geodesy import GeoOrigin
from gateway.mavlink.mission_codec import WireItem
from pilot.geometry import ROCKY7
from pilot.outputs import CycleOutput
from pilot.types import Pose2D
from tests.support.service_rig import service_rig

pytestmark = pytest.mark.sim

ORIGIN = GeoOrigin(-33.8688, 151.2093, 58.0, heading_deg=25.0)
OVERRIDES = (
    "geo.enabled=true",
    f"geo.origin_lat_deg={ORIGIN.lat_deg}",
    f"geo.origin_lon_deg={ORIGIN.lon_deg}",
    f"geo.origin_alt_m={ORIGIN.alt_m}",
    f"geo.heading_deg={ORIGIN.heading_deg}",
    "mavlink.stream_rates_hz={ GLOBAL_POSITION_INT = 10.0 }",
)
HALF_STEP_M = 0.5e-7 * math.pi / 180 * 6.4e6
"""Half a 1e-7 degree step of latitude on the ground: the wire's own resolution (~5.6 mm)."""


@dataclass(frozen=True)
class Sent:
    now_s: float
    estimate: Pose2D
    truth: tuple[float, float]


def test_global_position_int_at_its_rate_with_the_estimators_error_only() -> None:
    with service_rig("fig11", overrides=OVERRIDES) as rig:
        cycles: list[Sent] = []
        previous = rig.service.on_cycle

        def record(tick: Tick, out: CycleOutput) -> None:
            if previous is not None:
                previous(tick, out)
            pose = rig.plant.truth().pose
            cycles.append(Sent(tick.now_s, out.telemetry.pose, (pose.x_m, pose.y_m)))

        rig.service.on_cycle = record
        gcs = rig.gcs
        gcs.hello()
        lat, lon, _ = ORIGIN.world_to_geodetic(2.0, 0.5)
        goal = WireItem(6, 16, 0, 0.1, 0, 0, round(lat * 1e7), round(lon * 1e7), 0)
        assert gcs.upload([goal]).type == mavlink.MAV_MISSION_ACCEPTED
        assert gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 10).result == 0
        assert gcs.command(mavlink.MAV_CMD_DO_CHANGE_SPEED, 1, 0.2, -1).result == 0
        assert gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == 0
        gcs.inbox.clear()
        gcs.wait("MISSION_ITEM_REACHED", timeout_s=60.0)
        messages: list[Any] = [m for m in gcs.inbox if m.get_type() == "GLOBAL_POSITION_INT"]
        status = [m for m in gcs.inbox if m.get_type() == "SYS_STATUS"][-1]
        assert status.voltage_battery == pytest.approx(12_000, abs=200)  # the drives' bus
        assert 0 < status.load < 1000
        healthy = (
            mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO
            | mavlink.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
            | mavlink.MAV_SYS_STATUS_SENSOR_BATTERY
            | mavlink.MAV_SYS_STATUS_PREARM_CHECK
        )
        assert status.onboard_control_sensors_health & healthy == healthy
        hud = [m for m in gcs.inbox if m.get_type() == "VFR_HUD"][-1]
        assert 0.1 < hud.groundspeed < 0.3
        boot_s = cycles[0].now_s  # the endpoint's first poll, in the first cycle
        conversion, estimator = [], []
        for msg in messages:  # time_boot_ms is truncated to the millisecond
            sent = min(cycles, key=lambda c: abs((c.now_s - boot_s) * 1000 - msg.time_boot_ms))
            x, y = ORIGIN.geodetic_to_world(msg.lat / 1e7, msg.lon / 1e7)
            conversion.append(math.hypot(x - sent.estimate.x_m, y - sent.estimate.y_m))
            estimator.append(math.dist((x, y), sent.truth))
        span_s = (messages[-1].time_boot_ms - messages[0].time_boot_ms) / 1000
        rate_hz = (len(messages) - 1) / span_s
        print(
            f"\nGLOBAL_POSITION_INT: {len(messages)} in {span_s:.1f} s of sim time = "
            f"{rate_hz:.2f} Hz; vs the estimate max {max(conversion) * 1000:.2f} mm; vs truth "
            f"max {max(estimator) * 1000:.1f} mm"
        )
        assert rate_hz == pytest.approx(10.0, rel=0.02)
        assert max(conversion) <= HALF_STEP_M * 1.5  # lat and lon each within half a step
        own = [
            math.dist((c.estimate.x_m, c.estimate.y_m), c.truth)
            for c in (
                min(cycles, key=lambda c: abs((c.now_s - boot_s) * 1000 - m.time_boot_ms))
                for m in messages
            )
        ]
        for wire, estimate in zip(estimator, own, strict=True):
            assert wire <= estimate + HALF_STEP_M * 1.5  # the wire adds its step, no more


def test_every_pilot_event_reaches_statustext_once_at_its_severity() -> None:
    with service_rig("fig11") as rig:
        gcs = rig.gcs
        gcs.hello()
        item = WireItem(1, 16, 0, 0, 0, 0, 5000, 0, 0)  # 0.5 m north, LOCAL_NED
        assert gcs.upload([item]).type == mavlink.MAV_MISSION_ACCEPTED
        assert gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 10).result == 0
        assert gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == 0
        gcs.wait("STATUSTEXT", lambda m: m.text.startswith("mission.complete"), timeout_s=60.0)
        rig.gcs.run_for(0.5)
        texts = [(m.severity, m.text) for m in gcs.inbox if m.get_type() == "STATUSTEXT"]
        texts.append((mavlink.MAV_SEVERITY_INFO, "mission.complete"))
        info = mavlink.MAV_SEVERITY_INFO
        for kind in ("operator.input: armed", "command.started", "command.done"):
            found = [t for t in texts if t[1].startswith(kind)]
            assert len(found) == 1, (kind, texts)
            assert found[0][0] == info
        assert len(texts) == len(set(texts))  # nothing twice


def test_a_mission_speed_change_applies_from_the_next_waypoint() -> None:
    with service_rig("fig11") as rig:
        gcs = rig.gcs
        gcs.hello()
        items = [
            WireItem(1, 16, 0, 0, 0, 0, 3000, 0, 0),  # 0.3 m north
            WireItem(2, mavlink.MAV_CMD_DO_CHANGE_SPEED, 1, 0.05, -1, 0, 0, 0, 0),
            WireItem(1, 16, 0, 0, 0, 0, 6000, 0, 0),
        ]
        assert gcs.upload(items).type == mavlink.MAV_MISSION_ACCEPTED
        assert gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 10).result == 0
        assert gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == 0
        assert rig.service.pilot.cruise_speed_m_s == pytest.approx(0.1)
        assert gcs.wait("MISSION_ITEM_REACHED", timeout_s=60.0).seq == 0
        rig.gcs.run_for(1.0)
        assert rig.service.pilot.cruise_speed_m_s == pytest.approx(0.05)
        assert gcs.wait("MISSION_ITEM_REACHED", timeout_s=60.0).seq == 2


def test_return_to_launch_drives_back_to_the_home_a_ground_station_set() -> None:
    """DO_SET_HOME at a latitude and longitude, then a global waypoint and
    NAV_RETURN_TO_LAUNCH: by the plant's truth the rover ends at that home (the pilot's
    0.10 m MOVE_TO radius plus its estimate's own error then)."""
    home_xy, out_xy = (0.3, -0.4), (1.2, 0.4)
    with service_rig("fig11", overrides=OVERRIDES) as rig:
        gcs = rig.gcs
        gcs.hello()
        home_lat, home_lon, _ = ORIGIN.world_to_geodetic(*home_xy)
        gcs.inbox.clear()  # the HOME_POSITION of the origin's first appearance
        gcs.mav.command_int_send(  # degrees * 1e7: COMMAND_LONG's float32 is metres off
            1, 1, mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_CMD_DO_SET_HOME, 0, 0, 0, 0, 0, 0,
            round(home_lat * 1e7), round(home_lon * 1e7), 0,
        )  # fmt: skip
        ack = gcs.wait("COMMAND_ACK", lambda m: m.command == mavlink.MAV_CMD_DO_SET_HOME)
        assert ack.result == mavlink.MAV_RESULT_ACCEPTED
        home = gcs.wait("HOME_POSITION")
        assert ORIGIN.geodetic_to_world(home.latitude / 1e7, home.longitude / 1e7) == (
            pytest.approx(home_xy, abs=0.01)  # the wire's 1e-7 degree steps
        )
        set_xy = ORIGIN.geodetic_to_world(home.latitude / 1e7, home.longitude / 1e7)
        lat, lon, _ = ORIGIN.world_to_geodetic(*out_xy)
        items = [
            WireItem(6, 16, 0, 0, 0, 0, round(lat * 1e7), round(lon * 1e7), 0),
            WireItem(2, mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH, 0, 0, 0, 0, 0, 0, 0),
        ]
        assert gcs.upload(items).type == mavlink.MAV_MISSION_ACCEPTED
        gcs.command_accepted(mavlink.MAV_CMD_DO_CHANGE_SPEED, 1, 0.2, -1)
        gcs.command_accepted(mavlink.MAV_CMD_DO_SET_MODE, 1, 10)
        gcs.command_accepted(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        gcs.wait("MISSION_ITEM_REACHED", lambda m: m.seq == 1, timeout_s=120.0)
        truth, belief = rig.recording.truth[-1], rig.recording.pilot[-1]
        pivot = ROCKY7.pivot_x_m
        true_ref = (
            truth.x_m + pivot * math.cos(truth.yaw_rad),
            truth.y_m + pivot * math.sin(truth.yaw_rad),
        )
        believed_ref = (
            belief.x_m + pivot * math.cos(belief.heading_rad),
            belief.y_m + pivot * math.sin(belief.heading_rad),
        )
        error_m, estimate_error_m = math.dist(true_ref, set_xy), math.dist(believed_ref, true_ref)
        print(f"\nRTL: {error_m:.3f} m from home by truth (estimate off {estimate_error_m:.3f} m)")
        assert error_m < 0.10 + estimate_error_m + 0.2 * 0.02 + 0.002  # + one cycle driving
