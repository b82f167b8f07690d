"""The Foxglove view's pure parts: frames, conversions, the CAN frames' JSON.

Foxglove's message classes are write-only, so each message is encoded and decoded back
with its own schema (as a reader of the file would) before it is checked.
"""

from __future__ import annotations

import doctest
import json
import math
import re
from pathlib import Path
from typing import Any

import jsonschema  # type: ignore[import-untyped]  # jsonschema ships no type information
import numpy as np
import pytest
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from hypothesis import given, settings
from hypothesis import strategies as st

from drivers.codec import Codec, Frame
from gateway.viz import frames, messages, watch
from gateway.viz.can_frames import FrameJson, message_schema
from gateway.viz.layout import layout_json
from gateway.viz.view import RoverView, TimeBase
from gateway.viz.watch import Listen

CODEC = Codec.load()


def decoded(message: Any) -> Any:
    """``message`` through its protobuf encoding and back, as a reader sees it."""
    schema = type(message).get_schema()
    files = descriptor_pb2.FileDescriptorSet.FromString(schema.data)
    pool = descriptor_pool.DescriptorPool()
    for file in files.file:
        pool.Add(file)
    cls = message_factory.GetMessageClass(pool.FindMessageTypeByName(schema.name))
    return cls.FromString(message.encode())


def rotate(q: tuple[float, float, float, float], v: tuple[float, float, float]) -> np.ndarray:
    x, y, z, w = q
    r = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )
    out: np.ndarray = r @ np.array(v)
    return out


@pytest.mark.parametrize("module", [frames, watch])
def test_docstring_examples_run(module: Any) -> None:
    assert doctest.testmod(module).failed == 0


def test_pitch_is_nose_down_and_roll_right_side_down() -> None:
    nose = rotate(frames.quaternion_rpy(0.0, 0.3, 0.0), (1.0, 0.0, 0.0))
    assert nose[2] < 0
    left = rotate(frames.quaternion_rpy(0.3, 0.0, 0.0), (0.0, 1.0, 0.0))
    assert left[2] > 0  # the left side up: the right side down


def test_the_optical_frame_looks_along_the_camera_axis_with_x_right_y_down() -> None:
    q = frames.OPTICAL_IN_CAMERA
    assert rotate(q, (0.0, 0.0, 1.0)) == pytest.approx([1.0, 0.0, 0.0], abs=1e-9)
    assert rotate(q, (1.0, 0.0, 0.0)) == pytest.approx([0.0, -1.0, 0.0], abs=1e-9)
    assert rotate(q, (0.0, 1.0, 0.0)) == pytest.approx([0.0, 0.0, -1.0], abs=1e-9)


def test_the_elevation_grid_lies_in_front_of_the_rover_near_row_first_left_column_first() -> None:
    heights: list[float | None] = [0.0] * (30 * 18)
    heights[0] = 0.07  # row 0 (nearest), column 0 (leftmost)
    heights[18 * 29 + 17] = None  # the far right cell saw nothing
    message = {
        "grid": {
            "near_x_m": 0.3,
            "width_m": 1.0,
            "rows": 30,
            "columns": 18,
            "cell_x_m": 0.05,
            "cell_y_m": 1.0 / 18,
            "height_m": heights,
        }
    }
    grid = messages.elevation_grid(message, 5)
    assert grid is not None
    back = decoded(grid)
    assert back.frame_id == "base_link"
    q = back.pose.orientation
    origin = np.array([back.pose.position.x, back.pose.position.y, back.pose.position.z])
    # Foxglove: cell (row r, column c) spans [c, c+1] × [r, r+1] cell sizes in the grid
    # frame; its centre in the body frame:
    first = origin + rotate((q.x, q.y, q.z, q.w), (back.cell_size.x / 2, back.cell_size.y / 2, 0.0))
    assert first[:2] == pytest.approx([0.3 + 0.025, 0.5 - 1.0 / 36])
    values = np.frombuffer(back.data, "<f4")
    assert values[0] == pytest.approx(0.07)
    assert math.isnan(values[-1])
    assert back.row_stride == 18 * 4
    assert back.column_count == 18


