"""The MCAP writer: the ``mcap`` library against ``foxglove-sdk``, on the same messages.

More: ``docs/benchmarks.md`` (scripts.benches.bench_viz_library).
"""

from __future__ import annotations

import json
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np

from scripts.benches.figure import Figure

RUNS = 5
SECONDS = 60
Workload = list[tuple[str, str, int, bytes]]
"""(topic, encoding, log time ns, payload)."""


def workload() -> Workload:
    from foxglove.messages import (  # noqa: PLC0415
        FrameTransform,
        Pose,
        PoseInFrame,
        Quaternion,
        Timestamp,
        Vector3,
    )

    rng = np.random.default_rng(7)
    texture = cv2.GaussianBlur(rng.integers(0, 256, (240, 320), dtype=np.uint8), (5, 5), 1.5)
    jpeg = cv2.imencode(".jpg", texture, [cv2.IMWRITE_JPEG_QUALITY, 85])[1].tobytes()
    state = {
        "stamp_s": 0.0,
        "cycle": 0,
        "armed": True,
        "mode": "AUTO",
        "fsm_state": "DRIVING",
        "command": "MOVE_TO(100.0, 0.0)",
        "queues": {q: {"length": 1, "capacity": 64, "overflows": 0} for q in ("cmd", "evt")},
        "nodes": {f"WD_{i}": "ok" for i in range(9)},
        "answers": {f"WD_{i}": {"missing": 0, "late": 0} for i in range(9)},
    }
    out: Workload = []
    for cycle in range(SECONDS * 50):
        ns = cycle * 20_000_000
        for i in range(20):
            body = f'{{"sequence":{cycle % 256},"position":{cycle * 37 + i},"velocity":1.5}}'
            out.append((f"/can/M{i}", "json", ns, body.encode()))
        if cycle % 5 == 0:
            t = Timestamp(sec=ns // 10**9, nsec=ns % 10**9)
            pose = Pose(
                position=Vector3(x=cycle * 0.002, y=0.0, z=0.0),
                orientation=Quaternion(x=0.0, y=0.0, z=0.0, w=1.0),
            )
            for name in ("pose", "wheels", "imu", "state", "truth"):
                out.append((f"/telemetry/{name}", "json", ns, json.dumps(state).encode()))
            out.append(
                (
                    "/pose",
                    "protobuf",
                    ns,
                    PoseInFrame(timestamp=t, frame_id="odom", pose=pose).encode(),
                )
            )
            tf = FrameTransform(timestamp=t, parent_frame_id="odom", child_frame_id="base_link")
            out.append(("/tf", "protobuf", ns, tf.encode()))
        if cycle % 100 == 0:
            out.append(("/image", "protobuf", ns, jpeg))
    return out


def write_mcap_library(messages: Workload, path: Path) -> None:
    from mcap.writer import CompressionType, Writer  # noqa: PLC0415

    with path.open("wb") as stream:
        writer = Writer(stream, compression=CompressionType.ZSTD)
        writer.start()
        ids: dict[str, int] = {}
        for topic, encoding, ns, data in messages:
            channel = ids.get(topic)
            if channel is None:
                schema_encoding = "jsonschema" if encoding == "json" else "protobuf"
                schema = writer.register_schema(topic, schema_encoding, b"{}")
                channel = ids[topic] = writer.register_channel(topic, encoding, schema)
            writer.add_message(channel, ns, data, ns)
        writer.finish()  # type: ignore[no-untyped-call]  # mcap's writer is untyped here


def write_foxglove_sdk(messages: Workload, path: Path) -> None:
    import foxglove  # noqa: PLC0415

    context = foxglove.Context()
    writer = foxglove.open_mcap(path, allow_overwrite=True, context=context)
    channels: dict[str, foxglove.Channel] = {}
    for topic, encoding, ns, data in messages:
        channel = channels.get(topic)
        if channel is None:
            schema_encoding = "jsonschema" if encoding == "json" else "protobuf"
            schema = foxglove.Schema(name=topic, encoding=schema_encoding, data=b"{}")
            channel = channels[topic] = foxglove.Channel(
                topic, schema=schema, message_encoding=encoding, context=context
            )
        channel.log(data, log_time=ns)
    writer.close()


def timed(write: Callable[[Workload, Path], None], messages: Workload) -> tuple[float, int]:
    """(median CPU µs per message, file bytes) over ``RUNS`` runs."""
    costs = []
    size = 0
    for _ in range(RUNS):
        with tempfile.TemporaryDirectory(prefix="bench-viz-") as tmp:
            path = Path(tmp) / "run.mcap"
            cpu = time.process_time()
            write(messages, path)
            costs.append((time.process_time() - cpu) / len(messages) * 1e6)
            size = path.stat().st_size
    return statistics.median(costs), size


def import_ms(statement: str) -> float:
    """Median wall ms of ``statement`` in a fresh interpreter, its own start deducted."""

    def once(code: str) -> float:
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", code], check=True)
        return time.perf_counter() - t0

    bare = statistics.median(once("pass") for _ in range(RUNS))
    return (statistics.median(once(statement) for _ in range(RUNS)) - bare) * 1e3


def run() -> list[Figure]:
    messages = workload()
    mcap_us, mcap_bytes = timed(write_mcap_library, messages)
    sdk_us, sdk_bytes = timed(write_foxglove_sdk, messages)
    mcap_import = import_ms("import mcap.writer")
    sdk_import = import_ms("import foxglove, foxglove.channels, foxglove.messages")
    return [
        Figure("viz_write_us_per_msg_mcap", mcap_us, "us", target="(baseline)"),
        Figure(
            "viz_write_us_per_msg_foxglove_sdk",
            sdk_us,
            "us",
            baseline=mcap_us,
            baseline_name="viz_write_us_per_msg_mcap",
            target="decides the library with the rows below",
        ),
        Figure("viz_file_kb_mcap", mcap_bytes / 1e3, "kB", target=f"{len(messages)} messages"),
        Figure(
            "viz_file_kb_foxglove_sdk",
            sdk_bytes / 1e3,
            "kB",
            baseline=mcap_bytes / 1e3,
            baseline_name="viz_file_kb_mcap",
        ),
        Figure("viz_import_ms_mcap", mcap_import, "ms"),
        Figure(
            "viz_import_ms_foxglove_sdk",
            sdk_import,
            "ms",
            baseline=mcap_import,
            baseline_name="viz_import_ms_mcap",
        ),
    ]


if __name__ == "__main__":
    for figure in run():
        print(figure)
