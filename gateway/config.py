"""The configuration of ``morca pilot``: one TOML file plus command-line overrides.

Every key is declared once, in the dataclasses below, with its type, default, allowed
range and a one-line description; ``docs/configuration.md`` and
``scripts/morca.example.toml`` list the same keys. Loading reads the whole file through
the shared schema layer (``gateway.toml_schema``, the scenarios' too) and reports every
problem as one line naming the key (unknown keys, wrong types, values out of range,
missing files), so a rover team sees the mistake before the rover moves.

Overrides use the same dotted names as the errors: ``--set can.channel=vcan0``; the value
is read as a TOML value when it parses as one (``cycle.rate_hz=20``), else as a string.
"""

from __future__ import annotations

import dataclasses
import json
import re
import stat
import tomllib
import types
import typing
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import zenoh

from drivers import secoc
from drivers.codec import Codec
from gateway.drive_profile import drive_problems
from gateway.geodesy import GeoOrigin
from gateway.mavlink.signing import SigningError, load_key
from gateway.mavlink.streams import STREAM_IDS
from gateway.mavlink.transport import AddressError, UdpAddress
from gateway.toml_schema import Problems, SchemaError, Table, key_text, parse_toml
from gateway.zenoh_keys import rover_key


class ConfigError(SchemaError):
    """The configuration is invalid; ``problems`` holds one line per problem."""


def _key(
    default: Any,
    doc: str,
    *,
    min_value: float | None = None,
    max_value: float | None = None,
    choices: Sequence[str] = (),
) -> Any:
    """Declare a configuration key with its default and constraints."""
    meta = {"doc": doc, "min": min_value, "max": max_value, "choices": tuple(choices)}
    if isinstance(default, types.MappingProxyType):
        return field(default_factory=lambda: default, metadata=meta)
    return field(default=default, metadata=meta)


@dataclass(frozen=True)
class GeometrySection:
    """The rover's geometry (``pilot.geometry.RoverGeometry``); defaults: Rocky 7."""

    wheel_radius_m: float = _key(0.065, "wheel radius", min_value=0.01, max_value=1.0)
    track_m: float = _key(
        0.36, "lateral distance between left and right wheel centres", min_value=0.05, max_value=5.0
    )
    wheel_x_m: tuple[float, ...] = _key(
        (0.25, -0.05, -0.25),
        "body-frame x of the front, middle and rear axles (front > middle > rear)",
        min_value=-5.0,
        max_value=5.0,
    )
    pivot_x_m: float = _key(
        -0.15,
        "body x of the line of centres of rotation (between the middle and rear axles)",
        min_value=-5.0,
        max_value=5.0,
    )
    steer_limit_rad: float = _key(
        1.5, "front steering limit either side of straight", min_value=0.05, max_value=1.6
    )
    front_x_m: float = _key(
        0.30,
        "body x of the rover's front edge (stand-offs are measured from it)",
        min_value=-5.0,
        max_value=5.0,
    )
    half_length_m: float = _key(
        0.32,
        "avoidance footprint: half the body length around the body origin",
        min_value=0.05,
        max_value=5.0,
    )
    half_width_m: float = _key(
        0.21, "avoidance footprint: half the rover's width", min_value=0.05, max_value=5.0
    )
    stereo_x_m: float = _key(0.25, "stereo head: left camera body x", min_value=-5.0, max_value=5.0)
    stereo_y_m: float = _key(
        0.035, "stereo head: left camera body y", min_value=-5.0, max_value=5.0
    )
    stereo_z_m: float = _key(0.29, "stereo head: left camera height", min_value=0.0, max_value=5.0)
    stereo_roll_rad: float = _key(0.0, "stereo head: roll", min_value=-3.2, max_value=3.2)
    stereo_pitch_rad: float = _key(
        0.6283185307179586, "stereo head: pitch, positive nose down", min_value=-1.6, max_value=1.6
    )
    stereo_yaw_rad: float = _key(0.0, "stereo head: yaw", min_value=-3.2, max_value=3.2)


