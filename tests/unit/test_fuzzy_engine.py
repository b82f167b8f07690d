"""The fuzzy engine's own contract: shapes, rule-base validation, both inferences."""

from __future__ import annotations

import math

import pytest

from pilot.fuzzy import (
    Is,
    Mamdani,
    MembershipFunction,
    NoRuleFiredError,
    Rule,
    RuleBase,
    Variable,
    WeightedAverage,
    left_shoulder,
    right_shoulder,
    singleton,
    trapezoid,
    triangle,
)


@pytest.mark.parametrize(
    ("mf", "x", "expected"),
    [
        (triangle(0.0, 1.0, 3.0), -1.0, 0.0),
        (triangle(0.0, 1.0, 3.0), 0.0, 0.0),
        (triangle(0.0, 1.0, 3.0), 0.25, 0.25),
        (triangle(0.0, 1.0, 3.0), 1.0, 1.0),
        (triangle(0.0, 1.0, 3.0), 2.0, 0.5),
        (triangle(0.0, 1.0, 3.0), 3.0, 0.0),
        (trapezoid(0.0, 1.0, 2.0, 4.0), 1.5, 1.0),
        (trapezoid(0.0, 1.0, 2.0, 4.0), 3.0, 0.5),
        (left_shoulder(-1.0, 1.0), -100.0, 1.0),
        (left_shoulder(-1.0, 1.0), 0.5, 0.25),
        (left_shoulder(-1.0, 1.0), 1.0, 0.0),
        (right_shoulder(-1.0, 1.0), -1.0, 0.0),
        (right_shoulder(-1.0, 1.0), 0.0, 0.5),
        (right_shoulder(-1.0, 1.0), 100.0, 1.0),
        # A vertical edge belongs to the core (as skfuzzy's trimf at x == b).
        (triangle(0.0, 0.0, 1.0), 0.0, 1.0),
        (triangle(0.0, 0.0, 1.0), -1e-9, 0.0),
        (triangle(0.0, 1.0, 1.0), 1.0, 1.0),
        (singleton(0.5), 0.5, 1.0),
        (singleton(0.5), 0.5001, 0.0),
    ],
)
def test_membership_degrees(mf: MembershipFunction, x: float, expected: float) -> None:
    assert mf.degree(x) == pytest.approx(expected, abs=1e-12)


@pytest.mark.parametrize(
    "vertices",
    [
        (1.0, 0.0, 2.0, 3.0),
        (0.0, 1.0, 3.0, 2.0),
        (math.nan, 0.0, 1.0, 2.0),
        (-math.inf, 0.0, 1.0, 2.0),
        (0.0, 1.0, 2.0, math.inf),
        (math.inf, math.inf, math.inf, math.inf),
    ],
)
def test_bad_membership_vertices_are_refused(vertices: tuple[float, float, float, float]) -> None:
    with pytest.raises(ValueError, match=r"membership|vertices|infinite|core"):
        MembershipFunction(*vertices)


def two_rule_base(out_terms: dict[str, MembershipFunction]) -> RuleBase:
    x = Variable("x", (-1.0, 1.0), {"N": left_shoulder(-0.5, 0.5), "P": right_shoulder(-0.5, 0.5)})
    y = Variable("y", (-1.0, 1.0), out_terms)
    return RuleBase(
        inputs=(x,),
        outputs=(y,),
        rules=(Rule(Is("x", "N"), {"y": "down"}), Rule(Is("x", "P"), {"y": "up"})),
    )


def test_weighted_average_interpolates_between_core_centres() -> None:
    engine = WeightedAverage(two_rule_base({"down": singleton(-1.0), "up": singleton(1.0)}))
    assert engine.infer({"x": 0.25})["y"] == pytest.approx(0.5)
    assert engine.infer({"x": -0.9})["y"] == pytest.approx(-1.0)
    # Inputs outside the universe are clipped to it.
    assert engine.infer({"x": 7.0})["y"] == pytest.approx(1.0)


def test_weighted_average_uses_the_core_centre_clipped_to_the_universe() -> None:
    terms = {"down": left_shoulder(-0.5, 0.0), "up": trapezoid(0.0, 0.5, 0.9, 1.0)}
    engine = WeightedAverage(two_rule_base(terms))
    assert engine.infer({"x": -1.0})["y"] == pytest.approx(-0.75)  # core [-1, -0.5] in universe
    assert engine.infer({"x": 1.0})["y"] == pytest.approx(0.7)


def test_rule_weight_scales_the_firing_strength() -> None:
    x = Variable("x", (0.0, 1.0), {"any": trapezoid(0.0, 0.0, 1.0, 1.0)})
    y = Variable("y", (0.0, 1.0), {"lo": singleton(0.0), "hi": singleton(1.0)})
    base = RuleBase(
        inputs=(x,),
        outputs=(y,),
        rules=(Rule(Is("x", "any"), {"y": "lo"}), Rule(Is("x", "any"), {"y": "hi"}, weight=0.25)),
    )
    assert WeightedAverage(base).infer({"x": 0.5})["y"] == pytest.approx(0.2)


