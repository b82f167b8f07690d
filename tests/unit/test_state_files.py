"""The files of ``state.dir`` (issue #18, restart safety): written atomically, read back
exactly, and never torn by a crash.

A crash is a real SIGKILL: a child process writes a state file through ``StateDir`` and
kills itself at each step of the write (half the bytes written, before the ``fsync``,
before the rename, after the rename but before the directory's ``fsync``). The file is
then either the old one or the new one, whole, and its reader accepts it.
"""

from __future__ import annotations

import math
import os
import signal
import struct
import subprocess
import sys
import textwrap
from collections.abc import Callable
from pathlib import Path

import pytest

from gateway.geo_store import GeoState
from gateway.geodesy import GeoOrigin
from gateway.mavlink.mission_codec import WireItem
from gateway.mavlink.model import ParamSpec
from gateway.mavlink.wpl import WplError, dumps, loads
from gateway.param_store import decode_values, encode_values, metadata_xml
from gateway.pose_checkpoint import PoseCheckpoint, wheel_motion_rad
from gateway.state_dir import GEO_FILE, MISSION_FILE, PARAMS_FILE, POSE_FILE, StateDir
from gateway.state_writer import StateWriter
from pilot.types import Pose2D


def f32(value: float) -> float:
    return float(struct.unpack("<f", struct.pack("<f", value))[0])


SPECS = (
    ParamSpec("CRUISE_SPEED", 0.1, 0.01, 0.5, "m/s", "driving speed"),
    ParamSpec("WP_BAND", 0.0873, 0.01, 0.5, "rad", "go to a waypoint: band"),
)
MISSION = (
    WireItem(6, 16, 0.0, f32(0.3), 0.0, 0.0, 473977420, 85455940, 0.0),
    WireItem(2, 178, 1.0, f32(0.05), -1.0, 0.0, 0, 0, 0.0),
    WireItem(1, 16, 0.0, math.nan, 0.0, 0.0, 20000, -10000, f32(1.5)),
    WireItem(2, 20, 0.0, 0.0, 0.0, 0.0, 0, 0, 0.0, autocontinue=0),
)


def pose_file(x_m: float) -> bytes:
    return PoseCheckpoint(
        pose=Pose2D(x_m, -0.25, 0.5),
        cycle=1234,
        wall_time_s=1.8e9,
        wheel_rad=(1.0, 1.1, None, 1.3, 1.4, 1.5),
        mission_seq=2,
    ).encode()


VERSIONS: dict[str, tuple[bytes, bytes]] = {
    POSE_FILE: (pose_file(1.0), pose_file(2.0)),
    PARAMS_FILE: (
        encode_values(SPECS, {"CRUISE_SPEED": 0.05, "WP_BAND": 0.0873}),
        encode_values(SPECS, {"CRUISE_SPEED": 0.2, "WP_BAND": 0.1}),
    ),
    GEO_FILE: (
        GeoState(GeoOrigin(47.39, 8.54, 488.0, 10.0), Pose2D(0.0, 0.0, 0.0)).encode(),
        GeoState(GeoOrigin(47.40, 8.55, 490.0, 10.0), Pose2D(1.0, 2.0, 0.0)).encode(),
    ),
    MISSION_FILE: (dumps(MISSION[:2]).encode(), dumps(MISSION).encode()),
}
READERS: dict[str, Callable[[bytes], object]] = {
    POSE_FILE: PoseCheckpoint.decode,
    PARAMS_FILE: decode_values,
    GEO_FILE: GeoState.decode,
    MISSION_FILE: lambda data: loads(data.decode()),
}