@dataclass(frozen=True)
class RoverSection:
    id: str = _key("rocky7", "rover id: Zenoh keys live under rover/<id>/")
    geometry: GeometrySection = field(default_factory=GeometrySection)


@dataclass(frozen=True)
class CanSection:
    interface: str = _key(
        "socketcan",
        "python-can interface",
        choices=("socketcan", "virtual", "udp_multicast"),
    )
    channel: str = _key("can0", "python-can channel (can0, vcan0, a multicast group, a name)")
    bitrate: int = _key(1_000_000, "CAN bit rate in bit/s", min_value=10_000, max_value=1_000_000)
    dbc: str = _key("", "path of the DBC file; empty means the packaged dbc/rocky7.dbc")
    options: Mapping[str, Any] = _key(
        types.MappingProxyType({}), "extra keyword options passed to python-can's Bus"
    )
    authentication: str = _key(
        "off",
        "command frames: off (E2E CRC + counter) or secoc (CAN FD, MAC + freshness; "
        "docs/security.md)",
        choices=("off", "secoc"),
    )
    key_file: str = _key(
        "/etc/morca/can.key", "secoc: the command key file (mode 0600 or stricter)"
    )


@dataclass(frozen=True)
class CycleSection:
    clock: str = _key(
        "wall", "cycle clock: wall (the rover) or lockstep (HIL)", choices=("wall", "lockstep")
    )
    rate_hz: float = _key(50.0, "SYNC rate", min_value=10.0, max_value=100.0)
    answer_timeout_s: float = _key(
        0.008,
        "how long to wait for the answers to a SYNC (lockstep: give the plant time)",
        min_value=0.0005,
        max_value=10.0,
    )
    silent_cycles: int = _key(
        3, "a node that misses this many SYNCs in a row is silent", min_value=1, max_value=50
    )


@dataclass(frozen=True)
class PerceptionSection:
    latency_s: float = _key(
        0.3,
        "lockstep: a stereo frame is applied this long after it was taken (whole cycles)",
        min_value=0.0,
        max_value=60.0,
    )
    stereo_period_s: float = _key(
        0.0,
        "lockstep: the plant's stereo period, so the pilot waits for each frame (0: none)",
        min_value=0.0,
        max_value=600.0,
    )
    frame_timeout_s: float = _key(
        10.0, "lockstep: longest wait for an expected stereo frame", min_value=0.1, max_value=600.0
    )
    max_map_age_s: float = _key(
        0.0,
        "driving with no new elevation map for this long holds the rover (0: not checked)",
        min_value=0.0,
        max_value=600.0,
    )


@dataclass(frozen=True)
class PilotSection:
    cruise_speed_m_s: float = _key(
        0.1, "cruise speed at start (the paper: 0.1 m/s)", min_value=0.01, max_value=0.5
    )
    final_condition: bool = _key(
        True, "the paper's final condition: a goal is done when reached or passed (false: never)"
    )


@dataclass(frozen=True)
class ZenohSection:
    mode: str = _key("peer", "zenoh session mode", choices=("peer", "client"))
    listen: tuple[str, ...] = _key(("tcp/127.0.0.1:7447",), "endpoints to listen on (peer mode)")
    connect: tuple[str, ...] = _key((), "endpoints to connect to (a router in client mode)")
    telemetry_rate_hz: float = _key(
        10.0, "rate of the telemetry/* publications", min_value=0.1, max_value=100.0
    )
    config_file: str = _key(
        "",
        "zenoh JSON5 file adding authentication and access control (docs/security.md); "
        "zenoh.mode, listen and connect override it; empty: none",
    )


