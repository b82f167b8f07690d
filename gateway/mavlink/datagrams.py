"""One UDP datagram into MAVLink messages, with the junk between them skipped at C speed.

pymavlink's robust parser (``parse_buffer`` with ``robust_parsing``) steps over bytes that
cannot start a message one at a time in Python, so a datagram of random bytes costs tens
of microseconds, and a flood of them eats the control cycle's time (``docs/mavlink.md``,
"Floods"). Here each candidate message start (a MAVLink 1 or 2 magic
byte) is found with ``bytes.find``, and pymavlink parses one candidate from there with a
fresh parser. The result is what ``parse_buffer`` gives for the same bytes:

- every message pymavlink decodes (``UNKNOWN_<id>`` for ids it has no definition of), in
  order, each parsed exactly as pymavlink parses it;
- ``bad``, one for each BAD_DATA it would give (a run of bytes before or between
  messages, a candidate whose CRC or flags are wrong) plus one for a message cut short at
  the end of the datagram.

Where pymavlink raises on a candidate (it raises more than ``MAVError`` on some garbage),
that counts as one more bad packet and the rest of the datagram is dropped; the messages
before it are kept.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

_MAGIC_V1 = bytes([mavlink.PROTOCOL_MARKER_V1])
_MAGIC_V2 = bytes([mavlink.PROTOCOL_MARKER_V2])


@dataclass
class Parsed:
    """The messages of one datagram and how many bad packets it held."""

    messages: list[Any] = field(default_factory=list)
    bad: int = 0


def _next_start(data: bytes, pos: int) -> int:
    """Index of the first magic byte at or after ``pos``, or -1."""
    v2 = data.find(_MAGIC_V2, pos)
    v1 = data.find(_MAGIC_V1, pos, v2 if v2 >= 0 else len(data))
    return v1 if v1 >= 0 else v2


def parse_datagram(data: bytes) -> Parsed:
    """The MAVLink messages in ``data`` (see the module docstring); never raises."""
    out = Parsed()
    pos, end = 0, len(data)
    while pos < end:
        start = _next_start(data, pos)
        if start != pos:
            out.bad += 1  # bytes that cannot start a message, up to the next magic byte
            if start < 0:
                break
        parser = mavlink.MAVLink(None)
        parser.robust_parsing = True
        try:
            msg = parser.parse_char(data[start:])
        except Exception:  # pymavlink raises more than MAVError on some garbage
            out.bad += 1
            break
        if msg is None:  # a message cut short by the end of the datagram
            out.bad += 1
            break
        pos = end - parser.buf_len()
        if msg.get_type() == "BAD_DATA":
            out.bad += 1
        else:
            out.messages.append(msg)
    return out


__all__ = ["Parsed", "parse_datagram"]
