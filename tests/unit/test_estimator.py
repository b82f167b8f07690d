"""Position estimator (paper §3) on synthetic sensor streams with known truth.

The streams are generated here from first principles, independently of the estimator's
own formulas: a rigid body whose reference point (on the pivot line) moves at a commanded
speed while the body turns; every wheel's contact point velocity is the rigid-body one,
the front wheels are steered along theirs, and each encoder counts the projection on its
rolling direction (quantised to the plant's 9,600 ticks a turn). On a planar slope the body
frame follows the ground normal and the heading; the gyro reads the true body rates
(from the change of the attitude matrix) plus bias, bias random walk and white noise with
the plant's gyro figures, the tilt is the true roll and pitch plus noise.

Slip, as the paper says odometry suffers it: in every turn sharper than 3.3 m radius the
rover turns 10 % less than its wheels and steering say (skid), and one wheel at a time
spins 25 % faster than the ground it covers (a different wheel every episode).

The gyro: bias 0.5 °/s on z (the brief), white noise 0.0009 rad/s/√Hz (the plant's, ~Fig. 4
of the paper), bias random walk 2e-5 rad/s/√s, a tenth of the plant's 2e-4: with the
plant's figure the bias wanders by ~0.2 °/s over a 20 m run and drifts unobservably during
the turns, which alone costs ~1–3 % of the distance whatever the estimator does
(``docs/estimator.md`` has the numbers).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field

import numpy as np
import pytest

from pilot import events as pilot_events
from pilot.estimation import EstimatorOutput, EstimatorParams, PositionEstimator
from pilot.geometry import ROCKY7, WHEEL_NAMES
from pilot.types import ImuSample, Pose2D, Samples, SteerSample, WheelSample

DT_S = 0.02
TICKS_PER_REV = 9600


@dataclass(frozen=True, slots=True)
class Segment:
    """Drive ``duration_s`` at ``speed_m_s`` (reference point, along the ground) while the
    heading is commanded to change at ``heading_rate_rad_s``."""

    duration_s: float
    speed_m_s: float
    heading_rate_rad_s: float = 0.0


@dataclass(frozen=True, slots=True)
class World:
    """Everything about the synthetic run that is not the path."""

    seed: int = 1
    gyro_bias_rad_s: tuple[float, float, float] = (0.003, -0.002, math.radians(0.5))
    gyro_noise_density_rad_s_sqrt_hz: float = 0.0009
    gyro_bias_walk_rad_s_sqrt_s: float = 2.0e-5
    tilt_noise_rad: float = 0.002
    turn_slip: float = 0.10
    slip_above_curvature_1_m: float = 0.3
    slipping_wheel_excess: float = 0.25
    slip_episode_s: float = 3.0
    wheel_noise: float = 0.02
    slope_x: float = 0.0
    slope_y: float = 0.0
    stuck_wheel: int | None = None
    gyro_bias_step_rad_s: float = 0.0
    gyro_bias_step_at_s: float = math.inf
    stuck_from_s: float = 0.0
    speed_ramp_m_s2: float = 0.2
    heading_ramp_rad_s2: float = 0.2
    straight_drift_rad_s: float = 0.0
    drift_seen_by_wheels: float = 1.0
    spins: tuple[tuple[float, float, float], ...] = ()
    """(start s, duration s, yaw rate rad/s): the rover spun by the ground (a rock under
    one side) while its wheels roll as commanded, so they do not see it."""


@dataclass(slots=True)
class Step:
    """One cycle of the stream: what the estimator gets and the truth at its end."""

    now_s: float
    samples: Samples
    steer_angles_rad: tuple[float, float]
    truth: Pose2D
    truth_distance_m: float
    gyro_bias_z_rad_s: float
    heading_rate_rad_s: float


Vec3 = tuple[float, float, float]


def _unit(v: Vec3) -> Vec3:
    n = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    return v[0] / n, v[1] / n, v[2] / n


def _cross(a: Vec3, b: Vec3) -> Vec3:
    return a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]


def _dot(a: Vec3, b: Vec3) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def attitude(heading_rad: float, slope_x: float, slope_y: float) -> tuple[Vec3, Vec3, Vec3]:
    """Body axes x, y, z (world coordinates) on the plane z = slope_x·x + slope_y·y with
    the given horizontal heading: z is the plane's normal, x the in-plane direction whose
    horizontal projection points along the heading."""
    c, s = math.cos(heading_rad), math.sin(heading_rad)
    x_axis = _unit((c, s, slope_x * c + slope_y * s))
    z_axis = _unit((-slope_x, -slope_y, 1.0))
    return x_axis, _cross(z_axis, x_axis), z_axis


def roll_pitch(axes: tuple[Vec3, Vec3, Vec3]) -> tuple[float, float]:
    """Roll (right side down +) and pitch (nose down +) of yaw-pitch-roll Euler angles:
    from the third row of the rotation matrix whose columns are the body axes."""
    x_axis, y_axis, z_axis = axes
    return math.atan2(y_axis[2], z_axis[2]), -math.asin(x_axis[2])


def body_rates(before: tuple[Vec3, Vec3, Vec3], after: tuple[Vec3, Vec3, Vec3]) -> Vec3:
    """Body rates (p, q, r) of the rotation from ``before`` to ``after`` over DT_S. On a
    planar slope the body only turns about the plane normal, so p = q = 0 and r is the
    signed angle between the two x axes about that normal."""
    normal = before[2]
    angle = math.atan2(_dot(_cross(before[0], after[0]), normal), _dot(before[0], after[0]))
    return 0.0, 0.0, angle / DT_S


def ramp(current: float, target: float, max_step: float) -> float:
    return current + max(-max_step, min(max_step, target - current))


@dataclass(slots=True)
class _Plant:
    world: World
    rng: np.random.Generator = field(init=False)
    heading_rad: float = 0.0
    x_m: float = 0.0
    y_m: float = 0.0
    speed_m_s: float = 0.0
    heading_rate_rad_s: float = 0.0
    distance_m: float = 0.0
    wheel_rad: list[float] = field(default_factory=lambda: [0.0] * 6)
    steer_rad: list[float] = field(default_factory=lambda: [0.0, 0.0])
    bias: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        self.rng = np.random.default_rng(self.world.seed)
        self.bias = np.array(self.world.gyro_bias_rad_s, dtype=float)


def stream(path: Sequence[Segment], world: World = World()) -> Iterator[Step]:
    """The cycles of driving ``path`` in ``world``, starting at the origin, heading 0."""
    w = world
    plant = _Plant(w)
    rng = plant.rng
    g = ROCKY7
    wheel_xy = [g.wheel_position_m(i) for i in range(6)]
    ahead_m = -g.pivot_x_m
    now_s = 0.0
    slipping_wheel = -1
    for segment in path:
        for _ in range(round(segment.duration_s / DT_S)):
            now_s += DT_S
            plant.speed_m_s = ramp(plant.speed_m_s, segment.speed_m_s, w.speed_ramp_m_s2 * DT_S)
            plant.heading_rate_rad_s = ramp(
                plant.heading_rate_rad_s, segment.heading_rate_rad_s, w.heading_ramp_rad_s2 * DT_S
            )
            v, commanded_rate = plant.speed_m_s, plant.heading_rate_rad_s
            sharp = abs(commanded_rate) > w.slip_above_curvature_1_m * abs(v)
            true_rate = commanded_rate * (1.0 - w.turn_slip) if sharp else commanded_rate
            drift = w.straight_drift_rad_s if commanded_rate == 0.0 and v > 0.0 else 0.0
            spin = sum(r for t0, d, r in w.spins if t0 <= now_s < t0 + d) if v else 0.0
            true_rate += drift + spin

            rot0 = attitude(plant.heading_rad, w.slope_x, w.slope_y)
            mid_heading = plant.heading_rad + 0.5 * true_rate * DT_S
            rot_mid = attitude(mid_heading, w.slope_x, w.slope_y)
            plant.heading_rad += true_rate * DT_S
            rot1 = attitude(plant.heading_rad, w.slope_x, w.slope_y)
            rates = body_rates(rot0, rot1)
            roll, pitch = roll_pitch(rot_mid)
            horizontal = v * DT_S * math.cos(pitch)
            plant.x_m += horizontal * math.cos(mid_heading)
            plant.y_m += horizontal * math.sin(mid_heading)
            plant.distance_m += abs(v) * DT_S

            # What the wheels and steering do: the commanded motion, without the skid; a
            # drift while steered straight is rolled by the wheels (left/right unequal),
            # as far as ``drift_seen_by_wheels`` says, and not by the steering.
            drift_body = drift * rates[2] / true_rate if true_rate else 0.0
            spin_body = spin * rates[2] / true_rate if true_rate else 0.0
            body_rate_cmd = rates[2] - drift_body - spin_body
            body_rate_cmd = body_rate_cmd / (1.0 - w.turn_slip) if sharp else body_rate_cmd
            rolled_rate = body_rate_cmd + w.drift_seen_by_wheels * drift_body
            if int(now_s / w.slip_episode_s) % 2 == 1:
                if slipping_wheel < 0:
                    slipping_wheel = int(rng.integers(0, 6))
            else:
                slipping_wheel = -1
            for i, (x_i, y_i) in enumerate(wheel_xy):
                vx = v - rolled_rate * y_i
                vy = rolled_rate * (x_i - g.pivot_x_m)
                if i in (0, 3):
                    sx = v - body_rate_cmd * y_i
                    sy = body_rate_cmd * (x_i - g.pivot_x_m)
                    if math.hypot(sx, sy) > 1e-9:
                        plant.steer_rad[0 if i == 0 else 1] = (
                            math.atan(sy / sx) if abs(sx) > 1e-9 else math.copysign(math.pi / 2, sy)
                        )
                    delta = plant.steer_rad[0 if i == 0 else 1]
                    rolled = vx * math.cos(delta) + vy * math.sin(delta)
                else:
                    rolled = vx
                rolled *= DT_S * (1.0 + w.wheel_noise * rng.standard_normal())
                if i == slipping_wheel and sharp:
                    rolled *= 1.0 + w.slipping_wheel_excess
                if w.stuck_wheel == i and now_s >= w.stuck_from_s:
                    rolled = 0.0
                plant.wheel_rad[i] += rolled / g.wheel_radius_m

            sigma = w.gyro_noise_density_rad_s_sqrt_hz / math.sqrt(DT_S)
            plant.bias += w.gyro_bias_walk_rad_s_sqrt_s * math.sqrt(DT_S) * rng.standard_normal(3)
            if now_s - DT_S < w.gyro_bias_step_at_s <= now_s:
                plant.bias[2] += w.gyro_bias_step_rad_s
            gyro = np.array(rates) + plant.bias + sigma * rng.standard_normal(3)
            gyro = np.round(gyro / 1e-4) * 1e-4
            tick_rad = 2.0 * math.pi / TICKS_PER_REV
            wheels = tuple(
                WheelSample(position_rad=math.floor(a / tick_rad) * tick_rad, velocity_rad_s=0.0)
                for a in plant.wheel_rad
            )
            steer = (round(plant.steer_rad[0], 4), round(plant.steer_rad[1], 4))
            imu = ImuSample(
                rate_x_rad_s=float(gyro[0]),
                rate_y_rad_s=float(gyro[1]),
                rate_z_rad_s=float(gyro[2]),
                roll_rad=roll + w.tilt_noise_rad * float(rng.standard_normal()),
                pitch_rad=pitch + w.tilt_noise_rad * float(rng.standard_normal()),
            )
            samples = Samples(
                cycle=round(now_s / DT_S),
                wheels=wheels,
                steers=(SteerSample(steer[0]), SteerSample(steer[1])),
                imu=imu,
            )
            _, end_pitch = roll_pitch(rot1)
            offset = ahead_m * math.cos(end_pitch)
            truth = Pose2D(
                plant.x_m + offset * math.cos(plant.heading_rad),
                plant.y_m + offset * math.sin(plant.heading_rad),
                math.atan2(math.sin(plant.heading_rad), math.cos(plant.heading_rad)),
            )
            yield Step(
                now_s=now_s,
                samples=samples,
                steer_angles_rad=steer,
                truth=truth,
                truth_distance_m=plant.distance_m,
                gyro_bias_z_rad_s=float(plant.bias[2]),
                heading_rate_rad_s=true_rate,
            )


def run(steps: Sequence[Step], params: EstimatorParams | None = None) -> list[EstimatorOutput]:
    estimator = PositionEstimator(ROCKY7, params)
    estimator.reset(Pose2D(-ROCKY7.pivot_x_m, 0.0, 0.0))
    return [
        estimator.update(
            now_s=s.now_s, dt_s=DT_S, samples=s.samples, steer_angles_rad=s.steer_angles_rad
        )
        for s in steps
    ]


def position_error_m(output: EstimatorOutput, step: Step) -> float:
    return math.hypot(output.pose.x_m - step.truth.x_m, output.pose.y_m - step.truth.y_m)


V = 0.1
"""The paper's speed (10 cm/s)."""

