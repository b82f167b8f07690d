"""What ``morca pilot`` keeps in ``state.dir`` and how it comes back after a restart.

``Keeper`` owns the state files (``gateway.state_dir``) for the runtime:

- at start (``restore``): the origin and home (``geo.json``, else the configured
  origin), the parameters set at run time (``params.json``), the mission
  (``mission.waypoints``) and the pose checkpoint (``pose.json``). A restored
  checkpoint puts the pilot back at its pose, makes the mission current again at the
  item it was executing, and holds the rover (arming refused) until the operator
  confirms the pose or re-localizes; so does a mission kept without a usable
  checkpoint. Nothing is ever re-based silently.
- every cycle (``after_cycle``): the pose checkpoint at ``state.checkpoint_rate_hz``
  (not while a hold is on: the checkpoint then stays the last known pose; and the cycle
  after a re-localization, not the one it happened in), the origin
  and home when they change, the parameters after an accepted PARAM_SET. At the first
  cycle after a restore it compares the wheels' angles with the checkpoint's and
  reports the checkpoint's age and the motion since (``restart.pose_restored``).
- on request (``request``, from the zenoh ``localize`` query or MAVLink): confirm or
  re-localize.

Every write is atomic and made off the cycle (``gateway.state_writer``); a write that
fails is an event (at the next cycle) and leaves the old file.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable, Sequence

from gateway import events as service_events
from gateway.geo_store import GeoState
from gateway.geodesy import GeoOrigin
from gateway.mavlink.missions import MissionService
from gateway.mission_store import MissionStore, restore_mission
from gateway.param_store import decode_values, encode_values, metadata_xml
from gateway.pilot_vehicle import PilotVehicle
from gateway.pose_checkpoint import PoseCheckpoint, wheel_motion_rad
from gateway.state_dir import (
    GEO_FILE,
    MISSION_FILE,
    PARAM_METADATA_FILE,
    PARAMS_FILE,
    POSE_FILE,
    StateDir,
)
from gateway.state_writer import StateWriter
from pilot.layer import PilotingLayer
from pilot.outputs import Telemetry
from pilot.types import Event, Pose2D

HOW_TO_RESUME = (
    "confirm (MAV_CMD_USER_5 p1=1, or zenoh localize) or re-localize "
    "(MAV_CMD_EXTERNAL_POSITION_ESTIMATE, MAV_CMD_USER_5 p1=2, or zenoh localize)"
)
MOVED_RAD = 0.002
"""A wheel angle may differ by this without counting as motion (two encoder counts)."""


class Keeper:
    """The state files of one service (see the module docstring)."""

    def __init__(
        self,
        state: StateDir,
        *,
        checkpoint_rate_hz: float,
        wheel_radius_m: float,
        wall_clock_s: Callable[[], float] = time.time,
    ) -> None:
        self.state = state
        self.leftovers = state.remove_leftovers()
        """Temporary files of writes interrupted before this start (removed)."""
        self.writer = StateWriter(state)
        self.missions = MissionStore(state, self.writer)
        self._period_s = 1.0 / checkpoint_rate_hz
        self._wheel_radius_m = wheel_radius_m
        self._wall_clock_s = wall_clock_s
        self._next_checkpoint_s = -math.inf
        self._geo: GeoState | None = None
        self._restored: PoseCheckpoint | None = None
        self._restored_at_s = 0.0
        self._relocalizations = 0
        self.checkpoints = 0
        self.write_failures = 0
        self.restored_pose: Pose2D | None = None
        """The pose loaded from the checkpoint at start (None: none was)."""

    # -- start --------------------------------------------------------------------------

    def load_geo(self, configured: GeoOrigin | None) -> tuple[GeoState, list[Event]]:
        """The origin and home to start with: ``geo.json``'s, else the configured origin."""
        data = self.state.read(GEO_FILE)
        if data is not None:
            try:
                self._geo = GeoState.decode(data)
                return self._geo, []
            except ValueError as exc:
                text = f"{self.state.file(GEO_FILE)}: {exc}; the configured origin is used"
                self._geo = GeoState(configured, Pose2D(0.0, 0.0, 0.0))
                return self._geo, [service_events.STATE_WRITE_FAILED.make(0.0, text)]
        self._geo = GeoState(configured, Pose2D(0.0, 0.0, 0.0))
        return self._geo, []

    def restore(
        self, pilot: PilotingLayer, vehicle: PilotVehicle, missions: MissionService
    ) -> list[Event]:
        """Parameters, mission and pose from ``state.dir`` (see the module docstring);
        the events to report at the first cycle."""
        events = self._restore_params(vehicle)
        events += restore_mission(self.missions, vehicle, missions)
        data = self.state.read(POSE_FILE)
        checkpoint = None
        problem = ""
        if data is not None:
            try:
                checkpoint = PoseCheckpoint.decode(data)
            except ValueError as exc:
                problem = f" ({self.state.file(POSE_FILE)}: {exc})"
        if checkpoint is not None:
            pilot.relocalize(checkpoint.pose)
            self._restored = checkpoint
            self.restored_pose = checkpoint.pose
            self._restored_at_s = self._wall_clock_s()
            if checkpoint.mission_seq is not None and missions.items:
                vehicle.set_current_index(checkpoint.mission_seq)
            vehicle.hold_for_operator(
                f"pose restored from a checkpoint after a restart: {HOW_TO_RESUME}"
            )
        elif missions.items:
            reason = f"a mission was kept but the pose is unknown{problem}: {HOW_TO_RESUME}"
            vehicle.hold_for_operator(reason)
            events.append(service_events.POSE_UNKNOWN.make(0.0, reason))
        self._write_metadata(vehicle)
        return events

    def _restore_params(self, vehicle: PilotVehicle) -> list[Event]:
        data = self.state.read(PARAMS_FILE)
        if data is None:
            return []
        try:
            values = decode_values(data)
        except ValueError as exc:
            text = f"{self.state.file(PARAMS_FILE)}: {exc}"
            return [service_events.PARAMS_RESTORE_FAILED.make(0.0, text)]
        events: list[Event] = []
        applied = []
        for name, value in sorted(values.items()):
            outcome = vehicle.set_param(name, value)
            if outcome.accepted:
                applied.append(f"{name}={value:g}")
            else:
                text = f"kept {name}={value:g} not applied: {outcome.reason}"
                events.append(service_events.PARAMS_RESTORE_FAILED.make(0.0, text))
        if applied:
            text = f"parameters kept from before the restart: {', '.join(applied)}"
            events.append(service_events.PARAMS_RESTORED.make(0.0, text, count=len(applied)))
        return events

    def _write_metadata(self, vehicle: PilotVehicle) -> None:
        try:
            self.state.write(PARAM_METADATA_FILE, metadata_xml(vehicle.parameters()))
        except OSError:
            self.write_failures += 1  # documentation only: the service runs without it

    # -- every cycle ----------------------------------------------------------------------

    def after_cycle(
        self,
        now_s: float,
        telemetry: Telemetry,
        vehicle: PilotVehicle,
        wheel_rad: Sequence[float | None],
        *,
        params_changed: bool,
    ) -> list[Event]:
        """Write what is due (see the module docstring); events for failures and for
        the first cycle after a restore."""
        events = self._failures(now_s)
        if self._restored is not None and all(w is not None for w in wheel_rad):
            events.append(self._report_restore(now_s, wheel_rad))
        geo = GeoState(vehicle.origin, vehicle.home)
        if geo != self._geo:
            self._geo = geo
            self._write(GEO_FILE, geo.encode())
        if params_changed:
            data = encode_values(vehicle.parameters(), vehicle.param_values())
            self._write(PARAMS_FILE, data)
        if vehicle.relocalizations != self._relocalizations:
            # Set after this cycle's step: its telemetry has the old pose. The next one.
            self._relocalizations = vehicle.relocalizations
            self._next_checkpoint_s = -math.inf
        elif vehicle.hold is None and now_s >= self._next_checkpoint_s:
            self._next_checkpoint_s = now_s + self._period_s
            checkpoint = PoseCheckpoint(
                pose=telemetry.pose,
                cycle=telemetry.cycle,
                wall_time_s=self._wall_clock_s(),
                wheel_rad=tuple(wheel_rad),
                mission_seq=telemetry.mission_index,
            )
            self._write(POSE_FILE, checkpoint.encode())
            self.checkpoints += 1
        return events

    def close(self) -> None:
        """Write what is pending (the last checkpoint among it)."""
        self.writer.close()

    def _report_restore(self, now_s: float, wheel_rad: Sequence[float | None]) -> Event:
        checkpoint = self._restored
        assert checkpoint is not None
        self._restored = None
        age_s = self._restored_at_s - checkpoint.wall_time_s
        moved = wheel_motion_rad(checkpoint.wheel_rad, wheel_rad)
        pose = checkpoint.pose
        if moved is None:
            motion, moved_m = "the wheels' motion since is unknown", math.nan
        elif moved <= MOVED_RAD:
            motion, moved_m = "the drives report no motion since", 0.0
        else:
            moved_m = moved * self._wheel_radius_m
            motion = f"the drives report motion since: a wheel rolled {moved_m:.3f} m"
        text = (
            f"pose ({pose.x_m:.3f}, {pose.y_m:.3f}) m, {pose.heading_rad:.4f} rad restored "
            f"from a checkpoint {age_s:.1f} s old; {motion}; arming refused until the "
            f"operator confirms or re-localizes"
        )
        return service_events.POSE_RESTORED.make(
            now_s,
            text,
            x_m=pose.x_m,
            y_m=pose.y_m,
            heading_rad=pose.heading_rad,
            age_s=age_s,
            moved_m=moved_m,
        )

    def _write(self, name: str, data: bytes) -> None:
        self.writer.submit(name, data)

    def _failures(self, now_s: float) -> list[Event]:
        """The writes that failed since the last cycle, as events."""
        events = []
        for name, exc in self.writer.failures():
            self.write_failures += 1
            if name == MISSION_FILE:
                self.missions.failures += 1
                text = f"mission not kept for a restart: {exc}"
                events.append(service_events.MISSION_SAVE_FAILED.make(now_s, text))
            else:
                text = f"{self.state.file(name)} not written: {exc}"
                events.append(service_events.STATE_WRITE_FAILED.make(now_s, text))
        return events


def localize_request(vehicle: PilotVehicle, payload: bytes | None) -> dict[str, object]:
    """Apply a zenoh ``localize`` query: ``{"confirm": true}`` or ``{"x_m": .., "y_m":
    .., "heading_rad": ..}`` (world frame); the answer ``{"accepted", "reason"}``."""
    try:
        request = json.loads(payload or b"{}")
        if not isinstance(request, dict):
            raise ValueError("expected a JSON object")
        if request.get("confirm") is True:
            outcome = vehicle.confirm_pose()
        else:
            pose = Pose2D(
                float(request["x_m"]), float(request["y_m"]), float(request["heading_rad"])
            )
            outcome = vehicle.relocalize(pose)
    except (ValueError, KeyError, TypeError) as exc:
        return {
            "accepted": False,
            "reason": f'expected {{"confirm": true}} or x_m, y_m, heading_rad: {exc}',
        }
    return {"accepted": outcome.accepted, "reason": outcome.reason}


__all__ = ["HOW_TO_RESUME", "Keeper", "localize_request"]
