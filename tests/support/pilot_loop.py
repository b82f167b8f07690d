"""The pilot in a closed kinematic loop, for the piloting tests.

``KinematicRover`` turns the pilot's ``Setpoints`` into the rigid-body motion of Rocky 7
(the body twist that best fits the six commanded wheel speeds given the steering angles,
by least squares) and reports what the sensors would see. ``RockSensor`` builds the real
``ElevationMap`` type from known rocks as a perfect stereo system would, delivered a few
cycles after the frame was "taken". Everything in the pilot is real.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from pilot.commands import (
    Follow,
    MoveTo,
)
from pilot.elevation import ElevationMap, ElevationMapper, ElevationParams
from pilot.elevation.ground import SUPPORT_PLANE
from pilot.estimation import PositionEstimator
from pilot.geometry import ROCKY7, RoverGeometry
from pilot.layer import PilotingLayer
from pilot.motion import WheelCoordinator
from pilot.outputs import CycleOutput, Mode
from pilot.params import PilotParams
from pilot.stereo_frame import StereoFrame
from pilot.types import (
    Event,
    ImuSample,
    NodeHealth,
    Pose2D,
    Samples,
    Setpoints,
    SteerSample,
    WheelSample,
)

DT_S = 0.02
GRID = ElevationParams()
HALF_LENGTH_M = 0.30
HALF_WIDTH_M = 0.20


@dataclass(frozen=True)
class Rock:
    x_m: float
    y_m: float
    radius_m: float


class KinematicRover:
    """Rocky 7 as a rigid body on flat ground, moved by the commanded wheel speeds."""

    def __init__(self, geometry: RoverGeometry = ROCKY7) -> None:
        self.g = geometry
        self.ref_x_m = geometry.pivot_x_m  # body origin starts at (0, 0), heading 0
        self.ref_y_m = 0.0
        self.heading_rad = 0.0
        self.wheel_rad = [0.0] * 6
        self.wheel_rate = [0.0] * 6
        self.steer_rad = (0.0, 0.0)
        self.yaw_rate = 0.0
        self.jammed_steer: int | None = None
        self.spoofed_rad_s: float | None = None
        """Every wheel driven at this rate while the drives are on (a spoofed command)."""

    @property
    def pose(self) -> Pose2D:
        ahead = -self.g.pivot_x_m
        h = self.heading_rad
        return Pose2D(self.ref_x_m + ahead * math.cos(h), self.ref_y_m + ahead * math.sin(h), h)

    def _rolling_matrix(self) -> npt.NDArray[np.float64]:
        """Wheel angular rate per unit (reference speed, yaw rate)."""
        rows = []
        for i in range(6):
            x, y = self.g.wheel_position_m(i)
            delta = self.steer_rad[0] if i == 0 else self.steer_rad[1] if i == 3 else 0.0
            c, s = math.cos(delta), math.sin(delta)
            rows.append([c, -y * c + (x - self.g.pivot_x_m) * s])
        return np.array(rows, dtype=np.float64) / self.g.wheel_radius_m

    def apply(self, setpoints: Setpoints, dt_s: float) -> None:
        wanted_steer = list(setpoints.steer_angle_rad)
        if self.jammed_steer is not None:  # a jammed drive stays where it was
            wanted_steer[self.jammed_steer] = self.steer_rad[self.jammed_steer]
        self.steer_rad = (wanted_steer[0], wanted_steer[1])
        a = self._rolling_matrix()
        if setpoints.drive_enabled:
            wanted = np.array(setpoints.wheel_velocity_rad_s)
            if self.spoofed_rad_s is not None:
                wanted = np.full(6, self.spoofed_rad_s)
            speed, yaw_rate = np.linalg.lstsq(a, wanted, rcond=None)[0]
        else:
            speed, yaw_rate = 0.0, 0.0
        rates = a @ np.array([speed, yaw_rate])
        self.wheel_rate = [float(r) for r in rates]
        self.wheel_rad = [
            p + r * dt_s for p, r in zip(self.wheel_rad, self.wheel_rate, strict=True)
        ]
        h0 = self.heading_rad
        dh = float(yaw_rate) * dt_s
        ds = float(speed) * dt_s
        mid = h0 + 0.5 * dh
        chord = ds if abs(dh) < 1e-9 else 2.0 * ds / dh * math.sin(0.5 * dh)
        self.ref_x_m += chord * math.cos(mid)
        self.ref_y_m += chord * math.sin(mid)
        self.heading_rad = math.atan2(math.sin(h0 + dh), math.cos(h0 + dh))
        self.yaw_rate = float(yaw_rate)

    def samples(
        self,
        cycle: int,
        *,
        pitch_rad: float = 0.0,
        temperature_c: float | None = None,
        health: dict[str, NodeHealth] | None = None,
        invalid_wheels: tuple[int, ...] = (),
    ) -> Samples:
        wheels = tuple(
            WheelSample(
                self.wheel_rad[i],
                self.wheel_rate[i],
                valid=i not in invalid_wheels,
                temperature_c=temperature_c,
            )
            for i in range(6)
        )
        steers = (SteerSample(self.steer_rad[0]), SteerSample(self.steer_rad[1]))
        imu = ImuSample(0.0, 0.0, self.yaw_rate, 0.0, pitch_rad)
        return Samples(cycle, wheels, steers, imu, node_health=dict(health or {}))

    def clearance_m(self, rock: Rock) -> float:
        """Distance from the rock's edge to the rover's 60 × 40 cm footprint (< 0: hit)."""
        p = self.pose
        c, s = math.cos(p.heading_rad), math.sin(p.heading_rad)
        dx, dy = rock.x_m - p.x_m, rock.y_m - p.y_m
        bx, by = c * dx + s * dy, -s * dx + c * dy
        ox = max(abs(bx) - HALF_LENGTH_M, 0.0)
        oy = max(abs(by) - HALF_WIDTH_M, 0.0)
        return math.hypot(ox, oy) - rock.radius_m


class RockSensor:
    """What a perfect stereo elevation map shows of known rocks: points on each rock's
    disc, every 2 cm, binned into the 3×3 grid (a cell with any point is occupied) and
    into the fine grid (a fine cell with any point is high, 0.2 m)."""

    def __init__(self, rocks: list[Rock]) -> None:
        self.rocks = rocks

    def map(self, pose: Pose2D, cycle: int, stamp_s: float) -> ElevationMap:
        occupied = np.zeros((3, 3), dtype=np.bool_)
        cell_nearest = np.full((3, 3), np.inf)
        fine_rows, fine_cols = GRID.fine_shape
        fine_x, fine_y = GRID.fine_cell_m
        high = np.zeros((fine_rows, fine_cols), dtype=np.bool_)
        nearest: float | None = None
        c, s = math.cos(pose.heading_rad), math.sin(pose.heading_rad)
        cell_x = GRID.grid_length_m / 3
        cell_y = GRID.grid_width_m / 3
        for rock in self.rocks:
            u = np.arange(-rock.radius_m, rock.radius_m + 1e-9, 0.02)
            gx, gy = np.meshgrid(u, u)
            inside = gx**2 + gy**2 <= rock.radius_m**2
            wx, wy = rock.x_m + gx[inside], rock.y_m + gy[inside]
            dx, dy = wx - pose.x_m, wy - pose.y_m
            bx, by = c * dx + s * dy, -s * dx + c * dy
            fx = bx - GRID.grid_near_x_m
            left = GRID.grid_width_m / 2 - by
            keep = (fx >= 0) & (fx < GRID.grid_length_m) & (left >= 0) & (left < GRID.grid_width_m)
            if not keep.any():
                continue
            rows = (fx[keep] // cell_x).astype(int)
            cols = (left[keep] // cell_y).astype(int)
            occupied[rows, cols] = True
            np.minimum.at(cell_nearest, (rows, cols), fx[keep])
            high[(fx[keep] // fine_x).astype(int), (left[keep] // fine_y).astype(int)] = True
            closest = float(fx[keep].min())
            nearest = closest if nearest is None else min(nearest, closest)
        counts = occupied.astype(np.int64) * 10
        return ElevationMap(
            cycle=cycle,
            stamp_s=stamp_s,
            height_m=np.where(high, 0.2, 0.0).astype(np.float32),
            high_fine_cells=high,
            counts=counts,
            coverage=np.ones((3, 3)),
            occupied=occupied,
            nearest_obstacle_m=nearest,
            ground=SUPPORT_PLANE,
            valid_disparity_fraction=1.0,
            cell_nearest_m=cell_nearest,
        )


@dataclass
class Loop:
    """The pilot and the kinematic rover, stepping together at 50 Hz."""

    pilot: PilotingLayer
    rover: KinematicRover = field(default_factory=KinematicRover)
    rocks: list[Rock] = field(default_factory=list)
    frame_every: int = 10
    latency: int = 2
    cycle: int = 0
    outputs: list[CycleOutput] = field(default_factory=list)
    pitch: Callable[[float], float] = lambda _t: 0.0
    temperature: Callable[[float], float | None] = lambda _t: None
    health: Callable[[float], dict[str, NodeHealth]] = lambda _t: {}
    invalid_wheels: Callable[[float], tuple[int, ...]] = lambda _t: ()
    min_clearance_m: float = math.inf
    _frames: list[tuple[int, ElevationMap]] = field(default_factory=list)

    @property
    def now_s(self) -> float:
        return self.cycle * DT_S

    def step(self, *, stereo: StereoFrame | None = None) -> CycleOutput:
        t = self.now_s
        samples = self.rover.samples(
            self.cycle,
            pitch_rad=self.pitch(t),
            temperature_c=self.temperature(t),
            health=self.health(t),
            invalid_wheels=self.invalid_wheels(t),
        )
        if self.rocks and self.cycle % self.frame_every == 0:
            sensor = RockSensor(self.rocks)
            self._frames.append(
                (self.cycle + self.latency, sensor.map(self.rover.pose, self.cycle, t))
            )
        elevation = None
        if self._frames and self._frames[0][0] <= self.cycle:
            elevation = self._frames.pop(0)[1]
        if stereo is not None:
            out = self.pilot.step(t, DT_S, samples, stereo=stereo)
        else:
            out = self.pilot.step(t, DT_S, samples, elevation=elevation)
        self.rover.apply(out.setpoints, DT_S)
        for rock in self.rocks:
            self.min_clearance_m = min(self.min_clearance_m, self.rover.clearance_m(rock))
        self.outputs.append(out)
        self.cycle += 1
        return out

    def run_until(self, done: Callable[[CycleOutput], bool], *, max_s: float) -> CycleOutput:
        end = self.cycle + int(max_s / DT_S)
        while self.cycle < end:
            out = self.step()
            if done(out):
                return out
        raise AssertionError(f"condition not met within {max_s} s (state {self.pilot.state})")

    def run_for(self, seconds: float) -> None:
        for _ in range(int(seconds / DT_S)):
            self.step()

    def events(self, kind: str) -> list[Event]:
        return [e for out in self.outputs for e in out.events if e.kind == kind]


def make_pilot(mapper: ElevationMapper | None = None, **params: object) -> PilotingLayer:
    return PilotingLayer(
        estimator=PositionEstimator(ROCKY7),
        coordinator=WheelCoordinator(ROCKY7),
        mapper=mapper,
        params=PilotParams(**params),  # type: ignore[arg-type]  # keyword overrides per test
    )


def started(
    mission: list[MoveTo | Follow], mapper: ElevationMapper | None = None, **params: object
) -> Loop:
    pilot = make_pilot(mapper, **params)
    assert pilot.load_mission(mission).accepted
    assert pilot.set_mode(Mode.AUTO).accepted
    assert pilot.arm().accepted
    return Loop(pilot)


def reference_xy(pose: Pose2D) -> tuple[float, float]:
    c, s = math.cos(pose.heading_rad), math.sin(pose.heading_rad)
    return pose.x_m + ROCKY7.pivot_x_m * c, pose.y_m + ROCKY7.pivot_x_m * s


def mission_complete(out: CycleOutput) -> bool:
    return any(e.kind == "mission.complete" for e in out.events)