TWENTY_METRES: tuple[Segment, ...] = (
    Segment(15.0, 0.0),
    Segment(30.0, V),
    Segment(math.radians(90) / 0.1, V, 0.1),  # left 90° at 1 m radius (5.7 °/s)
    Segment(30.0, V),
    Segment(30.0, V, 0.01),  # a slow drift of 17° (0.57 °/s): odometry's regime
    Segment(math.radians(135) / 0.12, V, -0.12),  # right 135°
    Segment(25.0, V),
    Segment(math.radians(60) / 0.1, V, 0.1),  # left 60°
    Segment(25.0, V),
    Segment(math.radians(45) / 0.15, V, -0.15),  # right 45° at 0.67 m radius
    Segment(14.0, V),
    Segment(3.0, 0.0),
)


def twenty_metres(world: World) -> list[Step]:
    return list(stream(TWENTY_METRES, world))


ENCODERS_ONLY = EstimatorParams(heading_source="odometry")
GYRO_ONLY = EstimatorParams(heading_source="gyro", update_bias_while_straight=False)
"""The gyro-only baseline: gyro heading throughout, its bias from the initial rest only."""


def test_twenty_metres_with_turns_within_one_percent_and_better_than_either_source() -> None:
    """Five runs (different noise, slip episodes and bias walk): the blended runs end
    within 1 % of the distance RMS (each within 1.25 %) and each beats encoders-only on
    the same data; against gyro-only the comparison is over the five runs (RMS), because
    a single gyro-only run can be lucky: its error is set by how well the bias happened
    to be measured at rest. (The odometric turn includes the wheels' left/right
    difference, which this world's 2 % white noise per wheel and cycle makes a random
    walk of ~0.5° over the run: the price of seeing the yaw the steering does not make,
    ``test_a_slow_yaw_the_wheels_roll_is_heading_not_gyro_bias``.)"""
    e_blend, e_enc, e_gyro = [], [], []
    for seed in range(1, 6):
        steps = twenty_metres(World(seed=seed))
        travelled = steps[-1].truth_distance_m
        assert 19.5 < travelled < 21.0
        blended = run(steps)[-1]
        e_blend.append(position_error_m(blended, steps[-1]))
        e_enc.append(position_error_m(run(steps, ENCODERS_ONLY)[-1], steps[-1]))
        e_gyro.append(position_error_m(run(steps, GYRO_ONLY)[-1], steps[-1]))
        assert e_blend[-1] <= 0.0125 * travelled, (seed, e_blend[-1])
        assert e_blend[-1] < e_enc[-1], (seed, e_blend[-1], e_enc[-1])
        # The distance is the ground's, not the slipping wheel's.
        assert blended.distance_m == pytest.approx(travelled, rel=0.005)
        assert abs(blended.pose.heading_rad - steps[-1].truth.heading_rad) < math.radians(1.5)

    def rms(values: list[float]) -> float:
        return math.sqrt(sum(v * v for v in values) / len(values))

    assert rms(e_blend) <= 0.01 * 20.5, e_blend
    assert rms(e_blend) < 0.5 * rms(e_gyro), (e_blend, e_gyro)
    assert rms(e_blend) < 0.2 * rms(e_enc), (e_blend, e_enc)


