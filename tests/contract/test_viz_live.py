"""``morca telemetry --foxglove``: the live view, as the Foxglove app would see it.

``morca telemetry`` runs in a process of its own, subscribed over a real zenoh session on
loopback (scouting off) to what a pilot and a plant publish; a client speaking the
Foxglove WebSocket protocol (``foxglove_client``) connects, subscribes to every channel,
receives each and decodes it by its advertised schema. A client that stops reading does
not hold back the view: the others still get everything, up to the last message.
"""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Iterator
from contextlib import contextmanager

import cv2
import numpy as np

from gateway.zenoh_link import ZenohLink
from tests.support import viz_samples as samples
from tests.support.foxglove_client import FoxgloveClient, Received, served_url
from tests.support.viz_samples import (
    PERIOD_S,
    payload,
    publish,
    publisher,
    wait_for_subscribers,
)

KEYS_TO_TOPICS = {
    "telemetry/pose": ["/telemetry/pose", "/pose/estimate", "/tf", "/path/estimate"],
    "telemetry/wheels": ["/telemetry/wheels"],
    "telemetry/imu": ["/telemetry/imu"],
    "telemetry/state": ["/telemetry/state"],
    "telemetry/elevation": ["/telemetry/elevation", "/elevation/grid", "/elevation/occupancy"],
    "events": ["/events"],
    "sim/truth": ["/sim/truth", "/pose/truth", "/path/truth"],
    "stereo": ["/camera/left/image", "/camera/left/calibration"],
}
STATIC_TOPICS = ["/scene/rover", "/scene/rocks", "/tf_static"]


@contextmanager
def live_view() -> Iterator[tuple[ZenohLink, str]]:
    """A pilot's zenoh link and ``morca telemetry --foxglove 127.0.0.1:0`` on it; the URL."""
    with publisher() as (link, endpoint):
        proc = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "gateway.cli",
                "telemetry",
                "--connect",
                endpoint,
                "--foxglove",
                "127.0.0.1:0",
                "--time-base",
                "sim",
            ],
            stderr=subprocess.PIPE,
            text=True,
        )
        try:
            assert proc.stderr is not None
            url = served_url(proc.stderr, "morca telemetry")
            wait_for_subscribers(link)
            yield link, url
        finally:
            proc.terminate()
            proc.wait(timeout=30)
            if proc.stderr is not None:
                proc.stderr.close()


def publish_cycle(link: ZenohLink, cycle: int) -> None:
    for suffix in KEYS_TO_TOPICS:
        publish(link, suffix, payload(suffix, cycle, cycle * PERIOD_S))


def subscribe_then_wait(client: FoxgloveClient, topics: list[str]) -> None:
    """Subscribe to ``topics`` and the static ones, last; return once the static ones
    arrived: the server re-sends them on subscription, so the subscriptions before them
    in the same request are in place (the protocol acknowledges none)."""
    client.subscribe([client.topics[t] for t in [*topics, *STATIC_TOPICS]])
    client.statics = receive_until(client, set(STATIC_TOPICS))


def receive_until(client: FoxgloveClient, topics: set[str]) -> dict[str, Received]:
    """The first message of each of ``topics``."""
    got: dict[str, Received] = {}
    while not topics <= set(got):
        try:
            message = client.receive(timeout_s=30.0)
        except TimeoutError:
            raise AssertionError(f"nothing on {sorted(topics - set(got))}") from None
        got.setdefault(message.topic, message)
    return got


def test_a_client_subscribes_receives_and_decodes_every_channel() -> None:
    with live_view() as (link, url):
        client = FoxgloveClient(url)
        try:
            topics = client.handshake()
            assert client.server_info["name"] == "morca rocky7"
            assert client.server_info["capabilities"] == []  # read-only (docs/security.md)
            wanted = {t for ts in KEYS_TO_TOPICS.values() for t in ts} | set(STATIC_TOPICS)
            assert wanted <= set(topics)
            assert {"/can/WHEEL_STATUS_LF", "/can/SYNC"} <= set(topics)
            subscribe_then_wait(client, sorted(wanted - set(STATIC_TOPICS)))
            publish_cycle(link, 10)
            got = {**client.statics, **receive_until(client, wanted - set(STATIC_TOPICS))}
        finally:
            client.close()
    expected_pose = samples.pose(10, 10 * PERIOD_S)
    assert got["/telemetry/pose"].message == expected_pose
    assert got["/telemetry/pose"].log_time_ns == round(10 * PERIOD_S * 1e9)
    estimate = got["/pose/estimate"].message
    assert estimate.frame_id == "odom"
    assert estimate.pose.position.x == expected_pose["x_m"]
    assert got["/tf"].message.child_frame_id in {"base_link", "truth_link"}
    image = got["/camera/left/image"].message
    pixels = cv2.imdecode(np.frombuffer(image.data, np.uint8), cv2.IMREAD_GRAYSCALE)
    assert pixels is not None
    assert pixels.shape == (240, 320)
    assert got["/camera/left/calibration"].message.K[0] == 300.0
    log = got["/events"].message
    assert (log.name, log.level) == ("avoidance.obstacle", 3)
    assert len(got["/elevation/grid"].message.data) == 30 * 18 * 4
    # Published before the client connected, the static scene still reaches it.
    rover = got["/scene/rover"].message
    assert {e.id for e in rover.entities} == {"rover/estimate", "rover/truth"}
    frames = {t.child_frame_id for t in got["/tf_static"].message.transforms}
    assert "odom" in frames


def test_a_client_that_stops_reading_does_not_hold_back_the_others() -> None:
    with live_view() as (link, url):
        stalled = FoxgloveClient(url, max_queue=1)
        reader = FoxgloveClient(url)
        try:
            for client in (stalled, reader):
                client.handshake()
                subscribe_then_wait(client, ["/camera/left/image", "/telemetry/pose"])
            # The stalled client reads nothing from here on: its socket fills up.
            last = 0
            for cycle in range(200):
                publish(link, "stereo", payload("stereo", cycle, cycle * PERIOD_S))
                publish(link, "telemetry/pose", payload("telemetry/pose", cycle, cycle * PERIOD_S))
                last = cycle
            seen_last = False
            images = 0
            while not seen_last:
                message = reader.receive(timeout_s=60.0)
                images += message.topic == "/camera/left/image"
                if message.topic == "/telemetry/pose":
                    seen_last = message.message["cycle"] == last
            assert images >= 1
        finally:
            stalled.close()
            reader.close()
