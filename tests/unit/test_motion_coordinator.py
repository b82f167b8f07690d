"""Wheel coordination: one centre of rotation, the commanded motion, limits, rate limits.

Every check here reads the ``Setpoints`` alone and reconstructs the geometry from them
(centre of rotation from the front steering, yaw rate from the non-steered wheels), so it
does not trust the coordinator's own equations.
"""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pilot.geometry import ROCKY7, RoverGeometry
from pilot.motion import BodyMotion, WheelCoordinator, WheelLimits, curvature_limit_1_m
from pilot.types import Setpoints

DT_S = 0.02
G = ROCKY7
PIVOT = G.pivot_x_m
FRONT_X = G.wheel_x_m[0]
HALF = G.track_m / 2.0
R = G.wheel_radius_m


def body_from_unsteered(sp: Setpoints) -> tuple[float, float]:
    """(reference speed, yaw rate) from the middle and rear wheels; checks they agree."""
    w = sp.wheel_velocity_rad_s
    assert w[1] == pytest.approx(w[2], abs=1e-9)  # LM and LR roll alike
    assert w[4] == pytest.approx(w[5], abs=1e-9)  # RM and RR roll alike
    left, right = w[1] * R, w[4] * R
    return 0.5 * (left + right), (right - left) / G.track_m


def assert_one_centre_of_rotation(sp: Setpoints) -> None:
    """Every wheel's velocity is that of one rigid motion about a point on x = pivot."""
    speed, yaw_rate = body_from_unsteered(sp)
    for steer, (wheel, y) in enumerate(((0, HALF), (3, -HALF))):
        # Rigid-body velocity of the front wheel centre for (speed, yaw rate) about the pivot line.
        vx, vy = speed - yaw_rate * y, yaw_rate * (FRONT_X - PIVOT)
        rim = sp.wheel_velocity_rad_s[wheel] * R
        delta = sp.steer_angle_rad[steer]
        assert rim * math.cos(delta) == pytest.approx(vx, abs=1e-9)
        assert rim * math.sin(delta) == pytest.approx(vy, abs=1e-9)
    # The two steering axles meet on the pivot line (or are both straight).
    d_left, d_right = sp.steer_angle_rad
    if abs(d_left) < 1e-12 or abs(d_right) < 1e-12:
        assert abs(d_left) < 1e-9
        assert abs(d_right) < 1e-9
    else:
        y_left = HALF + (FRONT_X - PIVOT) / math.tan(d_left)
        y_right = -HALF + (FRONT_X - PIVOT) / math.tan(d_right)
        assert y_left == pytest.approx(y_right, rel=1e-9, abs=1e-9)
        if abs(yaw_rate) > 1e-9:
            assert speed / yaw_rate == pytest.approx(y_left, rel=1e-6, abs=1e-6)


def settle(c: WheelCoordinator, motion: BodyMotion, cycles: int = 400) -> Setpoints:
    sp = c.setpoints(motion, dt_s=DT_S, drive_enabled=True)
    for _ in range(cycles):
        sp = c.setpoints(motion, dt_s=DT_S, drive_enabled=True)
    return sp


@pytest.mark.parametrize(
    ("speed", "curvature"),
    [(0.1, 0.0), (0.1, 1.0), (0.1, -2.5), (-0.08, 1.5), (0.05, 4.0), (-0.1, -3.0)],
)
def test_settled_setpoints_realise_the_command(speed: float, curvature: float) -> None:
    c = WheelCoordinator()
    sp = settle(c, BodyMotion(speed, curvature))
    assert_one_centre_of_rotation(sp)
    assert c.applied.speed_m_s == pytest.approx(speed)
    assert c.applied.curvature_1_m == pytest.approx(curvature)
    # Expected values from the centre of rotation C = (pivot, 1/k), worked independently.
    yaw_rate = speed * curvature
    centre_y = 1.0 / curvature if curvature else math.inf
    for i in range(6):
        x, y = G.wheel_position_m(i)
        if curvature == 0.0:
            expected = speed / R
        elif i in (0, 3):  # steered: speed = |w| * distance to C, sign of travel
            expected = math.copysign(abs(yaw_rate) * math.hypot(x - PIVOT, y - centre_y), speed) / R
        else:  # not steered: the rolling (x) component only
            expected = yaw_rate * (centre_y - y) / R
        assert sp.wheel_velocity_rad_s[i] == pytest.approx(expected, abs=1e-9)
    assert body_from_unsteered(sp)[1] == pytest.approx(yaw_rate, abs=1e-9)


def test_curvature_is_clipped_to_the_steering_limit() -> None:
    c = WheelCoordinator()
    for sign in (1.0, -1.0):
        c.reset()
        sp = settle(c, BodyMotion(0.05, sign * 50.0))
        assert c.applied.curvature_1_m == pytest.approx(sign * curvature_limit_1_m(G))
        inner = 0 if sign > 0 else 1
        assert sp.steer_angle_rad[inner] == pytest.approx(sign * G.steer_limit_rad)
        assert abs(sp.steer_angle_rad[1 - inner]) < G.steer_limit_rad
        assert_one_centre_of_rotation(sp)


def test_speed_limit_slows_the_body_and_keeps_the_path() -> None:
    limits = WheelLimits(max_wheel_speed_rad_s=2.0)
    c = WheelCoordinator(limits=limits)
    sp = settle(c, BodyMotion(1.0, 2.0))
    assert max(abs(w) for w in sp.wheel_velocity_rad_s) == pytest.approx(2.0)
    assert c.applied.curvature_1_m == pytest.approx(2.0)  # path kept, speed reduced
    assert c.applied.speed_m_s < 1.0
    assert_one_centre_of_rotation(sp)