def test_mamdani_centroid_is_exact_for_a_clipped_triangle() -> None:
    """Centroids worked by hand.

    triangle(0, 1, 1) clipped at 0.5 is y = x on [0, 0.5] and 0.5 on [0.5, 1]:
    area 0.125 + 0.25 = 0.375, moment 0.5**3 / 3 + 0.1875, centroid 11/18.
    """
    terms = {"down": triangle(-1.0, -1.0, 0.0), "up": triangle(0.0, 1.0, 1.0)}
    engine = Mamdani(two_rule_base(terms))
    # x = 0.5 gives P = 1, N = 0: the whole "up" triangle, centroid 2/3.
    assert engine.infer({"x": 0.5})["y"] == pytest.approx(2.0 / 3.0, abs=1e-12)
    # x = 0 gives P = N = 0.5: symmetric, centroid 0.
    assert engine.infer({"x": 0.0})["y"] == pytest.approx(0.0, abs=1e-12)
    only_up = Mamdani(
        RuleBase(
            inputs=(Variable("x", (0.0, 1.0), {"half": triangle(0.0, 1.0, 2.0)}),),
            outputs=(Variable("y", (-1.0, 1.0), terms),),
            rules=(Rule(Is("x", "half"), {"y": "up"}),),
        )
    )
    # Clipped at 0.5: rising 0 -> 0.5 over [0, 0.5], flat 0.5 over [0.5, 1].
    area = 0.5 * 0.5 * 0.5 + 0.5 * 0.5
    moment = 0.5 * (0.5 * 0.5**2 * (2.0 / 3.0)) + 0.5 * (1.0 - 0.25) / 2.0
    assert moment / area == pytest.approx(11.0 / 18.0)
    assert only_up.infer({"x": 0.5})["y"] == pytest.approx(11.0 / 18.0, abs=1e-12)


def test_mamdani_envelope_of_crossing_sets() -> None:
    """Two overlapping sets clipped at different heights cross inside a piece."""
    x = Variable("x", (0.0, 1.0), {"one": trapezoid(0.0, 0.0, 1.0, 1.0)})
    y = Variable("y", (0.0, 4.0), {"a": triangle(0.0, 1.0, 3.0), "b": triangle(1.0, 3.0, 4.0)})
    base = RuleBase(
        inputs=(x,),
        outputs=(y,),
        rules=(Rule(Is("x", "one"), {"y": "a"}), Rule(Is("x", "one"), {"y": "b"}, weight=0.5)),
    )
    # Reference by dense numerical integration of max(min(1, a), min(0.5, b)).
    n = 400_001
    area = moment = 0.0
    a, b = y.terms["a"], y.terms["b"]
    for i in range(n):
        v = 4.0 * i / (n - 1)
        mu = max(a.degree(v), min(0.5, b.degree(v)))
        area += mu
        moment += mu * v
    assert Mamdani(base).infer({"x": 0.5})["y"] == pytest.approx(moment / area, abs=1e-6)


def test_no_rule_fired_is_an_error_not_a_guess() -> None:
    x = Variable("x", (-1.0, 1.0), {"P": right_shoulder(0.0, 1.0)})
    y = Variable("y", (-1.0, 1.0), {"up": triangle(0.0, 1.0, 1.0)})
    base = RuleBase(inputs=(x,), outputs=(y,), rules=(Rule(Is("x", "P"), {"y": "up"}),))
    for engine in (WeightedAverage(base), Mamdani(base)):
        with pytest.raises(NoRuleFiredError):
            engine.infer({"x": -0.5})


def test_bad_inputs_are_refused() -> None:
    engine = WeightedAverage(two_rule_base({"down": singleton(-1.0), "up": singleton(1.0)}))
    with pytest.raises(ValueError, match="NaN"):
        engine.infer({"x": math.nan})
    with pytest.raises(ValueError, match="missing"):
        engine.infer({"z": 0.0})


def test_mamdani_refuses_singleton_outputs() -> None:
    with pytest.raises(ValueError, match="singleton"):
        Mamdani(two_rule_base({"down": singleton(-1.0), "up": singleton(1.0)}))


def test_rule_base_is_validated_when_built() -> None:
    x = Variable("x", (-1.0, 1.0), {"P": right_shoulder(0.0, 1.0)})
    y = Variable("y", (-1.0, 1.0), {"up": singleton(1.0)})
    with pytest.raises(ValueError, match="unknown input variable 'q'"):
        RuleBase(inputs=(x,), outputs=(y,), rules=(Rule(Is("q", "P"), {"y": "up"}),))
    with pytest.raises(ValueError, match="unknown term 'N'"):
        RuleBase(inputs=(x,), outputs=(y,), rules=(Rule(Is("x", "N"), {"y": "up"}),))
    with pytest.raises(ValueError, match="unknown term 'down'"):
        RuleBase(inputs=(x,), outputs=(y,), rules=(Rule(Is("x", "P"), {"y": "down"}),))
    z = Variable("z", (-1.0, 1.0), {"up": singleton(1.0)})
    with pytest.raises(ValueError, match="concluded by no rule"):
        RuleBase(inputs=(x,), outputs=(y, z), rules=(Rule(Is("x", "P"), {"y": "up"}),))
    with pytest.raises(ValueError, match="used twice"):
        RuleBase(inputs=(x,), outputs=(x,), rules=(Rule(Is("x", "P"), {"x": "P"}),))
    with pytest.raises(ValueError, match="weight"):
        Rule(Is("x", "P"), {"y": "up"}, weight=0.0)
    with pytest.raises(ValueError, match="universe"):
        Variable("w", (1.0, 1.0), {"P": right_shoulder(0.0, 1.0)})


def test_rules_read_as_text() -> None:
    rule = Rule(Is("a", "P") & ~(Is("b", "N") | Is("c", "Z")), {"u": "PB"}, weight=0.5)
    assert str(rule) == "IF a IS P AND NOT (b IS N OR c IS Z) THEN u IS PB (weight 0.5)"
    # Chained ANDs are one flat AND.
    assert str(Is("a", "P") & Is("b", "N") & Is("c", "Z")) == "a IS P AND b IS N AND c IS Z"
