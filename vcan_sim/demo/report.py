"""The demo's report: what a run did, measured on the plant's truth (``docs/demo.md``).

More: ``docs/demo.md`` (vcan_sim.demo.report).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from pilot import events as pilot_events
from pilot.commands import MoveTo
from pilot.elevation.params import ElevationParams
from pilot.types import Event
from vcan_sim.demo.footprints import RoverFootprint, clearances_m, rock_outline
from vcan_sim.demo.mission import PilotFrame, goal_tolerance_m
from vcan_sim.demo.verdict import acceptance_m, failure_cause, max_tilt_deg
from vcan_sim.harness.recording import ContactChange, Recording
from vcan_sim.plant.params import DEFAULT_PARAMS, GeometryParams
from vcan_sim.scenarios.model import Scenario

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]

STILL_SPEED_M_S = 0.01
"""A tenth of the paper's 0.1 m/s."""
STILL_YAW_RATE_RAD_S = 0.02
"""About 1.1 deg/s: turning in place is not standing still."""
STOP_MIN_S = 0.5
SMOOTH_S = 0.2
CONTACT_MERGE_S = 0.5
ESTIMATOR_CHECKPOINTS_M = (10.0, 20.0, 50.0, 100.0)
BACKUP_ACTIVITIES = ("BACKUP", "BACK_DOWN")
OBSTACLE_HEIGHT_M = ElevationParams().elevation_threshold_m


def plural(count: int, noun: str, plural_noun: str | None = None) -> str:
    """``1 backup``, ``2 backups``: a count in words, for the summary and the plot."""
    return f"{count} {noun if count == 1 else (plural_noun or noun + 's')}"


@dataclass(frozen=True)
class Track:
    """Truth and estimate per cycle, aligned by SYNC counter, world frame.

    ``true_xy`` / ``est_xy`` are N × 2 (m), ``true_yaw`` / ``est_heading`` N (rad),
    ``time_s`` the plant's sim time, ``activity`` the pilot's driving item per cycle.
    """

    cycle: npt.NDArray[np.int64]
    time_s: FloatArray
    true_xy: FloatArray
    true_yaw: FloatArray
    est_xy: FloatArray
    est_heading: FloatArray
    odometer_m: FloatArray
    activity: list[str | None]

    @staticmethod
    def of(recording: Recording, frame: PilotFrame) -> Track:
        truth = {row.cycle: row for row in recording.truth}
        pairs = [(truth[p.cycle], p) for p in recording.pilot if p.cycle in truth]
        est = [frame.to_world(p.x_m, p.y_m) for _, p in pairs]
        return Track(
            cycle=np.array([t.cycle for t, _ in pairs], dtype=np.int64),
            time_s=np.array([t.sim_time_s for t, _ in pairs], dtype=np.float64),
            true_xy=np.array([(t.x_m, t.y_m) for t, _ in pairs], dtype=np.float64).reshape(-1, 2),
            true_yaw=np.array([t.yaw_rad for t, _ in pairs], dtype=np.float64),
            est_xy=np.array(est, dtype=np.float64).reshape(-1, 2),
            est_heading=np.array(
                [frame.heading_to_world(p.heading_rad) for _, p in pairs],
                dtype=np.float64,
            ),
            odometer_m=np.array([p.odometer_m for _, p in pairs], dtype=np.float64),
            activity=[p.activity for _, p in pairs],
        )

    def __len__(self) -> int:
        return len(self.cycle)

    def index_at(self, time_s: float) -> int:
        """The last cycle at or before ``time_s`` (0 if none)."""
        return max(0, int(np.searchsorted(self.time_s, time_s + 1e-9, side="right")) - 1)

    def path_length_m(self, start: int = 0, stop: int | None = None) -> FloatArray:
        """Cumulative true path length from ``start`` (m), one value per cycle."""
        xy = self.true_xy[start:stop]
        steps = np.hypot(*np.diff(xy, axis=0).T) if len(xy) > 1 else np.zeros(0)
        return np.concatenate([[0.0], np.cumsum(steps)])


