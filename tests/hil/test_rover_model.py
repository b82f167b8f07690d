"""The pybullet Rocky 7 (vcan_sim/plant/rover_model.py) behaves like the rover: kinematics,
rocker-bogie climbing, slopes, the differential, slip, determinism.

These drive the physics directly through ``RoverModel`` (the API the emulated ECUs use);
the same behaviours over CAN are the electronics' tests. Each test builds its own small
world (a scenario string) and runs seconds of sim time, at ~100x real time.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt
import pybullet as pb
import pytest

from drivers.rover_config import RoverBusConfig
from pilot.geometry import ROCKY7
from vcan_sim.plant.params import DEFAULT_PARAMS
from vcan_sim.plant.rover_model import RoverModel
from vcan_sim.scenarios.reader import load_scenario, parse_scenario

pytestmark = pytest.mark.sim

CYCLE_S = 0.02
G = DEFAULT_PARAMS.geometry
TORQUE_NM = DEFAULT_PARAMS.wheel_drive.max_wheel_torque_nm
STEER_TORQUE_NM = DEFAULT_PARAMS.steer_drive.max_torque_nm
FLAT = 'name = "flat"\n[terrain]\nextent_m = [-3, -3, 4, 3]\n'


def flat_with(extra: str = "") -> RoverModel:
    return RoverModel.create(parse_scenario(FLAT + extra))


def command(
    model: RoverModel, wheel_rad_s: Sequence[float], steer_rad: Sequence[float] = (0.0, 0.0)
) -> None:
    for i, speed in enumerate(wheel_rad_s):
        model.set_wheel_velocity(i, target_rad_s=speed, max_torque_nm=TORQUE_NM)
    for i, angle in enumerate(steer_rad):
        model.set_steer_position(i, target_rad=angle, max_torque_nm=STEER_TORQUE_NM)


def run(model: RoverModel, duration_s: float) -> npt.NDArray[np.float64]:
    """Step for ``duration_s``; rows of (t, x, y, z, roll, pitch, yaw) after each cycle."""
    rows = []
    for _ in range(round(duration_s / CYCLE_S)):
        model.step(CYCLE_S)
        p = model.truth_pose()
        rows.append((model.sim_time_s, p.x_m, p.y_m, p.z_m, p.roll_rad, p.pitch_rad, p.yaw_rad))
    return np.array(rows)


def arc_setpoints(radius_m: float, speed_m_s: float) -> tuple[list[float], list[float]]:
    """Rocky 7 kinematics (pilot.geometry): centre of rotation at (pivot_x, R) in the body
    frame; front wheels steered so their axles point at it; every wheel's rolling speed
    is the turn rate times its distance to it along its heading. R > 0 turns left."""
    rate = speed_m_s / radius_m
    wheels: list[float] = []
    steers: list[float] = []
    for index in range(6):
        x, y = ROCKY7.wheel_position_m(index)
        if index % 3 == 0:
            dx, dy = x - ROCKY7.pivot_x_m, radius_m - y
            steers.append(math.atan(dx / dy))
            wheels.append(rate * math.copysign(math.hypot(dx, dy), dy) / ROCKY7.wheel_radius_m)
        else:
            wheels.append(rate * (radius_m - y) / ROCKY7.wheel_radius_m)
    return wheels, steers


def fit_circle(x: npt.NDArray[np.float64], y: npt.NDArray[np.float64]) -> float:
    """Radius of the least-squares circle through the points."""
    a = np.stack([x, y, np.ones_like(x)], axis=1)
    c = np.linalg.lstsq(a, -(x * x + y * y), rcond=None)[0]
    return float(math.sqrt(c[0] ** 2 / 4 + c[1] ** 2 / 4 - c[2]))


# ------------------------------------------------------------------------ geometry


def test_geometry_agrees_with_pilot_geometry() -> None:
    assert G.wheel_radius_m == ROCKY7.wheel_radius_m
    assert G.track_m == ROCKY7.track_m
    assert G.wheel_x_m == ROCKY7.wheel_x_m
    assert G.bogie_pivot_x_m == ROCKY7.pivot_x_m
    assert G.steer_limit_rad == ROCKY7.steer_limit_rad
    with flat_with() as model:
        pose = model.truth_pose()
        assert abs(pose.z_m) < 0.005  # body origin on the ground at rest
        for index, (x, y, z) in enumerate(model.wheel_world_positions()):
            bx, by = ROCKY7.wheel_position_m(index)
            assert x - pose.x_m == pytest.approx(bx, abs=0.005)
            assert y - pose.y_m == pytest.approx(by, abs=0.005)
            assert z == pytest.approx(ROCKY7.wheel_radius_m, abs=0.003)
        c, body = model.client_id, model.body_id
        links = range(-1, pb.getNumJoints(body, physicsClientId=c))
        masses = [pb.getDynamicsInfo(body, link, physicsClientId=c)[0] for link in links]
        assert sum(masses) == pytest.approx(15.7)  # paper section 6
        infos = {
            pb.getJointInfo(body, j, physicsClientId=c)[1].decode(): pb.getJointInfo(
                body, j, physicsClientId=c
            )
            for j in range(pb.getNumJoints(body, physicsClientId=c))
        }
        for name in ("steer_LF", "steer_RF"):
            assert (infos[name][8], infos[name][9]) == (-ROCKY7.steer_limit_rad, 1.5)
        bogie_link = infos["bogie_L"][0]
        bogie_x = pb.getLinkState(body, bogie_link, physicsClientId=c)[4][0]
        assert bogie_x - pose.x_m == pytest.approx(ROCKY7.pivot_x_m, abs=0.005)


def test_drive_numbers_agree_with_the_drivers_defaults() -> None:
    drives = DEFAULT_PARAMS.wheel_drive
    assert drives.ticks_per_wheel_rev == RoverBusConfig().encoder_ticks_per_wheel_rev
    assert drives.command_timeout_s == RoverBusConfig().command_timeout_s
    assert DEFAULT_PARAMS.steer_drive.command_timeout_s == RoverBusConfig().command_timeout_s
    assert drives.max_wheel_speed_rad_s < RoverBusConfig().max_wheel_velocity_rad_s


# ------------------------------------------------------------------------ flat ground


def test_straight_at_a_tenth_of_a_metre_per_second() -> None:
    with flat_with() as model:
        command(model, [0.1 / G.wheel_radius_m] * 6)
        track = run(model, 20.0)
    t, x, y = track[:, 0], track[:, 1], track[:, 2]
    settled = t >= 1.0
    speed = np.polyfit(t[settled], x[settled], 1)[0]
    assert speed == pytest.approx(0.1, rel=0.05)
    distance = x[-1] - x[0]
    assert np.max(np.abs(y)) < 0.02 * distance  # within 2 % of straight
    assert abs(track[-1, 6]) < 0.02


@pytest.mark.parametrize("radius_m", [1.0, -1.0, 2.5])
def test_steering_gives_the_turn_radius_of_the_kinematics(radius_m: float) -> None:
    wheels, steers = arc_setpoints(radius_m, 0.1)
    with flat_with() as model:
        command(model, [0.0] * 6, steers)
        run(model, 1.5)  # steer in place first
        assert [model.steer_state(i)[0] for i in range(2)] == pytest.approx(steers, abs=0.01)
        command(model, wheels, steers)
        track = run(model, 25.0)
    yaw = track[:, 6]
    # The reference point of the kinematics: the body point on the line of the centre.
    x = track[:, 1] + ROCKY7.pivot_x_m * np.cos(yaw)
    y = track[:, 2] + ROCKY7.pivot_x_m * np.sin(yaw)
    measured = fit_circle(x[50:], y[50:])
    assert measured == pytest.approx(abs(radius_m), rel=0.10)
    assert np.sign(yaw[-1] - yaw[0]) == np.sign(radius_m)


def test_body_rates_and_gravity_in_body_frame() -> None:
    wheels, steers = arc_setpoints(1.0, 0.1)
    with flat_with() as model:
        command(model, wheels, steers)
        run(model, 5.0)
        yaw0 = model.truth_pose().yaw_rad
        rates = []
        for _ in range(50):
            model.step(CYCLE_S)
            rates.append(model.body_rates_rad_s())
        yaw_rate = (model.truth_pose().yaw_rad - yaw0) / 1.0
        gx, gy, gz = model.gravity_in_body()
    # The gyro's truth is each step's mean rate: summed, it is the turn itself (on flat
    # ground, where the body's z axis is the world's), not a sample of a jittering rate.
    assert np.sum([r[2] for r in rates]) * CYCLE_S == pytest.approx(yaw_rate * 1.0, rel=1e-3)
    assert yaw_rate > 0.05  # turning left
    assert (gx, gy) == pytest.approx((0.0, 0.0), abs=0.05)
    assert gz == pytest.approx(-9.81, abs=0.01)


def test_step_advances_exactly_dt_even_off_the_physics_grid() -> None:
    with flat_with() as model:
        command(model, [0.1 / G.wheel_radius_m] * 6)
        run(model, 1.0)
        x0 = model.truth_pose().x_m
        for _ in range(100):
            model.step(0.015)  # 1.5 physics steps each: cut into two 7.5 ms substeps
        assert model.sim_time_s == pytest.approx(2.5)
        assert model.truth_pose().x_m - x0 == pytest.approx(0.15, rel=0.03)


# ------------------------------------------------------------------ rocker-bogie


def test_climbs_a_step_of_half_a_wheel_diameter_without_flipping() -> None:
    step_m = ROCKY7.wheel_radius_m  # half the wheel diameter
    box = (
        "[[rocks]]\nname = 'step'\nshape = 'box'\nx_m = 1.6\ny_m = 0\n"
        f"size_m = [1.6, 1.6, {step_m}]\n"
    )
    with flat_with(box) as model:
        command(model, [0.05 / G.wheel_radius_m] * 6)
        track = run(model, 40.0)
        wheels_z = [z for _, _, z in model.wheel_world_positions()]
    assert np.max(np.abs(track[:, 4])) < math.radians(10)
    assert np.max(np.abs(track[:, 5])) < math.radians(35)
    assert track[-1, 3] == pytest.approx(step_m, abs=0.005)  # body on the plateau
    assert wheels_z == pytest.approx([step_m + ROCKY7.wheel_radius_m] * 6, abs=0.005)


def test_the_differential_keeps_body_pitch_the_rockers_mean() -> None:
    # A ledge under the left wheels only: the left rocker pitches, the right one counters.
    ledge = "[[rocks]]\nshape = 'box'\nx_m = 1.5\ny_m = 0.2\nsize_m = [0.5, 0.16, 0.05]\n"
    with flat_with(ledge) as model:
        command(model, [0.1 / G.wheel_radius_m] * 6)
        rows = []
        for _ in range(round(20.0 / CYCLE_S)):
            model.step(CYCLE_S)
            left, right = model.rocker_world_pitches_rad()
            rows.append((model.truth_pose().pitch_rad, left, right, *model.rocker_angles_rad()))
    body, left_w, right_w, left_j, right_j = np.array(rows).T
    assert np.max(np.abs(left_j)) > 0.05  # the ledge did move the rockers
    assert np.max(np.abs(body - (left_w + right_w) / 2)) < 0.01
    assert np.max(np.abs(left_j + right_j)) < 0.01  # left = −right relative to the body


def test_fifteen_degree_side_slope_does_not_roll_over() -> None:
    side = "[[terrain.slopes]]\nheading_deg = 90\nangle_deg = 15\nboth_sides = true\n"
    with flat_with(side) as model:
        assert model.roll_pitch_rad()[0] == pytest.approx(math.radians(15), abs=0.01)
        command(model, [0.1 / G.wheel_radius_m] * 6)
        track = run(model, 20.0)
        _, gy, gz = model.gravity_in_body()
    roll = track[:, 4]
    assert np.all(np.abs(roll - math.radians(15)) < math.radians(3))
    assert np.all(np.cos(roll) * np.cos(track[:, 5]) > math.cos(math.radians(20)))
    assert track[-1, 1] > 1.5  # still driving along the slope
    assert gy == pytest.approx(-9.81 * math.sin(math.radians(15)), abs=0.1)
    assert gz == pytest.approx(-9.81 * math.cos(math.radians(15)), abs=0.1)


# ------------------------------------------------------------------------ contact


def test_wedged_under_an_overhang_a_wheel_stalls_at_the_torque_limit() -> None:
    """A rocker-bogie climbs a plain wall (its rear wheels push the front ones up it);
    wedged under an overhang (a box whose bottom is below the wheel tops) it stalls:
    the state the drives' thermal model must heat up in."""
    overhang = (
        "[[rocks]]\nname = 'ledge'\nshape = 'box'\nx_m = 1.2\ny_m = 0\n"
        "size_m = [0.2, 2.0, 0.5]\nbase_m = 0.12\n"
    )
    with flat_with(overhang) as model:
        assert model.contact_with_rocks() == ()
        command(model, [0.1 / G.wheel_radius_m] * 6)
        run(model, 10.0)
        assert model.contact_with_rocks() == (0,)
        stalled = set(range(6))
        for _ in range(round(6.0 / CYCLE_S)):
            model.step(CYCLE_S)
            states = [model.wheel_state(i) for i in range(6)]
            stalled &= {
                i
                for i, (_, velocity, torque) in enumerate(states)
                if abs(velocity) < 0.3 and torque >= 0.95 * TORQUE_NM
            }
        pose = model.truth_pose()
    assert stalled, "no wheel held stalled at its torque limit"
    assert abs(pose.pitch_rad) < math.radians(20)  # wedged, not tipping over
    assert pose.x_m < 0.9  # and going nowhere


