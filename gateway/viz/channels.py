"""The channels of the Foxglove view, declared once on a ``foxglove.Context``.

Topics, schemas and encodings are ``docs/visualization.md``'s table. Static topics (the
rocks, the rover's body, fixed transforms) have two channels each (``Latched``): the one a
recording gets, once, and a live-only twin the view logs again when a live client
subscribes; each sink filters out the other's by the channel's ``morca.sink`` metadata.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from importlib import resources
from typing import Any

import foxglove
from foxglove.channels import (
    CameraCalibrationChannel,
    CompressedImageChannel,
    FrameTransformChannel,
    FrameTransformsChannel,
    GridChannel,
    LogChannel,
    PoseInFrameChannel,
    PosesInFrameChannel,
    SceneUpdateChannel,
)

from drivers.codec import Codec
from gateway.viz.can_frames import REJECTED_SCHEMA, REJECTED_TOPIC, message_schema, message_topic

JSON_TOPICS = {
    "telemetry/pose": "pose",
    "telemetry/wheels": "wheels",
    "telemetry/imu": "imu",
    "telemetry/state": "state",
    "telemetry/elevation": "elevation",
    "sim/truth": "truth",
}
"""Zenoh key suffixes recorded as they are (topic ``/<suffix>``) -> their schema."""
PROBLEMS_TOPIC = "/morca/problems"
VIEW_TOPICS = (
    *(f"/{s}" for s in JSON_TOPICS),
    "/events",
    PROBLEMS_TOPIC,
    "/pose/estimate",
    "/pose/truth",
    "/path/estimate",
    "/path/truth",
    "/tf",
    "/tf_static",
    "/elevation/grid",
    "/elevation/occupancy",
    "/camera/left/image",
    "/camera/left/calibration",
    "/scene/rocks",
    "/scene/rover",
)
"""The view's topics besides the CAN frames' (``Channels.topics`` has those too)."""
LIVE = {"morca.sink": "live"}
RECORDED = {"morca.sink": "record"}


def schema(name: str) -> dict[str, Any]:
    """The JSON Schema ``gateway/schemas/<name>.schema.json`` (installed with the package)."""
    text = resources.files("gateway").joinpath("schemas", f"{name}.schema.json").read_text()
    loaded: dict[str, Any] = json.loads(text)
    return loaded


class Latched:
    """A static topic's two channels (recorded once; live, re-sent on subscription)."""

    def __init__(self, make: Callable[[str, dict[str, str]], Any], topic: str) -> None:
        self.topic = topic
        self.recorded = make(topic, RECORDED)
        self.live = make(topic, LIVE)
        self.last: Any = None
        self.last_ns = 0


class Channels:
    """Every channel of the view on one context (module docstring)."""

    def __init__(self, context: foxglove.Context, codec: Codec) -> None:
        ctx = context
        self.json = {
            suffix: foxglove.Channel(
                f"/{suffix}",
                schema=foxglove.Schema(
                    name=f"morca.{suffix.replace('/', '.')}",
                    encoding="jsonschema",
                    data=json.dumps(schema(name)).encode(),
                ),
                message_encoding="json",
                context=ctx,
            )
            for suffix, name in JSON_TOPICS.items()
        }
        self.events = LogChannel("/events", context=ctx)
        self.problems = LogChannel(PROBLEMS_TOPIC, context=ctx)
        self.pose = {
            "estimate": PoseInFrameChannel("/pose/estimate", context=ctx),
            "truth": PoseInFrameChannel("/pose/truth", context=ctx),
        }
        self.path = {
            "estimate": PosesInFrameChannel("/path/estimate", context=ctx),
            "truth": PosesInFrameChannel("/path/truth", context=ctx),
        }
        self.tf = FrameTransformChannel("/tf", context=ctx)
        self.grid = GridChannel("/elevation/grid", context=ctx)
        self.occupancy = SceneUpdateChannel("/elevation/occupancy", context=ctx)
        self.image = CompressedImageChannel("/camera/left/image", context=ctx)
        self.calibration = CameraCalibrationChannel("/camera/left/calibration", context=ctx)
        self.can = {
            info.name: foxglove.Channel(
                message_topic(info.name), schema=message_schema(info), context=ctx
            )
            for info in codec.messages
        }
        self.can_topics = {message_topic(name): ch for name, ch in self.can.items()}
        self.can_rejected = foxglove.Channel(REJECTED_TOPIC, schema=REJECTED_SCHEMA, context=ctx)

        def scene(topic: str, meta: dict[str, str]) -> SceneUpdateChannel:
            return SceneUpdateChannel(topic, metadata=meta, context=ctx)

        def transforms(topic: str, meta: dict[str, str]) -> FrameTransformsChannel:
            return FrameTransformsChannel(topic, metadata=meta, context=ctx)

        self.rocks = Latched(scene, "/scene/rocks")
        self.rover = Latched(scene, "/scene/rover")
        self.tf_static = Latched(transforms, "/tf_static")
        self.latched = {
            latched.live.id(): latched for latched in (self.rocks, self.rover, self.tf_static)
        }

    @property
    def topics(self) -> list[str]:
        """Every topic the view declares (each once, live twins aside)."""
        return [*VIEW_TOPICS, *self.can_topics, REJECTED_TOPIC]


__all__ = [
    "JSON_TOPICS",
    "LIVE",
    "PROBLEMS_TOPIC",
    "RECORDED",
    "VIEW_TOPICS",
    "Channels",
    "Latched",
    "schema",
]
