"""Inference over a ``RuleBase``: weighted average (zero-order Sugeno) and Mamdani.

Both engines compile the rule base once (terms to indices, antecedents to small
closures) so that one evaluation is a few microseconds of plain Python.

- ``WeightedAverage``: each rule fires with strength ``w`` (antecedent degree times the
  rule weight); an output is ``sum(w * c) / sum(w)`` over the rules concluding it, where
  ``c`` is the centre of the concluded term's core (a singleton's value). With singleton
  output terms this is exactly zero-order Sugeno inference.
- ``Mamdani``: each output term is clipped at the largest strength of the rules concluding
  it (min implication, max aggregation) and the output is the centroid of the union over
  the output universe. The centroid is computed exactly: clipped trapezoids are
  piecewise linear, so the union is integrated piece by piece with its kinks found
  analytically, with no sampling of the universe.

An evaluation where no rule concluding an output fires has no defined output: it raises
``NoRuleFiredError`` (callers stop safely rather than guess).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Mapping, Sequence
from operator import itemgetter

from pilot.fuzzy.membership import MembershipFunction
from pilot.fuzzy.rules import And, Antecedent, Is, Not, Or, RuleBase

Strength = Callable[[Sequence[float]], float]


class NoRuleFiredError(ValueError):
    """No rule concluding an output fired for these inputs: the output is undefined."""


class _Compiled:
    """Terms flattened to indices and antecedents compiled to closures (shared by both engines)."""

    def __init__(self, rule_base: RuleBase) -> None:
        self.rule_base = rule_base
        self.index: dict[tuple[str, str], int] = {}
        # Per input: (name, lo, hi, ((degree index, membership degree function), ...)).
        self.fuzzifiers: list[
            tuple[str, float, float, tuple[tuple[int, Callable[[float], float]], ...]]
        ] = []
        for variable in rule_base.inputs:
            used = sorted(
                {
                    leaf.term
                    for rule in rule_base.rules
                    for leaf in rule.antecedent.leaves()
                    if leaf.variable == variable.name
                }
            )
            slots = []
            for term in used:
                self.index[(variable.name, term)] = len(self.index)
                slots.append((self.index[(variable.name, term)], variable.terms[term].degree))
            lo, hi = variable.universe
            self.fuzzifiers.append((variable.name, lo, hi, tuple(slots)))
        self.n_degrees = len(self.index)
        self.strengths: list[Strength] = [
            self._compile(rule.antecedent) for rule in rule_base.rules
        ]

    def _compile(self, antecedent: Antecedent) -> Strength:
        if isinstance(antecedent, Is):
            return itemgetter(self.index[(antecedent.variable, antecedent.term)])
        if isinstance(antecedent, And | Or):
            kind = type(antecedent)
            combine = min if kind is And else max
            flat = _flatten(antecedent, kind)
            if all(isinstance(p, Is) for p in flat):
                getter = itemgetter(*(self._leaf_index(p) for p in flat))
                return lambda d: combine(getter(d))
            parts = [self._compile(p) for p in flat]
            return lambda d: combine([f(d) for f in parts])
        if isinstance(antecedent, Not):
            inner = self._compile(antecedent.part)
            return lambda d: 1.0 - inner(d)
        raise TypeError(f"unknown antecedent type {type(antecedent).__name__}")

    def _leaf_index(self, leaf: Antecedent) -> int:
        assert isinstance(leaf, Is)
        return self.index[(leaf.variable, leaf.term)]

    def fuzzify(self, inputs: Mapping[str, float]) -> list[float]:
        """Degrees of every used (input, term), inputs clipped to their universes."""
        degrees = [0.0] * self.n_degrees
        for name, lo, hi, slots in self.fuzzifiers:
            try:
                x = float(inputs[name])
            except KeyError:
                raise ValueError(f"missing fuzzy input {name!r}") from None
            if math.isnan(x):
                raise ValueError(f"fuzzy input {name!r} is NaN")
            x = lo if x < lo else hi if x > hi else x
            for i, degree in slots:
                degrees[i] = degree(x)
        return degrees


def _flatten(node: And | Or, kind: type[And | Or]) -> list[Antecedent]:
    """The parts of nested ANDs (or ORs) as one list: both operators are associative."""
    flat: list[Antecedent] = []
    for part in node.parts:
        flat.extend(_flatten(part, kind) if isinstance(part, kind) else [part])
    return flat


class WeightedAverage:
    """Weighted-average inference (zero-order Sugeno with the terms' core centres)."""

    def __init__(self, rule_base: RuleBase) -> None:
        self._compiled = _Compiled(rule_base)
        self._outputs = tuple(v.name for v in rule_base.outputs)
        out_index = {name: k for k, name in enumerate(self._outputs)}
        # One entry per (rule, consequent): (strength, output index, term centre, weight).
        self._entries: list[tuple[Strength, int, float, float]] = []
        for rule, strength in zip(rule_base.rules, self._compiled.strengths, strict=True):
            for name, term in rule.consequent.items():
                variable = rule_base.variable(name)
                centre = variable.terms[term].core_centre(*variable.universe)
                self._entries.append((strength, out_index[name], centre, rule.weight))

    @property
    def rule_base(self) -> RuleBase:
        return self._compiled.rule_base

    def infer(self, inputs: Mapping[str, float]) -> dict[str, float]:
        """Crisp outputs for crisp ``inputs`` (by variable name)."""
        degrees = self._compiled.fuzzify(inputs)
        n = len(self._outputs)
        num = [0.0] * n
        den = [0.0] * n
        for strength, k, centre, weight in self._entries:
            w = strength(degrees) * weight
            num[k] += w * centre
            den[k] += w
        result = {}
        for k, name in enumerate(self._outputs):
            if den[k] <= 0.0:
                raise NoRuleFiredError(f"no rule for output {name!r} fired for {dict(inputs)}")
            result[name] = num[k] / den[k]
        return result


# An output term with its clip height.
_Clipped = tuple[MembershipFunction, float]


class Mamdani:
    """Mamdani inference: min implication, max aggregation, exact centroid."""

    def __init__(self, rule_base: RuleBase) -> None:
        self._compiled = _Compiled(rule_base)
        self._outputs: list[tuple[str, float, float, tuple[MembershipFunction, ...]]] = []
        term_index: dict[tuple[str, str], int] = {}
        for variable in rule_base.outputs:
            lo, hi = variable.universe
            mfs: list[MembershipFunction] = []
            for term, mf in variable.terms.items():
                if mf.is_singleton or mf.d <= lo or mf.a >= hi:
                    raise ValueError(
                        f"output term {variable.name}.{term} has no area in the universe "
                        "(Mamdani needs sets, not singletons)"
                    )
                term_index[(variable.name, term)] = len(mfs)
                mfs.append(mf)
            self._outputs.append((variable.name, lo, hi, tuple(mfs)))
        out_index = {name: k for k, (name, *_rest) in enumerate(self._outputs)}
        self._rules: list[tuple[Strength, tuple[tuple[int, int, float], ...]]] = []
        for rule, strength in zip(rule_base.rules, self._compiled.strengths, strict=True):
            consequents = tuple(
                (out_index[name], term_index[(name, term)], rule.weight)
                for name, term in rule.consequent.items()
            )
            self._rules.append((strength, consequents))

    @property
    def rule_base(self) -> RuleBase:
        return self._compiled.rule_base

    def infer(self, inputs: Mapping[str, float]) -> dict[str, float]:
        """Crisp outputs for crisp ``inputs`` (by variable name)."""
        degrees = self._compiled.fuzzify(inputs)
        cuts = [[0.0] * len(mfs) for _name, _lo, _hi, mfs in self._outputs]
        for strength, consequents in self._rules:
            w = strength(degrees)
            if w > 0.0:
                for k, t, weight in consequents:
                    ww = w * weight
                    cuts[k][t] = max(cuts[k][t], ww)
        result = {}
        for (name, lo, hi, mfs), levels in zip(self._outputs, cuts, strict=True):
            clipped = [(mf, h) for mf, h in zip(mfs, levels, strict=True) if h > 0.0]
            area, moment = _union_integrals(clipped, lo, hi)
            if area <= 0.0:
                raise NoRuleFiredError(f"no rule for output {name!r} fired for {dict(inputs)}")
            result[name] = moment / area
        return result


def _union_integrals(clipped: list[_Clipped], lo: float, hi: float) -> tuple[float, float]:
    """Area and first moment over ``[lo, hi]`` of ``max_t min(h_t, mu_t(y))``.

    Between consecutive vertices of the clipped trapezoids every clipped term is linear,
    so the union is the upper envelope of straight lines there, integrated exactly.
    """
    if not clipped:
        return 0.0, 0.0
    cuts = {lo, hi}
    for mf, h in clipped:
        for y in (mf.a, mf.a + h * (mf.b - mf.a), mf.d - h * (mf.d - mf.c), mf.d):
            if lo < y < hi:  # infinite shoulders give NaN or inf here and are skipped
                cuts.add(y)
    points = sorted(cuts)
    area = 0.0
    moment = 0.0
    for p, q in itertools.pairwise(points):
        mid = 0.5 * (p + q)
        lines = []
        for mf, h in clipped:
            mu = mf.degree(mid)
            if mu >= h:
                lines.append((h, h))
            else:
                s = mf.slope(mid)
                lines.append((mu + s * (p - mid), mu + s * (q - mid)))
        a, m = _envelope_integrals(p, q, lines)
        area += a
        moment += m
    return area, moment


def _envelope_integrals(
    p: float, q: float, lines: list[tuple[float, float]]
) -> tuple[float, float]:
    """Area and first moment over ``[p, q]`` of the upper envelope of straight lines.

    Each line is given by its values at ``p`` and ``q``. Where the line that is highest
    at ``p`` is not the highest at ``q``, the interval is split at their crossing.
    """
    if len(lines) == 1:
        return _segment_integrals(p, q, *lines[0])
    top_p = max(range(len(lines)), key=lambda i: (lines[i][0], lines[i][1]))
    top_q = max(range(len(lines)), key=lambda i: (lines[i][1], lines[i][0]))
    u_p, v_p = lines[top_p]
    u_q, v_q = lines[top_q]
    if v_p >= v_q - 1e-12 or q - p <= 1e-15:
        return _segment_integrals(p, q, u_p, v_p)
    # Crossing of the two lines: u_p >= u_q at p and v_p < v_q at q.
    frac = (u_p - u_q) / ((u_p - u_q) + (v_q - v_p))
    r = p + frac * (q - p)
    at_r = [u + frac * (v - u) for u, v in lines]
    left = _envelope_integrals(p, r, [(u, w) for (u, _v), w in zip(lines, at_r, strict=True)])
    right = _envelope_integrals(r, q, [(w, v) for (_u, v), w in zip(lines, at_r, strict=True)])
    return left[0] + right[0], left[1] + right[1]


def _segment_integrals(p: float, q: float, yp: float, yq: float) -> tuple[float, float]:
    """Exact area and first moment of the straight segment from ``(p, yp)`` to ``(q, yq)``."""
    width = q - p
    area = 0.5 * width * (yp + yq)
    moment = width / 6.0 * (yp * (2.0 * p + q) + yq * (p + 2.0 * q))
    return area, moment