def test_heading_sources_follow_the_turn_rate() -> None:
    steps = twenty_metres(World(seed=4))
    outputs = run(steps)
    rates = np.abs([s.heading_rate_rad_s for s in steps])
    settled = 100  # 2 s at a steady rate, past the gyro rate filter's lag
    fast = [
        outputs[k].gyro_weight
        for k in range(settled, len(steps))
        if rates[k - settled : k + 1].min() > math.radians(4.5)
    ]
    slow = [
        outputs[k].gyro_weight
        for k in range(settled, len(steps))
        if rates[k - settled : k + 1].max() < math.radians(1.5)
    ]
    assert len(fast) > 2000
    assert len(slow) > 5000
    assert min(fast) == 1.0
    assert max(slow) == 0.0
    for o in outputs:
        assert o.gyro_weight + o.odometry_weight == pytest.approx(1.0)


def test_gyro_bias_converges_at_rest_and_tracks_while_driving_straight() -> None:
    world = World(seed=5)
    steps = twenty_metres(world)
    outputs = run(steps)
    true_bias = world.gyro_bias_rad_s[2]
    end_of_rest = next(i for i, s in enumerate(steps) if s.now_s >= 15.0)
    assert outputs[0].gyro_bias_rad_s == pytest.approx(0.0, abs=1e-3)  # nothing known yet
    assert any(o.bias_update == "rest" for o in outputs[:end_of_rest])
    assert outputs[end_of_rest].gyro_bias_rad_s == pytest.approx(
        steps[end_of_rest].gyro_bias_z_rad_s, abs=math.radians(0.03)
    )
    assert abs(outputs[end_of_rest].gyro_bias_rad_s - true_bias) < math.radians(0.05)
    # While driving: straight updates keep following the random walk of the bias.
    assert sum(o.bias_update == "straight" for o in outputs) * DT_S > 60.0
    late = [
        abs(o.gyro_bias_rad_s - s.gyro_bias_z_rad_s)
        for o, s in zip(outputs, steps, strict=True)
        if s.now_s > 60.0
    ]
    assert max(late) < math.radians(0.06)
    # Without the straight-driving updates the estimate stays where the rest left it.
    frozen = run(steps, GYRO_ONLY)
    assert frozen[-1].gyro_bias_rad_s == pytest.approx(
        frozen[end_of_rest].gyro_bias_rad_s, abs=1e-4
    )


