"""The position estimator of paper §3: encoders for distance, odometry and gyro for heading.

One ``update`` per control cycle (time passed in, nothing read from a clock):

1. **Distance** from the six encoders through the kinematics, robust to one slipping wheel
   (``wheel_odometry``); stuck encoders are found, excluded and reported (``stuck_wheels``).
2. **Heading**: the odometric turn for slow turns, the bias-compensated gyro for fast ones,
   fuzzy-blended by turn rate; both converted to heading rate on a tilted body
   (``heading``).
3. **Gyro bias** estimated at rest and while driving straight (``gyro_bias``), *after* this
   cycle's heading used the previous estimate.
4. **Position**: the reference point (on the pivot line, the point that moves along body x)
   advances by the distance projected to the horizontal plane (``Δs · cos pitch``) along
   the mid-cycle heading; the reported pose is the body origin's.

Frames: world x, y horizontal, heading counter-clockwise from world x; body x forward,
y left, z up (``pilot.geometry``). Tilt from the IMU: roll positive right side down,
pitch positive nose down.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from pilot.estimation.gyro_bias import BiasSource, GyroBiasEstimator, SampleFate
from pilot.estimation.heading import (
    LowPass,
    gyro_weight,
    heading_turn_from_body_turn,
    yaw_rate_from_body_rates,
)
from pilot.estimation.params import EstimatorParams
from pilot.estimation.slip import SlipAction, SlipDetector, SlipState
from pilot.estimation.stuck_wheels import StuckWheelMonitor
from pilot.estimation.wheel_odometry import WheelOdometry
from pilot.events import (
    ENCODER_RECOVERED,
    ENCODER_STUCK,
    ESTIMATOR_EVENTS,
    GYRO_BIAS_REACQUIRED,
    IMU_LOST,
    IMU_RESTORED,
    ODOMETRY_DEGRADED,
    ODOMETRY_RESTORED,
)
from pilot.geometry import STEER_NAMES, WHEEL_NAMES, RoverGeometry
from pilot.types import Event, ImuSample, Pose2D, Samples


@dataclass(frozen=True, slots=True)
class EstimatorOutput:
    """What one cycle of the estimator reports.

    - ``pose``: body origin in the world frame (horizontal position, heading).
    - ``distance_m``: path length travelled by the reference point along the ground
      (on a slope longer than the horizontal distance), since ``reset``.
    - ``speed_m_s``: this cycle's signed speed along the ground; ``yaw_rate_rad_s``: this
      cycle's heading rate (blended).
    - ``gyro_bias_rad_s``: the z-gyro bias estimate; ``gyro_bias_xyz_rad_s`` all three.
    - ``odometry_weight`` + ``gyro_weight`` = 1: the heading sources' shares this cycle.
    - ``excluded_wheels``: wheels left out of the distance this cycle (stuck, invalid,
      faulty or outvoted), names in wheel order; ``stuck_wheels``: the latched stuck ones.
    - ``at_rest``: the wheels have been still for ``rest_settle_s``; ``bias_update``: which
      source updated the bias this cycle, if any (``"turning"``: a step was reacquired in
      a turn).
    - ``roll_rad``, ``pitch_rad``: the tilt used (the last valid one if the IMU is silent).
    - ``healthy``: at least ``min_wheels`` usable wheel encoders; False means the distance
      of this cycle is a guess (the pilot should stop).
    - ``events``: the events raised this cycle (kinds in ``pilot.events.ESTIMATOR_EVENTS``).
    """

    pose: Pose2D
    distance_m: float
    speed_m_s: float
    yaw_rate_rad_s: float
    gyro_bias_rad_s: float
    gyro_bias_xyz_rad_s: tuple[float, float, float]
    odometry_weight: float
    gyro_weight: float
    excluded_wheels: tuple[str, ...]
    stuck_wheels: tuple[str, ...]
    at_rest: bool
    bias_update: BiasSource | None
    roll_rad: float
    pitch_rad: float
    healthy: bool
    events: tuple[Event, ...]


class _Debounced:
    """A condition (initially true) that flips only after ``cycles`` consecutive cycles of
    the opposite value, so that one dropped frame does not raise a pair of events."""

    def __init__(self, cycles: int) -> None:
        self.state = True
        self._cycles = cycles
        self._count = 0

    def update(self, value: bool) -> bool:
        """Feed this cycle's value; True when the debounced state changed."""
        if value == self.state:
            self._count = 0
            return False
        self._count += 1
        if self._count < self._cycles:
            return False
        self.state = value
        self._count = 0
        return True


