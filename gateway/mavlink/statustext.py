"""STATUSTEXT out: a bounded queue of texts, and a text as MAVLink 2 STATUSTEXT chunks.

A text longer than 50 bytes goes out in chunks that share a non-zero id, numbered from 0;
when the last chunk is full, an empty one ends the text (MAVLink 2 STATUSTEXT ``id`` and
``chunk_seq``).
"""

from __future__ import annotations

import collections
from dataclasses import dataclass
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from gateway.mavlink.transport import Address
from pilot.types import Severity

TEXT_LEN = 50
"""Bytes of text in one STATUSTEXT."""


@dataclass(frozen=True)
class Text:
    """A text to send to the operators, and also to ``also_to`` when set."""

    severity: Severity
    text: str
    also_to: Address | None


class TextQueue:
    """Texts waiting to be sent: at most ``capacity`` (the oldest is dropped), ``per_poll``
    taken at a time."""

    def __init__(self, *, capacity: int, per_poll: int) -> None:
        self._texts: collections.deque[Text] = collections.deque()
        self._capacity = capacity
        self._per_poll = per_poll
        self._text_id = 0

    def push(self, text: Text) -> bool:
        """Queue ``text``; False when the oldest text was dropped to make room."""
        dropped = len(self._texts) >= self._capacity
        if dropped:
            self._texts.popleft()
        self._texts.append(text)
        return not dropped

    def take(self) -> list[Text]:
        """The next texts to send, oldest first (at most ``per_poll``)."""
        count = min(len(self._texts), self._per_poll)
        return [self._texts.popleft() for _ in range(count)]

    def messages(self, text: Text) -> list[Any]:
        """``text`` as STATUSTEXT messages (one, or chunks with the next id)."""
        data = text.text.encode("ascii", errors="replace")
        severity = int(text.severity)
        if len(data) <= TEXT_LEN:
            return [mavlink.MAVLink_statustext_message(severity, data, 0, 0)]
        self._text_id = self._text_id % 65535 + 1
        chunks = [data[i : i + TEXT_LEN] for i in range(0, len(data), TEXT_LEN)]
        if len(chunks[-1]) == TEXT_LEN:
            chunks.append(b"")  # the receiver needs a NUL to know the text ended
        return [
            mavlink.MAVLink_statustext_message(severity, chunk, self._text_id, seq)
            for seq, chunk in enumerate(chunks)
        ]
