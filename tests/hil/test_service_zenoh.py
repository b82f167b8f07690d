"""The service's zenoh side against the plant: stereo in, telemetry and status out (§5).

Three real zenoh sessions on loopback: the plant's (its ``ZenohOutput`` publishes the
rendered stereo pairs on ``rover/<id>/stereo``), the service's (subscribes to them,
publishes telemetry, answers ``status``) and a separate subscriber, the ground segment.
Peer to peer on explicit endpoints, and again through a zenoh router with all three as
clients. The service runs lockstep, so "at its rate" is exact: telemetry every
``cycle_rate / telemetry_rate`` cycles, an elevation map for every stereo frame, L cycles
after the SYNC it was taken at. Every message is validated against ``gateway/schemas/``.
"""

from __future__ import annotations

import itertools
import json
import threading
import time
from collections import defaultdict
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

import pytest
import zenoh
from pymavlink.dialects.v20 import common as mavlink

from gateway.config import ZenohSection
from gateway.zenoh_link import TELEMETRY_TOPICS, rover_key, session_config
from tests.support.service_rig import service_rig
from tests.support.telemetry_schemas import validate
from tests.support.waiting import wait_until
from vcan_sim.harness.ground_station import waypoints
from vcan_sim.harness.in_process import InProcessRig
from vcan_sim.harness.rig import free_zenoh_endpoint

pytestmark = pytest.mark.sim

ROVER = "rocky7"
STEREO_PERIOD_S = 1.0
LATENCY_CYCLES = 2
"""Cycles between a frame and its map: 0.04 s at the rig's 50 Hz."""
TELEMETRY_EVERY = 5  # 50 Hz cycle, 10 Hz telemetry
TOPICS = [f"telemetry/{t}" for t in TELEMETRY_TOPICS] + ["events"]


@dataclass
class Inbox:
    """What the ground segment's subscriber received, by topic, in arrival order."""

    messages: dict[str, list[dict[str, Any]]] = field(default_factory=lambda: defaultdict(list))
    lock: threading.Lock = field(default_factory=threading.Lock)

    def handler(self, topic: str) -> Callable[[zenoh.Sample], None]:
        def on_sample(sample: zenoh.Sample) -> None:
            message = json.loads(sample.payload.to_bytes())
            with self.lock:
                self.messages[topic].append(message)

        return on_sample

    def of(self, topic: str) -> list[dict[str, Any]]:
        with self.lock:
            return list(self.messages[topic])


def status(session: zenoh.Session) -> list[dict[str, Any]]:
    replies = session.get(rover_key(ROVER, "status"), timeout=2.0)
    return [json.loads(r.ok.payload.to_bytes()) for r in replies if r.ok is not None]


def until_answered(session: zenoh.Session) -> dict[str, Any]:
    """Query ``status`` until the service answers. Declarations travel in order on a
    link, so once it answers, the subscriptions declared before it are known too."""
    deadline = time.monotonic() + 20.0
    while time.monotonic() < deadline:
        answers = status(session)
        if answers:
            return answers[0]
    raise AssertionError("the status queryable never answered")


@dataclass
class ZenohRig:
    rig: InProcessRig
    ground: zenoh.Session
    plant_session: zenoh.Session
    inbox: Inbox


