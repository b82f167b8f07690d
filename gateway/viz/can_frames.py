"""CAN frames decoded by the DBC, as one JSON channel per DBC message.

``/can/<MESSAGE>`` (``/can/WHEEL_STATUS_LF``, ``/can/SYNC`` …) carries each frame's
signals in DBC units with its ``sequence`` (counter or SYNC echo), so a plot of
``/can/WHEEL_STATUS_LF.velocity`` is one click; its JSON Schema comes from the DBC (units,
ranges). Frames the codec rejects go to ``/can/rejected`` with the reason. ``CanTap`` is
the python-can listener that hands frames over; it does nothing else on the bus's thread.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from typing import Any

import can

from drivers.codec import Codec, Frame, MessageInfo, Rejection

CAN_PREFIX = "/can/"
REJECTED_TOPIC = "/can/rejected"


def message_topic(name: str) -> str:
    return f"{CAN_PREFIX}{name}"


def message_schema(info: MessageInfo) -> dict[str, Any]:
    """The JSON Schema of ``/can/<info.name>``: every payload signal with its unit."""
    properties: dict[str, Any] = {
        "sequence": {
            "type": "integer",
            "description": f"{info.sequence_signal} (modulo {info.sequence_modulus})",
        },
    }
    for signal in info.signals:
        unit = f" ({signal.unit})" if signal.unit else ""
        properties[signal.name] = {
            "type": "integer" if signal.is_integer else "number",
            "minimum": signal.minimum,
            "maximum": signal.maximum,
            "description": f"{signal.name}{unit}",
        }
    return {
        "title": f"morca.can.{info.name}",
        "description": f"CAN id 0x{info.frame_id:03X} from {info.sender or '?'}"
        + (f" about {info.node}" if info.node else ""),
        "type": "object",
        "properties": properties,
        "required": list(properties),
        "additionalProperties": False,
    }


REJECTED_SCHEMA: dict[str, Any] = {
    "title": "morca.can.rejected",
    "description": "a frame the DBC codec did not accept, and why",
    "type": "object",
    "properties": {
        "frame_id": {"type": "integer"},
        "name": {"type": ["string", "null"]},
        "reason": {"type": "string"},
        "detail": {"type": "string"},
    },
    "required": ["frame_id", "name", "reason", "detail"],
    "additionalProperties": False,
}


class FrameJson:
    """The ``/can/<name>`` message of a decoded frame: ``{"sequence": …, signal: value …}``
    in the DBC's signal order, from a format string per message (a quarter of the cost of
    ``json.dumps``; decoded values are finite numbers, whose ``repr`` is JSON)."""

    def __init__(self, codec: Codec) -> None:
        self._formats = {
            info.name: (
                tuple(s.name for s in info.signals),
                "{" + ",".join(['"sequence":%d', *(f'"{s.name}":%r' for s in info.signals)]) + "}",
            )
            for info in codec.messages
        }

    def __call__(self, frame: Frame) -> bytes:
        names, form = self._formats[frame.name]
        values = frame.signals
        return (form % (frame.sequence, *(values[n] for n in names))).encode()


def rejection_json(rejection: Rejection) -> bytes:
    return json.dumps(
        {
            "frame_id": rejection.frame_id,
            "name": rejection.name,
            "reason": rejection.reason.value,
            "detail": rejection.detail,
        },
        separators=(",", ":"),
    ).encode()


class CanTap(can.Listener):
    """Hands every frame it hears to ``submit(msg, stamp_ns)``; ``clock_ns`` stamps it
    (None: the frame's own ``timestamp``, wall time on a real bus)."""

    def __init__(
        self,
        submit: Callable[[can.Message, int], None],
        *,
        clock_ns: Callable[[], int] | None = None,
    ) -> None:
        self._submit = submit
        self._clock_ns = clock_ns

    def on_message_received(self, msg: can.Message) -> None:
        stamp_ns = self._clock_ns() if self._clock_ns is not None else int(msg.timestamp * 1e9)
        self._submit(msg, stamp_ns)

    def stop(self) -> None:
        return


class FrameDecoder:
    """(topic, JSON payload) of one frame; never raises (the codec does not)."""

    def __init__(self, codec: Codec) -> None:
        self._codec = codec
        self._json = FrameJson(codec)

    def __call__(self, msg: can.Message) -> tuple[str, bytes]:
        result = self._codec.decode(msg)
        if isinstance(result, Frame):
            return message_topic(result.name), self._json(result)
        return REJECTED_TOPIC, rejection_json(result)


__all__ = [
    "CAN_PREFIX",
    "REJECTED_SCHEMA",
    "REJECTED_TOPIC",
    "CanTap",
    "FrameDecoder",
    "FrameJson",
    "message_schema",
    "message_topic",
    "rejection_json",
]