def test_a_gyro_bias_step_is_reacquired_and_reported() -> None:
    """The z bias jumps by 6 °/s (beyond the gate) while driving straight. The gyro's
    phantom 6 °/s is not a turn (the wheels say the turn is slow, and the gyro disagrees
    with them beyond any skid): for the 3 s the gate holds while moving the heading is
    odometry's, then the bias restarts from the mean of the new readings."""
    world = World(seed=16, gyro_bias_step_rad_s=math.radians(6.0), gyro_bias_step_at_s=30.0)
    steps = twenty_metres(world)
    outputs = run(steps)
    events = [e for o in outputs for e in o.events]
    assert [e.kind for e in events] == ["estimator.gyro_bias_reacquired"]
    assert events[0].severity == pilot_events.GYRO_BIAS_REACQUIRED.severity
    assert 32.9 < events[0].time_s < 34.0
    at_45_s = next(k for k, s in enumerate(steps) if s.now_s >= 45.0)
    assert outputs[at_45_s].gyro_bias_rad_s == pytest.approx(
        steps[at_45_s].gyro_bias_z_rad_s, abs=math.radians(0.05)
    )
    heading_error = outputs[at_45_s].pose.heading_rad - steps[at_45_s].truth.heading_rad
    assert abs(heading_error) < math.radians(0.5)
    assert position_error_m(outputs[-1], steps[-1]) <= 0.01 * steps[-1].truth_distance_m


