"""The PARAM protocol over the model's tunables (all MAV_PARAM_TYPE_REAL32).

PARAM_REQUEST_LIST answers every PARAM_VALUE to the requester; PARAM_REQUEST_READ one,
by name or index (unknown ones are not answered, as the protocol says). PARAM_SET is
range-checked against the ``ParamSpec`` before the model sees it; the answer is always a
PARAM_VALUE with the value in force: on success to every ground station, on refusal
(unknown name, out of range, not finite, refused by the model) to the sender only,
with a STATUSTEXT saying why.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from gateway.mavlink import events as mavlink_events
from gateway.mavlink.model import ParamSpec, VehicleModel
from gateway.mavlink.outbox import Outbox
from gateway.mavlink.transport import Peer

_REAL32 = mavlink.MAV_PARAM_TYPE_REAL32


def param_name(raw: str | bytes) -> str:
    """A param id field as text (pymavlink gives str or bytes, NUL-padded or not)."""
    if isinstance(raw, bytes | bytearray):
        raw = bytes(raw).decode("ascii", errors="replace")
    return raw.split("\x00", 1)[0]


class ParamService:
    """Handles PARAM_* messages for a fixed list of tunables."""

    def __init__(self, model: VehicleModel, outbox: Outbox) -> None:
        self._model = model
        self._out = outbox
        self._specs: Sequence[ParamSpec] = tuple(model.parameters())
        self._index = {spec.name: i for i, spec in enumerate(self._specs)}
        if len(self._index) != len(self._specs):
            raise ValueError("the vehicle model declares a parameter name twice")
        self.unknown_requests = 0

    def handle(self, msg: Any, peer: Peer) -> None:
        kind = msg.get_type()
        if kind == "PARAM_REQUEST_LIST":
            for index in range(len(self._specs)):
                self._out.reply(self._value(index), peer)
        elif kind == "PARAM_REQUEST_READ":
            found = self._find(param_name(msg.param_id), int(msg.param_index))
            if found is None:
                self.unknown_requests += 1
            else:
                self._out.reply(self._value(found), peer)
        elif kind == "PARAM_SET":
            self._set(param_name(msg.param_id), float(msg.param_value), peer)

    def echo(self, name: str, peer: Peer) -> None:
        """Answer a refused PARAM_SET with the value in force (nothing for an unknown name)."""
        index = self._index.get(name)
        if index is not None:
            self._out.reply(self._value(index), peer)

    def _find(self, name: str, index: int) -> int | None:
        if index >= 0:
            return index if index < len(self._specs) else None
        return self._index.get(name)

    def _value(self, index: int) -> Any:
        spec = self._specs[index]
        return mavlink.MAVLink_param_value_message(
            spec.name.encode("ascii"),
            self._model.get_param(spec.name),
            _REAL32,
            len(self._specs),
            index,
        )

    def _set(self, name: str, value: float, peer: Peer) -> None:
        index = self._index.get(name)
        if index is None:
            self.unknown_requests += 1
            self._out.note(mavlink_events.PARAM_REJECTED, f"no parameter {name!r}")
            return
        spec = self._specs[index]
        if not (math.isfinite(value) and spec.min_value <= value <= spec.max_value):
            reason = f"{value:g} outside [{spec.min_value:g}, {spec.max_value:g}] {spec.unit}"
        else:
            outcome = self._model.set_param(name, value)
            if outcome.accepted:
                self._out.broadcast(self._value(index))
                self._out.note(mavlink_events.PARAM_SET, f"{name} = {value:g} {spec.unit}")
                return
            reason = outcome.reason or outcome.result.name
        self._out.reply(self._value(index), peer)
        self._out.note(mavlink_events.PARAM_REJECTED, f"{name}: {reason.strip()}")
