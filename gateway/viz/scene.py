"""The static scene: the scenario's rocks (world frame) and the rover's footprint.

The view knows no scenario file (``gateway`` imports no plant): whoever does (``morca
demo``) hands it ``SceneRock``s; ``morca telemetry`` against a rover has none.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from enum import Enum

from foxglove.messages import (
    Color,
    CubePrimitive,
    CylinderPrimitive,
    SceneEntity,
    SceneUpdate,
    SpherePrimitive,
    Vector3,
)

from gateway.viz.frames import BASE_LINK, TRUTH_LINK, WORLD
from gateway.viz.messages import pose, timestamp
from pilot.geometry import ROCKY7, RoverGeometry

BODY_SIZE_M = (0.60, 0.40, 0.33)
"""Rocky 7's body, length × width × height (DESIGN §8)."""
ROCK = Color(r=0.55, g=0.42, b=0.32, a=1.0)
ESTIMATE = Color(r=0.20, g=0.45, b=0.95, a=0.45)
TRUTH = Color(r=0.85, g=0.85, b=0.85, a=0.35)
WHEEL = Color(r=0.15, g=0.15, b=0.15, a=0.9)


class RockForm(Enum):
    """How a rock stands: a box on the ground, or a half-buried round body."""

    BOX = "box"
    ROUND = "round"


@dataclass(frozen=True, slots=True)
class SceneRock:
    """A rock at (``x_m``, ``y_m``) in the world frame, ``size_m`` = (length along its own
    x, width, height above the ground), turned ``yaw_rad`` about z; a box's bottom is
    ``base_m`` above the ground."""

    name: str
    x_m: float
    y_m: float
    size_m: tuple[float, float, float]
    yaw_rad: float = 0.0
    form: RockForm = RockForm.ROUND
    base_m: float = 0.0


def rocks_scene(rocks: Sequence[SceneRock], stamp_ns: int) -> SceneUpdate:
    """One entity per rock: boxes as cubes, the others as ellipsoids half in the ground."""
    entities = []
    for rock in rocks:
        length, width, height = rock.size_m
        cubes, spheres = [], []
        if rock.form is RockForm.BOX:
            centre = pose(rock.x_m, rock.y_m, rock.base_m + height / 2.0, yaw_rad=rock.yaw_rad)
            cubes.append(
                CubePrimitive(pose=centre, size=Vector3(x=length, y=width, z=height), color=ROCK)
            )
        else:
            centre = pose(rock.x_m, rock.y_m, 0.0, yaw_rad=rock.yaw_rad)
            spheres.append(
                SpherePrimitive(
                    pose=centre, size=Vector3(x=length, y=width, z=2.0 * height), color=ROCK
                )
            )
        entities.append(
            SceneEntity(
                timestamp=timestamp(stamp_ns),
                frame_id=WORLD,
                id=f"rock/{rock.name}",
                cubes=cubes,
                spheres=spheres,
            )
        )
    return SceneUpdate(entities=entities)


def rover_scene(stamp_ns: int, geometry: RoverGeometry = ROCKY7) -> SceneUpdate:
    """The body box and six wheels in ``base_link`` (the estimate, blue) and the body in
    ``truth_link`` (where the plant has it, grey)."""
    length, width, height = BODY_SIZE_M
    radius = geometry.wheel_radius_m
    wheels = [
        CylinderPrimitive(
            pose=pose(*geometry.wheel_position_m(i), radius, roll_rad=math.pi / 2),
            size=Vector3(x=2 * radius, y=2 * radius, z=0.05),
            bottom_scale=1.0,
            top_scale=1.0,
            color=WHEEL,
        )
        for i in range(6)
    ]

    def body(color: Color) -> CubePrimitive:
        # The body rides above the wheels' axles; the box spans axle height to the top.
        return CubePrimitive(
            pose=pose(0.0, 0.0, radius + (height - radius) / 2.0),
            size=Vector3(x=length, y=width, z=height - radius),
            color=color,
        )

    return SceneUpdate(
        entities=[
            SceneEntity(
                timestamp=timestamp(stamp_ns),
                frame_id=BASE_LINK,
                id="rover/estimate",
                frame_locked=True,
                cubes=[body(ESTIMATE)],
                cylinders=wheels,
            ),
            SceneEntity(
                timestamp=timestamp(stamp_ns),
                frame_id=TRUTH_LINK,
                id="rover/truth",
                frame_locked=True,
                cubes=[body(TRUTH)],
            ),
        ]
    )
