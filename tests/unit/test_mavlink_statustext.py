"""The STATUSTEXT queue and chunking (``gateway.mavlink.statustext``)."""

from __future__ import annotations

from gateway.mavlink.statustext import TEXT_LEN, Text, TextQueue
from pilot.types import Severity


def text(body: str) -> Text:
    return Text(Severity.WARNING, body, None)


def test_a_full_queue_drops_the_oldest_and_says_so() -> None:
    queue = TextQueue(capacity=2, per_poll=8)
    assert queue.push(text("a"))
    assert queue.push(text("b"))
    assert not queue.push(text("c"))
    assert [t.text for t in queue.take()] == ["b", "c"]
    assert queue.take() == []


def test_at_most_per_poll_texts_are_taken_at_a_time() -> None:
    queue = TextQueue(capacity=10, per_poll=3)
    for i in range(5):
        queue.push(text(str(i)))
    assert [t.text for t in queue.take()] == ["0", "1", "2"]
    assert [t.text for t in queue.take()] == ["3", "4"]


def test_a_short_text_is_one_message_without_an_id() -> None:
    (msg,) = TextQueue(capacity=1, per_poll=1).messages(text("x" * TEXT_LEN))
    assert (msg.id, msg.chunk_seq, msg.severity) == (0, 0, int(Severity.WARNING))


def test_a_long_text_is_numbered_chunks_and_a_full_last_chunk_gets_an_empty_end() -> None:
    queue = TextQueue(capacity=1, per_poll=1)
    first = queue.messages(text("y" * (2 * TEXT_LEN)))
    assert [m.chunk_seq for m in first] == [0, 1, 2]
    assert not first[-1].text
    assert {m.id for m in first} == {1}
    second = queue.messages(text("z" * (TEXT_LEN + 1)))
    assert [(m.id, m.chunk_seq) for m in second] == [(2, 0), (2, 1)]
