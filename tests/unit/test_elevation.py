"""Elevation map (paper §5, Figs. 8–9) on ray-cast synthetic stereo pairs.

The pairs come from ``tests.support.synthetic_stereo``: real geometry (rays from each camera
centre, a textured ground and rocks), so OpenCV's matcher does the real work here and a
wrong sign, frame or threshold anywhere in the chain moves the rock to another cell.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math

import numpy as np
import pytest

from pilot.avoidance import ObstacleMemory
from pilot.elevation import (
    CELL_LABELS,
    ElevationMap,
    ElevationMapper,
    ElevationParams,
)
from pilot.stereo_frame import StereoFrame
from pilot.types import Pose2D
from tests.support.synthetic_stereo import Box, RayCastRig, Rock, Scene, render_pair, rig_intrinsics

ROCK_RADIUS_M = 0.10
ROCK_HEIGHT_M = 0.15


@functools.lru_cache(maxsize=32)
def frame_of(scene: Scene, seed: int = 7) -> StereoFrame:
    return render_pair(scene, seed=seed)


@functools.lru_cache(maxsize=1)
def mapper() -> ElevationMapper:
    return ElevationMapper()


def elevation(scene: Scene, seed: int = 7) -> ElevationMap:
    return mapper().process(frame_of(scene, seed))


def near_edge_of_high_part_m(rock: Rock, threshold_m: float) -> float:
    """Body x where the half-ellipsoid first rises above ``threshold_m``, minus the grid's
    near edge: the expected nearest-obstacle distance."""
    r_high = rock.radius_m * math.sqrt(1.0 - (threshold_m / rock.height_m) ** 2)
    return rock.x_m - r_high - ElevationParams().grid_near_x_m


@pytest.mark.parametrize("seed", [3, 11])
def test_flat_ground_gives_no_occupied_cell(seed: int) -> None:
    result = elevation(Scene(), seed)
    assert result.occupied_labels == ()
    assert result.nearest_obstacle_m is None
    assert result.ground.fitted
    assert abs(result.ground.offset_m) < 0.01
    assert math.hypot(result.ground.slope_x, result.ground.slope_y) < 0.01
    # Stereo sees the medium and far rows almost entirely, and the ground is flat in them.
    assert result.coverage[1:].min() > 0.8
    assert np.nanmax(np.abs(result.height_m)) < 0.04


CELL_CENTRES = {
    "CL": (0.62, 0.27),
    "CF": (0.55, 0.0),
    "CR": (0.62, -0.27),
    "ML": (1.05, 0.36),
    "MF": (1.05, 0.0),
    "MR": (1.05, -0.33),
    "FL": (1.55, 0.33),
    "FF": (1.55, 0.0),
    "FR": (1.55, -0.36),
}


@pytest.mark.parametrize("label", ["CF", "MR", "FL", "CL", "CR", "ML", "FF", "FR"])
def test_a_rock_lands_in_its_cell(label: str) -> None:
    x_m, y_m = CELL_CENTRES[label]
    rock = Rock(x_m, y_m, ROCK_RADIUS_M, ROCK_HEIGHT_M)
    result = elevation(Scene(rocks=(rock,)))
    assert result.occupied_labels == (label,)
    assert result.cells[label]
    row, col = next(
        (r, c) for r, row in enumerate(CELL_LABELS) for c, v in enumerate(row) if v == label
    )
    assert result.occupied[row, col]
    assert result.nearest_obstacle_m is not None
    expected = near_edge_of_high_part_m(rock, ElevationParams().high_elevation_m)
    assert result.nearest_obstacle_m == pytest.approx(expected, abs=0.06)
    # The rock's top is measured, not just "something high".
    assert float(np.nanmax(result.height_m)) == pytest.approx(ROCK_HEIGHT_M, abs=0.03)


def test_rocks_outside_the_grid_are_not_in_it() -> None:
    """Beyond the far edge (x > 1.80 m) and beside the grid (|y| > 0.5 m)."""
    rocks = (Rock(2.05, 0.0, 0.1, 0.15), Rock(1.55, 0.68, 0.1, 0.15), Rock(1.55, -0.68, 0.1, 0.15))
    frame = frame_of(Scene(rocks=rocks))
    result = mapper().process(frame)
    assert result.occupied_labels == ()
    assert result.nearest_obstacle_m is None
    # The cameras do see them: a larger grid (to x = 2.2 m, |y| < 0.9 m) has all three.
    larger = ElevationMapper(ElevationParams(grid_length_m=1.9, grid_width_m=1.8)).process(frame)
    assert larger.occupied[:, 0].any()  # left rock
    assert larger.occupied[:, 2].any()  # right rock
    assert larger.occupied[2, 1]  # far rock
    assert not larger.occupied[:, 1][:2].any()


def test_pebbles_below_the_threshold_are_not_obstacles() -> None:
    """Thirty 2–5 cm pebbles scattered over the whole grid."""
    rng = np.random.default_rng(5)
    pebbles = tuple(
        Rock(float(x), float(y), float(r), float(h))
        for x, y, r, h in zip(
            rng.uniform(0.35, 1.75, 30),
            rng.uniform(-0.45, 0.45, 30),
            rng.uniform(0.02, 0.05, 30),
            rng.uniform(0.02, 0.05, 30),
            strict=True,
        )
    )
    result = elevation(Scene(rocks=pebbles))
    assert result.occupied_labels == ()
    assert result.ground.fitted


def test_two_obstacles_occupy_two_cells_and_the_nearest_one_sets_the_distance() -> None:
    rock = Rock(0.55, 0.0, ROCK_RADIUS_M, ROCK_HEIGHT_M)
    box = Box(1.55, -0.34, length_m=0.2, width_m=0.2, height_m=0.2)
    result = elevation(Scene(rocks=(rock,), boxes=(box,)))
    assert set(result.occupied_labels) == {"CF", "FR"}
    expected = near_edge_of_high_part_m(rock, ElevationParams().high_elevation_m)
    assert result.nearest_obstacle_m == pytest.approx(expected, abs=0.06)


def test_a_box_face_gives_its_distance() -> None:
    box = Box(1.0, 0.0, length_m=0.2, width_m=0.3, height_m=0.2)
    result = elevation(Scene(boxes=(box,)))
    assert result.occupied_labels == ("MF",)
    assert result.nearest_obstacle_m == pytest.approx(1.0 - 0.1 - 0.30, abs=0.05)


@pytest.mark.parametrize(("height_m", "occupied"), [(0.05, False), (0.12, True)])
def test_the_elevation_threshold_separates_low_from_high_rocks(
    height_m: float, occupied: bool
) -> None:
    result = elevation(Scene(rocks=(Rock(1.05, 0.0, ROCK_RADIUS_M, height_m),)))
    assert result.cells["MF"] is occupied
    assert result.occupied_labels == (("MF",) if occupied else ())


def test_the_count_threshold_filters_cells() -> None:
    """The same rock is occupied or not depending only on the count threshold."""
    frame = frame_of(Scene(rocks=(Rock(1.05, 0.0, ROCK_RADIUS_M, ROCK_HEIGHT_M),)))
    count = int(mapper().process(frame).counts[1, 1])
    assert count > ElevationParams().occupied_count_threshold
    strict = ElevationMapper(ElevationParams(occupied_count_threshold=count)).process(frame)
    assert strict.occupied_labels == ()
    assert int(strict.counts[1, 1]) == count


def test_a_slope_ahead_is_ground_not_an_obstacle() -> None:
    """8.5° up ahead and 4.6° sideways: elevations are measured from the fitted plane."""
    result = elevation(Scene(slope_x=0.15, slope_y=0.08))
    assert result.occupied_labels == ()
    assert result.ground.fitted
    assert result.ground.slope_x == pytest.approx(0.15, abs=0.01)
    assert result.ground.slope_y == pytest.approx(0.08, abs=0.01)
    # Measured from z = 0 instead, the far part of the same slope would be "high".
    no_fit = ElevationMapper(ElevationParams(ground_max_slope_rad=0.01))
    assert no_fit.process(frame_of(Scene(slope_x=0.15, slope_y=0.08))).occupied_labels != ()


def test_a_rock_on_a_slope_is_still_found() -> None:
    scene = Scene(
        rocks=(Rock(1.05, 0.0, ROCK_RADIUS_M, ROCK_HEIGHT_M),), slope_x=0.15, slope_y=0.08
    )
    assert elevation(scene).occupied_labels == ("MF",)


def test_a_larger_frame_is_downsampled_to_the_processing_size() -> None:
    rig = RayCastRig(
        intrinsics=rig_intrinsics(width_px=640, height_px=480, vertical_fov_rad=math.radians(64.0))
    )
    scene = Scene(rocks=(Rock(*CELL_CENTRES["MR"], ROCK_RADIUS_M, ROCK_HEIGHT_M),))
    frame = render_pair(scene, rig=rig, seed=7, supersample=1)
    assert frame.left.shape == (480, 640)
    assert mapper().disparity(frame).shape == (240, 320)
    assert mapper().process(frame).occupied_labels == ("MR",)


def test_padding_keeps_the_left_border_of_the_left_image() -> None:
    frame = frame_of(Scene())
    padded = mapper().process(frame)
    unpadded = ElevationMapper(ElevationParams(pad_left=False)).process(frame)
    assert padded.valid_disparity_fraction > unpadded.valid_disparity_fraction + 0.05


def test_the_map_is_reported_as_json_with_labels() -> None:
    result = elevation(Scene(rocks=(Rock(*CELL_CENTRES["CF"], ROCK_RADIUS_M, ROCK_HEIGHT_M),)))
    as_dict = json.loads(json.dumps(result.as_dict()))
    assert as_dict["labels"] == [list(row) for row in CELL_LABELS]
    assert as_dict["occupied"][0][1] is True
    assert sum(v for row in as_dict["occupied"] for v in row) == 1
    rows, cols = ElevationParams().fine_shape
    assert len(as_dict["height_m"]) == rows
    assert all(len(row) == cols for row in as_dict["height_m"])
    flat_heights = [h for row in as_dict["height_m"] for h in row]
    assert None in flat_heights  # no-data cells are null, not NaN (which JSON lacks)
    assert result.height_m.shape == (rows, cols)


def test_bad_frames_are_refused_with_a_reason_and_the_mapper_keeps_working() -> None:
    good = frame_of(Scene(rocks=(Rock(*CELL_CENTRES["MF"], ROCK_RADIUS_M, ROCK_HEIGHT_M),)))
    bad_frames = {
        "must be a 2-D uint8": dataclasses.replace(good, left=good.left.astype(np.float32)),
        "intrinsics say": dataclasses.replace(good, right=good.right[:, :-1]),
        "baseline_m": dataclasses.replace(good, baseline_m=0.0),
        "camera_pose": dataclasses.replace(
            good, camera_pose=dataclasses.replace(good.camera_pose, pitch_rad=math.nan)
        ),
    }
    m = ElevationMapper()
    for reason, frame in bad_frames.items():
        with pytest.raises(ValueError, match=reason):
            m.process(frame)
    assert m.process(good).occupied_labels == ("MF",)


@pytest.mark.parametrize(
    "changes",
    [
        {"num_disparities_px": 50},
        {"block_size_px": 4},
        {"elevation_threshold_m": 0.0},
        {"detection_margin_m": 0.08},
        {"ground_max_slope_rad": 2.0},
    ],
)
def test_invalid_parameters_are_refused(changes: dict[str, float]) -> None:
    with pytest.raises(ValueError, match=next(iter(changes))):
        ElevationParams(**changes)  # type: ignore[arg-type]  # values of mixed types on purpose


# --- obstacle memory -------------------------------------------------------------------


def test_rocks_beside_the_grid_are_remembered_from_the_side_bands() -> None:
    """The cameras see beside the 1 m grid: the rocks 0.68 m left and right come out in
    the side bands (body frame, near their centres) and so in the memory, never in the
    nine cells; the one beyond the far edge does not; flat ground gives nothing there;
    with no side columns the bands are not mapped. Measured cause: marsyard seeds 2 and
    6 at 0.1 m/s, a first right turn into a rock that was only ever seen beside the grid."""
    rocks = (Rock(2.05, 0.0, 0.1, 0.15), Rock(1.55, 0.68, 0.1, 0.15), Rock(1.55, -0.68, 0.1, 0.15))
    frame = frame_of(Scene(rocks=rocks))
    result = mapper().process(frame)
    assert result.occupied_labels == ()
    side = result.side_obstacles_xy
    assert side is not None
    assert len(side) >= 6
    for y_m in (0.68, -0.68):
        near = side[np.hypot(side[:, 0] - 1.55, side[:, 1] - y_m) < 0.12]
        assert len(near) >= 3
    assert np.all(np.abs(side[:, 1]) >= 0.5)
    assert np.all(side[:, 0] <= 1.8)
    body = ObstacleMemory().obstacle_points_body(result)
    assert len(body) == len(side)
    for seed in (3, 11):
        flat = elevation(Scene(), seed).side_obstacles_xy
        assert flat is not None
        assert flat.shape == (0, 2)
    # The side filter is its own: no side cell has more than its 60 fine cells high.
    strict = ElevationMapper(ElevationParams(side_occupied_count_threshold=60)).process(frame)
    assert strict.side_obstacles_xy is not None
    assert strict.side_obstacles_xy.shape == (0, 2)
    assert strict.occupied_labels == ()
    narrow = ElevationMapper(ElevationParams(side_columns=0)).process(frame)
    assert narrow.side_obstacles_xy is not None
    assert narrow.side_obstacles_xy.shape == (0, 2)


def test_the_memory_places_obstacles_in_the_world_and_keeps_only_the_last_maps() -> None:
    """A rock seen in MF from a pose turned 90° left lands at its world position; maps
    without obstacles push it out after ``maps_kept`` of them; free cells' high points
    (under the count threshold) are not obstacles."""
    rock = Rock(*CELL_CENTRES["MF"], ROCK_RADIUS_M, ROCK_HEIGHT_M)
    seen = elevation(Scene(rocks=(rock,)))
    memory = ObstacleMemory(maps_kept=2)
    memory.add(seen, Pose2D(10.0, 5.0, math.pi / 2))
    points = memory.points()
    assert len(points) >= 3
    # Body (1.05, 0) from (10, 5) facing +y is world (10, 6.05).
    centre = points.mean(axis=0)
    assert centre[0] == pytest.approx(10.0, abs=0.05)
    assert centre[1] == pytest.approx(5.0 + CELL_CENTRES["MF"][0], abs=0.08)
    empty = elevation(Scene())
    memory.add(empty, Pose2D(0.0, 0.0, 0.0))
    assert len(memory.points()) == len(points)
    memory.add(empty, Pose2D(0.0, 0.0, 0.0))
    assert len(memory.points()) == 0
    lone = dataclasses.replace(empty, high_fine_cells=np.eye(30, 18, dtype=np.bool_))
    assert memory.obstacle_points_body(lone).shape == (0, 2)  # no occupied cell


def test_the_memory_forgets_what_was_seen_more_than_its_distance_ago() -> None:
    """Maps are kept by travel, not by count alone: a rock seen 3.9 m of driving ago is
    still remembered (the rover dawdled beside it, backing up and turning), one seen
    4.1 m ago is not (the estimate's drift grows with the distance)."""
    rock = Rock(*CELL_CENTRES["MF"], ROCK_RADIUS_M, ROCK_HEIGHT_M)
    seen = elevation(Scene(rocks=(rock,)))
    empty = elevation(Scene())
    memory = ObstacleMemory(keep_distance_m=4.0)
    memory.add(seen, Pose2D(0.0, 0.0, 0.0), odometer_m=10.0)
    count = len(memory.points())
    assert count >= 3
    memory.add(empty, Pose2D(1.0, 0.0, 0.0), odometer_m=13.9)
    assert len(memory.points()) == count
    memory.add(empty, Pose2D(1.0, 0.0, 0.0), odometer_m=14.1)
    assert len(memory.points()) == 0
    with pytest.raises(ValueError, match="keep_distance_m"):
        ObstacleMemory(keep_distance_m=0.0)


def test_the_memory_refuses_a_map_of_another_grid() -> None:
    memory = ObstacleMemory(ElevationParams(fine_cells_per_coarse_x=5))
    with pytest.raises(ValueError, match="fine grid"):
        memory.add(elevation(Scene()), Pose2D(0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="maps_kept"):
        ObstacleMemory(maps_kept=0)


def test_a_rock_just_over_the_obstacle_height_needs_the_detection_margin() -> None:
    """A rock 10 cm tall, 12 cm across in MF: its cap above 8 cm covers two fine cells, so
    without the margin it is no obstacle; with it (points above 5 cm) it is."""
    frame = frame_of(Scene(rocks=(Rock(1.05, 0.0, 0.06, 0.10),)))
    with_margin = mapper().process(frame)
    assert with_margin.occupied_labels == ("MF",)
    no_margin = ElevationMapper(ElevationParams(detection_margin_m=0.0)).process(frame)
    assert no_margin.occupied_labels == ()
    assert with_margin.counts[1, 1] >= 2 * no_margin.counts[1, 1] > 0


def test_cell_distances_give_the_nearest_obstacle_of_the_cells_asked() -> None:
    rock = Rock(0.55, 0.0, ROCK_RADIUS_M, ROCK_HEIGHT_M)
    box = Box(1.55, -0.34, length_m=0.2, width_m=0.2, height_m=0.2)
    result = elevation(Scene(rocks=(rock,), boxes=(box,)))
    assert result.nearest_in_m(("CF",)) == result.nearest_obstacle_m
    far = result.nearest_in_m(("FR", "CR"))
    assert far == pytest.approx(1.55 - 0.1 - 0.30, abs=0.06)
    assert result.nearest_in_m(("CL", "CR")) is None
    assert result.cell_nearest_m is not None
    assert np.isinf(result.cell_nearest_m[~result.occupied]).all()