@dataclass(frozen=True)
class MavlinkSection:
    address: str = _key("udpin:127.0.0.1:14550", "pymavlink connection string of the vehicle")
    system_id: int = _key(1, "MAVLink system id of the rover", min_value=1, max_value=255)
    component_id: int = _key(1, "MAVLink component id", min_value=1, max_value=255)
    signing: str = _key(
        "required", "signing policy", choices=("off", "unsigned-telemetry", "required")
    )
    key_file: str = _key("/etc/morca/mavlink.key", "signing key file (mode 0600 or stricter)")
    stream_rates_hz: Mapping[str, Any] = _key(
        types.MappingProxyType({}),
        "rates of the streamed messages by name, e.g. { ATTITUDE = 10.0 }; others default",
    )


_MODES = (
    "profile_velocity",
    "cyclic_synchronous_velocity",
    "profile_position",
    "cyclic_synchronous_position",
)


@dataclass(frozen=True)
class DrivesSection:
    """The drive protocol, and for cia402 the drives (docs/drives.md)."""

    profile: str = _key(
        "rocky7",
        "drive protocol: rocky7 (dbc/rocky7.dbc) or cia402 (CANopen CiA 402, docs/drives.md)",
        choices=("rocky7", "cia402"),
    )
    node_ids: Mapping[str, Any] = _key(
        types.MappingProxyType({}),
        "cia402: node ids by drive (WD_LF .. SD_RF), e.g. { WD_LF = 11 }; others 1..8",
    )
    pilot_node_id: int = _key(
        127,
        "cia402: the pilot's node id; the drives consume its heartbeat",
        min_value=1,
        max_value=127,
    )
    heartbeat_consumer_ms: int = _key(
        100,
        "cia402: a drive quick-stops after this long without the pilot's heartbeat",
        min_value=10,
        max_value=65535,
    )
    drive_heartbeat_ms: int = _key(
        200, "cia402: each drive's heartbeat period (0x1017)", min_value=10, max_value=65535
    )
    sdo_timeout_s: float = _key(
        0.3, "cia402: longest wait for one SDO answer", min_value=0.01, max_value=10.0
    )
    configure_timeout_s: float = _key(
        10.0,
        "cia402: longest start-up SDO configuration of all drives",
        min_value=0.1,
        max_value=600.0,
    )
    wheel_eds: str = _key("", "cia402: the wheel drives' EDS; empty: dbc/morca_wheel_drive.eds")
    wheel_mode: str = _key(
        "profile_velocity", "cia402: the wheels' mode of operation", choices=_MODES[:2]
    )
    wheel_gear_ratio: float = _key(
        150.0, "cia402: motor turns per wheel turn", min_value=0.001, max_value=100000.0
    )
    wheel_encoder_counts_per_rev: int = _key(
        64, "cia402: wheel drives' position units per motor turn", min_value=1, max_value=1 << 24
    )
    wheel_max_velocity_rad_s: float = _key(
        10.0, "cia402: wheel velocity limit (0x607F)", min_value=0.01, max_value=100.0
    )
    wheel_acceleration_rad_s2: float = _key(
        15.0,
        "cia402: wheel profile acceleration (0x6083/0x6084)",
        min_value=0.01,
        max_value=1000.0,
    )
    wheel_quick_stop_deceleration_rad_s2: float = _key(
        60.0, "cia402: wheel quick stop deceleration (0x6085)", min_value=0.01, max_value=1000.0
    )
    wheel_temperature_index: int = _key(
        0x2001,
        "cia402: object of the winding temperature (INTEGER16, 0.1 °C); 0: none",
        min_value=0,
        max_value=0xFFFF,
    )
    steer_eds: str = _key("", "cia402: the steering drives' EDS; empty: dbc/morca_steer_drive.eds")
    steer_mode: str = _key(
        "cyclic_synchronous_position",
        "cia402: the steering's mode of operation",
        choices=_MODES[2:],
    )
    steer_gear_ratio: float = _key(
        100.0, "cia402: motor turns per steering turn", min_value=0.001, max_value=100000.0
    )
    steer_encoder_counts_per_rev: int = _key(
        4096,
        "cia402: steering drives' position units per motor turn",
        min_value=1,
        max_value=1 << 24,
    )
    steer_max_velocity_rad_s: float = _key(
        1.0, "cia402: steering slew limit (0x607F)", min_value=0.01, max_value=100.0
    )
    steer_acceleration_rad_s2: float = _key(
        20.0, "cia402: steering profile acceleration", min_value=0.01, max_value=1000.0
    )
    steer_quick_stop_deceleration_rad_s2: float = _key(
        40.0,
        "cia402: steering quick stop deceleration (0x6085)",
        min_value=0.01,
        max_value=1000.0,
    )
    steer_max_angle_rad: float = _key(
        1.5,
        "cia402: steering command limit either side of straight",
        min_value=0.01,
        max_value=3.2,
    )


