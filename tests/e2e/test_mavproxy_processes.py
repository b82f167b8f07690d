"""Stock MAVProxy flies ``morca sim`` + ``morca pilot`` as separate processes (issue #19).

Everything an operator with a map types, and nothing else: ``signing key``, ``wp load``
of a global-frame QGC WPL 110 file (five waypoints with their acceptance radius and a
DO_CHANGE_SPEED, as MAVProxy sends them by default: MISSION_ITEM_INT, degrees * 1e7),
``wp save`` (the download gives the same items back), ``mode AUTO``, ``arm throttle``,
``mode GUIDED`` + ``guided LAT LON ALT``, ``param set``, ``param help`` from the pilot's
metadata file, and ``param fetch`` after the pilot was restarted. The plant, the pilot
and MAVProxy run in one private network namespace
(``vcan_sim.harness.processes``: CAN on ``udp_multicast``, MAVLink on the namespace's
loopback), lockstep. Each waypoint is judged by the plant's truth when the pilot
reported it done; every wait is on a condition (MAVProxy's output, the plant's truth,
the pilot's events), never a sleep. The origin is 20 degrees off north, so a frame
turned the wrong way would miss every waypoint.
"""

from __future__ import annotations

import hashlib
import math
import time
from collections.abc import Callable
from pathlib import Path

import pytest

from gateway.geodesy import GeoOrigin
from gateway.state_dir import PARAM_METADATA_FILE
from pilot.geometry import ROCKY7
from tests.support.mavproxy import MavProxy, mavproxy
from vcan_sim.harness.processes import PILOT_MAVLINK_PORT, ProcessRig, ProcessSettings
from vcan_sim.harness.recording import Recording, TruthRow
from vcan_sim.scenarios.reader import load_scenario, scenario_dir

pytestmark = [pytest.mark.sim, pytest.mark.netns]

PASSPHRASE = "morca-processes-passphrase"
ORIGIN = GeoOrigin(34.2013, -118.1712, 350.0, heading_deg=20.0)
WAYPOINTS = ((0.8, 0.0), (1.4, 0.5), (1.4, 1.3), (0.6, 1.5), (0.2, 0.8))
"""World frame (the plant's: fig11 starts at the origin, heading 0), m."""
RADIUS_M = 0.15
SPEED_M_S = 0.2
GUIDED_TARGET = (0.9, 0.2)
WALL_LIMIT_S = 240.0


def mission_file(path: Path) -> Path:
    """The WPL 110 file as a map-based ground station saves it: global frame (3), lines
    of twelve fields, item 0 the first waypoint."""
    lines = ["QGC WPL 110"]
    rows: list[tuple[int, int, float, float, float]] = []
    for i, (x, y) in enumerate(WAYPOINTS):
        lat, lon, _ = ORIGIN.world_to_geodetic(x, y)
        rows.append((3, 16, RADIUS_M, lat, lon))
        if i == 0:
            rows.append((2, 178, SPEED_M_S, 0.0, 0.0))  # DO_CHANGE_SPEED from the second leg
    for seq, (frame, command, p2, lat, lon) in enumerate(rows):
        p1 = 1.0 if command == 178 else 0.0
        lines.append(
            f"{seq}\t{int(seq == 0)}\t{frame}\t{command}\t{p1}\t{p2}\t0\t0\t"
            f"{lat:.8f}\t{lon:.8f}\t0\t1"
        )
    path.write_text("\n".join(lines) + "\n")
    return path


def same_items(a: Path, b: Path) -> bool:
    """Whether two WPL 110 files hold the same items: number, frame, command, params (as
    float32), positions to the 1e-6 degree MAVProxy saves (it sends 1e-7 degree, and
    truncates to it). The current-item column is the vehicle's, not the file's."""

    def rows(path: Path) -> list[list[float]]:
        return [
            [float(f) for f in line.split("\t")]
            for line in path.read_text().split("\n")[1:]
            if line
        ]

    pairs = list(zip(rows(a), rows(b), strict=True))
    return all(
        [ra[0], *ra[2:4]] == [rb[0], *rb[2:4]]
        and all(abs(x - y) < 1e-6 for x, y in zip(ra[4:8], rb[4:8], strict=True))
        and abs(ra[8] - rb[8]) < 6e-7
        and abs(ra[9] - rb[9]) < 6e-7
        for ra, rb in pairs
    )


def reference(row: TruthRow) -> tuple[float, float]:
    """The plant's reference point (where the pilot's MOVE_TO aims), world frame."""
    return (
        row.x_m + ROCKY7.pivot_x_m * math.cos(row.yaw_rad),
        row.y_m + ROCKY7.pivot_x_m * math.sin(row.yaw_rad),
    )


def run_until(rig: ProcessRig, condition: Callable[[], bool], what: str) -> None:
    deadline = time.monotonic() + WALL_LIMIT_S
    while not condition():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        rig.cycle()


def test_mavproxy_flies_a_global_mission_guided_and_params_across_a_restart(
    tmp_path: Path,
) -> None:
    key = tmp_path / "gcs.key"
    key.write_text(hashlib.sha256(PASSPHRASE.encode()).hexdigest() + "\n")
    key.chmod(0o600)
    state = tmp_path / "state"
    state.mkdir()
    settings = ProcessSettings(
        scenario=load_scenario("fig11"),
        scenario_file=scenario_dir() / "fig11.toml",
        stereo=False,
        state_dir=state,
        log_dir=tmp_path,
        pilot_overrides=(
            f'mavlink.key_file="{key}"',
            "geo.enabled=true",
            f"geo.origin_lat_deg={ORIGIN.lat_deg}",
            f"geo.origin_lon_deg={ORIGIN.lon_deg}",
            f"geo.origin_alt_m={ORIGIN.alt_m}",
            f"geo.heading_deg={ORIGIN.heading_deg}",
        ),
    )
    recording = Recording()
    with ProcessRig(settings, recording) as rig:
        assert rig.netns is not None
        proxy = MavProxy(
            mavproxy(),
            PILOT_MAVLINK_PORT,
            tmp_path,
            modules="wp,mode,arm,signing,param",
            wrap=rig.netns.command,
        )
        try:
            fly(rig, proxy, recording, tmp_path, state)
        finally:
            proxy.close()