def test_wheels_slip_in_sand() -> None:
    """On the sandy ramp the encoders overstate the distance; on firm ground they do not."""
    with RoverModel.create(load_scenario("sand")) as model:
        command(model, [0.1 / G.wheel_radius_m] * 6)
        laps: dict[str, tuple[float, float]] = {}
        marks = {"firm": (0.2, 1.2), "ramp": (5.8, 7.2)}
        start: dict[str, tuple[float, float, float]] = {}
        while model.sim_time_s < 120.0 and len(laps) < len(marks):
            model.step(CYCLE_S)
            p = model.truth_pose()
            wheel = float(np.mean([model.wheel_state(i)[0] for i in range(6)]))
            for name, (x0, x1) in marks.items():
                if name not in start and p.x_m >= x0:
                    start[name] = (p.x_m, p.z_m, wheel)
                if name in start and name not in laps and p.x_m >= x1:
                    sx, sz, sw = start[name]
                    path = math.hypot(p.x_m - sx, p.z_m - sz)
                    laps[name] = (path, (wheel - sw) * G.wheel_radius_m)
    firm_path, firm_rolled = laps["firm"]
    ramp_path, ramp_rolled = laps["ramp"]
    assert 1 - firm_path / firm_rolled == pytest.approx(0.0, abs=0.01)
    assert 0.05 < 1 - ramp_path / ramp_rolled < 0.3