@dataclass(frozen=True)
class CameraSection:
    """``morca camera``: the stereo source, its calibration and period (docs/camera.md)."""

    source: str = _key(
        "v4l2",
        "v4l2 (two devices), side_by_side (one device), video (two files), folder (image pairs)",
        choices=("v4l2", "side_by_side", "video", "folder"),
    )
    left: str = _key(
        "/dev/video0", "left device or video file; the device (side_by_side) or folder (folder)"
    )
    right: str = _key("/dev/video2", "right device or video file (v4l2, video)")
    width_px: int = _key(
        640, "image width of one camera (devices are set to it)", min_value=16, max_value=4096
    )
    height_px: int = _key(480, "image height of one camera", min_value=16, max_value=4096)
    period_s: float = _key(2.0, "publish one pair this often", min_value=0.01, max_value=600.0)
    max_skew_s: float = _key(
        0.01, "drop a pair whose two exposures are further apart", min_value=0.0, max_value=1.0
    )
    calibration: str = _key(
        "/etc/morca/stereo.yaml", "the stereo calibration (morca camera calibrate)"
    )
    connect: tuple[str, ...] = _key(
        ("tcp/127.0.0.1:7447",), "zenoh endpoints to connect to (the pilot listens there)"
    )
    zenoh_config_file: str = _key(
        "",
        "zenoh JSON5 file of the camera's session: its `camera` user (docs/security.md); "
        "empty: none",
    )


@dataclass(frozen=True)
class StateSection:
    dir: str = _key(
        "/var/lib/morca",
        "directory for persistent state (signing timestamp, pose checkpoint, parameters, "
        "origin and home, mission)",
    )
    checkpoint_rate_hz: float = _key(
        10.0, "rate of the pose checkpoint in state.dir", min_value=0.1, max_value=100.0
    )


@dataclass(frozen=True)
class GeoSection:
    enabled: bool = _key(
        False,
        "place the world frame on the Earth at the origin below (false: no origin until a "
        "ground station sends SET_GPS_GLOBAL_ORIGIN)",
    )
    origin_lat_deg: float = _key(
        0.0,
        "latitude of the world frame's origin, WGS-84 degrees",
        min_value=-89.9999,
        max_value=89.9999,
    )
    origin_lon_deg: float = _key(
        0.0, "longitude of the world frame's origin, degrees", min_value=-180.0, max_value=180.0
    )
    origin_alt_m: float = _key(
        0.0,
        "height of the origin above the WGS-84 ellipsoid, m",
        min_value=-10_000.0,
        max_value=100_000.0,
    )
    heading_deg: float = _key(
        0.0,
        "compass bearing of world +x (the rover's heading at start), degrees from true north",
        min_value=-360.0,
        max_value=360.0,
    )


@dataclass(frozen=True)
class ServiceConfig:
    """The whole ``morca pilot`` configuration."""

    rover: RoverSection = field(default_factory=RoverSection)
    can: CanSection = field(default_factory=CanSection)
    cycle: CycleSection = field(default_factory=CycleSection)
    perception: PerceptionSection = field(default_factory=PerceptionSection)
    pilot: PilotSection = field(default_factory=PilotSection)
    zenoh: ZenohSection = field(default_factory=ZenohSection)
    mavlink: MavlinkSection = field(default_factory=MavlinkSection)
    state: StateSection = field(default_factory=StateSection)
    drives: DrivesSection = field(default_factory=DrivesSection)
    camera: CameraSection = field(default_factory=CameraSection)
    geo: GeoSection = field(default_factory=GeoSection)


