"""What a pilot and a plant publish, for the Foxglove view's tests: one documented message
per key and cycle (each valid against its schema in ``gateway/schemas/``, which the tests
check), real stereo wire payloads; the pilot's own zenoh link to publish them on a free
loopback endpoint; and readers of an MCAP file as a user's tool reads it (the official
``mcap`` reader, protobuf and JSON decoders).
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any

import numpy as np
from mcap.decoder import DecoderFactory as McapDecoderFactory
from mcap.reader import NonSeekingReader, make_reader
from mcap.records import Channel, Message, Schema
from mcap_protobuf.decoder import DecoderFactory as ProtobufDecoderFactory

from gateway import stereo_wire
from gateway.config import ZenohSection
from gateway.zenoh_link import ZenohLink, rover_key
from pilot.elevation import CELL_LABELS
from pilot.stereo_frame import CameraIntrinsics, CameraPose, StereoFrame
from vcan_sim.harness.rig import free_tcp_port
from vcan_sim.plant.outputs import wait_for_subscriber

LABELS = [label for row in CELL_LABELS for label in row]
WHEELS = ("LF", "LM", "LR", "RF", "RM", "RR")


def pose(cycle: int, stamp_s: float) -> dict[str, Any]:
    return {
        "stamp_s": stamp_s,
        "cycle": cycle,
        "x_m": 0.1 * stamp_s,
        "y_m": 0.01 * math.sin(stamp_s),
        "heading_rad": 0.02 * stamp_s,
        "roll_rad": 0.001,
        "pitch_rad": -0.002,
        "speed_m_s": 0.1,
        "distance_m": 0.1 * stamp_s,
        "gyro_bias_rad_s": 0.0001,
        "excluded_wheels": [],
    }


def wheels(cycle: int, stamp_s: float) -> dict[str, Any]:
    return {
        "stamp_s": stamp_s,
        "cycle": cycle,
        "wheels": [
            {
                "name": name,
                "velocity_rad_s": 1.5,
                "velocity_cmd_rad_s": 1.54,
                "position_rad": 1.5 * stamp_s,
                "current_a": 0.4 if cycle % 10 == 0 else None,
                "temperature_c": 31.0,
                "valid": True,
            }
            for name in WHEELS
        ],
        "steering": [
            {"name": name, "angle_rad": 0.01, "angle_cmd_rad": 0.012, "valid": True}
            for name in ("LF", "RF")
        ],
        "drive_enabled": True,
    }


def imu(cycle: int, stamp_s: float) -> dict[str, Any]:
    return {
        "stamp_s": stamp_s,
        "cycle": cycle,
        "rate_x_rad_s": 0.001,
        "rate_y_rad_s": -0.002,
        "rate_z_rad_s": 0.02,
        "roll_rad": 0.001,
        "pitch_rad": -0.002,
        "valid": True,
    }


def state(cycle: int, stamp_s: float) -> dict[str, Any]:
    nodes = ("WD_LF", "WD_LM", "WD_LR", "WD_RF", "WD_RM", "WD_RR", "SD_LF", "SD_RF", "IMU")
    return {
        "stamp_s": stamp_s,
        "cycle": cycle,
        "armed": True,
        "mode": "AUTO",
        "fsm_state": "DRIVING",
        "command": "MOVE_TO(10.0, 0.0)",
        "mission_index": 0,
        "mission_count": 1,
        "distance_to_goal_m": 10.0 - 0.1 * stamp_s,
        "queues": {"commands": {"length": 1, "capacity": 64, "overflows": 0}},
        "cycle_overruns": 0,
        "nodes": dict.fromkeys(nodes, "ok"),
        "answers": {n: {"missing": 0, "late": 0} for n in nodes},
        "bus": {"rx_frames": 11 * cycle, "tx_frames": 9 * cycle, "rejected": 0, "load_pct": 21.5},
    }


def elevation(cycle: int, stamp_s: float) -> dict[str, Any]:
    rows, columns = 30, 18
    heights: list[float | None] = [
        None if (i * 7) % 11 == 0 else round(0.01 * (i % 9), 3) for i in range(rows * columns)
    ]
    return {
        "stamp_s": stamp_s,
        "cycle": cycle,
        "frame_cycle": cycle - 2,
        "occupancy": {label: label == "MF" for label in LABELS},
        "counts": {label: 4 if label == "MF" else 0 for label in LABELS},
        "nearest_obstacle_m": 0.7,
        "valid_fraction": 0.91,
        "grid": {
            "near_x_m": 0.3,
            "width_m": 1.0,
            "rows": rows,
            "columns": columns,
            "cell_x_m": 1.5 / rows,
            "cell_y_m": 1.0 / columns,
            "height_m": heights,
        },
    }


def event(cycle: int, stamp_s: float) -> dict[str, Any]:
    return {
        "stamp_s": stamp_s,
        "kind": "avoidance.obstacle",
        "severity": 4,
        "severity_name": "WARNING",
        "message": "obstacle in MF",
        "data": {"cells": "MF", "cycle": cycle},
    }


def truth(cycle: int, stamp_s: float) -> dict[str, Any]:
    return {
        "cycle": cycle,
        "sim_time_s": stamp_s,
        "x_m": 0.1 * stamp_s + 0.01,
        "y_m": 0.0,
        "z_m": 0.002,
        "roll_rad": 0.0,
        "pitch_rad": 0.0,
        "yaw_rad": 0.02 * stamp_s,
    }


BUILDERS = {
    "telemetry/pose": pose,
    "telemetry/wheels": wheels,
    "telemetry/imu": imu,
    "telemetry/state": state,
    "telemetry/elevation": elevation,
    "events": event,
    "sim/truth": truth,
}
SCHEMA_OF = {
    "telemetry/pose": "pose",
    "telemetry/wheels": "wheels",
    "telemetry/imu": "imu",
    "telemetry/state": "state",
    "telemetry/elevation": "elevation",
    "events": "events",
    "sim/truth": "truth",
}


def json_payload(suffix: str, cycle: int, stamp_s: float) -> bytes:
    return json.dumps(BUILDERS[suffix](cycle, stamp_s)).encode()


def stereo_payload(cycle: int, stamp_s: float) -> bytes:
    """A real stereo wire payload of a textured 320 × 240 pair."""
    rng = np.random.default_rng(cycle)
    left = rng.integers(0, 256, (240, 320), dtype=np.uint8)
    frame = StereoFrame(
        cycle=cycle,
        stamp_s=stamp_s,
        left=left,
        right=np.roll(left, -8, axis=1),
        intrinsics=CameraIntrinsics(300.0, 300.0, 159.5, 119.5, 320, 240),
        baseline_m=0.1,
        camera_pose=CameraPose(0.25, 0.05, 0.45, 0.0, 0.7, 0.0),
    )
    return stereo_wire.encode(frame)


class JsonDecoderFactory(McapDecoderFactory):
    """Decodes MCAP ``json`` messages (the mcap package has protobuf, ROS; JSON is trivial)."""

    def decoder_for(self, message_encoding: str, schema: Schema | None) -> Any:
        if message_encoding != "json":
            return None
        return json.loads


def decoders() -> list[McapDecoderFactory]:
    """Fresh decoder factories (the protobuf one caches its classes by schema id, which
    differ from file to file)."""
    return [ProtobufDecoderFactory(), JsonDecoderFactory()]


def read_all(path: Path) -> list[tuple[Channel, Message, Any]]:
    """Every message of a finished MCAP file in log-time order, decoded, CRCs checked."""
    with path.open("rb") as stream:
        reader = make_reader(stream, decoder_factories=decoders(), validate_crcs=True)
        return [(c, m, d) for _s, c, m, d in reader.iter_decoded_messages(log_time_order=True)]


def read_cut(stream: IO[bytes]) -> Iterator[tuple[Channel, Message]]:
    """The messages of a file cut off anywhere, in file order, up to the first damage."""
    reader = NonSeekingReader(stream, validate_crcs=True)
    return ((c, m) for _s, c, m in reader.iter_messages(log_time_order=False))


ROVER = "rocky7"
PERIOD_S = 0.02
KEYS = (*BUILDERS, "stereo")


def payload(suffix: str, cycle: int, stamp_s: float) -> bytes:
    if suffix == "stereo":
        return stereo_payload(cycle, stamp_s)
    return json_payload(suffix, cycle, stamp_s)


def wait_until(condition: Callable[[], bool], *, timeout_s: float = 30.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        assert time.monotonic() < deadline, "condition not met in time"
        time.sleep(0.01)  # polling a condition, not synchronising on time


@contextmanager
def publisher() -> Iterator[tuple[ZenohLink, str]]:
    """The pilot's zenoh link (its own class), listening on a free loopback endpoint."""
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    with ZenohLink.open(ZenohSection(listen=(endpoint,)), ROVER) as link:
        yield link, endpoint


def publish(link: ZenohLink, suffix: str, body: bytes) -> None:
    if suffix == "stereo":
        link.publish_bytes(suffix, body)
    else:
        link.publish_json(suffix, json.loads(body))


def wait_for_subscribers(link: ZenohLink) -> None:
    session = link._session  # the publisher's session knows who subscribes
    for suffix in KEYS:
        assert wait_for_subscriber(session, rover_key(ROVER, suffix), timeout_s=20.0), suffix
