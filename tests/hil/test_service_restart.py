"""What ``morca pilot`` restores from ``state.dir`` at start, and how the hold ends (issue
#18): the service on a python-can ``virtual`` bus with no nodes (only the start and the
operator's side matter here; the drives' part is ``tests/e2e/test_process_faults.py`` and
the kill campaign), a real zenoh session for the ``localize`` query, real state files.
"""

from __future__ import annotations

import itertools
import json
import math
import os
import socket
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest
import zenoh

from gateway.config import ServiceConfig, ZenohSection, load_config
from gateway.geo_store import GeoState
from gateway.geodesy import GeoOrigin
from gateway.mavlink.mission_codec import WireItem
from gateway.mavlink.wpl import dumps
from gateway.param_store import encode_values
from gateway.pilot_vehicle import PilotVehicle
from gateway.pose_checkpoint import PoseCheckpoint
from gateway.runtime import PilotService, build_pilot
from gateway.state_dir import GEO_FILE, MISSION_FILE, PARAMS_FILE, POSE_FILE, StateDir
from gateway.zenoh_link import rover_key, session_config
from pilot.types import Pose2D

_channels = itertools.count()
POSE = Pose2D(3.25, -1.5, 0.75)
ORIGIN = GeoOrigin(47.3977, 8.5456, 488.0, heading_deg=12.0)


def free_endpoint() -> str:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


def keep(state: Path) -> None:
    """The state files a pilot that was driving leaves behind."""
    files = StateDir(state)
    files.write(
        POSE_FILE,
        PoseCheckpoint(
            pose=POSE, cycle=500, wall_time_s=1.7e9, wheel_rad=(0.0,) * 6, mission_seq=1
        ).encode(),
    )
    pilot, _mapper = build_pilot(config(state, free_endpoint()))
    specs = PilotVehicle(pilot).parameters()
    files.write(PARAMS_FILE, encode_values(specs, {"CRUISE_SPEED": 0.2}))
    files.write(GEO_FILE, GeoState(ORIGIN, Pose2D(1.0, 1.0, 0.0)).encode())
    items = [WireItem(1, 16, 0, 0, 0, 0, 10000 * i, 0, 0) for i in (4, 5, 6)]
    files.write(MISSION_FILE, dumps(items).encode())


def config(state: Path, endpoint: str) -> ServiceConfig:
    return load_config(
        None,
        overrides=[
            'can.interface="virtual"',
            f'can.channel="restart-{os.getpid()}-{next(_channels)}"',
            'cycle.clock="lockstep"',
            "cycle.answer_timeout_s=0.001",
            'mavlink.signing="off"',
            'mavlink.address="udpin:127.0.0.1:0"',
            f'state.dir="{state}"',
            f'zenoh.listen=["{endpoint}"]',
        ],
    )


@contextmanager
def started(state: Path) -> Iterator[tuple[PilotService, zenoh.Session]]:
    endpoint = free_endpoint()
    service = PilotService(config(state, endpoint))
    ground = zenoh.open(session_config(ZenohSection(listen=(), connect=(endpoint,))))
    try:
        service.start()
        yield service, ground
    finally:
        ground.close()
        service.stop()


def localize(service: PilotService, ground: zenoh.Session, request: object) -> dict[str, object]:
    """A zenoh ``localize`` query, answered while this thread runs the service's cycles."""
    answers: list[dict[str, object]] = []

    pace = threading.Event()

    def ask() -> None:
        deadline = time.monotonic() + 60.0  # a bound, on a loaded machine too
        while time.monotonic() < deadline:  # until the service's queryable is known here
            replies = list(
                ground.get(
                    rover_key("rocky7", "localize"), payload=json.dumps(request), timeout=5.0
                )
            )
            if replies and replies[0].ok is not None:
                answers.append(json.loads(replies[0].ok.payload.to_bytes()))
                return
            pace.wait(0.05)  # the next try

    asker = threading.Thread(target=ask)
    asker.start()
    while asker.is_alive():
        service.run_cycle()
    asker.join()
    assert answers, "no answer to the localize query"
    return answers[0]


def test_a_restart_restores_pose_params_origin_home_and_mission_and_holds(
    tmp_path: Path,
) -> None:
    keep(tmp_path)
    with started(tmp_path) as (service, ground):
        out = service.run_cycle()
        assert out.telemetry.pose == pytest.approx(POSE, abs=1e-9)  # not re-based
        assert service.vehicle.get_param("CRUISE_SPEED") == pytest.approx(0.2)
        assert service.vehicle.origin == ORIGIN
        assert service.vehicle.home == Pose2D(1.0, 1.0, 0.0)
        assert len(service.pilot.mission) == 3
        assert out.telemetry.mission_index == 1  # the item it was executing
        outcome = service.vehicle.arm(True)
        assert not outcome.accepted
        assert "pose restored" in outcome.reason
        answer = localize(service, ground, {"x_m": 1.0, "y_m": 2.0, "heading_rad": -0.5})
        assert answer == {"accepted": True, "reason": ""}
        out = service.run_cycle()
        assert out.telemetry.pose == pytest.approx(Pose2D(1.0, 2.0, -0.5), abs=1e-9)
        assert service.vehicle.hold is None
        bad = localize(service, ground, {"x_m": "a"})
        assert bad["accepted"] is False
        assert "x_m, y_m, heading_rad" in str(bad["reason"])
    # The next start: the checkpoint now holds the re-localized pose.
    with started(tmp_path) as (service, ground):
        out = service.run_cycle()
        assert out.telemetry.pose.x_m == pytest.approx(1.0, abs=1e-6)
        assert service.vehicle.hold is not None
        assert localize(service, ground, {"confirm": True})["accepted"] is True
        assert service.vehicle.hold is None


def test_a_fresh_state_dir_starts_without_a_hold(tmp_path: Path) -> None:
    with started(tmp_path) as (service, _ground):
        service.run_cycle()
        assert service.vehicle.hold is None
        assert service.keeper.writer.flush()
        assert (tmp_path / POSE_FILE).exists()  # the first checkpoint
        assert (tmp_path / "params.pdef.xml").read_bytes().startswith(b"<?xml")


def test_a_kept_mission_without_a_checkpoint_holds(tmp_path: Path) -> None:
    StateDir(tmp_path).write(MISSION_FILE, dumps([WireItem(1, 16, 0, 0, 0, 0, 9, 0, 0)]).encode())
    (tmp_path / ".pose.json.tmp").write_bytes(b"{")  # a write a crash interrupted
    with started(tmp_path) as (service, _ground):
        service.run_cycle()
        hold = service.vehicle.hold
        assert hold is not None
        assert "pose is unknown" in hold
        assert not (tmp_path / ".pose.json.tmp").exists()
        assert service.keeper.leftovers == [".pose.json.tmp"]
        assert math.isfinite(service.pilot.cruise_speed_m_s)
