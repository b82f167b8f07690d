"""``morca sim`` as a process: over ``udp_multicast`` inside a private network namespace
(lockstep, driven from this process over CAN), on zenoh over loopback (wall clock), and
its clear refusals (no pybullet, bad arguments)."""

from __future__ import annotations

import json
import os
import queue
import select
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from drivers.bus_config import UDP_MULTICAST_GROUP, BusConfig, open_bus
from drivers.codec import Codec, Frame
from gateway import stereo_wire
from gateway.cli import main
from gateway.config import ZenohSection
from gateway.zenoh_link import ZenohLink
from tests.support.waiting import HANG_GUARD_S
from vcan_sim.harness.netns import PrivateNetns
from vcan_sim.harness.rig import free_tcp_port

pytestmark = pytest.mark.sim

ROOT = Path(__file__).resolve().parents[2]
MORCA = [sys.executable, "-m", "gateway.cli"]


def wait_ready(proc: subprocess.Popen[str], timeout_s: float = 30.0) -> str:
    """The first line the process prints (its ready line), or fail with its stderr."""
    assert proc.stdout is not None
    ready, _, _ = select.select([proc.stdout], [], [], timeout_s)
    line = proc.stdout.readline() if ready else ""
    if not line.startswith("morca sim: ready"):
        proc.kill()
        _, err = proc.communicate()
        raise AssertionError(f"morca sim did not start: {line!r} {err}")
    return line


def stop(proc: subprocess.Popen[str]) -> tuple[int, str]:
    proc.send_signal(signal.SIGTERM)
    try:
        _, err = proc.communicate(timeout=20)
    except subprocess.TimeoutExpired:
        proc.kill()
        _, err = proc.communicate()
    return proc.returncode, err


def test_without_pybullet_it_says_how_to_install_it() -> None:
    code = (
        "import sys; sys.modules['pybullet'] = None; from gateway.cli import main; "
        "sys.exit(main(['sim', '--scenario', 'fig11']))"
    )
    result = subprocess.run(
        [sys.executable, "-c", code],
        check=False,
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 2
    assert "pip install 'morca[sim]'" in result.stderr


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--scenario", "nope"], "no shipped scenario called 'nope'"),
        (["--scenario", "fig11", "--fault", "dead_node:target=WD_XX,start_s=0"], "target"),
        (["--scenario", "fig11", "--rate-hz", "500"], "outside 10–100 Hz"),
        (["--scenario", "fig11", "--can", "nonsense"], "expected INTERFACE:CHANNEL"),
    ],
)
def test_bad_arguments_are_refused_with_the_reason(
    argv: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["sim", *argv, "--no-zenoh"]) == 2
    assert message in capsys.readouterr().err


@pytest.mark.netns
def test_lockstep_over_udp_multicast_in_a_private_namespace(netns: PrivateNetns) -> None:
    bus_text = f"udp_multicast:{UDP_MULTICAST_GROUP}"
    with netns.entered():
        pilot = open_bus(BusConfig.parse(bus_text))
    argv = [*MORCA, "sim", "--scenario", "fig11", "--can", bus_text, "--no-zenoh", "--no-stereo"]
    proc = subprocess.Popen(
        netns.command(argv),
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    codec = Codec.load()
    try:
        wait_ready(proc)
        counters: dict[str, int] = {}

        def send(name: str, values: dict[str, float]) -> None:
            counter = counters.get(name, 0)
            counters[name] = (counter + 1) % 16
            pilot.send(codec.encode(name, values, sequence=counter))

        send("NMT", {"command": 1, "node_id": 0})
        send("NMT", {"command": 16, "node_id": 0})
        answers: list[Frame] = []
        for k in range(100):
            pilot.send(codec.encode("SYNC", {}, sequence=k % 256))
            deadline = time.monotonic() + HANG_GUARD_S
            got = 0
            while got < 10 and time.monotonic() < deadline:  # 6 + 2 + 2 status frames
                msg = pilot.recv(timeout=0.5)
                if msg is None:
                    continue
                decoded = codec.decode(msg)
                if (
                    isinstance(decoded, Frame)
                    and decoded.sequence == k
                    and decoded.name
                    in {
                        *(f"WHEEL_STATUS_{w}" for w in ("LF", "LM", "LR", "RF", "RM", "RR")),
                        "STEER_STATUS_LF",
                        "STEER_STATUS_RF",
                        "IMU_RATE",
                        "IMU_TILT",
                    }
                ):
                    answers.append(decoded)
                    got += 1
            assert got == 10, f"SYNC {k}: {got} answers"
            for w in ("LF", "LM", "LR", "RF", "RM", "RR"):
                send(f"WHEEL_CMD_{w}", {"mode": 1, "velocity_target": 1.54})
    finally:
        code, err = stop(proc)
        pilot.shutdown()
    assert code == 0, err
    assert "stopped at 2.00 s sim time after 100 cycles" in err
    lf = [f.signals["position"] for f in answers if f.name == "WHEEL_STATUS_LF"]
    assert lf[-1] > lf[0] + 1000  # the wheel turned, commanded over CAN from here


def test_wall_clock_process_publishes_truth_and_stereo_on_zenoh() -> None:
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    argv = [
        *MORCA,
        "sim",
        "--scenario",
        "fig11",
        "--can",
        "virtual:cli-test",
        "--clock",
        "wall",
        "--zenoh-listen",
        endpoint,
        "--stereo-period-s",
        "0.5",
        "--rover-id",
        "cli-test",
    ]
    proc = subprocess.Popen(
        argv,
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    truths: queue.Queue[bytes] = queue.Queue()
    frames: queue.Queue[bytes] = queue.Queue()
    ground: ZenohLink | None = None
    try:
        wait_ready(proc)
        ground = ZenohLink.open(ZenohSection(listen=(), connect=(endpoint,)), "cli-test")
        ground.subscribe("sim/truth", truths.put)
        ground.subscribe("stereo", frames.put)
        truth = json.loads(truths.get(timeout=20.0))
        frame = stereo_wire.decode(frames.get(timeout=20.0))
    finally:
        code, err = stop(proc)
        if ground is not None:
            ground.close()
    assert code == 0, err
    assert truth["sim_time_s"] > 0
    assert frame.left.shape == (240, 320)
    assert frame.stamp_s > 0