def test_a_gyro_bias_step_in_a_fast_turn_is_reacquired_without_losing_the_heading() -> None:
    """The z bias jumps by 6 °/s in the middle of the 90° turn at 5.7 °/s, where the
    heading is the gyro's. The gyro then disagrees with the odometry by more than skid
    can explain (the allowance grows with the turn rate), so it is suspect at once: the
    heading is odometry's (10 % skid) until the step is reacquired 3 s later, from
    readings that carry the turn's skid. The rest of the turn (32°) is therefore flown
    on a heading off by the skid, the price of a step in a turn: a tenth of the 32°, and
    the first straight leg puts the bias right."""
    world = World(seed=17, gyro_bias_step_rad_s=math.radians(6.0), gyro_bias_step_at_s=55.0)
    steps = twenty_metres(world)
    assert abs(steps[round(55.0 / DT_S)].heading_rate_rad_s) > math.radians(4.5)
    outputs = run(steps)
    events = [e for o in outputs for e in o.events]
    assert [e.kind for e in events] == ["estimator.gyro_bias_reacquired"]
    assert 57.9 < events[0].time_s < 59.0
    after = next(k for k, o in enumerate(outputs) if o.events)
    assert outputs[after].bias_update == "turning"
    # Off by about the skid's share of the turn rate (0.57 °/s), plus noise.
    assert outputs[after].gyro_bias_rad_s == pytest.approx(
        steps[after].gyro_bias_z_rad_s, abs=math.radians(0.8)
    )
    at_90_s = next(k for k, s in enumerate(steps) if s.now_s >= 90.0)
    # 30 s of straight samples, averaged with the 3 s window that carried the skid.
    assert outputs[at_90_s].gyro_bias_rad_s == pytest.approx(
        steps[at_90_s].gyro_bias_z_rad_s, abs=math.radians(0.1)
    )
    heading_error = outputs[at_90_s].pose.heading_rad - steps[at_90_s].truth.heading_rad
    assert abs(heading_error) < 0.15 * math.radians(32.0)
    assert position_error_m(outputs[-1], steps[-1]) <= 0.05 * steps[-1].truth_distance_m


def test_spins_the_wheels_do_not_see_are_taken_from_the_gyro() -> None:
    """Steered straight over rough ground, a rock under one side spins the rover by
    3–6 °/s for 0.5–1.6 s at a time while every wheel rolls as commanded (marsyard seed 8:
    12° of heading lost in 10 s, 2 m after 20 m). The gyro and the wheels disagree beyond
    the gyro's noise for less than ``slip_max_s``: slip, so the gyro's yaw is kept, and
    the heading stays within a degree; the former design (``slip_max_s`` 0) followed the
    wheels and lost the spins' 10°. A spin beyond the bias gate is not a bias step either:
    no event."""
    spins = ((40.0, 1.0, -0.07), (45.0, 0.8, 0.05), (52.0, 1.6, -0.08), (60.0, 0.5, -0.06))
    net_rad = sum(d * r for _, d, r in spins)
    assert math.degrees(net_rad) < -9.0
    for seed in (1, 2):
        world = World(seed=seed, spins=spins)
        steps = list(stream(STRAIGHT_200_M_S, world))
        travelled = steps[-1].truth_distance_m
        out = run(steps)
        assert all(not o.events for o in out)
        heading_error = out[-1].pose.heading_rad - steps[-1].truth.heading_rad
        assert abs(heading_error) < math.radians(1.0), seed
        # The same ground without spins ends 0.1 m off (2 % wheel noise): within 1.5 %.
        assert position_error_m(out[-1], steps[-1]) <= 0.015 * travelled, seed
        former = run(steps, EstimatorParams(slip_max_s=0.0))[-1]
        assert former.pose.heading_rad - steps[-1].truth.heading_rad > 0.9 * -net_rad
        assert position_error_m(former, steps[-1]) > 5 * position_error_m(out[-1], steps[-1])


