"""The scenario model: the world, the start, the mission and the faults of one run.

Angles are radians here (the files give degrees). World frame as in ``pilot.geometry``: x
along the start heading unless the scenario says otherwise, y left, z up. Mission entries
are ``pilot.commands`` planner command specs (the pilot's own types), so named directions
follow its convention: north is world +x, east is world −y.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from gateway.toml_schema import SchemaError
from pilot.commands import PlannerCommand


class ScenarioError(SchemaError):
    """A scenario that cannot be used; ``problems`` holds one line per problem, each
    naming the file and the key."""


# --------------------------------------------------------------------------- the world


@dataclass(frozen=True, slots=True)
class StartPose:
    """Where the rover is put down: world position (m) and heading (rad, CCW from x)."""

    x_m: float
    y_m: float
    heading_rad: float


@dataclass(frozen=True, slots=True)
class Roughness:
    """Procedural roughness: smooth noise of ``octaves`` octaves, seeded by the scenario.

    The first octave has wavelength ``wavelength_m`` and peak amplitude ``amplitude_m``;
    each further octave halves both.
    """

    amplitude_m: float
    wavelength_m: float
    octaves: int


@dataclass(frozen=True, slots=True)
class Slope:
    """A planar ramp: rises at ``angle_rad`` towards ``uphill_heading_rad``.

    The height is ``tan(angle) * s`` where ``s`` is the distance uphill from the foot line
    through ``foot_x_m, foot_y_m``, clamped to ``[0, length_m]`` (a plateau after it);
    ``length_m`` None means the ramp never ends (the whole map is inclined beyond the
    foot, and declined before it when ``both_sides``).
    """

    foot_x_m: float
    foot_y_m: float
    uphill_heading_rad: float
    angle_rad: float
    length_m: float | None
    both_sides: bool


@dataclass(frozen=True, slots=True)
class HeightfieldFile:
    """Heights from a file: a 2-D array (``.npy`` or comma-separated ``.csv``) in metres.

    Element ``[i, j]`` is the height at ``x = origin_x_m + j * cell_m``,
    ``y = origin_y_m + i * cell_m`` (rows run along +y, columns along +x).
    """

    path: Path
    cell_m: float
    origin_x_m: float
    origin_y_m: float


@dataclass(frozen=True, slots=True)
class TerrainSpec:
    """The ground: heights (sum of the layers, flat when none), extent and friction.

    ``extent_m`` is ``(x_min, y_min, x_max, y_max)`` of the heightfield and of the drawn
    ground; None lets the loader derive it from the start, mission, rocks and patches.
    ``friction`` is the wheel–ground friction coefficient outside any patch.
    """

    extent_m: tuple[float, float, float, float]
    cell_m: float
    friction: float
    roughness: Roughness | None
    slopes: tuple[Slope, ...]
    heightfield: HeightfieldFile | None

    @property
    def is_flat(self) -> bool:
        """True when the ground is the plane z = 0 (no layer at all)."""
        return self.roughness is None and not self.slopes and self.heightfield is None


class RockShape(enum.Enum):
    """How a rock is drawn and collides (a convex hull for all but the box)."""

    BOX = "box"
    ELLIPSOID = "ellipsoid"
    BOULDER = "boulder"


@dataclass(frozen=True, slots=True)
class Rock:
    """A static rock standing on the ground at ``(x_m, y_m)``.

    ``size_m`` is (length along its own x, width, height above the ground); ``yaw_rad``
    turns it about z. Ellipsoids and boulders are half buried (their widest section is
    at ground level); a box stands on the ground. ``seed`` shapes a boulder.
    ``friction`` (None: the plant's rock default) is the rock's own coefficient, which
    pybullet multiplies by the wheel's. ``base_m`` lifts a box's bottom above the ground:
    an overhang a wheel wedges under and stalls against (a plain wall it would climb).
    """

    name: str
    x_m: float
    y_m: float
    size_m: tuple[float, float, float]
    shape: RockShape
    yaw_rad: float
    seed: int
    friction: float | None = None
    base_m: float = 0.0

    @property
    def radius_m(self) -> float:
        """Radius of the rock's footprint circle (half its larger ground dimension)."""
        return max(self.size_m[0], self.size_m[1]) / 2.0


@dataclass(frozen=True, slots=True)
class RockField:
    """A seeded random rock field; its rocks are in ``Scenario.rocks`` as ``field-NNN``."""

    count: int
    region_m: tuple[float, float, float, float]
    diameter_min_m: float
    diameter_max_m: float
    height_ratio_min: float
    height_ratio_max: float
    shapes: tuple[RockShape, ...]
    min_gap_m: float
    clear_zones: tuple[tuple[float, float, float], ...]
    power_exponent: float | None = None
    """None: diameters uniform in [min, max]; k: a size-frequency power law, the number
    of rocks wider than D falling as D^-k (Golombek & Rapp's Mars counts), truncated to
    [min, max]."""


@dataclass(frozen=True, slots=True)
class Patch:
    """A low-friction patch (sand): a rectangle or a circle with its own friction.

    ``slip_saturation`` (None: plain Coulomb friction) makes traction grow with wheel
    slip as in loose soil: a wheel's longitudinal friction is scaled by
    clip(slip ratio / slip_saturation, min, 1), so pulling hard means slipping.
    """

    name: str
    friction: float
    rect_m: tuple[float, float, float, float] | None
    circle_m: tuple[float, float, float] | None
    slip_saturation: float | None = None

    def contains(self, x_m: float, y_m: float) -> bool:
        """True when the ground point (x, y) lies in the patch."""
        if self.rect_m is not None:
            x0, y0, x1, y1 = self.rect_m
            return x0 <= x_m <= x1 and y0 <= y_m <= y1
        assert self.circle_m is not None
        cx, cy, r = self.circle_m
        return (x_m - cx) ** 2 + (y_m - cy) ** 2 <= r * r

    @property
    def bounds_m(self) -> tuple[float, float, float, float]:
        """Bounding box (x_min, y_min, x_max, y_max)."""
        if self.rect_m is not None:
            return self.rect_m
        assert self.circle_m is not None
        cx, cy, r = self.circle_m
        return (cx - r, cy - r, cx + r, cy + r)


# ------------------------------------------------------------------------- the mission

MissionCommand = PlannerCommand
"""A mission entry is a ``pilot.commands`` planner command spec (MOVE_TO, FOLLOW, …)."""


# -------------------------------------------------------------------------- the faults


class FaultKind(enum.Enum):
    """What a fault entry does (the electronics of ``vcan_sim`` apply them)."""

    DROP_FRAMES = "drop_frames"
    DELAY_FRAMES = "delay_frames"
    DUPLICATE_FRAMES = "duplicate_frames"
    CORRUPT_FRAMES = "corrupt_frames"
    DEAD_NODE = "dead_node"
    STUCK_ENCODER = "stuck_encoder"
    GYRO_BIAS_STEP = "gyro_bias_step"
    OVERHEAT = "overheat"
    JAMMED_STEERING = "jammed_steering"


FRAME_FAULTS = frozenset(
    {
        FaultKind.DROP_FRAMES,
        FaultKind.DELAY_FRAMES,
        FaultKind.DUPLICATE_FRAMES,
        FaultKind.CORRUPT_FRAMES,
    }
)


@dataclass(frozen=True, slots=True)
class FaultSpec:
    """One entry of the fault plan, active for ``start_s <= t < end_s`` of sim time.

    ``target`` is a CAN node of the DBC (``WD_LF`` … ``IMU``) or, for the frame faults, a
    node or a DBC message name. Only the parameters of the kind are meaningful:
    ``probability`` (frame faults: chance per frame, 1 = every frame), ``delay_s``
    (delay_frames), ``axis`` and ``step_rad_s`` (gyro_bias_step), ``extra_heat_w``
    (overheat: heat added to the winding).
    """

    kind: FaultKind
    target: str
    start_s: float
    end_s: float | None
    probability: float = 1.0
    delay_s: float | None = None
    axis: str | None = None
    step_rad_s: float | None = None
    extra_heat_w: float | None = None

    def active_at(self, time_s: float) -> bool:
        """True when the fault acts at sim time ``time_s``."""
        return self.start_s <= time_s and (self.end_s is None or time_s < self.end_s)


# ------------------------------------------------------------------------ the scenario


@dataclass(frozen=True, slots=True)
class StereoSpec:
    """Stereo frames: taken every ``period_s`` of sim time when ``enabled``."""

    period_s: float
    enabled: bool


@dataclass(frozen=True, slots=True)
class Scenario:
    """One simulated run's world, start, mission and faults (see ``docs/scenarios.md``)."""

    name: str
    description: str
    source: str
    seed: int
    time_limit_s: float
    start: StartPose
    terrain: TerrainSpec
    rocks: tuple[Rock, ...]
    rock_field: RockField | None
    patches: tuple[Patch, ...]
    mission: tuple[MissionCommand, ...]
    stereo: StereoSpec
    faults: tuple[FaultSpec, ...] = field(default_factory=tuple)

    def rock(self, name: str) -> Rock:
        """The rock called ``name``; KeyError when there is none."""
        for rock in self.rocks:
            if rock.name == name:
                return rock
        raise KeyError(name)


def load_heightfield_array(hf: HeightfieldFile) -> np.ndarray:
    """The heights of ``hf`` as a float64 array (rows along +y, columns along +x)."""
    if hf.path.suffix == ".npy":
        return np.asarray(np.load(hf.path, allow_pickle=False), dtype=np.float64)
    return np.asarray(np.loadtxt(hf.path, delimiter=",", ndmin=2), dtype=np.float64)