_CHILD = textwrap.dedent(
    """
    import os, signal, sys
    from pathlib import Path
    from gateway.state_dir import StateDir

    stage, name, source, directory = sys.argv[1:]
    real_write, real_fsync, real_replace = os.write, os.fsync, os.replace
    fsyncs = []

    def die():
        os.kill(os.getpid(), signal.SIGKILL)

    def write(fd, data):
        if stage == "write":
            real_write(fd, bytes(data)[: len(data) // 2])
            die()
        return real_write(fd, data)

    def fsync(fd):
        fsyncs.append(fd)
        if stage == "fsync" or (stage == "dirsync" and len(fsyncs) == 2):
            die()
        return real_fsync(fd)

    def replace(a, b):
        if stage == "replace":
            die()
        return real_replace(a, b)

    os.write, os.fsync, os.replace = write, fsync, replace
    StateDir(Path(directory)).write(name, Path(source).read_bytes())
    """
)


@pytest.mark.parametrize("name", sorted(VERSIONS))
@pytest.mark.parametrize("stage", ["write", "fsync", "replace", "dirsync"])
def test_a_kill_mid_write_leaves_the_old_file_or_the_new_one(
    tmp_path: Path, name: str, stage: str
) -> None:
    old, new = VERSIONS[name]
    state = StateDir(tmp_path)
    state.write(name, old)
    source = tmp_path.parent / f"{tmp_path.name}-{name}.new"
    source.write_bytes(new)
    child = subprocess.run(
        [sys.executable, "-c", _CHILD, stage, name, str(source), str(tmp_path)],
        check=False,
        capture_output=True,
        env={**os.environ, "PYTHONPATH": str(Path(__file__).parents[2])},
    )
    assert child.returncode == -signal.SIGKILL, child.stderr.decode()
    kept = state.read(name)
    assert kept is not None
    assert kept == (new if stage == "dirsync" else old)
    READERS[name](kept)  # whole: its reader accepts it
    state.write(name, new)  # a leftover temporary file does not stand in the way
    assert state.read(name) == new


def test_a_missing_directory_keeps_nothing(tmp_path: Path) -> None:
    state = StateDir(tmp_path / "none")
    assert not state.enabled
    state.write(POSE_FILE, b"x")
    assert state.read(POSE_FILE) is None
    assert not (tmp_path / "none").exists()


def test_files_are_private(tmp_path: Path) -> None:
    StateDir(tmp_path).write(POSE_FILE, pose_file(1.0))
    assert (tmp_path / POSE_FILE).stat().st_mode & 0o777 == 0o600


def test_the_wpl_text_round_trips_exactly() -> None:
    text = dumps(MISSION)
    assert text.splitlines()[0] == "QGC WPL 110"
    assert text.splitlines()[1].split("\t") == [
        *("0", "1", "6", "16", "0.0", "0.3", "0.0", "0.0"),
        *("47.3977420", "8.5455940", "0.0", "1"),
    ]
    back = loads(text)
    assert dumps(back) == text
    assert [(i.frame, i.command, i.x, i.y, i.autocontinue) for i in back] == [
        (i.frame, i.command, i.x, i.y, i.autocontinue) for i in MISSION
    ]
    assert back[1].params == MISSION[1].params  # float32, as received
    assert math.isnan(back[2].param2)


@pytest.mark.parametrize(
    ("text", "what"),
    [
        ("QGC WPL 100\n", "line 1"),
        ("QGC WPL 110\n0\t1\t1\t16\n", "line 2: 4 fields"),
        ("QGC WPL 110\n1\t1\t1\t16\t0\t0\t0\t0\t1\t2\t0\t1\n", "item 1, expected 0"),
        ("QGC WPL 110\n0\t1\t1\t16\t0\t0\t0\t0\tx\t2\t0\t1\n", "line 2"),
        ("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t1e9\t2\t0\t1\n", "out of range"),
    ],
)
def test_a_bad_wpl_text_names_its_line(text: str, what: str) -> None:
    with pytest.raises(WplError, match=what):
        loads(text)


def test_the_mavproxy_format_reads_too() -> None:
    """What MAVProxy's ``wp save`` writes (``%f``, a home line the vehicle treats as item 0)."""
    line = ["0", "1", "3", "16", *["0.000000"] * 4, "47.397742", "8.545594", "0.000000", "1"]
    text = "QGC WPL 110\n" + "\t".join(line) + "\n"
    (item,) = loads(text)
    assert (item.frame, item.x, item.y) == (3, 473977420, 85455940)


