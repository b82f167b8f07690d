"""Distance and odometric turn from the six wheel encoders, through Rocky 7's kinematics.

The body turns about a centre on the lateral line ``x = pivot_x_m`` (``pilot.geometry``);
the *reference point* ``(pivot_x_m, 0)`` travels ``Δs`` while the body turns by ``Δψ``. A
wheel at ``(x_i, y_i)`` steered by ``δ_i`` rolls ``d_i = a_i · Δs + b_i · Δψ``; the front
steering fixes the direction of ``(Δs, Δψ)``, and each wheel measures the amount ``λ``
along it, ``λ_i = d_i / c_i``. Fusion, robust to one slipping wheel: the median of the
``λ_i`` picks the wheels within the outlier tolerance, a least squares over those gives
``λ``, and a second one fits with it the turn ``ε`` the wheels' left/right difference
says beyond the steering's (off with ``turn_from_wheel_difference`` False). The
odometric turn is ``Δψ = λ u_ψ + ε``. ``docs/estimator.md`` §2 has the derivation.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from pilot.estimation.params import EstimatorParams
from pilot.geometry import RoverGeometry

FRONT_WHEELS: tuple[int, int] = (0, 3)
"""Indices (LF, RF) of the steered wheels, in steering order."""

_MIN_INDEPENDENCE = 0.2
"""``ε`` is fitted only when its column and ``λ``'s are this far from parallel
(``1 − cos²`` of the angle between them): on the spot they are parallel."""


@dataclass(frozen=True, slots=True)
class OdometryIncrement:
    """One cycle of wheel odometry.

    ``distance_m`` is the reference point's travel along body x (signed, + forward);
    ``body_turn_rad`` the body's rotation about its z axis (+ counter-clockwise), of which
    ``extra_turn_rad`` is the part beyond the steering geometry (``ε``, the wheels' difference).
    ``measured_m`` / ``predicted_m`` give, per wheel, the distance it rolled and the distance
    the fused motion says it should have rolled (None when it had no increment).
    """

    distance_m: float
    body_turn_rad: float
    extra_turn_rad: float
    fused: tuple[int, ...]
    outliers: tuple[int, ...]
    measured_m: tuple[float | None, ...]
    predicted_m: tuple[float | None, ...]


def motion_direction(
    geometry: RoverGeometry, steer_angles_rad: Sequence[float]
) -> tuple[float, float]:
    """Unit direction ``(u_s, u_ψ)`` of ``(Δs, Δψ)`` set by the front steering.

    Normalised so that ``u_s² + (ℓ u_ψ)² = 1`` with ``ℓ`` the front axle's distance from
    the pivot line. Each front wheel gives the direction up to its sign; the second is
    aligned with the first before they are averaged, and the result is signed so that
    ``u_s > 0`` (or ``u_ψ > 0`` for a turn on the spot). The sign is a convention only:
    the amount of motion ``λ`` carries the direction of travel.
    """
    lever_m = geometry.wheel_x_m[0] - geometry.pivot_x_m
    directions = []
    for wheel, delta in zip(FRONT_WHEELS, steer_angles_rad, strict=True):
        _, y_m = geometry.wheel_position_m(wheel)
        s = lever_m * math.cos(delta) + y_m * math.sin(delta)
        psi_scaled = lever_m * math.sin(delta)
        norm = math.hypot(s, psi_scaled)
        directions.append((s / norm, psi_scaled / norm))
    (s0, p0), (s1, p1) = directions
    if s0 * s1 + p0 * p1 < 0.0:
        s1, p1 = -s1, -p1
    sum_s, sum_psi = s0 + s1, p0 + p1
    if sum_s < -1e-6 or (abs(sum_s) <= 1e-6 and sum_psi < 0.0):
        sum_s, sum_psi = -sum_s, -sum_psi
    norm = math.hypot(sum_s, sum_psi)
    return sum_s / norm, sum_psi / norm / lever_m


def wheel_coefficients(
    geometry: RoverGeometry, steer_angles_rad: Sequence[float]
) -> tuple[tuple[float, float], ...]:
    """``(a_i, b_i)`` of every wheel: its rolled distance is ``a_i Δs + b_i Δψ``."""
    return _coefficients(_wheel_levers(geometry), steer_angles_rad)


def _wheel_levers(geometry: RoverGeometry) -> tuple[tuple[float, float], ...]:
    """``(x_i − pivot_x, y_i)`` of every wheel."""
    return tuple(
        (x_m - geometry.pivot_x_m, y_m)
        for x_m, y_m in (geometry.wheel_position_m(i) for i in range(6))
    )


def _coefficients(
    levers: tuple[tuple[float, float], ...], steer_angles_rad: Sequence[float]
) -> tuple[tuple[float, float], ...]:
    left, right = steer_angles_rad
    result = []
    for wheel, (lever_m, y_m) in enumerate(levers):
        delta = left if wheel == FRONT_WHEELS[0] else right if wheel == FRONT_WHEELS[1] else 0.0
        if delta == 0.0:
            result.append((1.0, -y_m))
        else:
            c, s = math.cos(delta), math.sin(delta)
            result.append((c, lever_m * s - y_m * c))
    return tuple(result)


def _median(values: list[float]) -> float:
    ordered = sorted(values)
    mid = len(ordered) // 2
    return ordered[mid] if len(ordered) % 2 else 0.5 * (ordered[mid - 1] + ordered[mid])


class WheelOdometry:
    """Turns successive unwrapped wheel angles into per-cycle ``OdometryIncrement``s."""

    def __init__(self, geometry: RoverGeometry, params: EstimatorParams) -> None:
        self._geometry = geometry
        self._params = params
        self._previous_rad: list[float | None] = [None] * 6
        self._levers = _wheel_levers(geometry)

    def forget(self) -> None:
        """Drop the previous readings (after a reset the next cycle only primes)."""
        self._previous_rad = [None] * 6

    def step(
        self,
        positions_rad: Sequence[float | None],
        usable: Sequence[bool],
        steer_angles_rad: Sequence[float],
    ) -> OdometryIncrement:
        """One cycle: ``positions_rad[i]`` is None when wheel i gave no valid reading;
        ``usable[i]`` False keeps a wheel out of the fusion (its increment is still
        measured and predicted, for the stuck-encoder monitor)."""
        radius = self._geometry.wheel_radius_m
        measured: list[float | None] = [None] * 6
        for i, position in enumerate(positions_rad):
            previous = self._previous_rad[i]
            if position is not None and previous is not None:
                measured[i] = (position - previous) * radius
            self._previous_rad[i] = position
        u_s, u_psi = motion_direction(self._geometry, steer_angles_rad)
        coefficients = [
            a * u_s + b * u_psi for a, b in _coefficients(self._levers, steer_angles_rad)
        ]
        largest = max(abs(c) for c in coefficients)
        candidates = [
            i
            for i in range(6)
            if usable[i]
            and measured[i] is not None
            and abs(coefficients[i]) >= self._params.min_coefficient_ratio * largest
        ]
        amount, fused, outliers = self._fuse(candidates, measured, coefficients)
        extra = self._extra_turn(candidates, measured, coefficients, steer_angles_rad)
        predicted: tuple[float | None, ...] = tuple(
            None if measured[i] is None else coefficients[i] * amount for i in range(6)
        )
        return OdometryIncrement(
            distance_m=amount * u_s,
            body_turn_rad=amount * u_psi + extra,
            extra_turn_rad=extra,
            fused=fused,
            outliers=outliers,
            measured_m=tuple(measured),
            predicted_m=predicted,
        )

    def _fuse(
        self, candidates: list[int], measured: list[float | None], coefficients: list[float]
    ) -> tuple[float, tuple[int, ...], tuple[int, ...]]:
        """Amount of motion ``λ`` from the candidate wheels, the wheels fused, the outliers."""
        if not candidates:
            return 0.0, (), ()
        rolled = {i: m for i in candidates if (m := measured[i]) is not None}
        estimates = {i: rolled[i] / coefficients[i] for i in candidates}
        centre = _median(list(estimates.values()))
        p = self._params
        tolerance = max(p.outlier_abs_tolerance_m, p.outlier_rel_tolerance * abs(centre))
        kept = [i for i in candidates if abs(estimates[i] - centre) <= tolerance]
        if not kept:  # the middle wheels disagree with each other: trust the middle ones
            by_distance = sorted(candidates, key=lambda i: abs(estimates[i] - centre))
            kept = by_distance[: 2 - len(candidates) % 2]
        outliers = tuple(i for i in candidates if i not in kept)
        weight = sum(coefficients[i] ** 2 for i in kept)
        amount = sum(coefficients[i] * rolled[i] for i in kept) / weight
        return amount, tuple(kept), outliers

    def _extra_turn(
        self,
        candidates: list[int],
        measured: list[float | None],
        coefficients: list[float],
        steer_angles_rad: Sequence[float],
    ) -> float:
        """``ε``: the turn beyond the steering geometry, least squares jointly with ``λ``.

        Its own outlier vote: the residuals of the joint fit over the candidate wheels,
        then the fit again over those within the vote's tolerance. (Reusing the median
        vote on ``λ_i`` would not do: trimming towards one median cuts the high wheels of
        the side that rolls further and the low ones of the other, shrinking ``ε``.) Only
        ``ε`` is taken from the joint fit: the distance and the stuck-encoder monitor's
        predictions keep the median-voted ``λ`` (in a straight line the two agree, the
        columns being orthogonal)."""
        p = self._params
        if not p.turn_from_wheel_difference:
            return 0.0
        turn_columns = _coefficients(self._levers, steer_angles_rad)
        rolled = {i: m for i in candidates if (m := measured[i]) is not None}
        fit = _joint_fit(rolled, coefficients, turn_columns, p.min_wheels)
        if fit is None:
            return 0.0
        amount, extra = fit
        tolerance = max(p.outlier_abs_tolerance_m, p.outlier_rel_tolerance * abs(amount))
        kept = {
            i: d
            for i, d in rolled.items()
            if abs(d - coefficients[i] * amount - turn_columns[i][1] * extra)
            <= tolerance * abs(coefficients[i])
        }
        if len(kept) == len(rolled):
            return extra
        fit = _joint_fit(kept, coefficients, turn_columns, p.min_wheels)
        return 0.0 if fit is None else fit[1]


def _joint_fit(
    rolled: dict[int, float],
    coefficients: list[float],
    turn_columns: tuple[tuple[float, float], ...],
    min_wheels: int,
) -> tuple[float, float] | None:
    """Least-squares ``(λ, ε)`` of ``d_i = c_i λ + b_i ε`` over the wheels in ``rolled``;
    None with fewer than ``min_wheels`` or (nearly) parallel columns."""
    if len(rolled) < min_wheels:
        return None
    b = {i: turn_columns[i][1] for i in rolled}
    scc = sum(coefficients[i] ** 2 for i in rolled)
    sbb = sum(b[i] ** 2 for i in rolled)
    scb = sum(coefficients[i] * b[i] for i in rolled)
    det = scc * sbb - scb * scb
    if sbb <= 0.0 or det < _MIN_INDEPENDENCE * scc * sbb:
        return None
    scd = sum(coefficients[i] * d for i, d in rolled.items())
    sbd = sum(b[i] * d for i, d in rolled.items())
    return (sbb * scd - scb * sbd) / det, (scc * sbd - scb * scd) / det