def _type_name(tp: Any) -> str:
    origin = typing.get_origin(tp)
    if origin is tuple:
        return "array of numbers" if typing.get_args(tp)[0] is float else "array of strings"
    if origin in (dict, Mapping):
        return "table"
    return {str: "string", int: "integer", float: "number", bool: "boolean"}.get(tp, str(tp))


def _read_key(table: Table, name: str, tp: Any, meta: Mapping[str, Any], default: Any) -> Any:
    """The value of key ``name`` of declared type ``tp`` (its default when absent)."""
    origin = typing.get_origin(tp)
    if origin is tuple and typing.get_args(tp)[0] is float:
        values = table.numbers(name, len(default), list(default))
        for i, value in enumerate(values):
            if not meta["min"] <= value <= meta["max"]:
                table.fail(f"{name}[{i}]", f"must be in {meta['min']}..{meta['max']}, got {value}")
        return values
    if origin is tuple:
        return table.strings(name, default)
    if origin in (dict, Mapping):
        return types.MappingProxyType(table.mapping(name, default))
    if tp is float:
        return table.number(name, default, minimum=meta["min"], maximum=meta["max"])
    if tp is int:
        return table.integer(name, default, minimum=meta["min"], maximum=meta["max"])
    if tp is bool:
        return table.boolean(name, default)
    return table.string(name, default, choices=meta["choices"])


def _read_section(cls: type[Any], table: Table) -> Any:
    """The dataclass ``cls`` from ``table``: every key read, every problem recorded."""
    hints = typing.get_type_hints(cls)
    values: dict[str, Any] = {}
    for f in dataclasses.fields(cls):
        tp = hints[f.name]
        with table.problems.guard():
            if dataclasses.is_dataclass(tp):
                section = table.table(f.name)
                if section is not None:
                    values[f.name] = _read_section(typing.cast(type[Any], tp), section)
                continue
            default = f.default if f.default_factory is dataclasses.MISSING else f.default_factory()
            values[f.name] = _read_key(table, f.name, tp, f.metadata, default)
    with table.problems.guard():
        table.finish()
    return cls(**values)


def _dotted(key: str) -> str:
    """An override's dotted key as it appears in a problem (each part as ``key_text``)."""
    return ".".join(key_text(part) for part in key.strip().split("."))


def _apply_override(data: dict[str, Any], override: str, problems: list[str]) -> None:
    key, sep, raw = override.partition("=")
    if not sep or not key.strip():
        problems.append(f"--set {override!r}: expected KEY=VALUE, e.g. can.channel=vcan0")
        return
    try:
        value: Any = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw
    except RecursionError:  # tomllib recurses once per level of nesting
        problems.append(f"--set {_dotted(key)}: the value is nested too deeply")
        return
    except ValueError as exc:  # e.g. an integer of more than 4,300 digits
        problems.append(f"--set {_dotted(key)}: the value cannot be read: {exc}")
        return
    *parents, leaf = key.strip().split(".")
    node = data
    for part in parents:
        child = node.setdefault(part, {})
        if not isinstance(child, dict):
            problems.append(f"--set {_dotted(key)}: {key_text(part)} is not a table")
            return
        node = child
    node[leaf] = value


def _check_dbc(path: str) -> str | None:
    """Why the DBC file at ``path`` cannot replace the packaged one (None if it can)."""
    if not Path(path).is_file():
        return f"can.dbc: cannot read DBC file {path!r}"
    try:
        codec = Codec.load(Path(path))
    except Exception as exc:  # cantools raises its own parse errors besides OSError
        reason = " ".join(str(exc).split()) or type(exc).__name__
        return f"can.dbc: cannot load DBC file {path!r}: {reason}"
    missing = {m.name for m in Codec.load().messages} - {m.name for m in codec.messages}
    if missing:
        return f"can.dbc: {path!r} lacks the protocol's messages {', '.join(sorted(missing))}"
    return None