# ----------------------------------------------------------------- terrain, determinism


def test_heightfield_collision_matches_the_height_query() -> None:
    with RoverModel.create(load_scenario("marsyard")) as model:
        terrain = model.terrain
        rng = np.random.default_rng(1)
        starts, ends, expected = [], [], []
        for _ in range(200):
            x, y = rng.uniform(-2.5, 24.5), rng.uniform(-11.5, 11.5)
            starts.append([x, y, 2.0])
            ends.append([x, y, -2.0])
            expected.append(terrain.height_at(x, y))
        hits = pb.rayTestBatch(starts, ends, physicsClientId=model.client_id)
        ground = [
            (hit[3][2], e)
            for hit, e in zip(hits, expected, strict=True)
            if hit[0] == terrain.ground_body
        ]
    assert len(ground) > 150  # most rays miss the rocks
    assert max(abs(h - e) for h, e in ground) < 0.01
    assert np.ptp([e for _, e in ground]) > 0.03  # the ground really is rough


def test_same_scenario_and_commands_give_identical_truth() -> None:
    def trajectory() -> npt.NDArray[np.float64]:
        with RoverModel.create(load_scenario("marsyard")) as model:
            rows = []
            for k in range(750):  # 15 s with a turn and a straight
                wheels, steers = arc_setpoints(1.5 if k < 400 else 1e6, 0.1)
                command(model, wheels, steers)
                model.step(CYCLE_S)
                p = model.truth_pose()
                rows.append((p.x_m, p.y_m, p.z_m, p.roll_rad, p.pitch_rad, p.yaw_rad))
            return np.array(rows)

    first, second = trajectory(), trajectory()
    assert np.ptp(first[:, 5]) > 0.3  # it did turn
    np.testing.assert_array_equal(first, second)
