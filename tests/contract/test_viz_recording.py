"""MCAP recordings of the Foxglove view, read back as a user's tool reads them.

A pilot's and a plant's publications (documented messages over real zenoh sessions on
loopback, scouting off; real stereo wire payloads; real DBC frames on a python-can
``virtual`` bus) are recorded by ``RoverView`` and by ``morca telemetry --record
FILE.mcap`` in a process of its own; the files are read with the official ``mcap``
reader (CRCs checked) and decoded with the protobuf and JSON decoders: every channel
there with a valid schema, messages in time order, as many as were published. A
recording process killed with SIGKILL leaves a file readable up to its last chunk.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
from collections import Counter
from pathlib import Path
from typing import IO, Any

import can
import cv2
import jsonschema  # type: ignore[import-untyped]  # jsonschema ships no type information
import numpy as np
import pytest
import zenoh
from mcap.exceptions import McapError
from mcap.records import Chunk, Message
from mcap.stream_reader import StreamReader, breakup_chunk

from drivers.codec import Codec
from gateway import stereo_wire
from gateway.config import ZenohSection
from gateway.viz.channels import schema
from gateway.viz.scene import SceneRock
from gateway.viz.view import RoverView, TimeBase
from gateway.viz.zenoh_source import subscribe
from gateway.zenoh_link import session_config
from tests.support import viz_samples as samples
from tests.support.viz_samples import (
    PERIOD_S,
    ROVER,
    payload,
    publish,
    publisher,
    wait_for_subscribers,
    wait_until,
)

CYCLES = 60
TELEMETRY_EVERY = 5


def plan() -> list[tuple[str, int, float]]:
    """What the pilot and the plant publish over ``CYCLES`` cycles: (suffix, cycle, time)."""
    out = []
    for cycle in range(CYCLES):
        t = cycle * PERIOD_S
        if cycle % TELEMETRY_EVERY == 0:
            out += [(s, cycle, t) for s in ("telemetry/pose", "telemetry/wheels", "sim/truth")]
            out += [(s, cycle, t) for s in ("telemetry/imu", "telemetry/state")]
        if cycle % 10 == 3:
            out += [("stereo", cycle, t), ("telemetry/elevation", cycle, t)]
        if cycle % 20 == 7:
            out.append(("events", cycle, t))
    return out


def test_sample_messages_are_what_the_schemas_describe() -> None:
    for suffix, name in samples.SCHEMA_OF.items():
        body = samples.BUILDERS[suffix](5, 0.1)
        jsonschema.Draft202012Validator(schema(name)).validate(body)


def test_a_recording_holds_every_channel_in_time_order_with_the_published_counts(
    tmp_path: Path,
) -> None:
    codec = Codec.load()
    path = tmp_path / "run.mcap"
    channel = f"viz-{os.getpid()}"
    published: Counter[str] = Counter()
    frames_sent: Counter[str] = Counter()
    rocks = [SceneRock("r0", 2.0, 0.3, (0.3, 0.2, 0.15))]
    with (
        publisher() as (link, endpoint),
        can.Bus(interface="virtual", channel=channel) as pilot_bus,
        can.Bus(interface="virtual", channel=channel) as tap_bus,
    ):
        section = ZenohSection(listen=(), connect=(endpoint,))
        session = zenoh.open(session_config(section))
        view = RoverView(time_base=TimeBase.SIM, rover_id=ROVER, rocks=rocks, codec=codec)
        notifier = can.Notifier(tap_bus, [view.can_tap(clock_ns=lambda: 0)])
        try:
            view.record(path, {"scenario": "test"})
            subscribers = subscribe(session, view)
            wait_for_subscribers(link)
            for suffix, cycle, t in plan():
                publish(link, suffix, payload(suffix, cycle, t))
                published[suffix] += 1
                if suffix == "telemetry/pose":
                    for name, values in (
                        ("SYNC", {}),
                        ("WHEEL_CMD_LF", {"mode": 1, "velocity_target": 1.5}),
                        ("STEER_CMD_LF", {"mode": 1, "angle_target": 0.1}),
                    ):
                        pilot_bus.send(codec.encode(name, values, sequence=cycle % 16))
                        frames_sent[name] += 1
                # Pace by what the view took in (a condition), so DROP never has to drop.
                wait_until(lambda: view.stats.received == published + _can(frames_sent))
            for subscriber in subscribers:
                subscriber.undeclare()
        finally:
            notifier.stop()
            view.close()
            session.close()

    messages = samples.read_all(path)
    counts = Counter(c.topic for c, _m, _d in messages)
    for suffix, n in published.items():
        expected = "/events" if suffix == "events" else f"/{suffix}"
        if suffix == "stereo":
            expected = "/camera/left/image"
        assert counts[expected] == n, expected
    assert counts["/pose/estimate"] == published["telemetry/pose"]
    assert counts["/pose/truth"] == published["sim/truth"]
    assert counts["/tf"] == published["telemetry/pose"] + published["sim/truth"]
    assert counts["/elevation/grid"] == counts["/elevation/occupancy"]
    assert counts["/elevation/grid"] == published["telemetry/elevation"]
    assert counts["/camera/left/calibration"] == published["stereo"]
    assert counts["/scene/rocks"] == counts["/scene/rover"] == 1
    assert counts["/tf_static"] == 2  # the start, then the cameras' mount once known
    assert 1 <= counts["/path/estimate"] <= published["telemetry/pose"]
    for name, n in frames_sent.items():
        assert counts[f"/can/{name}"] == n
    assert counts["/morca/problems"] == 0

    last: dict[str, int] = {}
    for c, m, _d in messages:  # the reader sorted by log time; each channel stays ordered
        assert m.log_time >= last.get(c.topic, 0)
        last[c.topic] = m.log_time
    check_schemas_and_content(path, messages)


def _can(frames: Counter[str]) -> Counter[str]:
    total = sum(frames.values())
    return Counter({"can": total}) if total else Counter()


def check_schemas_and_content(path: Path, messages: list[tuple[Any, Any, Any]]) -> None:
    with path.open("rb") as stream:
        from mcap.reader import make_reader  # noqa: PLC0415

        reader = make_reader(stream)
        summary = reader.get_summary()
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
    assert summary is not None
    assert meta["morca"]["time_base"] == "sim"
    assert meta["morca"]["scenario"] == "test"
    assert meta["morca"]["morca_version"]
    validators = {}
    for ch in summary.channels.values():
        sch = summary.schemas[ch.schema_id]
        if ch.message_encoding == "json":
            assert sch.encoding == "jsonschema"
            body = json.loads(sch.data)
            jsonschema.Draft202012Validator.check_schema(body)
            validators[ch.topic] = jsonschema.Draft202012Validator(body)
        else:
            assert (ch.message_encoding, sch.encoding) == ("protobuf", "protobuf")
            assert sch.name.startswith("foxglove.")
    for c, _m, decoded in messages:
        if c.topic in validators:
            validators[c.topic].validate(decoded)
    by_topic: dict[str, list[Any]] = {}
    for c, _m, decoded in messages:
        by_topic.setdefault(c.topic, []).append(decoded)
    first_pose = samples.pose(0, 0.0)
    assert by_topic["/pose/estimate"][0].pose.position.x == pytest.approx(first_pose["x_m"])
    assert by_topic["/pose/estimate"][0].frame_id == "odom"
    assert by_topic["/pose/truth"][0].frame_id == "world"
    image = by_topic["/camera/left/image"][0]
    assert image.format == "jpeg"
    assert image.frame_id == "camera_left_optical"
    pixels = cv2.imdecode(np.frombuffer(image.data, np.uint8), cv2.IMREAD_GRAYSCALE)
    assert pixels is not None
    original = stereo_wire.decode(samples.stereo_payload(3, 3 * PERIOD_S)).left
    assert pixels.shape == original.shape
    assert np.abs(pixels.astype(int) - original).mean() < 25  # JPEG of noise, q=75
    grid = by_topic["/elevation/grid"][0]
    heights = np.frombuffer(grid.data, "<f4")
    sample = samples.elevation(3, 0.06)["grid"]["height_m"]
    assert heights.size == len(sample) == grid.column_count * 30
    assert [h is None for h in sample] == list(np.isnan(heights))
    log = by_topic["/events"][0]
    assert (log.name, log.level) == ("avoidance.obstacle", 3)  # Foxglove's WARNING
    cells = by_topic["/elevation/occupancy"][0].entities[0]
    assert len(cells.cubes) == 9
    assert {t.text for t in cells.texts} >= {"MF 4", "CL 0"}
    wheel_cmd = by_topic["/can/WHEEL_CMD_LF"][0]
    assert wheel_cmd == {"sequence": 0, "mode": 1, "velocity_target": pytest.approx(1.5)}


def recorder_process(endpoint: str, path: Path, *extra: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [
            sys.executable,
            "-m",
            "gateway.cli",
            "telemetry",
            "--connect",
            endpoint,
            "--record",
            str(path),
            "--time-base",
            "sim",
            *extra,
        ],
        stderr=subprocess.PIPE,
        text=True,
    )


def wait_for_line(stream: IO[str] | None, text: str) -> None:
    """Read lines (blocking; the process is killed by the caller on failure) until one
    contains ``text``."""
    assert stream is not None
    for line in stream:
        if text in line:
            return
    raise AssertionError(f"the process ended without saying {text!r}")


def test_morca_telemetry_records_mcap_by_suffix_and_keeps_malformed_payloads(
    tmp_path: Path,
) -> None:
    path = tmp_path / "run.mcap"
    sent = [(s, c, t) for s, c, t in plan() if s != "stereo"][:40]
    with publisher() as (link, endpoint):
        proc = recorder_process(endpoint, path, "--count", str(len(sent) + 1))
        try:
            wait_for_line(proc.stderr, "recording to")
            wait_for_subscribers(link)
            for suffix, cycle, t in sent:
                publish(link, suffix, payload(suffix, cycle, t))
            link.publish_bytes("telemetry/state", b"\xff not json")
            assert proc.wait(timeout=60) == 0
        finally:
            proc.kill()
            proc.wait()
            if proc.stderr is not None:
                proc.stderr.close()
    messages = samples.read_all(path)
    counts = Counter(c.topic for c, _m, _d in messages)
    expected = Counter("/events" if s == "events" else f"/{s}" for s, _c, _t in sent)
    for topic, n in expected.items():
        assert counts[topic] == n, topic
    problems = [d for c, _m, d in messages if c.topic == "/morca/problems"]
    assert len(problems) == 1
    assert "telemetry/state: not JSON" in problems[0].message
    assert "not json" in problems[0].message  # the raw text is kept


def complete_chunks(path: Path) -> tuple[int, int]:
    """(complete chunks, messages in them) of a file being written or cut off."""
    chunks = messages = 0
    with path.open("rb") as stream:
        reader = StreamReader(stream, emit_chunks=True)
        try:
            for record in reader.records:
                if isinstance(record, Chunk):
                    chunks += 1
                    messages += sum(isinstance(r, Message) for r in breakup_chunk(record))
        except (McapError, OverflowError, EOFError, ValueError):
            pass  # the record being written
    return chunks, messages


def test_a_recording_killed_with_sigkill_is_readable_up_to_its_last_chunk(
    tmp_path: Path,
) -> None:
    path = tmp_path / "cut.mcap"
    stop = threading.Event()
    with publisher() as (link, endpoint):
        proc = recorder_process(endpoint, path)
        try:
            wait_for_line(proc.stderr, "recording to")
            wait_for_subscribers(link)

            def drive() -> None:
                cycle = 0
                while not stop.is_set():
                    for suffix in ("telemetry/pose", "sim/truth", "telemetry/state"):
                        publish(link, suffix, payload(suffix, cycle, cycle * PERIOD_S))
                    if cycle % 10 == 0:
                        publish(link, "stereo", payload("stereo", cycle, cycle * PERIOD_S))
                    cycle += 1
                    stop.wait(0.005)  # a pilot's pace, not a synchronisation

            thread = threading.Thread(target=drive, name="test-publisher")
            thread.start()
            try:
                wait_until(lambda: path.exists() and complete_chunks(path)[0] >= 2, timeout_s=60)
                os.kill(proc.pid, signal.SIGKILL)
                proc.wait(timeout=10)
            finally:
                stop.set()
                thread.join()
        finally:
            proc.kill()
            proc.wait()
            if proc.stderr is not None:
                proc.stderr.close()
    assert proc.returncode == -signal.SIGKILL
    chunks, in_chunks = complete_chunks(path)
    assert chunks >= 2
    read: Counter[str] = Counter()
    decoders = {}
    with path.open("rb") as stream:
        try:
            for c, m in samples.read_cut(stream):
                read[c.topic] += 1
                if c.topic == "/telemetry/pose":
                    assert json.loads(m.data)["cycle"] >= 0
                decoders[c.topic] = c.message_encoding
        except McapError:
            pass  # the chunk being written when the process died
    assert sum(read.values()) == in_chunks
    assert read["/telemetry/pose"] > 0
    assert read["/camera/left/image"] > 0
    assert read["/pose/truth"] > 0
