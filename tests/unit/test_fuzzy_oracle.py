"""The fuzzy engine's Mamdani inference against scikit-fuzzy, used as an oracle.

scikit-fuzzy discretises every universe and integrates the sampled polyline; our engine
integrates the clipped sets exactly. The universes below put every membership vertex on
a sample, so the two differ only by where clipped sets cross between samples (O(h^2),
about 1e-5 here): 1e-3 is a real bound, not a formality.

Cost: ``skfuzzy.control.ControlSystemSimulation`` takes ~0.7 ms for the paper's 2-rule
controller (all 10,000 inputs go through it) but ~20 ms for the 27-rule base, which would
be over three minutes for 10,000 inputs. For that base all 10,000 inputs go through
scikit-fuzzy's lower-level functions computing the same Mamdani inference
(``trapmf``/``trimf`` sets, ``interp_membership`` fuzzification, ``np.fmin``/``np.fmax``
for AND, implication and aggregation, ``defuzz(..., "centroid")``), and a random subset
of 150 also goes through the full ``ControlSystemSimulation``, which checks that the
lower-level path is what scikit-fuzzy's own control API computes.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

skfuzzy = pytest.importorskip("skfuzzy")
ctrl = pytest.importorskip("skfuzzy.control")

from pilot.forward.waypoint import ORIENTATION, TURN, orientation_rule_base  # noqa: E402
from pilot.fuzzy import (  # noqa: E402
    Is,
    Mamdani,
    Rule,
    RuleBase,
    Variable,
    left_shoulder,
    right_shoulder,
    triangle,
)

# skfuzzy 0.5 calls np.maximum with a positional ``out``, which numpy 2 deprecates.
pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")

N_INPUTS = 10_000
TOLERANCE = 1e-3
BAND_RAD = math.radians(5.0)
INPUT_TERMS = {
    "N": left_shoulder(-1.0, 0.0),
    "Z": triangle(-1.0, 0.0, 1.0),
    "P": right_shoulder(0.0, 1.0),
}
OUTPUT_TERMS = {
    "NB": triangle(-1.0, -1.0, -0.5),
    "NS": triangle(-1.0, -0.5, 0.0),
    "Z": triangle(-0.5, 0.0, 0.5),
    "PS": triangle(0.0, 0.5, 1.0),
    "PB": triangle(0.5, 1.0, 1.0),
}
OUTPUT_NAMES = ("NB", "NS", "Z", "PS", "PB")
SIGN = {"N": -1, "Z": 0, "P": 1}
INPUT_NAMES = ("a", "b", "c")


def random_inputs(
    rng: np.random.Generator, lo: float, hi: float, shape: tuple[int, ...]
) -> np.ndarray:
    """Uniform over the universe, with 2 % beyond it (both sides clip to the universe)."""
    span = hi - lo
    return rng.uniform(lo - 0.01 * span, hi + 0.01 * span, shape)


# --- the paper's controller (1 input, 2 rules): the full skfuzzy control API ---------------


def paper_skfuzzy() -> object:
    universe = np.linspace(-math.pi, math.pi, 3601)  # 0.1 deg samples: +-5 deg are on it
    orientation = ctrl.Antecedent(universe, ORIENTATION)
    orientation["L"] = skfuzzy.trapmf(universe, [-BAND_RAD, BAND_RAD, math.pi, math.pi])
    orientation["R"] = skfuzzy.trapmf(universe, [-math.pi, -math.pi, -BAND_RAD, BAND_RAD])
    out_universe = np.linspace(-1.0, 1.0, 201)
    turn = ctrl.Consequent(out_universe, TURN, defuzzify_method="centroid")
    turn["left"] = skfuzzy.trimf(out_universe, [0.0, 1.0, 1.0])
    turn["right"] = skfuzzy.trimf(out_universe, [-1.0, -1.0, 0.0])
    system = ctrl.ControlSystem(
        [ctrl.Rule(orientation["L"], turn["left"]), ctrl.Rule(orientation["R"], turn["right"])]
    )
    return ctrl.ControlSystemSimulation(system, cache=False)


def test_paper_controller_matches_skfuzzy_on_10000_inputs() -> None:
    engine = Mamdani(orientation_rule_base(BAND_RAD))
    sim = paper_skfuzzy()
    rng = np.random.default_rng(7)
    # Half over the whole circle, half inside and around the proportional band.
    xs = np.concatenate(
        [
            random_inputs(rng, -math.pi, math.pi, (N_INPUTS // 2,)),
            rng.uniform(-3 * BAND_RAD, 3 * BAND_RAD, N_INPUTS - N_INPUTS // 2),
        ]
    )
    worst = 0.0
    for x in xs:
        sim.input[ORIENTATION] = float(x)  # type: ignore[attr-defined]
        sim.compute()  # type: ignore[attr-defined]
        expected = float(sim.output[TURN])  # type: ignore[attr-defined]
        got = engine.infer({ORIENTATION: float(x)})[TURN]
        worst = max(worst, abs(got - expected))
    assert worst < TOLERANCE, f"largest difference {worst:.2e}"


# --- a 3-input, 27-rule base ----------------------------------------------------------------


def rule_table() -> list[tuple[tuple[str, str, str], str]]:
    """Every (a, b, c) term triple -> output term by the clamped sign sum a + b - c."""
    table = []
    for ta, tb, tc in itertools.product("NZP", repeat=3):
        s = SIGN[ta] + SIGN[tb] - SIGN[tc]
        table.append(((ta, tb, tc), OUTPUT_NAMES[max(-2, min(2, s)) + 2]))
    return table


def rule_base_27() -> RuleBase:
    rules = tuple(
        Rule(Is("a", ta) & Is("b", tb) & Is("c", tc), {"u": out})
        for (ta, tb, tc), out in rule_table()
    )
    return RuleBase(
        inputs=tuple(Variable(n, (-2.0, 2.0), INPUT_TERMS) for n in INPUT_NAMES),
        outputs=(Variable("u", (-1.0, 1.0), OUTPUT_TERMS),),
        rules=rules,
    )


IN_UNIVERSE = np.linspace(-2.0, 2.0, 401)
OUT_UNIVERSE = np.linspace(-1.0, 1.0, 401)


def skfuzzy_input_sets() -> dict[str, np.ndarray]:
    u = IN_UNIVERSE
    return {
        "N": skfuzzy.trapmf(u, [-2.0, -2.0, -1.0, 0.0]),
        "Z": skfuzzy.trimf(u, [-1.0, 0.0, 1.0]),
        "P": skfuzzy.trapmf(u, [0.0, 1.0, 2.0, 2.0]),
    }


def skfuzzy_output_sets() -> dict[str, np.ndarray]:
    return {
        name: skfuzzy.trimf(OUT_UNIVERSE, [mf.a, mf.b, mf.d]) for name, mf in OUTPUT_TERMS.items()
    }


def skfuzzy_lowlevel_27(xs: np.ndarray) -> np.ndarray:
    """Mamdani over the 27 rules with skfuzzy's functions, vectorised over the inputs."""
    in_sets = skfuzzy_input_sets()
    out_sets = skfuzzy_output_sets()
    clipped = np.clip(xs, IN_UNIVERSE[0], IN_UNIVERSE[-1])  # skfuzzy clips to the universe
    degree = {
        (name, term): skfuzzy.interp_membership(IN_UNIVERSE, mf, clipped[:, k])
        for k, name in enumerate(INPUT_NAMES)
        for term, mf in in_sets.items()
    }
    cut = {name: np.zeros(len(xs)) for name in OUTPUT_NAMES}
    for (ta, tb, tc), out in rule_table():
        strength = np.fmin(np.fmin(degree[("a", ta)], degree[("b", tb)]), degree[("c", tc)])
        cut[out] = np.fmax(cut[out], strength)  # max accumulation of the rules' cuts
    aggregated = np.zeros((len(xs), len(OUT_UNIVERSE)))
    for name in OUTPUT_NAMES:
        aggregated = np.fmax(aggregated, np.fmin(cut[name][:, None], out_sets[name][None, :]))
    return np.array([skfuzzy.defuzz(OUT_UNIVERSE, row, "centroid") for row in aggregated])


