"""Configuration errors name the key; good files and overrides give the typed config."""

from __future__ import annotations

from pathlib import Path

import pytest

from gateway.config import ConfigError, configured_origin, describe, load_config
from gateway.geodesy import GeoOrigin

EXAMPLE = Path(__file__).resolve().parents[2] / "scripts" / "morca.example.toml"


def problems_of(tmp_path: Path, text: str, *overrides: str) -> list[str]:
    path = tmp_path / "pilot.toml"
    path.write_text(text)
    with pytest.raises(ConfigError) as info:
        load_config(path, overrides=overrides)
    return info.value.problems


def test_defaults_without_a_file_use_signing_so_need_a_key() -> None:
    with pytest.raises(ConfigError, match=r"mavlink\.key_file: signing is 'required'"):
        load_config(None)


def test_overrides_set_typed_values() -> None:
    config = load_config(
        None, overrides=['mavlink.signing="off"', "cycle.rate_hz=20", "can.channel=vcan0"]
    )
    assert config.cycle.rate_hz == 20.0
    assert isinstance(config.cycle.rate_hz, float)
    assert config.can.channel == "vcan0"
    assert config.mavlink.signing == "off"


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("[can]\nbitrat = 5\n", "can.bitrat: unknown key (did you mean 'bitrate'?)"),
        ("[cann]\n", "cann: unknown key (did you mean 'can'?)"),
        ("[can]\nchannel = 3\n", "can.channel: expected a string, got integer 3"),
        ("[cycle]\nrate_hz = 200\n", "cycle.rate_hz: must be <= 100, got 200"),
        ("[cycle]\nrate_hz = true\n", "cycle.rate_hz: expected a number, got boolean true"),
        ("[cycle]\nclock = 'fast'\n", "cycle.clock: must be one of wall, lockstep; got 'fast'"),
        (
            "[zenoh]\nlisten = 'tcp/x'\n",
            "zenoh.listen: expected an array of strings, got string 'tcp/x'",
        ),
        ("can = 1\n", "can: expected a table ([can]), got integer 1"),
    ],
)
def test_each_problem_is_one_line_naming_the_key(tmp_path: Path, text: str, expected: str) -> None:
    assert expected in problems_of(tmp_path, text + "[mavlink]\nsigning = 'off'\n")


def test_every_problem_is_reported_at_once(tmp_path: Path) -> None:
    found = problems_of(tmp_path, "[can]\nbitrat = 5\n[cycle]\nrate_hz = 1\n")
    assert len(found) == 2


def test_broken_toml_and_unreadable_files(tmp_path: Path) -> None:
    assert "not valid TOML" in problems_of(tmp_path, "[can\n")[0]
    with pytest.raises(ConfigError, match="cannot read"):
        load_config(tmp_path / "missing.toml")
    binary = tmp_path / "bin.toml"
    binary.write_bytes(b"\xff\xfe\x00")
    with pytest.raises(ConfigError, match="not UTF-8"):
        load_config(binary)


def test_missing_dbc_and_key_files(tmp_path: Path) -> None:
    found = problems_of(tmp_path, f"[can]\ndbc = '{tmp_path}/nope.dbc'\n")
    assert any(p.startswith("can.dbc: cannot read DBC file") for p in found)
    found = problems_of(tmp_path, f"[mavlink]\nkey_file = '{tmp_path}/nokey'\n")
    assert any(p.startswith("mavlink.key_file:") and "does not exist" in p for p in found)


def test_key_file_readable_by_others_is_refused(tmp_path: Path) -> None:
    key = tmp_path / "key"
    key.write_text("ab" * 32 + "\n")
    key.chmod(0o644)
    text = f"[mavlink]\nkey_file = '{key}'\n[state]\ndir = '{tmp_path}'\n"
    found = problems_of(tmp_path, text)
    assert any("mode 0644" in p and "chmod 600" in p for p in found)
    key.chmod(0o600)
    assert load_config(tmp_path / "pilot.toml").mavlink.key_file == str(key)


def test_a_key_that_is_not_64_hex_characters_is_refused(tmp_path: Path) -> None:
    key = tmp_path / "key"
    key.write_bytes(b"k" * 32)
    key.chmod(0o600)
    found = problems_of(tmp_path, f"[mavlink]\nkey_file = '{key}'\n[state]\ndir = '{tmp_path}'\n")
    assert any(p.startswith("mavlink.key_file:") and "64 hexadecimal" in p for p in found)