_ZENOH_ERROR_LOCATION = re.compile(r"\s*at \S+\.rs:\d+\.?")


def _zenoh_reason(exc: Exception) -> str:
    """A zenoh error on one line, without the Rust source locations it appends."""
    return " ".join(_ZENOH_ERROR_LOCATION.sub("", str(exc)).split()) or type(exc).__name__


def _secret_file_problem(what: str, path: str) -> str | None:
    """Why the file at ``path`` holding secrets is unfit (None if it is fine)."""
    try:
        info = Path(path).stat()
    except OSError as exc:
        return f"{what} {path!r}: {exc.strerror}"
    if not stat.S_ISREG(info.st_mode):
        return f"{what} {path!r} is not a regular file"
    if info.st_mode & (stat.S_IRWXG | stat.S_IRWXO):
        return (
            f"{what} {path!r} has mode {stat.S_IMODE(info.st_mode):04o}; it holds passwords "
            "and must not be accessible by group or others (chmod 600)"
        )
    return None


def check_zenoh_file(path: str, *, name: str = "zenoh.config_file") -> list[str]:
    """Problems with the zenoh configuration file at ``path``, as zenoh itself sees them,
    each a line starting with ``name`` (the key or option that named the file).

    The file is parsed by zenoh, the files holding passwords are checked like the MAVLink
    key, and an isolated session (no endpoints, no scouting) is opened and closed once, so
    what zenoh would refuse only at start (an incomplete access-control block, a missing
    password dictionary) is reported now.
    """
    try:
        Path(path).read_bytes()
    except OSError as exc:
        return [f"{name}: cannot read zenoh configuration {path!r}: {exc.strerror}"]
    try:
        conf = zenoh.Config.from_file(path)
    except zenoh.ZError as exc:
        return [f"{name}: {path!r} is not a valid zenoh configuration: {_zenoh_reason(exc)}"]
    problems = []
    usrpwd = json.loads(conf.get_json("transport/auth/usrpwd"))
    if usrpwd.get("password") is not None and (
        problem := _secret_file_problem("zenoh configuration", path)
    ):
        problems.append(f"{name}: {problem}")
    dictionary = usrpwd.get("dictionary_file")
    if dictionary is not None and (
        problem := _secret_file_problem("zenoh password dictionary", dictionary)
    ):
        problems.append(f"{name}: {problem}")
    if problems:
        return problems
    for key, value in (
        ("mode", '"peer"'),
        ("listen/endpoints", "[]"),
        ("connect/endpoints", "[]"),
        ("scouting/multicast/enabled", "false"),
        ("scouting/gossip/enabled", "false"),
    ):
        conf.insert_json5(key, value)
    try:
        zenoh.open(conf).close()
    except zenoh.ZError as exc:
        return [f"{name}: zenoh refuses {path!r}: {_zenoh_reason(exc)}"]
    return []


_ZENOH_ENDPOINT = re.compile(r"^(tcp|udp|tls|quic|ws|unixsock-stream)/\S+$")


def is_zenoh_endpoint(text: str) -> bool:
    """Whether ``text`` is a zenoh endpoint as the configuration accepts them
    (``tcp/127.0.0.1:7447``, ``udp/…``, ``unixsock-stream/…``)."""
    return _ZENOH_ENDPOINT.match(text) is not None


