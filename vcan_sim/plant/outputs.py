"""Where the plant's truth and stereo frames go besides a test's recorder: zenoh.

``ZenohOutput`` publishes truth (``rover/<id>/sim/truth``, JSON) and stereo frames
(``rover/<id>/stereo``, the stereo wire format); ``ContactsOutput`` publishes the rocks
touching the rover (``rover/<id>/sim/contacts``) whenever they change, for a report made
in another process (``morca sim --contacts``). ``RockContacts`` reads those contacts from
pybullet; ``wait_for_subscriber`` holds the start until the pilot listens.
"""

from __future__ import annotations

import json
import threading
from collections.abc import Callable, Sequence
from typing import Any

import pybullet as pb
import zenoh

from gateway.zenoh_link import ZenohLink
from pilot.stereo_frame import StereoFrame
from vcan_sim.plant.loop import TruthSample
from vcan_sim.plant.rover_model import WHEEL_JOINTS, RoverModel

Touching = tuple[tuple[int, ...], tuple[int, ...]]
"""(rocks touching the rover, those touched by a part other than a wheel): indices."""
CONTACTS_KEY = "sim/contacts"
"""Under ``rover/<id>/``: the rocks touching the rover, published by ``morca sim --contacts``."""


class ZenohOutput:
    """Publishes truth (JSON, every ``truth_every`` cycles) and stereo frames on zenoh.

    Truth goes with congestion control DROP (the next sample supersedes a lost one);
    stereo frames with BLOCK (``ZenohLink.publish_bytes``): a frame is not repeated.
    """

    def __init__(
        self,
        link: ZenohLink,
        *,
        encode_stereo: Callable[[StereoFrame], bytes],
        truth_every: int = 1,
    ) -> None:
        if truth_every < 1:
            raise ValueError("truth_every must be >= 1")
        self._link = link
        self._encode_stereo = encode_stereo
        self._truth_every = truth_every
        self._cycles = 0

    def truth(self, sample: TruthSample) -> None:
        if self._cycles % self._truth_every == 0:
            self._link.publish_json("sim/truth", sample.as_json())
        self._cycles += 1

    def stereo(self, frame: StereoFrame) -> None:
        self._link.publish_bytes("stereo", self._encode_stereo(frame))


class RockContacts:
    """Which rocks touch the rover now, and which of them a part other than a wheel.

    Read with pybullet's ``getContactPoints`` on the model's own client and body (what
    ``RoverModel.contact_with_rocks`` reads, here with the link of the rover that
    touches); call on the plant's thread only (pybullet is not thread-safe).
    """

    def __init__(self, model: RoverModel) -> None:
        client, body = model.client_id, model.body_id
        links = {}
        for joint in range(pb.getNumJoints(body, physicsClientId=client)):
            info = pb.getJointInfo(body, joint, physicsClientId=client)
            links[info[1].decode()] = joint  # a joint's child link has the joint's index
        self._wheel_links = frozenset(links[name] for name in WHEEL_JOINTS)
        self._model = model
        self._touching: Touching = ((), ())

    def changed(self) -> Touching | None:
        """What ``read`` gives now, when it differs from the last time; else None."""
        touching = self.read()
        if touching == self._touching:
            return None
        self._touching = touching
        return touching

    def read(self) -> Touching:
        """(rocks touching, rocks touched by a part other than a wheel), sorted indices
        into ``scenario.rocks``."""
        model = self._model
        rocks: set[int] = set()
        body: set[int] = set()
        points = pb.getContactPoints(bodyA=model.body_id, physicsClientId=model.client_id)
        for point in points:
            rock = model.terrain.rock_of_body(int(point[2]))
            if rock is None:
                continue
            rocks.add(rock)
            if int(point[3]) not in self._wheel_links:
                body.add(rock)
        return tuple(sorted(rocks)), tuple(sorted(body))


class ContactsOutput:
    """A ``PlantOutput`` publishing the rocks touching the rover on ``rover/<id>/sim/contacts``
    (``contacts_message``) whenever they change: the contacts half of the ground truth,
    for a report made in another process (``morca sim --contacts``).

    Sent with BLOCK congestion control (``ZenohLink.publish_bytes``): a change is not
    repeated, so it must not be dropped.
    """

    def __init__(self, link: ZenohLink) -> None:
        self._link = link
        self._contacts: RockContacts | None = None

    def attach(self, model: RoverModel) -> None:
        self._contacts = RockContacts(model)

    def truth(self, sample: TruthSample) -> None:
        touching = self._contacts.changed() if self._contacts is not None else None
        if touching is not None:
            message = contacts_message(sample.cycle, sample.sim_time_s, *touching)
            self._link.publish_bytes(CONTACTS_KEY, json.dumps(message).encode())

    def stereo(self, frame: StereoFrame) -> None:
        return


def contacts_message(
    cycle: int, sim_time_s: float, rocks: Sequence[int], body: Sequence[int]
) -> dict[str, Any]:
    """The ``rover/<id>/sim/contacts`` JSON object (``morca sim --contacts``)."""
    return {
        "cycle": cycle,
        "sim_time_s": sim_time_s,
        "rocks": list(rocks),
        "body_rocks": list(body),
    }


def wait_for_subscriber(session: zenoh.Session, key: str, *, timeout_s: float) -> bool:
    """Whether ``session`` knows a subscriber matching ``key`` within ``timeout_s``
    (waits on zenoh's matching listener, not by polling)."""
    matched = threading.Event()
    probe = session.declare_publisher(key)
    listener = probe.declare_matching_listener(
        lambda status: matched.set() if _matching(status) else None
    )
    try:
        return _matching(probe.matching_status) or matched.wait(timeout_s)
    finally:
        listener.undeclare()
        probe.undeclare()


def _matching(status: object) -> bool:
    """A zenoh matching status as a bool (zenoh 1.x returns a ``MatchingStatus`` whose
    ``matching`` says it; its stub declares a plain bool)."""
    return bool(getattr(status, "matching", status))


__all__ = [
    "CONTACTS_KEY",
    "ContactsOutput",
    "RockContacts",
    "ZenohOutput",
    "contacts_message",
    "wait_for_subscriber",
]