def test_the_checkpoint_and_the_geo_state_round_trip() -> None:
    data = pose_file(1.5)
    checkpoint = PoseCheckpoint.decode(data)
    assert checkpoint.pose == Pose2D(1.5, -0.25, 0.5)
    assert checkpoint.encode() == data
    geo = GeoState(GeoOrigin(47.39, 8.54, 488.0, 10.0), Pose2D(1.0, 2.0, 0.0))
    assert GeoState.decode(geo.encode()) == geo
    assert GeoState.decode(GeoState(None, Pose2D(0.0, 0.0, 0.0)).encode()).origin is None
    for bad in (b"", b"{}", b'{"version": 1}', b'{"version": 1, "x_m": "a"}'):
        with pytest.raises(ValueError, match="not a pose checkpoint"):
            PoseCheckpoint.decode(bad)
        with pytest.raises(ValueError, match="not a geo state file"):
            GeoState.decode(bad)


def test_wheel_motion_since_a_checkpoint() -> None:
    assert wheel_motion_rad((0.0, 0.5, None), (0.1, 1.5, 7.0)) == pytest.approx(1.0)
    assert wheel_motion_rad((None,), (3.0,)) is None


def test_parameters_keep_what_differs_from_the_default_with_the_metadata() -> None:
    data = encode_values(SPECS, {"CRUISE_SPEED": 0.05, "WP_BAND": 0.0873})
    assert decode_values(data) == {"CRUISE_SPEED": 0.05}
    assert b'"unit": "m/s"' in data
    for bad in (b"[]", b'{"version": 2, "params": {}}', b'{"version": 1, "params": {"A": {}}}'):
        with pytest.raises(ValueError, match="not a parameter file"):
            decode_values(bad)


def test_the_metadata_file_is_what_mavproxy_reads(tmp_path: Path) -> None:
    """MAVProxy's own parser (``param help``) finds every tunable with its range and unit."""
    from MAVProxy.modules.lib.param_help import ParamHelp  # noqa: PLC0415 (test extra)

    path = tmp_path / "params.pdef.xml"
    path.write_bytes(metadata_xml(SPECS))
    helper = ParamHelp()
    helper.xml_filepath = str(path)
    tree = helper.param_help_tree()
    assert tree is not None
    assert set(tree) == {"CRUISE_SPEED", "WP_BAND"}
    fields = {f.get("name"): str(f) for f in tree["CRUISE_SPEED"].field}
    assert fields == {"Range": "0.01 0.5", "Units": "m/s", "Default": "0.1"}
    assert tree["WP_BAND"].get("documentation") == "go to a waypoint: band"


def test_the_writer_writes_off_the_caller_the_newest_bytes_and_reports_failures(
    tmp_path: Path,
) -> None:
    """``StateWriter``: what is submitted is on disk after ``flush``, the newest bytes of a
    file win, and a write that fails (its target is a directory) is kept for the caller
    to report, the other files written all the same."""
    writer = StateWriter(StateDir(tmp_path))
    (tmp_path / GEO_FILE).mkdir()  # os.replace onto a directory fails
    for i in range(20):
        writer.submit(POSE_FILE, f"pose {i}".encode())
    writer.submit(GEO_FILE, b"geo")
    writer.submit(PARAMS_FILE, b"params")
    assert writer.flush(timeout_s=10.0)
    assert (tmp_path / POSE_FILE).read_bytes() == b"pose 19"
    assert (tmp_path / PARAMS_FILE).read_bytes() == b"params"
    failed = writer.failures()
    assert [name for name, _exc in failed] == [GEO_FILE]
    assert isinstance(failed[0][1], OSError)
    assert writer.failures() == []  # each failure once
    writer.submit(MISSION_FILE, b"mission")
    writer.close()  # writes what is pending
    assert (tmp_path / MISSION_FILE).read_bytes() == b"mission"
    assert not list(tmp_path.glob(".*.tmp"))
