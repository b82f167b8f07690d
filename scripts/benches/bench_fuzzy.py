"""Fuzzy engine speed against scikit-fuzzy, same rule bases, same run.

Two rule bases: the paper's "go to a waypoint" controller (1 input, 2 rules) and a
3-input, 27-rule base (the oracle test's). scikit-fuzzy runs its control API
(``ControlSystemSimulation``, Mamdani + centroid, cache off, a fresh input each time);
ours runs both the weighted average the pilot uses and Mamdani with the exact centroid.
Each figure is microseconds per evaluation, its baseline the scikit-fuzzy figure;
``fuzzy_speedup_vs_skfuzzy`` is the pilot's inference (weighted average) on the paper's
controller, and ``fuzzy_mamdani_speedup_vs_skfuzzy`` the same inference as scikit-fuzzy's
(Mamdani) on the 27-rule base, the harder comparison.
"""

from __future__ import annotations

import itertools
import math
import time
import warnings
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import skfuzzy  # the test extra, which `make bench` installs
from skfuzzy import control as ctrl

from pilot.forward.waypoint import ORIENTATION, TURN, orientation_rule_base
from pilot.fuzzy import (
    Is,
    Mamdani,
    Rule,
    RuleBase,
    Variable,
    WeightedAverage,
    left_shoulder,
    right_shoulder,
    triangle,
)
from scripts.benches.figure import Figure

BAND_RAD = math.radians(5.0)
SIGN = {"N": -1, "Z": 0, "P": 1}
OUTPUTS = ("NB", "NS", "Z", "PS", "PB")
OUTPUT_TERMS = {
    "NB": (-1.0, -1.0, -0.5),
    "NS": (-1.0, -0.5, 0.0),
    "Z": (-0.5, 0.0, 0.5),
    "PS": (0.0, 0.5, 1.0),
    "PB": (0.5, 1.0, 1.0),
}


def table_27() -> list[tuple[tuple[str, str, str], str]]:
    rows = []
    for ta, tb, tc in itertools.product("NZP", repeat=3):
        s = SIGN[ta] + SIGN[tb] - SIGN[tc]
        rows.append(((ta, tb, tc), OUTPUTS[max(-2, min(2, s)) + 2]))
    return rows


def ours_27() -> RuleBase:
    terms = {"N": left_shoulder(-1, 0), "Z": triangle(-1, 0, 1), "P": right_shoulder(0, 1)}
    return RuleBase(
        inputs=tuple(Variable(n, (-2.0, 2.0), terms) for n in "abc"),
        outputs=(Variable("u", (-1.0, 1.0), {k: triangle(*v) for k, v in OUTPUT_TERMS.items()}),),
        rules=tuple(
            Rule(Is("a", a) & Is("b", b) & Is("c", c), {"u": out}) for (a, b, c), out in table_27()
        ),
    )


def skfuzzy_paper() -> Any:
    u = np.linspace(-math.pi, math.pi, 3601)
    orientation = ctrl.Antecedent(u, ORIENTATION)
    orientation["L"] = skfuzzy.trapmf(u, [-BAND_RAD, BAND_RAD, math.pi, math.pi])
    orientation["R"] = skfuzzy.trapmf(u, [-math.pi, -math.pi, -BAND_RAD, BAND_RAD])
    v = np.linspace(-1.0, 1.0, 201)
    turn = ctrl.Consequent(v, TURN, defuzzify_method="centroid")
    turn["left"] = skfuzzy.trimf(v, [0.0, 1.0, 1.0])
    turn["right"] = skfuzzy.trimf(v, [-1.0, -1.0, 0.0])
    rules = [ctrl.Rule(orientation["L"], turn["left"]), ctrl.Rule(orientation["R"], turn["right"])]
    return ctrl.ControlSystemSimulation(ctrl.ControlSystem(rules), cache=False)


