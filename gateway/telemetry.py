"""The JSON telemetry messages of DESIGN §5, built from one cycle's pilot output.

Each builder returns exactly the object its schema in ``gateway/schemas/`` describes (the
tests validate real publications against them). Values are SI, frames as in
``pilot.geometry``; only finite numbers are emitted (JSON has no NaN).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from drivers.bus_stats import StatsSnapshot
from drivers.cycle import NodeCycleCounters
from pilot.elevation import CELL_LABELS, ElevationMap, ElevationParams
from pilot.geometry import STEER_NAMES, WHEEL_NAMES
from pilot.outputs import Telemetry
from pilot.types import Event, ImuSample, NodeHealth, Samples, Setpoints, Severity

JsonObject = dict[str, Any]


@dataclass(frozen=True, slots=True)
class ServiceHealth:
    """The service's side of ``telemetry/state`` at one cycle (built by the runtime)."""

    cycle_overruns: int
    bus: StatsSnapshot
    nodes: Mapping[str, NodeHealth]
    """Each node's health in this cycle's samples."""
    answers: Mapping[str, NodeCycleCounters]
    """Each node's answer counters since start."""


def _finite(value: float | None) -> float | None:
    return value if value is not None and math.isfinite(value) else None


def _number(value: float) -> float:
    return value if math.isfinite(value) else 0.0


def event_message(event: Event) -> JsonObject:
    """One ``events`` message."""
    return {
        "stamp_s": _number(event.time_s),
        "kind": event.kind,
        "severity": int(event.severity),
        "severity_name": Severity(event.severity).name,
        "message": event.message,
        "data": {
            k: (v if not isinstance(v, float) or math.isfinite(v) else None)
            for k, v in event.data.items()
        },
    }


class TelemetryBuilder:
    """Builds the ``telemetry/*`` messages of one service (stateless); ``elevation_params``
    are the mapper's, which place the fine grid in the body frame."""

    def __init__(self, elevation_params: ElevationParams | None = None) -> None:
        self._grid = elevation_params or ElevationParams()

    @staticmethod
    def _head(tel: Telemetry) -> JsonObject:
        return {"stamp_s": _number(tel.stamp_s), "cycle": tel.cycle}

    def pose(self, tel: Telemetry) -> JsonObject:
        est = tel.estimate
        return {
            **self._head(tel),
            "x_m": _number(tel.pose.x_m),
            "y_m": _number(tel.pose.y_m),
            "heading_rad": _number(tel.pose.heading_rad),
            "roll_rad": _number(est.roll_rad) if est is not None else 0.0,
            "pitch_rad": _number(est.pitch_rad) if est is not None else 0.0,
            "speed_m_s": _number(est.speed_m_s) if est is not None else 0.0,
            "distance_m": _number(tel.odometer_m),
            "gyro_bias_rad_s": _number(est.gyro_bias_rad_s) if est is not None else 0.0,
            "excluded_wheels": list(est.excluded_wheels) if est is not None else [],
        }

    def wheels(self, tel: Telemetry, samples: Samples, setpoints: Setpoints) -> JsonObject:
        return {
            **self._head(tel),
            "wheels": [
                {
                    "name": name,
                    "velocity_rad_s": _number(w.velocity_rad_s),
                    "velocity_cmd_rad_s": _number(cmd),
                    "position_rad": _number(w.position_rad),
                    "current_a": _finite(w.current_a),
                    "temperature_c": _finite(w.temperature_c),
                    "valid": w.valid,
                }
                for name, w, cmd in zip(
                    WHEEL_NAMES, samples.wheels, setpoints.wheel_velocity_rad_s, strict=True
                )
            ],
            "steering": [
                {
                    "name": name,
                    "angle_rad": _number(s.angle_rad),
                    "angle_cmd_rad": _number(cmd),
                    "valid": s.valid,
                }
                for name, s, cmd in zip(
                    STEER_NAMES, samples.steers, setpoints.steer_angle_rad, strict=True
                )
            ],
            "drive_enabled": setpoints.drive_enabled,
        }

    def imu(self, tel: Telemetry, imu: ImuSample) -> JsonObject:
        return {
            **self._head(tel),
            "rate_x_rad_s": _number(imu.rate_x_rad_s),
            "rate_y_rad_s": _number(imu.rate_y_rad_s),
            "rate_z_rad_s": _number(imu.rate_z_rad_s),
            "roll_rad": _number(imu.roll_rad),
            "pitch_rad": _number(imu.pitch_rad),
            "valid": imu.valid,
        }

    def state(self, tel: Telemetry, health: ServiceHealth) -> JsonObject:
        stats = health.bus
        return {
            **self._head(tel),
            "armed": tel.armed,
            "mode": tel.mode.value,
            "fsm_state": tel.fsm_state.value,
            "command": tel.command,
            "mission_index": tel.mission_index,
            "mission_count": tel.mission_count,
            "distance_to_goal_m": _finite(tel.distance_to_goal_m),
            "queues": {
                name: {"length": q.length, "capacity": q.capacity, "overflows": q.overflows}
                for name, q in tel.queues.items()
            },
            "cycle_overruns": health.cycle_overruns,
            "nodes": {node: NodeHealth(h).value for node, h in health.nodes.items()},
            "answers": {
                node: {"missing": c.missing_answers, "late": c.late_answers}
                for node, c in health.answers.items()
            },
            "bus": {
                "rx_frames": stats.rx_frames,
                "tx_frames": stats.tx_frames,
                "rejected": stats.rejected,
                "rejected_by_reason": dict(sorted(stats.rejected_by_reason.items())),
                "load_pct": _number(stats.load * 100.0),
            },
        }

    def elevation(self, elevation: ElevationMap, tel: Telemetry) -> JsonObject:
        counts = {
            label: int(elevation.counts[row, col])
            for row, labels in enumerate(CELL_LABELS)
            for col, label in enumerate(labels)
        }
        return {
            **self._head(tel),
            "frame_cycle": elevation.cycle,
            "occupancy": elevation.cells,
            "counts": counts,
            "nearest_obstacle_m": _finite(elevation.nearest_obstacle_m),
            "valid_fraction": _number(float(elevation.coverage.mean())),
            "grid": self._fine_grid(elevation),
        }

    def _fine_grid(self, elevation: ElevationMap) -> JsonObject:
        p = self._grid
        rows, columns = elevation.height_m.shape
        heights = np.round(elevation.height_m.astype(np.float64), 3).ravel().tolist()
        return {
            "near_x_m": p.grid_near_x_m,
            "width_m": p.grid_width_m,
            "rows": rows,
            "columns": columns,
            "cell_x_m": p.grid_length_m / rows,
            "cell_y_m": p.grid_width_m / columns,
            "height_m": [h if math.isfinite(h) else None for h in heights],
        }
