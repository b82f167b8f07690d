"""A scenario's ``[[faults]]`` entries, and the same grammar on the command line
(``morca sim --fault KIND:KEY=VALUE,…``)."""

from __future__ import annotations

import math
from functools import cache
from typing import Any

from drivers.cia402.config import frame_names
from drivers.codec import Codec
from drivers.protocol import ALL_NODES, PILOT_NODE
from gateway.toml_schema import REQUIRED, Problems, Table
from vcan_sim.scenarios.model import FRAME_FAULTS, FaultKind, FaultSpec, ScenarioError

# Per fault kind: which parameter keys it takes, with defaults (``REQUIRED``: required).
_FAULT_PARAMS: dict[FaultKind, dict[str, Any]] = {
    FaultKind.DROP_FRAMES: {"probability": 1.0},
    FaultKind.DELAY_FRAMES: {"delay_s": REQUIRED, "probability": 1.0},
    FaultKind.DUPLICATE_FRAMES: {"probability": 1.0},
    FaultKind.CORRUPT_FRAMES: {"probability": 1.0},
    FaultKind.DEAD_NODE: {},
    FaultKind.STUCK_ENCODER: {},
    FaultKind.GYRO_BIAS_STEP: {"axis": "z", "step_rad_s": REQUIRED},
    FaultKind.OVERHEAT: {"extra_heat_w": 10.0},
    FaultKind.JAMMED_STEERING: {},
}


def read_fault(table: Table) -> FaultSpec:
    """One ``[[faults]]`` entry (``docs/faults.md``)."""
    kind = FaultKind(table.string("kind", choices=[k.value for k in FaultKind]))
    target = table.string("target")
    nodes, messages = _dbc_names()
    if kind in FRAME_FAULTS:
        allowed = sorted(nodes | messages)
        ok = target in nodes or target in messages
    else:
        prefix = {
            FaultKind.STUCK_ENCODER: "WD_",
            FaultKind.OVERHEAT: "WD_",
            FaultKind.JAMMED_STEERING: "SD_",
            FaultKind.GYRO_BIAS_STEP: "IMU",
        }.get(kind, "")
        allowed = sorted(n for n in nodes if n.startswith(prefix) and n != "PILOT")
        ok = target in allowed
    if not ok:
        table.fail(
            "target", f"{target!r} is not a target of {kind.value} (one of: {', '.join(allowed)})"
        )
    start_s = table.number("start_s", minimum=0.0)
    end_s = table.optional_number("end_s")
    if end_s is not None and end_s <= start_s:
        table.fail("end_s", f"must be after start_s ({start_s:g}), got {end_s:g}")
    params = _FAULT_PARAMS[kind]
    values: dict[str, float | str | None] = {}
    for key, default in params.items():
        if key == "axis":
            values[key] = table.string(key, default, choices=("x", "y", "z"))
        elif key == "probability":
            values[key] = table.number(key, default, minimum=0.0, maximum=1.0)
        elif key == "step_rad_s":
            values[key] = table.number(key, default)
        else:
            values[key] = table.number(key, default, positive=True)
    table.finish()
    probability = values.get("probability", 1.0)
    assert isinstance(probability, float)
    return FaultSpec(
        kind=kind,
        target=target,
        start_s=start_s,
        end_s=end_s,
        probability=probability,
        delay_s=_opt_float(values.get("delay_s")),
        axis=_opt_str(values.get("axis")),
        step_rad_s=_opt_float(values.get("step_rad_s")),
        extra_heat_w=_opt_float(values.get("extra_heat_w")),
    )


def _opt_float(value: float | str | None) -> float | None:
    return value if isinstance(value, float) else None


def _opt_str(value: float | str | None) -> str | None:
    return value if isinstance(value, str) else None


@cache
def _dbc_names() -> tuple[frozenset[str], frozenset[str]]:
    """Node names (``drivers.protocol``) and message names: those of ``dbc/rocky7.dbc`` and
    the CANopen frames of the CiA 402 drives (``RPDO1_WD_LF`` ...)."""
    messages = frozenset(m.name for m in Codec.load().messages) | frozenset(frame_names())
    return frozenset((*ALL_NODES, PILOT_NODE)), messages


def parse_fault_option(text: str) -> FaultSpec:
    """A fault from the command line: ``KIND:KEY=VALUE,KEY=VALUE…``.

    The keys are those of a scenario's ``[[faults]]`` entry, read by the same reader, so
    both ways of giving a fault agree:

    >>> spec = parse_fault_option("drop_frames:target=WD_LF,start_s=2,end_s=4")
    >>> spec.kind.value, spec.target, spec.start_s, spec.end_s
    ('drop_frames', 'WD_LF', 2.0, 4.0)

    Raises ``ScenarioError`` naming the bad part.
    """
    where = f"--fault {text!r}"
    kind, sep, rest = text.strip().partition(":")
    if not sep or not kind:
        raise ScenarioError(
            [
                f"{where}: expected KIND:KEY=VALUE,... (e.g. "
                "dead_node:target=WD_LF,start_s=5,end_s=10)"
            ]
        )
    data: dict[str, object] = {"kind": kind.strip()}
    for pair in filter(None, (p.strip() for p in rest.split(","))):
        key, eq, value = pair.partition("=")
        if not eq or not key.strip().isidentifier():
            raise ScenarioError([f"{where}: {pair!r} is not KEY=VALUE"])
        data[key.strip()] = _option_value(value.strip())
    problems = Problems(prefix=f"{where}: ")
    with problems.guard():
        return read_fault(Table(data, path="", problems=problems))
    raise ScenarioError(problems.lines)


def _option_value(text: str) -> object:
    """A command-line value: a number when it reads as a finite one, else a string."""
    try:
        number = float(text)
    except ValueError:
        return text
    return number if math.isfinite(number) else text


__all__ = ["parse_fault_option", "read_fault"]