def test_a_disagreement_that_lasts_is_not_slip() -> None:
    """A z bias step of 2 °/s, under the 3 °/s gate, while driving straight: the gyro and
    the wheels disagree beyond the slip threshold, but for longer than ``slip_max_s``, so
    it is not slip and the gyro's heading over it is dropped: the heading is odometry's,
    as without the slip rule, and the bias follows the step by the straight-driving
    average."""
    world = World(seed=5, gyro_bias_step_rad_s=math.radians(2.0), gyro_bias_step_at_s=40.0)
    steps = list(stream(STRAIGHT_200_M_S, world))
    out = run(steps)
    assert all(not o.events for o in out)
    for o, step in zip(out[::50], steps[::50], strict=True):
        heading_error = o.pose.heading_rad - step.truth.heading_rad
        assert abs(heading_error) < math.radians(0.5), step.now_s
    assert out[-1].gyro_bias_rad_s == pytest.approx(
        steps[-1].gyro_bias_z_rad_s, abs=math.radians(0.1)
    )


STRAIGHT_200_M_S: tuple[Segment, ...] = (Segment(15.0, 0.0), Segment(200.0, V), Segment(2.0, 0.0))


def test_a_slow_yaw_the_wheels_roll_is_heading_not_gyro_bias() -> None:
    """Steered straight for 20 m, the rover yaws at −0.057 °/s (the slow skid of the
    plant after a contact: unequal wheel speeds, the front wheels at 0). The steering
    geometry says "no turn"; the wheels' left/right difference says the turn, so it is
    heading, and the bias estimate is not dragged to the yaw. Without the wheels'
    difference (the former design) the yaw is learned as bias and missed as heading."""
    for seed in (1, 2, 3):
        world = World(seed=seed, straight_drift_rad_s=-0.001)
        steps = list(stream(STRAIGHT_200_M_S, world))
        travelled = steps[-1].truth_distance_m
        truth = steps[-1].truth.heading_rad
        assert math.degrees(truth) < -11.0
        out = run(steps)[-1]
        assert position_error_m(out, steps[-1]) <= 0.01 * travelled, seed
        assert abs(out.pose.heading_rad - truth) < math.radians(1.0), seed
        assert abs(out.gyro_bias_rad_s - steps[-1].gyro_bias_z_rad_s) < math.radians(0.015)
        former = run(steps, EstimatorParams(turn_from_wheel_difference=False))[-1]
        assert abs(former.pose.heading_rad - truth) > math.radians(10.0)
        assert former.gyro_bias_rad_s - steps[-1].gyro_bias_z_rad_s < -math.radians(0.04)
        assert position_error_m(former, steps[-1]) > 5 * position_error_m(out, steps[-1])


def test_a_slipping_wheel_is_outvoted() -> None:
    """Straight 5 m with LM spinning 30 % faster all the way: the distance stays right."""
    path = (Segment(2.0, 0.0), Segment(50.0, V), Segment(2.0, 0.0))
    world = World(seed=6, slip_episode_s=1e9)
    steps = list(stream(path, world))
    # Make LM slip throughout by rewriting its encoder: 30 % more than it rolled.
    slipped = []
    for s in steps:
        wheels = list(s.samples.wheels)
        wheels[1] = dataclasses.replace(wheels[1], position_rad=wheels[1].position_rad * 1.3)
        slipped.append(
            dataclasses.replace(s, samples=dataclasses.replace(s.samples, wheels=tuple(wheels)))
        )
    outputs = run(slipped)
    assert outputs[-1].distance_m == pytest.approx(steps[-1].truth_distance_m, rel=0.003)
    moving = [o for o in outputs if abs(o.speed_m_s) > 0.05]
    assert sum("LM" in o.excluded_wheels for o in moving) > 0.9 * len(moving)
    assert outputs[-1].stuck_wheels == ()  # slip is not a stuck encoder
    # A plain mean of the six wheels would be 5 % long.
    naive = (
        sum(
            (slipped[-1].samples.wheels[i].position_rad - slipped[0].samples.wheels[i].position_rad)
            for i in range(6)
        )
        / 6.0
        * ROCKY7.wheel_radius_m
    )
    assert naive > 1.04 * steps[-1].truth_distance_m


def test_a_stuck_encoder_is_detected_excluded_and_reported_once() -> None:
    world = World(seed=7, stuck_wheel=4, stuck_from_s=40.0)  # RM freezes while driving
    steps = twenty_metres(world)
    outputs = run(steps)
    stuck_events = [
        (o, e) for o in outputs for e in o.events if e.kind == "estimator.encoder_stuck"
    ]
    assert len(stuck_events) == 1
    _, event = stuck_events[0]
    assert event.data["wheel"] == "RM"
    assert event.severity == pilot_events.ENCODER_STUCK.severity
    assert 40.0 <= event.time_s < 41.0  # within 5 cm of travel at 10 cm/s
    after = [o for o, s in zip(outputs, steps, strict=True) if s.now_s > event.time_s]
    assert all(o.stuck_wheels == ("RM",) and "RM" in o.excluded_wheels for o in after)
    assert all(o.healthy for o in after)
    travelled = steps[-1].truth_distance_m
    assert position_error_m(outputs[-1], steps[-1]) <= 0.01 * travelled
    assert outputs[-1].distance_m == pytest.approx(travelled, rel=0.005)