def skfuzzy_control_27() -> object:
    in_sets = skfuzzy_input_sets()
    antecedents = {}
    for name in INPUT_NAMES:
        antecedent = ctrl.Antecedent(IN_UNIVERSE, name)
        for term, mf in in_sets.items():
            antecedent[term] = mf
        antecedents[name] = antecedent
    u = ctrl.Consequent(OUT_UNIVERSE, "u", defuzzify_method="centroid")
    for term, mf in skfuzzy_output_sets().items():
        u[term] = mf
    rules = [
        ctrl.Rule(antecedents["a"][ta] & antecedents["b"][tb] & antecedents["c"][tc], u[out])
        for (ta, tb, tc), out in rule_table()
    ]
    return ctrl.ControlSystemSimulation(ctrl.ControlSystem(rules), cache=False)


def test_27_rule_base_matches_skfuzzy_on_10000_inputs() -> None:
    engine = Mamdani(rule_base_27())
    rng = np.random.default_rng(11)
    xs = random_inputs(rng, -2.0, 2.0, (N_INPUTS, 3))
    expected = skfuzzy_lowlevel_27(xs)
    got = np.array(
        [engine.infer(dict(zip(INPUT_NAMES, map(float, x), strict=True)))["u"] for x in xs]
    )
    worst = float(np.max(np.abs(got - expected)))
    assert worst < TOLERANCE, f"largest difference {worst:.2e}"
    # The output really varies over the inputs: the comparison is not of constants.
    assert float(np.ptp(got)) > 1.0