def test_unknown_streams_and_missing_state_dir(tmp_path: Path) -> None:
    found = problems_of(
        tmp_path,
        "[mavlink]\nsigning = 'off'\nstream_rates_hz = { ATTITUDE = 5.0, ATTITUD = 1.0 }\n",
    )
    assert found == [
        "mavlink.stream_rates_hz.ATTITUD: unknown stream; streams are ATTITUDE, "
        "AVAILABLE_MODES_MONITOR, BATTERY_STATUS, CURRENT_MODE, EXTENDED_SYS_STATE, "
        "GLOBAL_POSITION_INT, GPS_GLOBAL_ORIGIN, HEARTBEAT, HOME_POSITION, "
        "LOCAL_POSITION_NED, MISSION_CURRENT, NAV_CONTROLLER_OUTPUT, SYS_STATUS, VFR_HUD"
    ]
    key = tmp_path / "key"
    key.write_text("ab" * 32)
    key.chmod(0o600)
    found = problems_of(
        tmp_path, f"[mavlink]\nkey_file = '{key}'\n[state]\ndir = '{tmp_path}/no'\n"
    )
    assert any(p.startswith("state.dir:") for p in found)


def test_bad_override_syntax(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="expected KEY=VALUE"):
        load_config(None, overrides=["can.channel"])


def test_the_example_file_documents_every_key() -> None:
    text = EXAMPLE.read_text()
    for key, _type, _default, _doc in describe():
        assert key.rsplit(".", 1)[-1] in text, f"{key} missing from {EXAMPLE.name}"
    load_config(EXAMPLE, overrides=['mavlink.signing="off"'])


def test_the_configuration_page_lists_every_key() -> None:
    page = (EXAMPLE.parents[1] / "docs" / "configuration.md").read_text()
    for key, _type, _default, _doc in describe():
        assert f"`{key}`" in page, f"{key} missing from docs/configuration.md"


@pytest.mark.parametrize(
    ("override", "expected"),
    [
        ('rover.id="a/b"', "rover.id: rover id 'a/b' cannot be used in a zenoh key"),
        ('mavlink.address="tcp:nowhere"', "mavlink.address:"),
        ('zenoh.listen=["bogus"]', "zenoh.listen: 'bogus' is not a zenoh endpoint"),
        ('zenoh.mode="client"', "zenoh.connect: client mode needs the endpoint of a zenoh router"),
        (
            "cycle.answer_timeout_s=0.5",
            "cycle.answer_timeout_s: 0.5 s leaves no time for the cycle",
        ),
        ("zenoh.telemetry_rate_hz=80", "zenoh.telemetry_rate_hz: 80.0 Hz is above the cycle rate"),
    ],
)
def test_values_that_would_only_fail_at_start_are_refused_now(override: str, expected: str) -> None:
    with pytest.raises(ConfigError) as info:
        load_config(None, overrides=['mavlink.signing="off"', override])
    assert any(p.startswith(expected) for p in info.value.problems), info.value.problems


def test_lockstep_may_wait_long_for_the_plant() -> None:
    config = load_config(
        None,
        overrides=['mavlink.signing="off"', 'cycle.clock="lockstep"', "cycle.answer_timeout_s=5.0"],
    )
    assert config.cycle.answer_timeout_s == 5.0


def test_authenticated_can_needs_a_private_key_and_the_rocky7_profile(tmp_path: Path) -> None:
    key = tmp_path / "can.key"
    key.write_text("ab" * 32 + "\n")
    key.chmod(0o644)
    base = ['mavlink.signing="off"', 'can.authentication="secoc"', f'can.key_file="{key}"']
    with pytest.raises(ConfigError, match="chmod 600"):
        load_config(None, overrides=base)
    key.chmod(0o600)
    assert load_config(None, overrides=base).can.authentication == "secoc"
    with pytest.raises(ConfigError, match="secures the rocky7 profile"):
        load_config(None, overrides=[*base, 'drives.profile="cia402"'])


def test_a_geodetic_origin_is_configured_when_enabled(tmp_path: Path) -> None:
    base = "[mavlink]\nsigning = 'off'\n[geo]\n"
    found = problems_of(tmp_path, base + "enabled = true\norigin_lat_deg = 95.0\n")
    assert found == ["geo.origin_lat_deg: must be <= 89.9999, got 95"]
    path = tmp_path / "ok.toml"
    path.write_text(base + "enabled = true\norigin_lat_deg = 47.4\norigin_lon_deg = 8.5\n")
    assert configured_origin(load_config(path)) == GeoOrigin(47.4, 8.5)
    path.write_text(base + "origin_lat_deg = 47.4\norigin_lon_deg = 8.5\n")
    assert configured_origin(load_config(path)) is None