@dataclass(frozen=True, slots=True, kw_only=True)
class RunFacts:
    """What the run loop knows besides the recording."""

    scenario: Scenario
    speed_m_s: float
    rate_hz: float
    latency_s: float
    estimate_arrived: bool
    """The pilot said it reached the last item (its estimate within the tolerance)."""
    end_reason: str
    armed_at_s: float
    end_at_s: float
    wall_s: float
    cpu_s: float
    setup_wall_s: float
    geometry: GeometryParams = DEFAULT_PARAMS.geometry
    """The simulated rover's (its pivot line and footprint)."""
    command_line: Sequence[str] = ()
    link: dict[str, Any] = field(default_factory=dict)


def build_report(recording: Recording, facts: RunFacts, frame: PilotFrame) -> dict[str, Any]:
    """The ``report.json`` object (see the module docstring for the definitions)."""
    scenario = facts.scenario
    track = Track.of(recording, frame)
    first = track.index_at(facts.armed_at_s)
    last = track.index_at(facts.end_at_s)
    run = slice(first, last + 1)
    path = track.path_length_m(first, last + 1)
    distance_m = float(path[-1]) if len(path) else 0.0
    events = recording.events
    manoeuvres = _manoeuvres(events, track)
    collisions, pebbles = _collisions(recording.contacts, scenario)
    clearance, clearance_rock = _min_clearance(track, run, scenario, facts.geometry)
    error = _estimator_error(track, last) if len(track) else None
    stops = _stops(track, run)
    backup_stops = _stops(track, run, backing_only=True)
    sim_s = facts.end_at_s
    goal_error = _goal_error(track, last, scenario, facts.geometry)
    acceptance = acceptance_m(goal_tolerance_m(scenario.mission), distance_m)
    goal_reached = goal_error is not None and acceptance is not None and goal_error <= acceptance
    in_run = [t for t in recording.truth if facts.armed_at_s <= t.sim_time_s <= facts.end_at_s]
    report: dict[str, Any] = {
        "scenario": scenario.name,
        "seed": scenario.seed,
        "speed_m_s": facts.speed_m_s,
        "goal_reached": goal_reached,
        "estimate_arrived": facts.estimate_arrived,
        "clean": goal_reached and facts.estimate_arrived and not collisions,
        "failure_cause": None,
        "end_reason": facts.end_reason,
        "goal_error_m": goal_error,
        "goal_acceptance_m": acceptance,
        "collisions": len(collisions),
        "body_collisions": sum(e["parts"] == "body" for e in [*collisions, *pebbles]),
        "pebble_contacts": len(pebbles),
        "min_clearance_m": clearance,
        "min_clearance_rock": clearance_rock,
        "distance_m": distance_m,
        "sim_s": sim_s,
        "wall_s": facts.wall_s,
        "rtf": sim_s / facts.wall_s if facts.wall_s > 0 else None,
        "cpu_s": facts.cpu_s,
        "setup_wall_s": facts.setup_wall_s,
        "stops": len(stops),
        "stop_list": stops,
        "backup_stops": len(backup_stops),
        "backup_stop_list": backup_stops,
        "max_tilt_deg": max_tilt_deg([t.roll_rad for t in in_run], [t.pitch_rad for t in in_run]),
        "avoidance_manoeuvres": len(manoeuvres),
        "backups": sum(1 for m in manoeuvres if m["action"] == "backup"),
        "manoeuvres": manoeuvres,
        "estimator_error_m": error,
        "estimator_error_pct": (
            100.0 * error / distance_m if error is not None and distance_m > 0 else None
        ),
        "estimator_checkpoints": _checkpoints(track, first, path),
        "odometer_m": float(track.odometer_m[last]) if len(track) else 0.0,
        "final_true_pose": _pose(track.true_xy, track.true_yaw, last),
        "final_estimated_pose": _pose(track.est_xy, track.est_heading, last),
        "contact_threshold_m": OBSTACLE_HEIGHT_M,
        "collision_list": collisions,
        "pebble_contact_list": pebbles,
        "rate_hz": facts.rate_hz,
        "stereo_period_s": scenario.stereo.period_s if scenario.stereo.enabled else None,
        "latency_s": facts.latency_s,
        "stereo_frames": recording.stereo_frames,
        "mission": [type(c).__name__ for c in scenario.mission],
        "link": facts.link,
        "command": list(facts.command_line),
        "events": [_event_json(e) for e in events],
    }
    report["failure_cause"] = failure_cause(report, straight_m=_straight_m(scenario))
    return report


