"""The ground and the rocks of a scenario, built into one pybullet client.

Collision and drawing are kept apart, each as cheap as it can be:
- collision: the plane z = 0 when the scenario's terrain is flat, else one pybullet
  heightfield at the scenario's ``cell_m``; rocks are static convex hulls (boxes for box
  rocks) in maximal coordinates, which cost the physics step almost nothing;
- drawing: textured mesh tiles of ``TerrainRenderParams.tile_m`` that exist only around
  the last camera view (created on demand, removed when far, because every body in the
  world costs each physics step), and rocks far from the view are given alpha 0, which
  TinyRenderer skips. The heightfield itself is never drawn (its thousands of triangles
  would dominate the render time).

Heights are held in a :class:`HeightGrid`; ``height_at`` interpolates it bilinearly, which
matches the collision heightfield to within the terrain's curvature over one cell.
Textures are seeded noise so the same scenario renders the same images.
"""

from __future__ import annotations

import math
import tempfile
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import numpy.typing as npt
import pybullet as pb

from vcan_sim.plant.params import ContactParams, TerrainRenderParams
from vcan_sim.scenarios.model import (
    HeightfieldFile,
    Rock,
    RockShape,
    Scenario,
    TerrainSpec,
    load_heightfield_array,
)

FloatArray = npt.NDArray[np.float64]


# ------------------------------------------------------------------------ heights


@dataclass(frozen=True)
class HeightGrid:
    """Heights on a regular grid: ``heights[i, j]`` at ``(x0 + j*cell, y0 + i*cell)``."""

    origin_x_m: float
    origin_y_m: float
    cell_m: float
    heights: FloatArray

    @property
    def shape(self) -> tuple[int, int]:
        """(rows along y, columns along x)."""
        ny, nx = self.heights.shape
        return ny, nx

    @property
    def is_flat(self) -> bool:
        """True when every height is zero (the plane z = 0 stands in for it)."""
        return not bool(np.any(self.heights))

    def height_at(self, x_m: float, y_m: float) -> float:
        """Ground height at (x, y), bilinear; clamped to the grid's edge outside it."""
        ny, nx = self.heights.shape
        fx = min(max((x_m - self.origin_x_m) / self.cell_m, 0.0), nx - 1.000001)
        fy = min(max((y_m - self.origin_y_m) / self.cell_m, 0.0), ny - 1.000001)
        j = int(fx)
        i = int(fy)
        tx = fx - j
        ty = fy - i
        h = self.heights
        top = h[i, j] * (1 - tx) + h[i, j + 1] * tx
        bottom = h[i + 1, j] * (1 - tx) + h[i + 1, j + 1] * tx
        return float(top * (1 - ty) + bottom * ty)

    def heights_at(self, xs: FloatArray, ys: FloatArray) -> FloatArray:
        """Vectorised :meth:`height_at` for arrays of the same shape."""
        ny, nx = self.heights.shape
        fx = np.clip((xs - self.origin_x_m) / self.cell_m, 0.0, nx - 1.000001)
        fy = np.clip((ys - self.origin_y_m) / self.cell_m, 0.0, ny - 1.000001)
        j = fx.astype(np.int64)
        i = fy.astype(np.int64)
        tx = fx - j
        ty = fy - i
        h = self.heights
        top = h[i, j] * (1 - tx) + h[i, j + 1] * tx
        bottom = h[i + 1, j] * (1 - tx) + h[i + 1, j + 1] * tx
        return np.asarray(top * (1 - ty) + bottom * ty, dtype=np.float64)

    def normal_at(self, x_m: float, y_m: float) -> tuple[float, float, float]:
        """Unit upward normal of the ground at (x, y), from central differences."""
        d = self.cell_m
        gx = (self.height_at(x_m + d, y_m) - self.height_at(x_m - d, y_m)) / (2 * d)
        gy = (self.height_at(x_m, y_m + d) - self.height_at(x_m, y_m - d)) / (2 * d)
        n = math.sqrt(gx * gx + gy * gy + 1.0)
        return (-gx / n, -gy / n, 1.0 / n)


