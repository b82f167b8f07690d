"""Rule bases as data: linguistic variables, antecedents (IS, AND, OR, NOT) and rules.

A rule base is validated when it is built: every rule names existing variables and
terms, every output is concluded by at least one rule. AND is the minimum, OR the
maximum and NOT the complement (Zadeh's operators, as in scikit-fuzzy's defaults).

>>> from pilot.fuzzy.membership import left_shoulder, right_shoulder, singleton
>>> x_terms = {"N": left_shoulder(-1, 1), "P": right_shoulder(-1, 1)}
>>> base = RuleBase(
...     inputs=(Variable("x", (-1.0, 1.0), x_terms),),
...     outputs=(Variable("y", (-1.0, 1.0), {"down": singleton(-1.0), "up": singleton(1.0)}),),
...     rules=(Rule(Is("x", "N"), {"y": "down"}), Rule(Is("x", "P"), {"y": "up"})),
... )
>>> print(base.rules[0])
IF x IS N THEN y IS down
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

from pilot.fuzzy.membership import MembershipFunction


@dataclass(frozen=True, eq=False)
class Variable:
    """A linguistic variable: a name, a universe ``(lo, hi)`` and named terms.

    Input values outside the universe are clipped to it before fuzzification.
    """

    name: str
    universe: tuple[float, float]
    terms: Mapping[str, MembershipFunction]

    def __post_init__(self) -> None:
        lo, hi = self.universe
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise ValueError(f"variable {self.name!r}: universe must be finite with lo < hi")
        if not self.terms:
            raise ValueError(f"variable {self.name!r} has no terms")
        object.__setattr__(self, "terms", MappingProxyType(dict(self.terms)))


class Antecedent:
    """Base of the IF part; ``&``, ``|`` and ``~`` build AND, OR and NOT."""

    def __and__(self, other: Antecedent) -> And:
        return And(*_flat(self, And), *_flat(other, And))

    def __or__(self, other: Antecedent) -> Or:
        return Or(*_flat(self, Or), *_flat(other, Or))

    def __invert__(self) -> Not:
        return Not(self)

    def leaves(self) -> tuple[Is, ...]:
        """Every ``Is`` clause of this antecedent, left to right."""
        raise NotImplementedError


@dataclass(frozen=True)
class Is(Antecedent):
    """``variable IS term``: the degree of the variable's value in the term."""

    variable: str
    term: str

    def leaves(self) -> tuple[Is, ...]:
        return (self,)

    def __str__(self) -> str:
        return f"{self.variable} IS {self.term}"


@dataclass(frozen=True, init=False)
class And(Antecedent):
    """All of the parts (minimum of their degrees)."""

    parts: tuple[Antecedent, ...]

    def __init__(self, *parts: Antecedent) -> None:
        if len(parts) < 2:
            raise ValueError("AND needs at least two parts")
        object.__setattr__(self, "parts", parts)

    def leaves(self) -> tuple[Is, ...]:
        return tuple(leaf for part in self.parts for leaf in part.leaves())

    def __str__(self) -> str:
        return " AND ".join(_bracket(p) for p in self.parts)


@dataclass(frozen=True, init=False)
class Or(Antecedent):
    """Any of the parts (maximum of their degrees)."""

    parts: tuple[Antecedent, ...]

    def __init__(self, *parts: Antecedent) -> None:
        if len(parts) < 2:
            raise ValueError("OR needs at least two parts")
        object.__setattr__(self, "parts", parts)

    def leaves(self) -> tuple[Is, ...]:
        return tuple(leaf for part in self.parts for leaf in part.leaves())

    def __str__(self) -> str:
        return " OR ".join(_bracket(p) for p in self.parts)


@dataclass(frozen=True)
class Not(Antecedent):
    """The complement of a part (one minus its degree)."""

    part: Antecedent

    def leaves(self) -> tuple[Is, ...]:
        return self.part.leaves()

    def __str__(self) -> str:
        return f"NOT {_bracket(self.part)}"


def _flat(part: Antecedent, kind: type[And | Or]) -> tuple[Antecedent, ...]:
    """``part``'s own parts when it is already a ``kind`` (AND and OR are associative)."""
    return part.parts if isinstance(part, kind) else (part,)


def _bracket(part: Antecedent) -> str:
    return f"({part})" if isinstance(part, And | Or) else str(part)


@dataclass(frozen=True)
class Rule:
    """``IF antecedent THEN output IS term [AND ...]``, optionally weighted (0, 1].

    The weight scales the rule's firing strength (scikit-fuzzy's consequent weight).
    """

    antecedent: Antecedent
    consequent: Mapping[str, str]
    weight: float = 1.0

    def __post_init__(self) -> None:
        if not self.consequent:
            raise ValueError(f"rule IF {self.antecedent} has no consequent")
        if not 0.0 < self.weight <= 1.0:
            raise ValueError(f"rule weight must be in (0, 1], got {self.weight}")
        object.__setattr__(self, "consequent", MappingProxyType(dict(self.consequent)))

    def __str__(self) -> str:
        then = " AND ".join(f"{v} IS {t}" for v, t in self.consequent.items())
        weight = "" if self.weight == 1.0 else f" (weight {self.weight:g})"
        return f"IF {self.antecedent} THEN {then}{weight}"


@dataclass(frozen=True, eq=False)
class RuleBase:
    """Inputs, outputs and rules, checked for consistency when built."""

    inputs: tuple[Variable, ...]
    outputs: tuple[Variable, ...]
    rules: tuple[Rule, ...]
    _by_name: Mapping[str, Variable] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        names = [v.name for v in (*self.inputs, *self.outputs)]
        duplicates = sorted({n for n in names if names.count(n) > 1})
        if duplicates:
            raise ValueError(f"variable names used twice: {duplicates}")
        if not self.inputs or not self.outputs or not self.rules:
            raise ValueError("a rule base needs inputs, outputs and rules")
        inputs = {v.name: v for v in self.inputs}
        outputs = {v.name: v for v in self.outputs}
        for rule in self.rules:
            for leaf in rule.antecedent.leaves():
                _check_term(inputs, leaf.variable, leaf.term, rule, "input")
            for variable, term in rule.consequent.items():
                _check_term(outputs, variable, term, rule, "output")
        concluded = {v for rule in self.rules for v in rule.consequent}
        silent = sorted(set(outputs) - concluded)
        if silent:
            raise ValueError(f"outputs concluded by no rule: {silent}")
        object.__setattr__(self, "_by_name", MappingProxyType({**inputs, **outputs}))

    def variable(self, name: str) -> Variable:
        """The input or output variable called ``name``."""
        return self._by_name[name]

    def describe(self) -> list[str]:
        """The rules as text, one ``IF ... THEN ...`` line each."""
        return [str(rule) for rule in self.rules]


def _check_term(
    variables: Mapping[str, Variable], name: str, term: str, rule: Rule, role: str
) -> None:
    if name not in variables:
        raise ValueError(f"rule '{rule}' names unknown {role} variable {name!r}")
    if term not in variables[name].terms:
        raise ValueError(f"rule '{rule}' names unknown term {term!r} of {role} {name!r}")