@contextmanager
def zenoh_rig(topology: str) -> Iterator[ZenohRig]:
    """fig13 with stereo every second; the three sessions as ``topology`` says."""
    router: zenoh.Session | None = None
    plant_side: ZenohSection | None = None
    if topology == "router":
        hub = free_zenoh_endpoint()
        conf = session_config(ZenohSection(listen=(hub,)))
        conf.insert_json5("mode", '"router"')
        router = zenoh.open(conf)
        plant_side = ground_side = ZenohSection(mode="client", listen=(), connect=(hub,))
        service_keys = ['zenoh.mode="client"', "zenoh.listen=[]", f'zenoh.connect=["{hub}"]']
    else:
        service_ep = free_zenoh_endpoint()
        ground_side = ZenohSection(listen=(), connect=(service_ep,))
        service_keys = [f'zenoh.listen=["{service_ep}"]']
    ground = zenoh.open(session_config(ground_side))
    inbox = Inbox()
    subscribers = [ground.declare_subscriber(rover_key(ROVER, t), inbox.handler(t)) for t in TOPICS]
    overrides = [
        *service_keys,
        f"perception.latency_s={LATENCY_CYCLES / 50.0!r}",
        "zenoh.telemetry_rate_hz=10.0",
    ]
    try:
        with service_rig(
            "fig13",
            overrides=overrides,
            stereo_period_s=STEREO_PERIOD_S,
            zenoh=True,
            plant_zenoh=plant_side,
        ) as rig:
            # Before the first SYNC: the service must know the ground segment's
            # subscriptions (the rig has waited for its stereo subscription).
            assert rig.plant_session is not None
            until_answered(rig.plant_session)
            until_answered(ground)
            yield ZenohRig(rig, ground, rig.plant_session, inbox)
    finally:
        for subscriber in subscribers:
            subscriber.undeclare()
        ground.close()
        if router is not None:
            router.close()


@pytest.mark.parametrize("topology", ["peer", "router"])
def test_every_topic_at_its_rate_valid_and_status_answers(topology: str) -> None:
    with zenoh_rig(topology) as z:
        rig, inbox = z.rig, z.inbox
        gcs = rig.gcs
        gcs.hello()
        assert gcs.upload(waypoints((2.0, 0.0))).type == mavlink.MAV_MISSION_ACCEPTED
        assert gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 10).result == 0
        assert gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == 0
        rig.gcs.run_for(2.5)
        last_cycle = rig.service.last_output.telemetry.cycle if rig.service.last_output else 0
        last_due = last_cycle - last_cycle % TELEMETRY_EVERY
        wait_until(lambda: any(m["cycle"] == last_due for m in inbox.of("telemetry/state")))
        frames = rig.plant.counters.stereo_frames
        wait_until(lambda: len(inbox.of("telemetry/elevation")) == frames)

        for topic in TOPICS:
            for message in inbox.of(topic):
                validate(topic, message)
        every_due = list(range(0, last_due + 1, TELEMETRY_EVERY))
        for topic in ("telemetry/pose", "telemetry/wheels", "telemetry/imu", "telemetry/state"):
            assert [m["cycle"] for m in inbox.of(topic)] == every_due, topic
        stamps = [m["stamp_s"] for m in inbox.of("telemetry/pose")]
        assert {round(b - a, 6) for a, b in itertools.pairwise(stamps)} == {0.1}
        # An elevation map per stereo frame, L cycles after its SYNC. SYNC k advances
        # physics to (k + 1) x 20 ms, so the frames of 0 s, 1 s and 2 s are SYNC 0, 49, 99.
        elevation = inbox.of("telemetry/elevation")
        assert frames == 3
        assert [m["frame_cycle"] for m in elevation] == [0, 49, 99]
        assert [m["cycle"] - m["frame_cycle"] for m in elevation] == [LATENCY_CYCLES] * 3
        assert all(m["valid_fraction"] > 0.5 for m in elevation)  # stereo really matched
        assert rig.service.perception.missing == rig.service.perception.rejected == 0
        last_state = inbox.of("telemetry/state")[-1]
        assert last_state["answers"] == {  # every node, none lost in lockstep
            node: {"missing": 0, "late": 0} for node in last_state["nodes"]
        }
        assert len(last_state["answers"]) == 9
        kinds = [m["kind"] for m in inbox.of("events")]
        assert "mavlink.mission_loaded" in kinds
        assert any(m["message"] == "armed" for m in inbox.of("events"))

        answer = until_answered(z.ground)
        validate("status", answer)
        assert (answer["armed"], answer["mode"], answer["cycle"]) == (True, "AUTO", last_due)
        assert answer["mission_count"] == 1