def _check_consistency(config: ServiceConfig, problems: list[str]) -> None:
    """Problems only visible across keys, or that would otherwise surface only at start."""
    try:
        rover_key(config.rover.id, "status")
    except ValueError as exc:
        problems.append(f"rover.id: {exc}")
    try:
        UdpAddress.parse(config.mavlink.address)
    except AddressError as exc:
        problems.append(f"mavlink.address: {exc}")
    for key, endpoints in (("listen", config.zenoh.listen), ("connect", config.zenoh.connect)):
        for endpoint in endpoints:
            if not _ZENOH_ENDPOINT.match(endpoint):
                problems.append(
                    f"zenoh.{key}: {endpoint!r} is not a zenoh endpoint like tcp/127.0.0.1:7447"
                )
    if config.zenoh.mode == "client" and not config.zenoh.connect:
        problems.append("zenoh.connect: client mode needs the endpoint of a zenoh router")
    cycle = config.cycle
    period_s = 1.0 / cycle.rate_hz
    if cycle.clock == "wall" and cycle.answer_timeout_s > period_s / 2:
        problems.append(
            f"cycle.answer_timeout_s: {cycle.answer_timeout_s} s leaves no time for the cycle "
            f"at {cycle.rate_hz} Hz in wall mode (at most half the period, {period_s / 2:.4f} s)"
        )
    if config.zenoh.telemetry_rate_hz > cycle.rate_hz:
        problems.append(
            f"zenoh.telemetry_rate_hz: {config.zenoh.telemetry_rate_hz} Hz is above the cycle "
            f"rate {cycle.rate_hz} Hz"
        )


def _check_geometry(g: GeometrySection, problems: list[str]) -> None:
    """Problems of ``[rover.geometry]`` across its keys, each naming the key."""
    front, middle, rear = g.wheel_x_m
    where = "rover.geometry"
    if not front > middle > rear:
        problems.append(
            f"{where}.wheel_x_m: axles must be front > middle > rear, got {list(g.wheel_x_m)}"
        )
        return
    if not rear <= g.pivot_x_m <= middle:
        problems.append(
            f"{where}.pivot_x_m: {g.pivot_x_m} m must lie between the middle and rear axles "
            f"({middle} .. {rear} m)"
        )
    if g.front_x_m < front:
        problems.append(f"{where}.front_x_m: {g.front_x_m} m is behind the front axle ({front} m)")
    if g.half_width_m < g.track_m / 2:
        problems.append(
            f"{where}.half_width_m: {g.half_width_m} m does not cover the wheels "
            f"(track_m / 2 = {g.track_m / 2} m)"
        )
    if g.half_length_m < max(front, -rear):
        problems.append(
            f"{where}.half_length_m: {g.half_length_m} m does not cover the axles "
            f"({front} .. {rear} m)"
        )


def _check_files(config: ServiceConfig, problems: list[str]) -> None:
    problems.extend(drive_problems(config.drives))
    if config.can.dbc and (problem := _check_dbc(config.can.dbc)) is not None:
        problems.append(problem)
    if config.zenoh.config_file:
        problems.extend(check_zenoh_file(config.zenoh.config_file))
    for name, rate in config.mavlink.stream_rates_hz.items():
        if name not in STREAM_IDS:
            problems.append(
                f"mavlink.stream_rates_hz.{key_text(name)}: unknown stream; streams are "
                f"{', '.join(sorted(STREAM_IDS))}"
            )
        elif isinstance(rate, bool) or not isinstance(rate, int | float) or not 0 <= rate <= 50:
            problems.append(
                f"mavlink.stream_rates_hz.{key_text(name)}: expected a rate 0..50 Hz, got {rate!r}"
            )
    if config.can.authentication == "secoc":
        if config.drives.profile != "rocky7":
            problems.append(
                "can.authentication: secoc secures the rocky7 profile's command frames; "
                f"drives.profile is {config.drives.profile!r}"
            )
        try:
            secoc.load_key(Path(config.can.key_file))
        except secoc.SecOcError as exc:
            problems.append(f"can.key_file: {exc}")
    if config.mavlink.signing != "off":
        key = Path(config.mavlink.key_file)
        if not key.exists():
            problems.append(
                f"mavlink.key_file: signing is {config.mavlink.signing!r} but the key file "
                f"{str(key)!r} does not exist"
            )
        else:
            try:
                load_key(key)
            except SigningError as exc:
                problems.append(f"mavlink.key_file: {exc}")
        if not Path(config.state.dir).is_dir():
            problems.append(
                f"state.dir: {config.state.dir!r} is not a directory (the signing timestamp "
                "is kept there)"
            )