def fly(rig: ProcessRig, proxy: MavProxy, recording: Recording, tmp: Path, state: Path) -> None:
    proxy.command("module list", "signing")
    proxy.send(f"signing key {PASSPHRASE}")
    proxy.wait_for("online system 1")
    loaded = mission_file(tmp / "global.txt")
    proxy.command(f"wp load {loaded}", "TYPE_MISSION: ACCEPTED")
    saved = tmp / "saved.txt"
    proxy.command(f"wp save {saved}", f"Saved 6 waypoints to {saved}")  # a download
    assert same_items(loaded, saved)
    proxy.command("mode AUTO", "DO_SET_MODE: ACCEPTED")
    proxy.command("arm throttle", "COMPONENT_ARM_DISARM: ACCEPTED")

    def done() -> list[tuple[int, float]]:
        return [
            (int(e.data["seq"]), e.time_s)
            for e in list(recording.events)
            if e.kind == "command.done" and isinstance(e.data.get("seq"), int)
        ]

    run_until(rig, lambda: any(e.kind == "mission.complete" for e in recording.events), "AUTO")
    reached = dict(done())
    nav_seqs = [0, 2, 3, 4, 5]  # item 1 is the DO_CHANGE_SPEED
    closest, at_done, drift, wire = [], [], [], []
    leg_start_s = 0
    for seq, waypoint in zip(nav_seqs, WAYPOINTS, strict=True):
        assert seq in reached, f"item {seq} never reported done: {sorted(reached)}"
        # MAVProxy sends int(degrees * 1e7), truncated: the goal the pilot was given.
        lat, lon, _ = ORIGIN.world_to_geodetic(*waypoint)
        x, y = ORIGIN.geodetic_to_world(int(lat * 1e7) / 1e7, int(lon * 1e7) / 1e7)
        wire.append(math.dist((x, y), waypoint))
        done_s = reached[seq]
        belief = min(recording.pilot, key=lambda row: abs(row.time_s - done_s))
        truth = min(recording.truth, key=lambda row: abs(row.cycle - belief.cycle))
        leg = [r for r in recording.truth if leg_start_s <= r.cycle <= truth.cycle]
        closest.append(min(math.dist(reference(r), (x, y)) for r in leg))
        at_done.append(math.dist(reference(truth), (x, y)))
        believed = (
            belief.x_m + ROCKY7.pivot_x_m * math.cos(belief.heading_rad),
            belief.y_m + ROCKY7.pivot_x_m * math.sin(belief.heading_rad),
        )
        drift.append(math.dist(believed, reference(truth)))
        leg_start_s = truth.cycle
    print(
        "\nwaypoints by truth: closest (m)",
        ", ".join(f"{e:.3f}" for e in closest),
        "| when reported done (m)",
        ", ".join(f"{e:.3f}" for e in at_done),
        "| the estimate's own error then (m)",
        ", ".join(f"{e:.3f}" for e in drift),
        "| MAVProxy's 1e-7 degree truncation (m)",
        ", ".join(f"{e:.3f}" for e in wire),
    )
    # The pilot reports an item done when its estimate of the reference point enters the
    # acceptance radius of the goal it was given: by truth the rover is then within the
    # radius of that goal plus the estimate's own error (dead reckoning, growing along
    # the path) and a cycle of driving. The frames add nothing: a conversion error would
    # show as a miss beyond that. (Distances here are to the goal as sent.)
    for error, estimate_error in zip(at_done, drift, strict=True):
        assert error < RADIUS_M + estimate_error + SPEED_M_S * 0.02 + 0.002

    proxy.command("mode GUIDED", "DO_SET_MODE: ACCEPTED")
    lat, lon, _ = ORIGIN.world_to_geodetic(*GUIDED_TARGET)
    proxy.command(f"guided {lat:.8f} {lon:.8f} 0", "DO_REPOSITION: ACCEPTED")

    def at_target() -> bool:
        if not recording.truth:
            return False
        rx, ry = reference(recording.truth[-1])
        return math.hypot(rx - GUIDED_TARGET[0], ry - GUIDED_TARGET[1]) < 0.12

    run_until(rig, at_target, "the guided target")

    proxy.send("param set CRUISE_SPEED 0.15")
    proxy.command("param fetch CRUISE_SPEED", "CRUISE_SPEED = 0.15")
    proxy.send(f"param set_xml_filepath {state / PARAM_METADATA_FILE}")
    proxy.command("param help CRUISE_SPEED", "driving speed of every planner command")
    proxy.command("disarm", "COMPONENT_ARM_DISARM: ACCEPTED")

    rig.kill_pilot()  # SIGKILL: nothing is saved on the way out
    rig.start_pilot()
    mark = len(proxy.lines)
    deadline = time.monotonic() + WALL_LIMIT_S
    while True:  # ask until the restarted pilot answers
        proxy.send("param fetch CRUISE_SPEED")
        try:
            line = proxy.wait_for("CRUISE_SPEED = ", after=mark, timeout_s=5.0)
            break
        except AssertionError:
            assert time.monotonic() < deadline, "the restarted pilot never answered"
    assert "CRUISE_SPEED = 0.15" in proxy.lines[line]
