"""The checks across keys and of the files the configuration names (DBC, keys, zenoh
file, drives), made once every key has been read."""

from __future__ import annotations

from pathlib import Path

from drivers import secoc
from drivers.codec import Codec
from gateway.config.service import ServiceConfig
from gateway.config.zenoh_checks import check_zenoh_file, is_zenoh_endpoint
from gateway.drive_profile import drive_problems
from gateway.mavlink.signing import SigningError, load_key
from gateway.mavlink.streams import STREAM_IDS
from gateway.mavlink.transport import AddressError, UdpAddress
from gateway.toml_schema import key_text
from gateway.zenoh_keys import rover_key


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


def check_consistency(config: ServiceConfig, problems: list[str]) -> None:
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
            if not is_zenoh_endpoint(endpoint):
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


def check_named_files(config: ServiceConfig, problems: list[str]) -> None:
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
