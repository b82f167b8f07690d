"""``NominalFeedback``: the estimator and the elevation map, through the nominal FIFO.

Each cycle the position estimator runs on the samples, and a stereo frame (or a map
computed off the cycle) becomes an elevation map; both go into the nominal-feedback
FIFO in order of occurrence (paper §2). Draining it updates the pilot's world model
(``Situation``: pose, distance, tilt), moves the driven track along, and hands the new
maps to obstacle detection in order. The poses of the last ``POSE_HISTORY_CYCLES``
cycles are kept, so that a map is registered where its pair was taken (``pose_at``), not
where it arrives.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass

from pilot import events
from pilot.avoidance import ObstacleAvoidance
from pilot.elevation import ElevationMap, ElevationMapper
from pilot.estimation import EstimatorOutput, PositionEstimator
from pilot.queues import BoundedFifo
from pilot.situation import Situation
from pilot.stereo_frame import StereoFrame
from pilot.types import Pose2D, Samples


@dataclass(frozen=True, slots=True)
class MapUpdate:
    """A nominal-feedback item: an elevation map (tagged with its frame's cycle)."""

    map: ElevationMap


@dataclass(frozen=True, slots=True)
class PoseUpdate:
    """A nominal-feedback item: the estimator's output for a cycle."""

    cycle: int
    estimate: EstimatorOutput


NominalItem = MapUpdate | PoseUpdate

POSE_HISTORY_CYCLES = 2048
"""Poses kept for registering late maps: 41 s at 50 Hz, past the paper's 8 s latency."""


class NominalFeedback:
    """The estimator, the elevation mapper and the nominal-feedback FIFO between them and
    the rest of the cycle."""

    EMITS = (events.FRAME_SKIPPED, *PositionEstimator.EMITS)

    def __init__(
        self,
        situation: Situation,
        avoidance: ObstacleAvoidance,
        *,
        estimator: PositionEstimator,
        mapper: ElevationMapper | None,
        capacity: int,
    ) -> None:
        self._situation = situation
        self._avoidance = avoidance
        self._estimator = estimator
        self.mapper = mapper
        self.queue: BoundedFifo[NominalItem] = BoundedFifo("nominal", capacity=capacity)
        self.estimate: EstimatorOutput | None = None
        """The estimator's output of the last cycle (None before the first)."""
        self._history: deque[tuple[int, Pose2D, float]] = deque(maxlen=POSE_HISTORY_CYCLES)

    def sense(
        self,
        samples: Samples,
        *,
        dt_s: float,
        steer_angles_rad: Sequence[float],
        stereo: StereoFrame | None,
        elevation: ElevationMap | None,
    ) -> None:
        """The estimate of this cycle and, from ``stereo`` or ``elevation``, a new map;
        ``steer_angles_rad`` the steering angles to estimate with (LF, RF)."""
        now_s = self._situation.now_s
        estimate = self._estimator.update(
            now_s=now_s, dt_s=dt_s, samples=samples, steer_angles_rad=steer_angles_rad
        )
        self.estimate = estimate
        self.queue.add(PoseUpdate(samples.cycle, estimate))
        if stereo is not None:
            if self.mapper is None:
                raise ValueError("a stereo frame was given but the pilot has no mapper")
            try:
                elevation = self.mapper.process(stereo)
            except ValueError as exc:
                self._situation.emit(
                    events.FRAME_SKIPPED.make(
                        now_s, f"stereo frame {stereo.cycle} skipped: {exc}", frame=stereo.cycle
                    )
                )
        if elevation is not None:
            self.queue.add(MapUpdate(elevation))

    def relocalize(self, pose: Pose2D) -> None:
        """The estimate starts again from ``pose`` (body origin, world frame)."""
        self._estimator.reset(pose)
        self._situation.pose = pose
        self._situation.odometer_m = 0.0

    def consume(self) -> list[ElevationMap]:
        """Drain the FIFO in order: poses update the world model, maps are returned in
        order for obstacle detection."""
        situation = self._situation
        maps: list[ElevationMap] = []
        for item in self.queue.drain():
            if isinstance(item, PoseUpdate):
                est = item.estimate
                situation.pose, situation.odometer_m = est.pose, est.distance_m
                self._history.append((item.cycle, est.pose, est.distance_m))
                self._avoidance.follow(
                    situation.tuning.reference_xy(est.pose), est.pose.heading_rad, est.speed_m_s
                )
                situation.roll_rad, situation.pitch_rad = est.roll_rad, est.pitch_rad
            else:
                maps.append(item.map)
        return maps

    def pose_at(self, cycle: int) -> tuple[Pose2D, float] | None:
        """The estimated pose and odometer at SYNC ``cycle`` (None: not kept)."""
        history = self._history
        if not history:
            return None
        back = history[-1][0] - cycle
        if 0 <= back < len(history) and history[-1 - back][0] == cycle:
            _, pose, odometer_m = history[-1 - back]
            return pose, odometer_m
        for kept, pose, odometer_m in reversed(history):  # cycles were skipped
            if kept == cycle:
                return pose, odometer_m
            if kept < cycle:
                return None
        return None