# --- the parts ----------------------------------------------------------------------------


def _pose(xy: FloatArray, yaw: FloatArray, i: int) -> dict[str, float] | None:
    if not len(xy):
        return None
    return {
        "x_m": float(xy[i, 0]),
        "y_m": float(xy[i, 1]),
        "heading_deg": math.degrees(yaw[i]),
    }


def _event_json(event: Event) -> dict[str, Any]:
    return {
        "time_s": event.time_s,
        "kind": event.kind,
        "severity": event.severity.name,
        "message": event.message,
        "data": dict(event.data),
    }


def _manoeuvres(events: Sequence[Event], track: Track) -> list[dict[str, Any]]:
    """One entry per avoidance decision, with the true pose where it was taken."""
    out: list[dict[str, Any]] = []
    for event in events:
        if event.spec is not pilot_events.AVOIDANCE_PLANNED:
            continue
        entry: dict[str, Any] = {
            "time_s": event.time_s,
            "rule": event.data.get("rule"),
            "action": event.data.get("action"),
            "cell": event.data.get("cell") or None,
        }
        if len(track):
            i = track.index_at(event.time_s)
            entry["x_m"] = float(track.true_xy[i, 0])
            entry["y_m"] = float(track.true_xy[i, 1])
        out.append(entry)
    return out


def _collisions(
    changes: Sequence[ContactChange], scenario: Scenario
) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """Contact episodes per rock (see the module docstring): (obstacles, pebbles)."""
    episodes: dict[int, list[list[float]]] = {}
    """Per rock: [start_s, end_s, body touched (0/1)] per episode."""
    touching: tuple[int, ...] = ()
    for change in changes:
        for rock in set(change.rocks) - set(touching):
            spans = episodes.setdefault(rock, [])
            if spans and change.sim_time_s - spans[-1][1] <= CONTACT_MERGE_S:
                spans[-1][1] = math.inf  # the same episode, resumed
            else:
                spans.append([change.sim_time_s, math.inf, 0.0])
        for rock in set(touching) - set(change.rocks):
            episodes[rock][-1][1] = change.sim_time_s
        for rock in change.body_rocks:
            episodes[rock][-1][2] = 1.0
        touching = change.rocks
    obstacles: list[dict[str, Any]] = []
    pebbles: list[dict[str, Any]] = []
    for index, spans in sorted(episodes.items()):
        stone = scenario.rocks[index]
        for start_s, end_s, body in spans:
            entry = {
                "rock": stone.name,
                "height_m": stone.size_m[2],
                "start_s": start_s,
                "end_s": None if math.isinf(end_s) else end_s,
                "parts": "body" if body else "wheels",
            }
            (obstacles if stone.size_m[2] > OBSTACLE_HEIGHT_M else pebbles).append(entry)
    obstacles.sort(key=lambda e: e["start_s"])
    pebbles.sort(key=lambda e: e["start_s"])
    return obstacles, pebbles


def _min_clearance(
    track: Track, run: slice, scenario: Scenario, geometry: GeometryParams
) -> tuple[float | None, str | None]:
    rocks = [r for r in scenario.rocks if r.size_m[2] > OBSTACLE_HEIGHT_M]
    if not rocks or not len(track):
        return None, None
    poses = np.column_stack([track.true_xy[run], track.true_yaw[run]])
    distances = clearances_m(poses, [rock_outline(r) for r in rocks], RoverFootprint.of(geometry))
    per_rock = distances.min(axis=0)
    best = int(np.argmin(per_rock))
    return float(max(per_rock[best], 0.0)), rocks[best].name


def _estimator_error(track: Track, i: int) -> float:
    return float(np.hypot(*(track.est_xy[i] - track.true_xy[i])))