def skfuzzy_27() -> Any:
    u = np.linspace(-2.0, 2.0, 401)
    v = np.linspace(-1.0, 1.0, 401)
    antecedents = {}
    for name in "abc":
        a = ctrl.Antecedent(u, name)
        a["N"] = skfuzzy.trapmf(u, [-2.0, -2.0, -1.0, 0.0])
        a["Z"] = skfuzzy.trimf(u, [-1.0, 0.0, 1.0])
        a["P"] = skfuzzy.trapmf(u, [0.0, 1.0, 2.0, 2.0])
        antecedents[name] = a
    out = ctrl.Consequent(v, "u", defuzzify_method="centroid")
    for k, abc in OUTPUT_TERMS.items():
        out[k] = skfuzzy.trimf(v, list(abc))
    rules = [
        ctrl.Rule(antecedents["a"][a] & antecedents["b"][b] & antecedents["c"][c], out[o])
        for (a, b, c), o in table_27()
    ]
    return ctrl.ControlSystemSimulation(ctrl.ControlSystem(rules), cache=False)


def per_call_us(call: Callable[[Sequence[float]], object], inputs: np.ndarray) -> float:
    """Median over 5 passes of the mean microseconds per call over ``inputs``."""
    passes = []
    for _ in range(5):
        t0 = time.perf_counter()
        for x in inputs:
            call(x)
        passes.append((time.perf_counter() - t0) / len(inputs) * 1e6)
    return float(np.median(passes))


def skfuzzy_call(sim: Any, names: Sequence[str], out: str) -> Callable[[Sequence[float]], object]:
    def call(x: Sequence[float]) -> object:
        for name, value in zip(names, x, strict=True):
            sim.input[name] = float(value)
        sim.compute()
        return sim.output[out]

    return call


def ours_call(
    engine: WeightedAverage | Mamdani, names: Sequence[str]
) -> Callable[[Sequence[float]], object]:
    def call(x: Sequence[float]) -> object:
        return engine.infer(dict(zip(names, map(float, x), strict=True)))

    return call


def run() -> list[Figure]:
    warnings.filterwarnings("ignore", category=DeprecationWarning)  # skfuzzy on numpy 2
    rng = np.random.default_rng(5)
    paper = orientation_rule_base(BAND_RAD)
    base27 = ours_27()
    cases = {
        "paper": (
            (ORIENTATION,),
            TURN,
            paper,
            skfuzzy_paper(),
            rng.uniform(-math.pi, math.pi, (400, 1)),
        ),
        "27": (("a", "b", "c"), "u", base27, skfuzzy_27(), rng.uniform(-2.0, 2.0, (400, 3))),
    }
    figures: list[Figure] = []
    speedups: dict[str, float] = {}
    for label, (names, out, base, sim, inputs) in cases.items():
        sk_inputs = inputs if label == "paper" else inputs[:40]
        sk_us = per_call_us(skfuzzy_call(sim, names, out), sk_inputs)
        wa_us = per_call_us(ours_call(WeightedAverage(base), names), inputs)
        mam_us = per_call_us(ours_call(Mamdani(base), names), inputs)
        rules = f"{len(base.inputs)} in/{len(base.rules)} rules"
        figures += [
            Figure(f"skfuzzy_{label}_us", sk_us, "us", f"reference ({rules})"),
            Figure(f"fuzzy_{label}_weighted_avg_us", wa_us, "us", "", sk_us, f"skfuzzy_{label}_us"),
            Figure(f"fuzzy_{label}_mamdani_us", mam_us, "us", "", sk_us, f"skfuzzy_{label}_us"),
        ]
        speedups[f"wa_{label}"] = sk_us / wa_us
        speedups[f"mamdani_{label}"] = sk_us / mam_us
    figures += [
        Figure("fuzzy_speedup_vs_skfuzzy", speedups["wa_paper"], "x", ">= 100x"),
        Figure("fuzzy_speedup_vs_skfuzzy_27", speedups["wa_27"], "x", ">= 100x"),
        Figure("fuzzy_mamdani_speedup_vs_skfuzzy", speedups["mamdani_27"], "x", ">= 100x"),
        Figure("fuzzy_mamdani_speedup_paper", speedups["mamdani_paper"], "x", ""),
    ]
    return figures