def _wrap_rad(angle: float) -> float:
    return math.atan2(math.sin(angle), math.cos(angle))


def _advance(
    state: tuple[float, float, float], horizontal_m: float, turn_rad: float
) -> tuple[float, float, float]:
    """The reference point (x, y) and heading after ``horizontal_m`` along the mid-cycle
    heading and a turn of ``turn_rad``."""
    x_m, y_m, heading_rad = state
    mid_heading = heading_rad + 0.5 * turn_rad
    return (
        x_m + horizontal_m * math.cos(mid_heading),
        y_m + horizontal_m * math.sin(mid_heading),
        _wrap_rad(heading_rad + turn_rad),
    )


def _imu_usable(imu: ImuSample | None) -> bool:
    if imu is None or not imu.valid:
        return False
    values = (imu.rate_x_rad_s, imu.rate_y_rad_s, imu.rate_z_rad_s, imu.roll_rad, imu.pitch_rad)
    return all(math.isfinite(v) for v in values) and abs(imu.pitch_rad) < 1.4


class PositionEstimator:
    """Dead reckoning from the encoders, steering and IMU; see the module docstring."""

    EMITS = ESTIMATOR_EVENTS

    def __init__(self, geometry: RoverGeometry, params: EstimatorParams | None = None) -> None:
        self.geometry = geometry
        self.params = params or EstimatorParams()
        self._odometry = WheelOdometry(geometry, self.params)
        self._stuck = StuckWheelMonitor(self.params)
        self._bias = GyroBiasEstimator(self.params)
        self._turn_filter = LowPass(self.params.turn_rate_filter_s)
        self._slip = SlipDetector(self.params)
        self._slip_pose: tuple[float, float, float] | None = None
        """During a slip episode: reference point and heading with the gyro's yaw."""
        self._ref_x_m = 0.0
        self._ref_y_m = 0.0
        self._heading_rad = 0.0
        self._distance_m = 0.0
        self._roll_rad = 0.0
        self._pitch_rad = 0.0
        self._still_s = 0.0
        self._straight_s = 0.0
        self._imu_ok = _Debounced(self.params.event_debounce_cycles)
        self._odometry_ok = _Debounced(self.params.event_debounce_cycles)
        self.reset(Pose2D(0.0, 0.0, 0.0))

    @property
    def _origin_ahead_m(self) -> float:
        """How far the body origin lies ahead of the reference point, along body x."""
        return -self.geometry.pivot_x_m

    def reset(self, pose: Pose2D) -> None:
        """Start again from ``pose`` (body origin) with zero distance. The gyro bias and the
        stuck-encoder latches are kept: they describe the sensors, not the position."""
        offset = self._origin_ahead_m * math.cos(self._pitch_rad)
        self._heading_rad = _wrap_rad(pose.heading_rad)
        self._ref_x_m = pose.x_m - offset * math.cos(self._heading_rad)
        self._ref_y_m = pose.y_m - offset * math.sin(self._heading_rad)
        self._distance_m = 0.0
        self._still_s = 0.0
        self._straight_s = 0.0
        self._odometry.forget()
        self._turn_filter.reset()
        self._slip.reset()
        self._slip_pose = None

    @property
    def pose(self) -> Pose2D:
        """The current body-origin pose."""
        offset = self._origin_ahead_m * math.cos(self._pitch_rad)
        return Pose2D(
            self._ref_x_m + offset * math.cos(self._heading_rad),
            self._ref_y_m + offset * math.sin(self._heading_rad),
            self._heading_rad,
        )

    def update(
        self,
        *,
        now_s: float,
        dt_s: float,
        samples: Samples,
        steer_angles_rad: Sequence[float],
    ) -> EstimatorOutput:
        """One cycle. ``steer_angles_rad`` are the front steering angles (LF, RF; rad,
        positive left) the wheels had over the cycle: the measured ones when the steering
        drives answered, else the commanded ones. Bad arguments raise ValueError and leave
        the state untouched; bad sensor values are excluded and reported instead."""
        self._check_arguments(dt_s, samples, steer_angles_rad)
        p = self.params
        events: list[Event] = []

        imu = samples.imu
        imu_ok = _imu_usable(imu)
        self._note_imu(imu_ok, now_s, events)
        if imu is not None and imu_ok:
            self._roll_rad, self._pitch_rad = imu.roll_rad, imu.pitch_rad
        roll, pitch = self._roll_rad, self._pitch_rad

        positions: list[float | None] = [
            w.position_rad if w.valid and not w.fault and math.isfinite(w.position_rad) else None
            for w in samples.wheels
        ]
        usable = [pos is not None and i not in self._stuck.stuck for i, pos in enumerate(positions)]
        increment = self._odometry.step(positions, usable, steer_angles_rad)
        for change in self._stuck.update(increment.measured_m, increment.predicted_m):
            events.append(self._stuck_event(change.wheel, change.stuck, change.ratio, now_s))
        measured = [m for i, m in enumerate(increment.measured_m) if usable[i] and m is not None]
        healthy = sum(usable) >= p.min_wheels
        self._note_odometry(healthy, sum(usable), now_s, events)

        # Heading: odometric turn and gyro rate, blended by how fast the wheels say the
        # rover turns. A gyro that disagrees with the odometry by more than skid can
        # explain is suspect (a bias step): odometry alone until the bias is reacquired.
        odometric_turn = heading_turn_from_body_turn(
            increment.body_turn_rad, roll_rad=roll, pitch_rad=pitch
        )
        odometric_body_rate = increment.body_turn_rad / dt_s
        # Quick to rise (a turn's start, or its reversal through 0), slow to fall.
        odometric_rate = odometric_turn / dt_s
        turn_rate = max(abs(odometric_rate), abs(self._turn_filter.update(odometric_rate, dt_s)))
        gyro_rate = 0.0
        bias = self._bias.bias_rad_s
        gyro_trusted = imu is not None and imu_ok
        if imu is not None and imu_ok:
            gyro_rate = yaw_rate_from_body_rates(
                rate_y_rad_s=imu.rate_y_rad_s - bias[1],
                rate_z_rad_s=imu.rate_z_rad_s - bias[2],
                roll_rad=roll,
                pitch_rad=pitch,
            )
            gyro_trusted = not (
                healthy and self._bias.outside(imu.rate_z_rad_s, odometric_body_rate)
            )
        w_gyro = gyro_weight(turn_rate, p, gyro_available=gyro_trusted)
        turn = (1.0 - w_gyro) * odometric_turn + w_gyro * gyro_rate * dt_s
        # Wheel slip: a gyro and wheels that disagree for a moment are slip, and the
        # gyro's yaw is the true one. That hypothesis is integrated beside the pose
        # until the episode is over: taken if it ends in time, dropped if it turns out
        # to be a bias step (``slip``), so that the pose never follows a stepped gyro.
        still = bool(measured) and all(abs(m) <= p.rest_speed_m_s * dt_s for m in measured)
        comparable = False
        residual = 0.0
        if imu is not None and imu_ok and healthy and not still and p.heading_source == "blend":
            comparable = True
            residual = imu.rate_z_rad_s - bias[2] - odometric_body_rate
        verdict = self._slip.update(residual, dt_s, comparable=comparable)
        if verdict.action is SlipAction.BEGIN:
            self._slip_pose = (self._ref_x_m, self._ref_y_m, self._heading_rad)
        w_slip = max(w_gyro, verdict.gyro_weight_floor)
        turn_slip = (1.0 - w_slip) * odometric_turn + w_slip * gyro_rate * dt_s

        # Gyro bias, from this cycle's evidence (used from the next cycle on); a slip
        # episode's samples are a turn the wheels missed, not bias: only watched.
        self._still_s = self._still_s + dt_s if still else 0.0
        straight = not still and all(abs(a) <= p.straight_steer_rad for a in steer_angles_rad)
        self._straight_s = self._straight_s + dt_s if straight else 0.0
        at_rest = still and self._still_s >= p.rest_settle_s
        bias_update: BiasSource | None = None
        if imu is not None and imu_ok and healthy:
            previous_bias = self._bias.bias_rad_s[2]
            fate: SampleFate | None = None
            if at_rest:
                rates = (imu.rate_x_rad_s, imu.rate_y_rad_s, imu.rate_z_rad_s)
                fate = self._bias.update_at_rest(rates, dt_s)
                bias_update = "rest"
            elif still:
                pass  # settling: neither at rest nor moving
            elif (
                p.update_bias_while_straight
                and self._straight_s >= p.straight_settle_s
                and self._slip.state is not SlipState.SLIP
            ):
                fate = self._bias.update_straight(imu.rate_z_rad_s, odometric_body_rate, dt_s)
                bias_update = "straight"
            else:
                fate = self._bias.watch_moving(imu.rate_z_rad_s, odometric_body_rate, dt_s)
                bias_update = "turning"
            if fate in (None, "ignored", "watched"):
                bias_update = None
            if fate == "reacquired":
                events.append(self._bias_event(previous_bias, now_s, moving=not at_rest))
                if self._slip.state is SlipState.SLIP:
                    verdict = self._slip.revert()  # a bias step after all

        # Position of the reference point: horizontal projection, mid-cycle heading.
        distance = increment.distance_m
        horizontal = distance * math.cos(pitch)
        self._ref_x_m, self._ref_y_m, self._heading_rad = _advance(
            (self._ref_x_m, self._ref_y_m, self._heading_rad), horizontal, turn
        )
        if self._slip_pose is not None:
            self._slip_pose = _advance(self._slip_pose, horizontal, turn_slip)
            if verdict.action is SlipAction.ACCEPT:
                self._ref_x_m, self._ref_y_m, self._heading_rad = self._slip_pose
            if verdict.action in (SlipAction.REVERT, SlipAction.ACCEPT):
                self._slip_pose = None
        self._distance_m += abs(distance)

        excluded = {i for i in range(6) if not usable[i]} | set(increment.outliers)
        bias_now = self._bias.bias_rad_s
        return EstimatorOutput(
            pose=self.pose,
            distance_m=self._distance_m,
            speed_m_s=distance / dt_s,
            yaw_rate_rad_s=turn / dt_s,
            gyro_bias_rad_s=bias_now[2],
            gyro_bias_xyz_rad_s=(bias_now[0], bias_now[1], bias_now[2]),
            odometry_weight=1.0 - w_gyro,
            gyro_weight=w_gyro,
            excluded_wheels=tuple(WHEEL_NAMES[i] for i in sorted(excluded)),
            stuck_wheels=tuple(WHEEL_NAMES[i] for i in sorted(self._stuck.stuck)),
            at_rest=at_rest,
            bias_update=bias_update,
            roll_rad=roll,
            pitch_rad=pitch,
            healthy=healthy,
            events=tuple(events),
        )

    @staticmethod
    def _check_arguments(dt_s: float, samples: Samples, steer_angles_rad: Sequence[float]) -> None:
        if not (math.isfinite(dt_s) and dt_s > 0.0):
            raise ValueError(f"dt_s must be a positive number of seconds, got {dt_s!r}")
        if len(samples.wheels) != len(WHEEL_NAMES):
            raise ValueError(
                f"expected {len(WHEEL_NAMES)} wheel samples, got {len(samples.wheels)}"
            )
        if len(steer_angles_rad) != len(STEER_NAMES) or not all(
            math.isfinite(a) for a in steer_angles_rad
        ):
            raise ValueError(
                f"expected {len(STEER_NAMES)} finite steering angles (LF, RF), "
                f"got {steer_angles_rad!r}"
            )

    def _note_imu(self, imu_ok: bool, now_s: float, events: list[Event]) -> None:
        if not self._imu_ok.update(imu_ok):
            return
        if imu_ok:
            events.append(IMU_RESTORED.make(now_s, "IMU readings usable again"))
        else:
            events.append(
                IMU_LOST.make(
                    now_s,
                    "IMU invalid: heading from odometry only, tilt frozen",
                )
            )

    def _note_odometry(self, healthy: bool, wheels: int, now_s: float, events: list[Event]) -> None:
        if not self._odometry_ok.update(healthy):
            return
        if healthy:
            events.append(ODOMETRY_RESTORED.make(now_s, f"{wheels} usable wheels", wheels=wheels))
        else:
            events.append(
                ODOMETRY_DEGRADED.make(
                    now_s,
                    f"only {wheels} usable wheel encoders (need {self.params.min_wheels})",
                    wheels=wheels,
                )
            )

    def _stuck_event(self, wheel: int, stuck: bool, ratio: float, now_s: float) -> Event:
        name = WHEEL_NAMES[wheel]
        if stuck:
            message = f"encoder {name} stuck (rolled {ratio:.0%} of the others' travel): excluded"
            return ENCODER_STUCK.make(now_s, message, wheel=name, ratio=ratio)
        message = f"encoder {name} agrees with the others again: included"
        return ENCODER_RECOVERED.make(now_s, message, wheel=name, ratio=ratio)

    def _bias_event(self, previous_rad_s: float, now_s: float, *, moving: bool) -> Event:
        bias = self._bias.bias_rad_s[2]
        p = self.params
        window_s = p.bias_reacquire_moving_s if moving else p.bias_reacquire_s
        message = (
            f"gyro bias stepped: the gyro disagreed with the odometry for "
            f"{window_s:.1f} s; bias {math.degrees(previous_rad_s):.2f} → "
            f"{math.degrees(bias):.2f} °/s"
        )
        return GYRO_BIAS_REACQUIRED.make(
            now_s,
            message,
            previous_rad_s=previous_rad_s,
            bias_rad_s=bias,
        )