def _checkpoints(track: Track, first: int, path: FloatArray) -> list[dict[str, float]]:
    out = []
    for mark_m in ESTIMATOR_CHECKPOINTS_M:
        reached = np.flatnonzero(path >= mark_m)
        if not reached.size:
            break
        i = first + int(reached[0])
        error = _estimator_error(track, i)
        out.append(
            {
                "distance_m": float(path[reached[0]]),
                "sim_s": float(track.time_s[i]),
                "error_m": error,
                "error_pct": 100.0 * error / float(path[reached[0]]),
            }
        )
    return out


def _straight_m(scenario: Scenario) -> float | None:
    """The straight distance from the start to the last goal (None without one)."""
    last = scenario.mission[-1] if scenario.mission else None
    if not isinstance(last, MoveTo):
        return None
    return math.hypot(last.x_m - scenario.start.x_m, last.y_m - scenario.start.y_m)


def _goal_error(track: Track, i: int, scenario: Scenario, geometry: GeometryParams) -> float | None:
    last = scenario.mission[-1] if scenario.mission else None
    if not isinstance(last, MoveTo) or not len(track):
        return None
    yaw = track.true_yaw[i]
    ref_x = track.true_xy[i, 0] + geometry.bogie_pivot_x_m * math.cos(yaw)
    ref_y = track.true_xy[i, 1] + geometry.bogie_pivot_x_m * math.sin(yaw)
    return math.hypot(ref_x - last.x_m, ref_y - last.y_m)


def smoothed_rates(track: Track) -> tuple[FloatArray, FloatArray]:
    """True planar speed (m/s) and |yaw rate| (rad/s) per cycle, central differences over
    ``SMOOTH_S``."""
    n = len(track)
    if n < 2:
        return np.zeros(n), np.zeros(n)
    dt_s = float(np.median(np.diff(track.time_s)))
    half = max(1, round(SMOOTH_S / dt_s / 2))
    idx = np.arange(n)
    lo, hi = np.clip(idx - half, 0, n - 1), np.clip(idx + half, 0, n - 1)
    span_s = np.maximum(track.time_s[hi] - track.time_s[lo], 1e-9)
    speed = np.hypot(*(track.true_xy[hi] - track.true_xy[lo]).T) / span_s
    yaw = np.unwrap(track.true_yaw)
    yaw_rate = np.abs(yaw[hi] - yaw[lo]) / span_s
    return speed, yaw_rate


def _stops(track: Track, run: slice, *, backing_only: bool = False) -> list[dict[str, float]]:
    """Intervals the rover stood still outside a backup (see the module docstring), or
    with ``backing_only`` inside one."""
    if not len(track):
        return []
    speed, yaw_rate = smoothed_rates(track)
    indices = np.arange(len(track))[run]
    if not indices.size:
        return []
    moving = indices[
        (speed[indices] > 2 * STILL_SPEED_M_S) | (yaw_rate[indices] > 2 * STILL_YAW_RATE_RAD_S)
    ]
    if not moving.size:
        if backing_only:
            return []
        span_s = float(track.time_s[indices[-1]] - track.time_s[indices[0]])
        return (
            [{"start_s": float(track.time_s[indices[0]]), "duration_s": span_s}]
            if span_s >= STOP_MIN_S
            else []
        )
    window = indices[indices >= moving[0]]
    still = (speed[window] < STILL_SPEED_M_S) & (yaw_rate[window] < STILL_YAW_RATE_RAD_S)
    backing = np.array(
        [(track.activity[i] or "").startswith(BACKUP_ACTIVITIES) for i in window],
        dtype=bool,
    )
    standing = still & (backing if backing_only else ~backing)
    stops: list[dict[str, float]] = []
    start: int | None = None
    for k, flag in enumerate([*standing.tolist(), False]):
        if flag and start is None:
            start = k
        elif not flag and start is not None:
            t0, t1 = (
                float(track.time_s[window[start]]),
                float(track.time_s[window[k - 1]]),
            )
            if t1 - t0 >= STOP_MIN_S:
                stops.append({"start_s": t0, "duration_s": t1 - t0})
            start = None
    return stops


__all__ = ["RunFacts", "Track", "build_report", "smoothed_rates"]