def test_events_are_logged_at_their_severity_with_their_kind_and_data() -> None:
    event = {
        "stamp_s": 1.0,
        "kind": "monitor.tilt",
        "severity": 2,
        "severity_name": "CRITICAL",
        "message": "tilt 31°",
        "data": {"roll_rad": 0.54},
    }
    log = decoded(messages.event_log(event, 1_000_000_000))
    assert log.level == 5  # FATAL: Foxglove has no CRITICAL
    assert log.name == "monitor.tilt"
    assert log.message == 'tilt 31° {"roll_rad":0.54}'
    assert log.timestamp.seconds == 1
    notice = decoded(messages.event_log({**event, "severity": 5, "data": {}}, 0))
    assert notice.level == 2  # INFO
    assert notice.message == "tilt 31°"


def test_the_path_keeps_a_point_every_step() -> None:
    path = messages.Path("odom", step_m=0.2)
    added = [path.add(messages.placement(0.05 * i, 0.0)) for i in range(10)]
    assert added == [True, False, False, False, True, False, False, False, True, False]
    back = decoded(path.message(7))
    assert [p.position.x for p in back.poses] == pytest.approx([0.0, 0.2, 0.4])


def _values(draw: Any, name: str) -> dict[str, float | int]:
    out: dict[str, float | int] = {}
    for s in CODEC.info(name).signals:
        if s.is_integer:
            out[s.name] = draw(st.integers(math.ceil(s.minimum), int(s.maximum)))
        else:
            steps = int((s.maximum - s.minimum) / s.scale)
            out[s.name] = s.minimum + s.scale * draw(st.integers(0, steps))
    return out


@st.composite
def frames_of_the_dbc(draw: Any) -> Frame:
    info = draw(st.sampled_from(CODEC.messages))
    values = _values(draw, info.name)
    sequence = draw(st.integers(0, info.sequence_modulus - 1))
    result = CODEC.decode(CODEC.encode(info.name, values, sequence=sequence))
    assert isinstance(result, Frame)
    return result


@settings(max_examples=300, deadline=None)
@given(frames_of_the_dbc())
def test_a_can_frame_becomes_the_json_its_schema_describes(frame: Frame) -> None:
    text = FrameJson(CODEC)(frame)
    body = json.loads(text)
    assert body == {"sequence": frame.sequence, **frame.signals}
    jsonschema.Draft202012Validator(message_schema(CODEC.info(frame.name))).validate(body)


@pytest.mark.parametrize(
    ("text", "problem"),
    [("localhost:", "expected [HOST:]PORT"), ("70000", "outside 0-65535"), ("x:y", "PORT")],
)
def test_a_bad_listen_address_says_why(text: str, problem: str) -> None:
    with pytest.raises(ValueError, match=re.escape(problem)):
        Listen.parse(text)


def test_the_shipped_layout_is_current_and_names_only_channels_of_the_view() -> None:
    shipped = (Path(__file__).resolve().parents[2] / "docs" / "foxglove-layout.json").read_text()
    assert shipped == layout_json(), "run: python -m gateway.viz.layout > docs/foxglove-layout.json"
    with RoverView(time_base=TimeBase.SIM) as view:
        topics = set(view.topics)
    named: set[str] = set()

    def walk(node: Any) -> None:
        if isinstance(node, dict):
            for key, value in node.items():
                if key == "topics" and isinstance(value, dict):
                    named.update(value)
                walk(value)
        elif isinstance(node, list):
            for value in node:
                walk(value)
        elif isinstance(node, str) and node.startswith("/"):
            named.add(node.split(".", 1)[0])

    walk(json.loads(shipped))
    assert named
    assert named <= topics, named - topics