def test_a_stuck_encoder_that_turns_again_is_taken_back() -> None:
    path = (Segment(1.0, 0.0), Segment(30.0, V))
    steps = list(stream(path, World(seed=8, slip_episode_s=1e9)))
    frozen_at = 50  # LR's reading frozen between cycles 50 and 400, then counting again
    value = steps[frozen_at].samples.wheels[2].position_rad
    jump = steps[400].samples.wheels[2].position_rad - value
    edited = []
    for k, s in enumerate(steps):
        wheels = list(s.samples.wheels)
        if k >= frozen_at:
            offset = jump if k >= 400 else wheels[2].position_rad - value
            wheels[2] = dataclasses.replace(wheels[2], position_rad=wheels[2].position_rad - offset)
        edited.append(
            dataclasses.replace(s, samples=dataclasses.replace(s.samples, wheels=tuple(wheels)))
        )
    outputs = run(edited)
    kinds = [(e.kind, e.data.get("wheel")) for o in outputs for e in o.events]
    assert kinds == [("estimator.encoder_stuck", "LR"), ("estimator.encoder_recovered", "LR")]
    assert outputs[-1].stuck_wheels == ()
    assert "LR" not in outputs[-1].excluded_wheels


@pytest.mark.parametrize("slope_deg", [15.0, -20.0])
def test_distance_is_projected_to_the_horizontal_on_a_slope(slope_deg: float) -> None:
    """5 m straight up (or down) a slope: the pose moves by 5 m · cos(slope)."""
    slope = math.tan(math.radians(slope_deg))
    path = (Segment(5.0, 0.0), Segment(50.0, V), Segment(2.0, 0.0))
    steps = list(stream(path, World(seed=9, slope_x=slope)))
    output = run(steps)[-1]
    ground = steps[-1].truth_distance_m
    assert output.distance_m == pytest.approx(ground, rel=0.003)
    assert output.pitch_rad == pytest.approx(-math.radians(slope_deg), abs=0.01)
    start_x = -ROCKY7.pivot_x_m
    expected_dx = steps[-1].truth.x_m - start_x
    assert expected_dx == pytest.approx(ground * math.cos(math.radians(slope_deg)), rel=0.01)
    assert output.pose.x_m - start_x == pytest.approx(expected_dx, abs=0.02)
    assert abs(output.pose.x_m - start_x - ground) > 0.1  # not the unprojected distance


def test_turning_on_a_side_slope_uses_the_tilted_yaw_rate() -> None:
    """A full circle on a 20° slope: heading and position stay with the truth."""
    slope = math.tan(math.radians(20.0))
    path = (Segment(15.0, 0.0), Segment(2 * math.pi / 0.1, V, 0.1), Segment(2.0, 0.0))
    steps = list(stream(path, World(seed=10, slope_y=slope)))
    outputs = run(steps)
    heading_errors = [
        abs(math.remainder(o.pose.heading_rad - s.truth.heading_rad, 2 * math.pi))
        for o, s in zip(outputs, steps, strict=True)
    ]
    assert max(heading_errors) < math.radians(2.0)
    assert position_error_m(outputs[-1], steps[-1]) < 0.03
    assert max(abs(o.roll_rad) for o in outputs) > math.radians(15.0)
    # The untilted formula (ψ̇ = r) would be off by up to 1/cos(20°) − 1 = 6 % of the rate.
    naive_heading = sum(s.samples.imu.rate_z_rad_s for s in steps[750:] if s.samples.imu) * DT_S
    assert abs(naive_heading - 2 * math.pi) > math.radians(4.0)


def test_reset_sets_the_pose_and_zeroes_the_distance() -> None:
    steps = list(stream((Segment(1.0, 0.0), Segment(10.0, V)), World(seed=11)))
    estimator = PositionEstimator(ROCKY7)
    for s in steps:
        estimator.update(
            now_s=s.now_s, dt_s=DT_S, samples=s.samples, steer_angles_rad=s.steer_angles_rad
        )
    estimator.reset(Pose2D(5.0, -2.0, math.pi / 2))
    assert estimator.pose.x_m == pytest.approx(5.0)
    assert estimator.pose.y_m == pytest.approx(-2.0)
    assert estimator.pose.heading_rad == pytest.approx(math.pi / 2)
    # The next update only primes the encoders: no jump from the old readings.
    last = steps[-1]
    out = estimator.update(
        now_s=last.now_s + DT_S, dt_s=DT_S, samples=last.samples, steer_angles_rad=(0.0, 0.0)
    )
    assert out.distance_m == 0.0
    assert out.pose.x_m == pytest.approx(5.0, abs=1e-6)