def build_height_grid(spec: TerrainSpec, *, seed: int) -> HeightGrid:
    """Sample the terrain's layers (roughness, slopes, heightfield file) onto its grid."""
    x0, y0, x1, y1 = spec.extent_m
    cell = spec.cell_m
    nx = math.ceil((x1 - x0) / cell) + 1
    ny = math.ceil((y1 - y0) / cell) + 1
    xs = x0 + cell * np.arange(nx, dtype=np.float64)
    ys = y0 + cell * np.arange(ny, dtype=np.float64)
    gx, gy = np.meshgrid(xs, ys)  # shape (ny, nx)
    heights = np.zeros((ny, nx), dtype=np.float64)
    if spec.roughness is not None:
        rng = np.random.default_rng(seed)
        amplitude = spec.roughness.amplitude_m
        wavelength = spec.roughness.wavelength_m
        for _ in range(spec.roughness.octaves):
            heights += amplitude * _value_noise(rng, nx=nx, ny=ny, cells_per_wave=wavelength / cell)
            amplitude /= 2.0
            wavelength /= 2.0
    for slope in spec.slopes:
        s = (gx - slope.foot_x_m) * math.cos(slope.uphill_heading_rad) + (
            gy - slope.foot_y_m
        ) * math.sin(slope.uphill_heading_rad)
        if slope.length_m is not None:
            s = np.clip(s, 0.0, slope.length_m)
        elif not slope.both_sides:
            s = np.maximum(s, 0.0)
        heights += math.tan(slope.angle_rad) * s
    if spec.heightfield is not None:
        heights += _resample_heightfield(spec.heightfield, gx, gy)
    return HeightGrid(origin_x_m=x0, origin_y_m=y0, cell_m=cell, heights=heights)


def _value_noise(
    rng: np.random.Generator, *, nx: int, ny: int, cells_per_wave: float
) -> FloatArray:
    """Smooth noise in [-1, 1]: a random lattice (one value per wavelength), bicubic."""
    cx = max(2, math.ceil(nx / max(cells_per_wave, 1.0)) + 1)
    cy = max(2, math.ceil(ny / max(cells_per_wave, 1.0)) + 1)
    lattice = rng.uniform(-1.0, 1.0, size=(cy, cx)).astype(np.float32)
    up = cv2.resize(lattice, (nx, ny), interpolation=cv2.INTER_CUBIC)
    return np.clip(up.astype(np.float64), -1.0, 1.0)


