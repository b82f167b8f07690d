"""A small, fast fuzzy-logic engine for the pilot's controllers (stdlib only).

Membership functions (``membership``), rule bases as data (``rules``) and two inference
methods (``inference``): weighted average / zero-order Sugeno, and Mamdani with an exact
centroid. ``docs/fuzzy-control.md`` describes the conventions.
"""

from pilot.fuzzy.inference import Mamdani, NoRuleFiredError, WeightedAverage
from pilot.fuzzy.membership import (
    MembershipFunction,
    left_shoulder,
    right_shoulder,
    singleton,
    trapezoid,
    triangle,
)
from pilot.fuzzy.rules import And, Antecedent, Is, Not, Or, Rule, RuleBase, Variable

__all__ = [
    "And",
    "Antecedent",
    "Is",
    "Mamdani",
    "MembershipFunction",
    "NoRuleFiredError",
    "Not",
    "Or",
    "Rule",
    "RuleBase",
    "Variable",
    "WeightedAverage",
    "left_shoulder",
    "right_shoulder",
    "singleton",
    "trapezoid",
    "triangle",
]