def test_lost_imu_falls_back_to_odometry_and_is_reported() -> None:
    steps = twenty_metres(World(seed=12))
    lost_from, back_at, dropped = 3000, 3500, 4000  # a long outage, then one dropped frame
    edited = []
    for k, s in enumerate(steps):
        if (lost_from <= k < back_at or k == dropped) and s.samples.imu is not None:
            imu = dataclasses.replace(s.samples.imu, valid=False)
            edited.append(dataclasses.replace(s, samples=dataclasses.replace(s.samples, imu=imu)))
        else:
            edited.append(s)
    outputs = run(edited)
    debounce = EstimatorParams().event_debounce_cycles
    events = [(k, e.kind) for k, o in enumerate(outputs) for e in o.events]
    assert events == [
        (lost_from + debounce - 1, "estimator.imu_lost"),
        (back_at + debounce - 1, "estimator.imu_restored"),
    ]
    assert all(o.gyro_weight == 0.0 for o in outputs[lost_from:back_at])
    assert outputs[dropped].gyro_weight == 0.0  # the dropped frame is not used, silently
    # Heading from odometry alone during the outage (it includes turns): still within 2 %.
    assert position_error_m(outputs[-1], steps[-1]) < 0.02 * steps[-1].truth_distance_m


def test_too_few_wheels_is_degraded_and_reported() -> None:
    steps = list(stream((Segment(1.0, 0.0), Segment(5.0, V)), World(seed=13)))
    edited = []
    for k, s in enumerate(steps):
        wheels = list(s.samples.wheels)
        if k >= 150:
            for i in (0, 1, 3, 4):
                wheels[i] = dataclasses.replace(wheels[i], valid=False)
        edited.append(
            dataclasses.replace(s, samples=dataclasses.replace(s.samples, wheels=tuple(wheels)))
        )
    outputs = run(edited)
    debounce = EstimatorParams().event_debounce_cycles
    assert all(o.healthy for o in outputs[:150])
    assert not any(o.healthy for o in outputs[150:])  # at once, without waiting
    events = [(k, e.kind) for k, o in enumerate(outputs) for e in o.events]
    assert events == [(150 + debounce - 1, "estimator.odometry_degraded")]
    assert set(outputs[-1].excluded_wheels) == {WHEEL_NAMES[i] for i in (0, 1, 3, 4)}


def test_turn_on_the_spot_is_odometry() -> None:
    """Both front wheels pointed at the centre: the rover spins, distance stays ~0."""
    steps = list(stream((Segment(15.0, 0.0), Segment(2 * math.pi / 0.3, 0.0, 0.3)), World(seed=14)))
    outputs = run(steps, ENCODERS_ONLY)
    assert outputs[-1].distance_m < 0.01
    # Skid (10 %): the wheels claim a tenth more turn than the truth (~36° a turn).
    claimed = sum(o.yaw_rate_rad_s for o in outputs) * DT_S
    truth = sum(s.heading_rate_rad_s for s in steps) * DT_S
    assert truth > 5.0
    assert claimed == pytest.approx(truth / 0.9, rel=0.01)
    assert run(steps)[-1].pose.heading_rad == pytest.approx(steps[-1].truth.heading_rad, abs=0.02)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"dt_s": 0.0}, "dt_s"),
        ({"dt_s": math.nan}, "dt_s"),
        ({"steer_angles_rad": (0.0,)}, "steering"),
        ({"steer_angles_rad": (0.0, math.inf)}, "steering"),
    ],
)
def test_bad_arguments_are_refused_without_changing_state(
    kwargs: dict[str, object], match: str
) -> None:
    steps = list(stream((Segment(1.0, 0.0), Segment(2.0, V)), World(seed=15)))
    estimator = PositionEstimator(ROCKY7)
    for s in steps[:-1]:
        estimator.update(
            now_s=s.now_s, dt_s=DT_S, samples=s.samples, steer_angles_rad=s.steer_angles_rad
        )
    before = estimator.pose
    call: dict[str, object] = {
        "now_s": steps[-1].now_s,
        "dt_s": DT_S,
        "samples": steps[-1].samples,
        "steer_angles_rad": steps[-1].steer_angles_rad,
    }
    call.update(kwargs)
    with pytest.raises(ValueError, match=match):
        estimator.update(**call)  # type: ignore[arg-type]  # deliberately wrong types
    assert estimator.pose == before
    short = dataclasses.replace(steps[-1].samples, wheels=steps[-1].samples.wheels[:5])
    with pytest.raises(ValueError, match="6 wheel samples"):
        estimator.update(
            now_s=steps[-1].now_s, dt_s=DT_S, samples=short, steer_angles_rad=(0.0, 0.0)
        )


def test_invalid_parameters_are_refused() -> None:
    with pytest.raises(ValueError, match="fast_turn_rate_rad_s"):
        EstimatorParams(slow_turn_rate_rad_s=0.1, fast_turn_rate_rad_s=0.05)
    with pytest.raises(ValueError, match="heading_source"):
        EstimatorParams(heading_source="compass")  # type: ignore[arg-type]  # not a source