def _resample_heightfield(hf: HeightfieldFile, gx: FloatArray, gy: FloatArray) -> FloatArray:
    source = load_heightfield_array(hf).astype(np.float32)
    map_x = ((gx - hf.origin_x_m) / hf.cell_m).astype(np.float32)
    map_y = ((gy - hf.origin_y_m) / hf.cell_m).astype(np.float32)
    out = cv2.remap(source, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    return out.astype(np.float64)


# ----------------------------------------------------------------------- textures


def noise_texture(
    rng: np.random.Generator, size_px: int, *, mean: float, contrast: float
) -> npt.NDArray[np.uint8]:
    """A grey texture of multi-scale noise and pebbles: texture at every scale for SGBM.

    It tiles only at its edges (used once per tile). ``mean`` and ``contrast`` are in
    grey levels (0–255).
    """
    img = np.zeros((size_px, size_px), dtype=np.float32)
    weight = 1.0
    scale = 2
    while scale <= size_px // 4:
        cells = size_px // scale
        lattice = rng.standard_normal((cells, cells)).astype(np.float32)
        img += weight * cv2.resize(lattice, (size_px, size_px), interpolation=cv2.INTER_LINEAR)
        weight *= 0.8
        scale *= 2
    n_pebbles = size_px * size_px // 300
    for _ in range(n_pebbles):
        cx, cy = (int(v) for v in rng.integers(0, size_px, size=2))
        radius = int(rng.integers(1, max(2, size_px // 100)))
        shade = float(rng.uniform(-2.5, 2.5))
        cv2.circle(img, (cx, cy), radius, shade, thickness=-1)
    img -= float(img.mean())
    img *= contrast / max(float(img.std()), 1e-6)
    return np.asarray(np.clip(img + mean, 0, 255), dtype=np.uint8)


def _load_texture(client: int, image: npt.NDArray[np.uint8], folder: Path, name: str) -> int:
    path = folder / f"{name}.png"
    cv2.imwrite(str(path), image)
    texture = int(pb.loadTexture(str(path), physicsClientId=client))
    path.unlink()
    if texture < 0:
        raise RuntimeError(f"pybullet could not load texture {name}")
    return texture


# -------------------------------------------------------------------------- meshes


def _icosphere(subdivisions: int) -> tuple[FloatArray, list[tuple[int, int, int]]]:
    """Unit icosphere: vertices (n × 3) and counter-clockwise faces."""
    t = (1.0 + math.sqrt(5.0)) / 2.0
    verts = [
        (-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0),
        (0, -1, t), (0, 1, t), (0, -1, -t), (0, 1, -t),
        (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1),
    ]  # fmt: skip
    faces = [
        (0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11),
        (1, 5, 9), (5, 11, 4), (11, 10, 2), (10, 7, 6), (7, 1, 8),
        (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8), (3, 8, 9),
        (4, 9, 5), (2, 4, 11), (6, 2, 10), (8, 6, 7), (9, 8, 1),
    ]  # fmt: skip
    points = [np.array(v, dtype=np.float64) / np.linalg.norm(v) for v in verts]
    for _ in range(subdivisions):
        faces = _subdivide(points, faces)
    return np.array(points), faces


def _subdivide(
    points: list[FloatArray], faces: list[tuple[int, int, int]]
) -> list[tuple[int, int, int]]:
    """Split every face in four, adding the edge midpoints (on the unit sphere)."""
    midpoint: dict[tuple[int, int], int] = {}

    def mid(a: int, b: int) -> int:
        key = (min(a, b), max(a, b))
        if key not in midpoint:
            m = points[a] + points[b]
            points.append(m / np.linalg.norm(m))
            midpoint[key] = len(points) - 1
        return midpoint[key]

    out: list[tuple[int, int, int]] = []
    for a, b, c in faces:
        ab, bc, ca = mid(a, b), mid(b, c), mid(c, a)
        out += [(a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca)]
    return out


def rock_mesh(rock: Rock) -> tuple[FloatArray, list[int], FloatArray, FloatArray]:
    """Vertices (rock frame, z = 0 at ground level), indices, uvs and normals of a rock.

    Ellipsoids have semi-axes (length/2, width/2, height); boulders perturb them with
    seeded noise (the collision shape is the convex hull of the same vertices).
    """
    unit, faces = _icosphere(2)
    radii = np.array([rock.size_m[0] / 2.0, rock.size_m[1] / 2.0, rock.size_m[2]])
    if rock.shape is RockShape.BOULDER:
        rng = np.random.default_rng(rock.seed)
        bumps = 1.0 + rng.uniform(-0.18, 0.12, size=len(unit))
        # Flatten the top a little: boulders rarely come to a point.
        flatten = np.where(unit[:, 2] > 0.6, 0.85, 1.0)
        scale = bumps * flatten
        verts = unit * radii * scale[:, None]
    else:
        verts = unit * radii
    normals = unit / radii * radii.min()
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    u = (np.arctan2(unit[:, 1], unit[:, 0]) / (2 * math.pi) + 0.5) * 3.0
    v = (unit[:, 2] + 1.0) * 1.5
    uvs = np.stack([u, v], axis=1)
    indices = [i for face in faces for i in face]
    return verts, indices, uvs, normals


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
                _load_texture(
                    client,
                    noise_texture(rng, render.texture_px, mean=128.0, contrast=38.0),
                    folder,
                    f"ground{k}",
                )
                for k in range(_N_GROUND_TEXTURES)
            )
            rock_texture = _load_texture(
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