def test_skfuzzy_lowlevel_path_is_what_its_control_api_computes() -> None:
    rng = np.random.default_rng(13)
    xs = random_inputs(rng, -2.0, 2.0, (150, 3))
    lowlevel = skfuzzy_lowlevel_27(xs)
    sim = skfuzzy_control_27()
    worst = 0.0
    for x, low in zip(xs, lowlevel, strict=True):
        for name, value in zip(INPUT_NAMES, x, strict=True):
            sim.input[name] = float(value)  # type: ignore[attr-defined]
        sim.compute()  # type: ignore[attr-defined]
        worst = max(worst, abs(float(sim.output["u"]) - low))  # type: ignore[attr-defined]
    assert worst < TOLERANCE, f"largest difference {worst:.2e}"


# --- OR and NOT ------------------------------------------------------------------------------


def test_or_and_not_match_skfuzzy() -> None:
    terms = {
        "N": left_shoulder(-1.0, 0.0),
        "Z": triangle(-1.0, 0.0, 1.0),
        "P": right_shoulder(0.0, 1.0),
    }
    base = RuleBase(
        inputs=(Variable("a", (-2.0, 2.0), terms), Variable("b", (-2.0, 2.0), terms)),
        outputs=(Variable("u", (-1.0, 1.0), OUTPUT_TERMS),),
        rules=(
            Rule(Is("a", "P") | Is("b", "P"), {"u": "PB"}),
            Rule(Is("a", "N") & ~Is("b", "P"), {"u": "NS"}),
            Rule(~(Is("a", "Z") | Is("b", "N")), {"u": "Z"}),
            Rule(Is("a", "Z") & Is("b", "Z"), {"u": "NB"}),
        ),
    )
    engine = Mamdani(base)
    in_sets = skfuzzy_input_sets()
    a, b = (ctrl.Antecedent(IN_UNIVERSE, name) for name in "ab")
    for antecedent in (a, b):
        for term, mf in in_sets.items():
            antecedent[term] = mf
    u = ctrl.Consequent(OUT_UNIVERSE, "u", defuzzify_method="centroid")
    for term, mf in skfuzzy_output_sets().items():
        u[term] = mf
    system = ctrl.ControlSystem(
        [
            ctrl.Rule(a["P"] | b["P"], u["PB"]),
            ctrl.Rule(a["N"] & ~b["P"], u["NS"]),
            ctrl.Rule(~(a["Z"] | b["N"]), u["Z"]),
            ctrl.Rule(a["Z"] & b["Z"], u["NB"]),
        ]
    )
    sim = ctrl.ControlSystemSimulation(system, cache=False)
    rng = np.random.default_rng(17)
    worst = 0.0
    for x in random_inputs(rng, -2.0, 2.0, (500, 2)):
        sim.input["a"], sim.input["b"] = float(x[0]), float(x[1])
        try:
            sim.compute()
        except (ValueError, AssertionError):  # skfuzzy: no rule fired -> ours must agree
            with pytest.raises(ValueError, match="no rule"):
                engine.infer({"a": float(x[0]), "b": float(x[1])})
            continue
        got = engine.infer({"a": float(x[0]), "b": float(x[1])})["u"]
        worst = max(worst, abs(got - float(sim.output["u"])))
    assert worst < TOLERANCE, f"largest difference {worst:.2e}"
