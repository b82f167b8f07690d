"""Piecewise-linear membership functions: triangle, trapezoid, left/right shoulders, singleton.

Every shape is one trapezoid ``(a, b, c, d)`` with ``a <= b <= c <= d``: the degree rises
linearly from 0 at ``a`` to 1 at ``b``, stays 1 over the core ``[b, c]`` and falls to 0 at
``d``. A shoulder has an infinite side (``a = b = -inf`` for a left shoulder, ``c = d = +inf``
for a right one), so it keeps degree 1 to the end of any universe. A vertical edge
(``a == b`` or ``c == d``) belongs to the core: the degree *at* the edge is 1, as in
scikit-fuzzy's ``trimf``/``trapmf``.

>>> triangle(0.0, 1.0, 2.0).degree(0.5)
0.5
>>> left_shoulder(-1.0, 1.0).degree(-5.0), left_shoulder(-1.0, 1.0).degree(0.0)
(1.0, 0.5)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field


@dataclass(frozen=True, slots=True)
class MembershipFunction:
    """A trapezoid ``(a, b, c, d)``; build one with the functions below rather than directly."""

    a: float
    b: float
    c: float
    d: float
    _k_rise: float = field(init=False, repr=False, compare=False)
    _k_fall: float = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        a, b, c, d = self.a, self.b, self.c, self.d
        if any(math.isnan(v) for v in (a, b, c, d)):
            raise ValueError(f"membership function with NaN vertex: {(a, b, c, d)}")
        if not a <= b <= c <= d:
            raise ValueError(f"membership vertices must satisfy a <= b <= c <= d: {(a, b, c, d)}")
        if math.isinf(a) != math.isinf(b) or math.isinf(c) != math.isinf(d):
            raise ValueError(
                f"an infinite side needs both of its vertices infinite: {(a, b, c, d)}"
            )
        if (math.isinf(b) and b > 0) or (math.isinf(c) and c < 0):
            raise ValueError(f"the core of a membership function cannot be empty: {(a, b, c, d)}")
        rise = b - a if math.isfinite(a) else 0.0
        fall = d - c if math.isfinite(d) else 0.0
        object.__setattr__(self, "_k_rise", 1.0 / rise if rise > 0.0 else 0.0)
        object.__setattr__(self, "_k_fall", 1.0 / fall if fall > 0.0 else 0.0)

    def degree(self, x: float) -> float:
        """Degree of membership of ``x``, in [0, 1]."""
        if x < self.b:
            return 0.0 if x <= self.a else (x - self.a) * self._k_rise
        if x > self.c:
            return 0.0 if x >= self.d else (self.d - x) * self._k_fall
        return 1.0

    def slope(self, x: float) -> float:
        """Derivative of the degree at ``x`` (a point strictly inside one linear piece)."""
        if self.a < x < self.b:
            return self._k_rise
        if self.c < x < self.d:
            return -self._k_fall
        return 0.0

    def core_centre(self, lo: float, hi: float) -> float:
        """Centre of the core ``[b, c]`` clipped to the universe ``[lo, hi]``.

        This is the value a weighted-average (zero-order Sugeno) inference gives an
        output term: for a symmetric triangle its peak, for a singleton its value.
        """
        return 0.5 * (min(max(self.b, lo), hi) + max(min(self.c, hi), lo))

    @property
    def is_singleton(self) -> bool:
        """True when the support is a single point (zero area: Mamdani cannot use it)."""
        return self.a == self.d


def triangle(a: float, b: float, c: float) -> MembershipFunction:
    """0 at ``a``, 1 at the peak ``b``, 0 at ``c``."""
    return MembershipFunction(a, b, b, c)


def trapezoid(a: float, b: float, c: float, d: float) -> MembershipFunction:
    """0 at ``a``, 1 over ``[b, c]``, 0 at ``d``."""
    return MembershipFunction(a, b, c, d)


def left_shoulder(a: float, b: float) -> MembershipFunction:
    """1 up to ``a``, falling linearly to 0 at ``b``, 0 beyond."""
    return MembershipFunction(-math.inf, -math.inf, a, b)


def right_shoulder(a: float, b: float) -> MembershipFunction:
    """0 up to ``a``, rising linearly to 1 at ``b``, 1 beyond."""
    return MembershipFunction(a, b, math.inf, math.inf)


def singleton(value: float) -> MembershipFunction:
    """Degree 1 at ``value`` only: a zero-order Sugeno consequent."""
    return MembershipFunction(value, value, value, value)
