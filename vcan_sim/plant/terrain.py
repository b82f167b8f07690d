"""The ground and the rocks of a scenario, built into one pybullet client.

More: ``docs/plant.md`` (vcan_sim.plant.terrain).
"""

from __future__ import annotations

import math
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt
import pybullet as pb

from vcan_sim.plant.heights import HeightGrid, build_height_grid
from vcan_sim.plant.params import ContactParams, TerrainRenderParams
from vcan_sim.plant.surfaces import load_texture, noise_texture, rock_mesh
from vcan_sim.scenarios.model import (
    Rock,
    RockShape,
    Scenario,
)

FloatArray = npt.NDArray[np.float64]


def _grid_mesh(
    xs: FloatArray, ys: FloatArray, zs: FloatArray
) -> tuple[FloatArray, list[int], FloatArray, FloatArray]:
    """A (ny × nx) height mesh: vertices, counter-clockwise indices, uvs, normals."""
    ny, nx = zs.shape
    gx, gy = np.meshgrid(xs, ys)
    verts = np.stack([gx.ravel(), gy.ravel(), zs.ravel()], axis=1)
    span_x = float(xs[-1] - xs[0])
    span_y = float(ys[-1] - ys[0])
    uvs = np.stack([(gx.ravel() - xs[0]) / span_x, (gy.ravel() - ys[0]) / span_y], axis=1)
    dzdy, dzdx = np.gradient(zs, ys, xs)
    normals = np.stack([-dzdx.ravel(), -dzdy.ravel(), np.ones(nx * ny)], axis=1)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    indices: list[int] = []
    for i in range(ny - 1):
        for j in range(nx - 1):
            a = i * nx + j
            b = a + 1
            c = a + nx
            d = c + 1
            indices += [a, b, c, b, d, c]
    return verts, indices, uvs, normals


def _quat_yaw(yaw_rad: float) -> tuple[float, float, float, float]:
    return (0.0, 0.0, math.sin(yaw_rad / 2.0), math.cos(yaw_rad / 2.0))


# ------------------------------------------------------------------------- terrain


@dataclass(frozen=True, slots=True)
class GroundContact:
    """Wheel–ground friction coefficient and, in loose soil, the slip ratio at which
    traction saturates (``scenario.Patch``)."""

    friction: float
    slip_saturation: float | None


# Flat tiles need few triangles: TinyRenderer maps textures perspective-correctly
# (stereo accuracy measured the same with 0.1 m and 1 m cells) and its cost is the fill.
_TILE_VISUAL_CELL_M = 1.0
_N_GROUND_TEXTURES = 4


