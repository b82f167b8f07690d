"""What the plant draws: seeded noise textures (texture at every scale, for stereo
matching) and the rock meshes (subdivided icospheres shaped per rock)."""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np
import numpy.typing as npt
import pybullet as pb

from vcan_sim.scenarios.model import Rock, RockShape

FloatArray = npt.NDArray[np.float64]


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


def load_texture(client: int, image: npt.NDArray[np.uint8], folder: Path, name: str) -> int:
    path = folder / f"{name}.png"
    cv2.imwrite(str(path), image)
    texture = int(pb.loadTexture(str(path), physicsClientId=client))
    path.unlink()
    if texture < 0:
        raise RuntimeError(f"pybullet could not load texture {name}")
    return texture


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