KEY_CREDENTIAL = "mavlink.key"
"""The signing key's credential name (the unit's ``LoadCredential=mavlink.key:…``)."""


def environment_defaults(environ: Mapping[str, str]) -> dict[str, dict[str, str]]:
    """The defaults systemd's environment gives (``systemd.exec(5)``): ``state.dir`` from
    ``$STATE_DIRECTORY`` (its first entry), ``mavlink.key_file`` from the credential
    ``mavlink.key`` in ``$CREDENTIALS_DIRECTORY``. A file or ``--set`` still wins."""
    defaults: dict[str, dict[str, str]] = {}
    state = environ.get("STATE_DIRECTORY", "").split(":")[0]
    if state:
        defaults["state"] = {"dir": state}
    credentials = environ.get("CREDENTIALS_DIRECTORY", "")
    if credentials and (Path(credentials) / KEY_CREDENTIAL).exists():
        defaults["mavlink"] = {"key_file": str(Path(credentials) / KEY_CREDENTIAL)}
    return defaults


def load_config(
    path: Path | None,
    *,
    overrides: Sequence[str] = (),
    check_files: bool = True,
    environ: Mapping[str, str] | None = None,
) -> ServiceConfig:
    """Read, override and validate; raise ``ConfigError`` listing every problem.

    ``environ`` (``morca pilot`` passes ``os.environ``) supplies the defaults of
    ``environment_defaults`` for the keys the file does not set."""
    problems = Problems()
    data: dict[str, Any] = {}
    if path is not None:
        try:
            data = parse_toml(path.read_text(), where=str(path))
        except OSError as exc:
            raise ConfigError([f"{path}: cannot read: {exc.strerror}"]) from exc
        except UnicodeDecodeError as exc:
            raise ConfigError([f"{path}: not UTF-8 text ({exc.reason})"]) from exc
        except SchemaError as exc:
            raise ConfigError(exc.problems) from exc
    for section, keys in environment_defaults(environ or {}).items():
        table = data.setdefault(section, {})
        if isinstance(table, dict):  # otherwise reading reports the section's type
            for key, value in keys.items():
                table.setdefault(key, value)
    for override in overrides:
        _apply_override(data, override, problems.lines)
    config = _read_section(ServiceConfig, Table(data, path="", problems=problems))
    if not problems:
        _check_geometry(config.rover.geometry, problems.lines)
    if not problems and check_files:
        _check_consistency(config, problems.lines)
        _check_files(config, problems.lines)
    if problems:
        raise ConfigError(problems.lines)
    return typing.cast(ServiceConfig, config)


def describe() -> list[tuple[str, str, str, str]]:
    """(key, type, default, description) of every key, for the docs and ``--help``."""
    rows: list[tuple[str, str, str, str]] = []

    def walk(cls: type[Any], prefix: str) -> None:
        hints = typing.get_type_hints(cls)
        for f in dataclasses.fields(cls):
            tp = hints[f.name]
            if dataclasses.is_dataclass(tp):
                walk(typing.cast(type[Any], tp), f"{prefix}{f.name}.")
                continue
            default = f.default if f.default_factory is dataclasses.MISSING else f.default_factory()
            if isinstance(default, types.MappingProxyType):
                default = dict(default)
            rows.append((f"{prefix}{f.name}", _type_name(tp), repr(default), f.metadata["doc"]))

    walk(ServiceConfig, "")
    return rows


def configured_origin(config: ServiceConfig) -> GeoOrigin | None:
    """The ``[geo]`` origin, None when none is configured (``geo.enabled`` false)."""
    geo = config.geo
    if not geo.enabled:
        return None
    return GeoOrigin(geo.origin_lat_deg, geo.origin_lon_deg, geo.origin_alt_m, geo.heading_deg)


__all__ = ["ConfigError", "ServiceConfig", "configured_origin", "describe", "load_config"]