class Terrain:
    """The scenario's ground and rocks inside one pybullet client (see module doc).

    Build with :meth:`build`; the client owns the bodies (disconnecting frees them).
    """

    def __init__(
        self,
        *,
        client: int,
        scenario: Scenario,
        grid: HeightGrid,
        ground_body: int,
        rock_bodies: tuple[int, ...],
        ground_textures: tuple[int, ...],
        render: TerrainRenderParams,
    ) -> None:
        self._client = client
        self.scenario = scenario
        self.grid = grid
        self.ground_body = ground_body
        self.rock_bodies = rock_bodies
        self._ground_textures = ground_textures
        self._render = render
        self._tiles: dict[tuple[int, int], int] = {}
        self._tile_shapes: dict[tuple[int, int], int] = {}
        self._rock_visible = [True] * len(rock_bodies)
        self._rock_index = {body: i for i, body in enumerate(rock_bodies)}

    # ----------------------------------------------------------------- building

    @classmethod
    def build(
        cls,
        client: int,
        scenario: Scenario,
        *,
        contact: ContactParams,
        render: TerrainRenderParams,
    ) -> Terrain:
        """Create the ground (plane or heightfield) and the rocks of ``scenario``."""
        grid = build_height_grid(scenario.terrain, seed=scenario.seed)
        ground = _build_ground(client, grid, contact)
        rng = np.random.default_rng(scenario.seed + 7919)
        with tempfile.TemporaryDirectory(prefix="morca-tex-") as tmp:
            folder = Path(tmp)
            ground_textures = tuple(
                load_texture(
                    client,
                    noise_texture(rng, render.texture_px, mean=128.0, contrast=38.0),
                    folder,
                    f"ground{k}",
                )
                for k in range(_N_GROUND_TEXTURES)
            )
            rock_texture = load_texture(
                client, noise_texture(rng, 256, mean=95.0, contrast=45.0), folder, "rock"
            )
        rocks = tuple(
            _build_rock(client, rock, grid, contact, rock_texture) for rock in scenario.rocks
        )
        return cls(
            client=client,
            scenario=scenario,
            grid=grid,
            ground_body=ground,
            rock_bodies=rocks,
            ground_textures=ground_textures,
            render=render,
        )

    # ----------------------------------------------------------------- queries

    def height_at(self, x_m: float, y_m: float) -> float:
        """Ground height (without rocks) at world (x, y)."""
        return self.grid.height_at(x_m, y_m)

    def normal_at(self, x_m: float, y_m: float) -> tuple[float, float, float]:
        """Upward unit normal of the ground at world (x, y)."""
        return self.grid.normal_at(x_m, y_m)

    def ground_at(self, x_m: float, y_m: float) -> GroundContact:
        """Wheel–ground contact at (x, y): the last patch containing it, else the
        terrain's own friction (plain Coulomb)."""
        ground = GroundContact(friction=self.scenario.terrain.friction, slip_saturation=None)
        for patch in self.scenario.patches:
            if patch.contains(x_m, y_m):
                ground = GroundContact(patch.friction, patch.slip_saturation)
        return ground

    def rock_of_body(self, body: int) -> int | None:
        """Index into ``scenario.rocks`` of a pybullet body id, None if not a rock."""
        return self._rock_index.get(body)

    @property
    def drawn_tiles(self) -> frozenset[tuple[int, int]]:
        """Grid indices (along x, along y) of the ground tiles that exist now."""
        return frozenset(self._tiles)

    @property
    def tile_bodies(self) -> frozenset[int]:
        """Body ids of the drawn ground tiles that exist now (segmentation: terrain)."""
        return frozenset(self._tiles.values())

    # ----------------------------------------------------------------- drawing

    def prepare_view(self, x_m: float, y_m: float) -> None:
        """Make what a camera centred on world (x, y) can see drawable, nothing else.

        Ground tiles within ``visible_radius_m`` are created, farther ones (with one tile
        of hysteresis) removed; rocks farther than the radius get alpha 0.
        """
        radius = self._render.visible_radius_m
        tile = self._render.tile_m
        x0, y0, x1, y1 = self.scenario.terrain.extent_m
        n_tx = max(1, math.ceil((x1 - x0) / tile))
        n_ty = max(1, math.ceil((y1 - y0) / tile))
        wanted: set[tuple[int, int]] = set()
        reach = radius + tile * math.sqrt(0.5)
        for tx in range(n_tx):
            cx = x0 + (tx + 0.5) * tile
            if abs(cx - x_m) > reach:
                continue
            for ty in range(n_ty):
                cy = y0 + (ty + 0.5) * tile
                if math.hypot(cx - x_m, cy - y_m) <= reach:
                    wanted.add((tx, ty))
        keep = reach + tile
        for key in list(self._tiles):
            cx = x0 + (key[0] + 0.5) * tile
            cy = y0 + (key[1] + 0.5) * tile
            if key not in wanted and math.hypot(cx - x_m, cy - y_m) > keep:
                pb.removeBody(self._tiles.pop(key), physicsClientId=self._client)
        for key in sorted(wanted - set(self._tiles)):
            self._tiles[key] = self._create_tile(key)
        for i, (rock, body) in enumerate(zip(self.scenario.rocks, self.rock_bodies, strict=True)):
            visible = math.hypot(rock.x_m - x_m, rock.y_m - y_m) <= radius + rock.radius_m
            if visible != self._rock_visible[i]:
                alpha = 1.0 if visible else 0.0
                pb.changeVisualShape(
                    body, -1, rgbaColor=[1, 1, 1, alpha], physicsClientId=self._client
                )
                self._rock_visible[i] = visible

    def _create_tile(self, key: tuple[int, int]) -> int:
        tile = self._render.tile_m
        x0, y0, _, _ = self.scenario.terrain.extent_m
        tx0 = x0 + key[0] * tile
        ty0 = y0 + key[1] * tile
        shape = self._tile_shapes.get(key)
        if shape is None:
            cell = self.grid.cell_m if not self.grid.is_flat else _TILE_VISUAL_CELL_M
            n = max(2, round(tile / cell) + 1)
            xs = np.linspace(0.0, tile, n)
            ys = np.linspace(0.0, tile, n)
            gx, gy = np.meshgrid(xs + tx0, ys + ty0)
            zs = self.grid.heights_at(gx, gy)
            verts, indices, uvs, normals = _grid_mesh(xs, ys, zs)
            shape = int(
                pb.createVisualShape(
                    pb.GEOM_MESH,
                    vertices=verts.tolist(),
                    indices=indices,
                    uvs=uvs.tolist(),
                    normals=normals.tolist(),
                    physicsClientId=self._client,
                )
            )
            self._tile_shapes[key] = shape
        body = int(
            pb.createMultiBody(
                baseMass=0.0,
                baseCollisionShapeIndex=-1,
                baseVisualShapeIndex=shape,
                basePosition=[tx0, ty0, 0.0],
                physicsClientId=self._client,
            )
        )
        texture = self._ground_textures[(key[0] * 7 + key[1] * 13) % len(self._ground_textures)]
        pb.changeVisualShape(body, -1, textureUniqueId=texture, physicsClientId=self._client)
        return body


