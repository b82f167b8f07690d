"""The pilot's zenoh link on real zenoh sessions over loopback: peer to peer, and through
a zenoh router with both ends as clients (DESIGN §5)."""

from __future__ import annotations

import json
import queue
import time
from collections.abc import Iterator
from typing import Any

import pytest
import zenoh

from gateway.config import ZenohSection
from gateway.zenoh_link import ZenohLink, rover_key, session_config
from tests.support.waiting import HANG_GUARD_S
from vcan_sim.harness.rig import free_tcp_port


def receive_while_publishing(
    link: ZenohLink, suffix: str, inbox: queue.Queue[bytes], message: dict[str, Any]
) -> dict[str, Any]:
    """Publish until the subscriber has one (discovery takes a moment), then return it."""
    deadline = time.monotonic() + HANG_GUARD_S
    while time.monotonic() < deadline:
        link.publish_json(suffix, message)
        try:
            got: dict[str, Any] = json.loads(inbox.get(timeout=0.05))
        except queue.Empty:
            continue
        return got
    raise AssertionError(f"nothing arrived on {suffix}")


@pytest.fixture
def peers() -> Iterator[tuple[ZenohLink, ZenohLink]]:
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    pilot = ZenohLink.open(ZenohSection(listen=(endpoint,)), "rocky7")
    ground = ZenohLink.open(ZenohSection(listen=(), connect=(endpoint,)), "rocky7")
    yield pilot, ground
    ground.close()
    pilot.close()


def test_telemetry_reaches_a_separate_subscriber(peers: tuple[ZenohLink, ZenohLink]) -> None:
    pilot, ground = peers
    inbox: queue.Queue[bytes] = queue.Queue()
    ground.subscribe("telemetry/pose", inbox.put)
    got = receive_while_publishing(pilot, "telemetry/pose", inbox, {"x_m": 1.5})
    assert got == {"x_m": 1.5}


def test_events_are_delivered_in_order(peers: tuple[ZenohLink, ZenohLink]) -> None:
    pilot, ground = peers
    inbox: queue.Queue[bytes] = queue.Queue()
    ground.subscribe("events", inbox.put)
    first = receive_while_publishing(pilot, "events", inbox, {"n": -1})
    assert first == {"n": -1}
    for n in range(200):
        pilot.publish_json("events", {"n": n})
    seen: list[int] = []
    while len(seen) < 200:
        n = json.loads(inbox.get(timeout=5.0))["n"]
        if n >= 0:  # the discovery probes may still be arriving
            seen.append(n)
    assert seen == list(range(200))


def test_status_queryable_answers(peers: tuple[ZenohLink, ZenohLink]) -> None:
    pilot, ground = peers
    pilot.declare_status(lambda: {"mode": "HOLD", "armed": False})
    deadline = time.monotonic() + HANG_GUARD_S
    answers: list[bytes] = []
    while not answers and time.monotonic() < deadline:
        replies = ground._session.get(rover_key("rocky7", "status"), timeout=1.0)
        answers = [r.ok.payload.to_bytes() for r in replies if r.ok is not None]
    assert [json.loads(a) for a in answers] == [{"mode": "HOLD", "armed": False}]


def test_through_a_router_with_both_ends_as_clients() -> None:
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    router_conf = session_config(ZenohSection(listen=(endpoint,)))
    router_conf.insert_json5("mode", '"router"')
    router = zenoh.open(router_conf)
    client = ZenohSection(mode="client", listen=(), connect=(endpoint,))
    pilot = ZenohLink.open(client, "rocky7")
    ground = ZenohLink.open(client, "rocky7")
    try:
        inbox: queue.Queue[bytes] = queue.Queue()
        ground.subscribe("telemetry/state", inbox.put)
        got = receive_while_publishing(pilot, "telemetry/state", inbox, {"mode": "AUTO"})
        assert got == {"mode": "AUTO"}
    finally:
        ground.close()
        pilot.close()
        router.close()


@pytest.mark.parametrize("bad", ["", "a/b", "x*", "$y", "q?"])
def test_rover_ids_that_break_key_expressions_are_refused(bad: str) -> None:
    with pytest.raises(ValueError, match="cannot be used in a zenoh key"):
        rover_key(bad, "status")