def test_reversing_turns_the_other_way_for_the_same_curvature() -> None:
    c = WheelCoordinator()
    sp = settle(c, BodyMotion(-0.1, 1.0))
    assert all(w < 0.0 for w in sp.wheel_velocity_rad_s)
    assert sp.steer_angle_rad[0] > 0.0  # steered left
    assert sp.steer_angle_rad[1] > 0.0
    assert body_from_unsteered(sp)[1] == pytest.approx(-0.1)  # clockwise
    assert_one_centre_of_rotation(sp)


def test_disabled_drives_get_zero_velocity_and_restart_from_rest() -> None:
    c = WheelCoordinator()
    turning = settle(c, BodyMotion(0.1, 2.0))
    off = c.setpoints(BodyMotion(0.1, 2.0), dt_s=DT_S, drive_enabled=False)
    assert not off.drive_enabled
    assert off.wheel_velocity_rad_s == (0.0,) * 6
    assert off.steer_angle_rad == turning.steer_angle_rad  # held, no jump on re-enable
    on = c.setpoints(BodyMotion(0.1, 2.0), dt_s=DT_S, drive_enabled=True)
    step = c.limits.max_wheel_accel_rad_s2 * DT_S
    assert max(abs(w) for w in on.wheel_velocity_rad_s) <= step + 1e-12
    assert_one_centre_of_rotation(on)


def test_bad_arguments_are_refused() -> None:
    c = WheelCoordinator()
    for dt in (0.0, -0.02, math.nan, math.inf):
        with pytest.raises(ValueError, match="dt_s"):
            c.setpoints(BodyMotion(0.1, 0.0), dt_s=dt, drive_enabled=True)
    with pytest.raises(ValueError, match="finite"):
        BodyMotion(math.nan, 0.0)
    with pytest.raises(ValueError, match="finite"):
        BodyMotion(0.1, math.inf)
    with pytest.raises(ValueError, match="positive"):
        WheelLimits(max_steer_rate_rad_s=0.0)
    with pytest.raises(ValueError, match="steering limit"):
        WheelCoordinator(RoverGeometry(steer_limit_rad=math.pi / 2.0))


motions = st.builds(
    BodyMotion,
    st.floats(-0.4, 0.4, allow_nan=False),
    st.one_of(st.floats(-8.0, 8.0, allow_nan=False), st.sampled_from([0.0, 50.0, -50.0])),
)


@settings(max_examples=60, deadline=None)
@given(
    commands=st.lists(
        st.tuples(motions, st.integers(1, 40), st.booleans()), min_size=1, max_size=12
    ),
    limits=st.builds(
        WheelLimits,
        st.floats(0.5, 6.0),
        st.floats(0.2, 8.0),
        st.floats(0.1, 3.0),
    ),
)
def test_every_cycle_is_consistent_and_within_limits(
    commands: list[tuple[BodyMotion, int, bool]], limits: WheelLimits
) -> None:
    """Random command sequences (including enable/disable): each cycle's setpoints keep
    one centre of rotation and respect the velocity, angle and rate limits."""
    c = WheelCoordinator(limits=limits)
    previous = Setpoints((0.0,) * 6, (0.0, 0.0), drive_enabled=True)
    for motion, cycles, enabled in commands:
        for _ in range(cycles):
            sp = c.setpoints(motion, dt_s=DT_S, drive_enabled=enabled)
            assert all(
                abs(w) <= limits.max_wheel_speed_rad_s + 1e-9 for w in sp.wheel_velocity_rad_s
            )
            assert all(abs(d) <= G.steer_limit_rad + 1e-12 for d in sp.steer_angle_rad)
            for d, d0 in zip(sp.steer_angle_rad, previous.steer_angle_rad, strict=True):
                assert abs(d - d0) <= limits.max_steer_rate_rad_s * DT_S + 1e-9
            if enabled:
                w0s = previous.wheel_velocity_rad_s if previous.drive_enabled else (0.0,) * 6
                for w, w0 in zip(sp.wheel_velocity_rad_s, w0s, strict=True):
                    assert abs(w - w0) <= limits.max_wheel_accel_rad_s2 * DT_S + 1e-9
                assert_one_centre_of_rotation(sp)
            previous = sp


@pytest.mark.parametrize("dt_s", [0.5, 2.0, 10.0])
def test_long_cycles_reach_the_command_in_one_step(dt_s: float) -> None:
    """A cycle long enough for every rate limit: the command (clipped) is applied at once."""
    for curvature in (3.0, -50.0):
        c = WheelCoordinator()
        sp = c.setpoints(BodyMotion(0.1, curvature), dt_s=dt_s, drive_enabled=True)
        expected = max(-curvature_limit_1_m(G), min(curvature_limit_1_m(G), curvature))
        if dt_s >= 2.0:
            assert c.applied.curvature_1_m == pytest.approx(expected)
        assert abs(c.applied.curvature_1_m) <= curvature_limit_1_m(G) + 1e-12
        assert all(abs(d) <= G.steer_limit_rad for d in sp.steer_angle_rad)
        assert_one_centre_of_rotation(sp)


def test_a_held_command_is_reached_within_the_rate_limits() -> None:
    """From rest to (0.1 m/s, 2 /m): steering 1 rad/s and accel 4 rad/s^2 -> under 2 s."""
    c = WheelCoordinator()
    target = BodyMotion(0.1, 2.0)
    for _ in range(int(2.0 / DT_S)):
        c.setpoints(target, dt_s=DT_S, drive_enabled=True)
    assert c.applied.speed_m_s == pytest.approx(0.1)
    assert c.applied.curvature_1_m == pytest.approx(2.0)