def _build_ground(client: int, grid: HeightGrid, contact: ContactParams) -> int:
    # A tiny transparent visual shape stops pybullet from drawing the collision shape.
    hidden = pb.createVisualShape(
        pb.GEOM_BOX, halfExtents=[0.001] * 3, rgbaColor=[0, 0, 0, 0], physicsClientId=client
    )
    if grid.is_flat:
        shape = pb.createCollisionShape(pb.GEOM_PLANE, physicsClientId=client)
        position = [0.0, 0.0, 0.0]
    else:
        ny, nx = grid.shape
        h = grid.heights
        shape = pb.createCollisionShape(
            pb.GEOM_HEIGHTFIELD,
            meshScale=[grid.cell_m, grid.cell_m, 1.0],
            heightfieldData=h.ravel().tolist(),
            numHeightfieldRows=nx,
            numHeightfieldColumns=ny,
            physicsClientId=client,
        )
        # Bullet centres a heightfield on its bounding box.
        position = [
            grid.origin_x_m + (nx - 1) * grid.cell_m / 2.0,
            grid.origin_y_m + (ny - 1) * grid.cell_m / 2.0,
            (float(h.min()) + float(h.max())) / 2.0,
        ]
    body = int(
        pb.createMultiBody(
            baseMass=0.0,
            baseCollisionShapeIndex=shape,
            baseVisualShapeIndex=hidden,
            basePosition=position,
            useMaximalCoordinates=True,
            physicsClientId=client,
        )
    )
    pb.changeDynamics(
        body,
        -1,
        lateralFriction=contact.ground_lateral_friction,
        restitution=contact.restitution,
        physicsClientId=client,
    )
    return body


def _build_rock(
    client: int, rock: Rock, grid: HeightGrid, contact: ContactParams, texture: int
) -> int:
    ground = grid.height_at(rock.x_m, rock.y_m)
    orientation = _quat_yaw(rock.yaw_rad)
    if rock.shape is RockShape.BOX:
        half = [s / 2.0 for s in rock.size_m]
        # Stand on the lowest ground under the footprint so no edge floats.
        corners = [
            grid.height_at(rock.x_m + dx * half[0], rock.y_m + dy * half[1])
            for dx in (-1, 1)
            for dy in (-1, 1)
        ]
        base = min([ground, *corners])
        collision = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half, physicsClientId=client)
        visual = pb.createVisualShape(pb.GEOM_BOX, halfExtents=half, physicsClientId=client)
        position = [rock.x_m, rock.y_m, base + rock.base_m + half[2]]
    else:
        verts, indices, uvs, normals = rock_mesh(rock)
        collision = pb.createCollisionShape(
            pb.GEOM_MESH, vertices=verts.tolist(), physicsClientId=client
        )
        visual = pb.createVisualShape(
            pb.GEOM_MESH,
            vertices=verts.tolist(),
            indices=indices,
            uvs=uvs.tolist(),
            normals=normals.tolist(),
            physicsClientId=client,
        )
        position = [rock.x_m, rock.y_m, ground]
    body = int(
        pb.createMultiBody(
            baseMass=0.0,
            baseCollisionShapeIndex=collision,
            baseVisualShapeIndex=visual,
            basePosition=position,
            baseOrientation=list(orientation),
            useMaximalCoordinates=True,
            physicsClientId=client,
        )
    )
    pb.changeDynamics(
        body,
        -1,
        lateralFriction=contact.rock_lateral_friction if rock.friction is None else rock.friction,
        restitution=contact.restitution,
        physicsClientId=client,
    )
    pb.changeVisualShape(body, -1, textureUniqueId=texture, physicsClientId=client)
    return body
