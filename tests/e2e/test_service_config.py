"""Configuration errors through the real ``morca pilot`` command: one clear line per
problem naming the key, exit status 78 (EX_CONFIG), no traceback, and nothing started.

``tests/unit/test_config.py`` covers the validation rules on ``load_config``; this module
runs the installed console script as systemd would (``--config``) and as an operator
does (``--check-config``), for the files a deployment gets wrong: a DBC that is not a
DBC, a DBC without the protocol's messages, a key file readable by others, a missing
key file, a state directory that is a file, and several problems at once. A valid
configuration the service cannot start with (a zenoh endpoint or MAVLink port in use, an
unreadable signing state file) is one line too, exit status 1, with the bus released.
"""

from __future__ import annotations

import socket
import subprocess
import sys
from pathlib import Path

import pytest

from drivers.codec import Codec

MORCA = Path(sys.executable).with_name("morca")
KEY = bytes(range(32)).hex()


def morca_pilot(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [str(MORCA), "pilot", *args],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )


def deployment(tmp_path: Path, **replace: str) -> Path:
    """A deployment-like config (signing required, key 0600, state dir), with the given
    ``[section] key = value`` lines replaced; returns the config path."""
    key = tmp_path / "mavlink.key"
    key.write_text(KEY + "\n")
    key.chmod(0o600)
    state = tmp_path / "state"
    state.mkdir(exist_ok=True)
    values = {
        "can.interface": '"virtual"',
        "can.channel": '"config-test"',
        "mavlink.address": '"udpin:127.0.0.1:0"',
        "mavlink.signing": '"required"',
        "mavlink.key_file": f'"{key}"',
        "state.dir": f'"{state}"',
        "zenoh.listen": "[]",
        **replace,
    }
    sections: dict[str, list[str]] = {}
    for dotted, value in values.items():
        section, name = dotted.split(".")
        sections.setdefault(section, []).append(f"{name} = {value}")
    path = tmp_path / "pilot.toml"
    path.write_text("".join(f"[{s}]\n" + "\n".join(lines) + "\n" for s, lines in sections.items()))
    return path


def problems(result: subprocess.CompletedProcess[str]) -> list[str]:
    assert result.returncode == 78, result  # EX_CONFIG
    assert result.stdout == ""
    assert "Traceback" not in result.stderr
    lines = result.stderr.splitlines()
    assert all(line.startswith("morca pilot: ") for line in lines), lines
    return [line.removeprefix("morca pilot: ") for line in lines]


def test_a_valid_deployment_config_checks_clean(tmp_path: Path) -> None:
    result = morca_pilot("--check-config", str(deployment(tmp_path)), cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert "configuration is valid" in result.stdout


@pytest.mark.parametrize("option", ["--config", "--check-config"])
def test_a_file_that_is_not_a_dbc(tmp_path: Path, option: str) -> None:
    dbc = tmp_path / "rover.dbc"
    dbc.write_text("this is not a DBC file\n")
    result = morca_pilot(option, str(deployment(tmp_path, **{"can.dbc": f'"{dbc}"'})), cwd=tmp_path)
    [line] = problems(result)
    assert line.startswith(f"can.dbc: cannot load DBC file '{dbc}': ")
    assert "Invalid syntax" in line


def test_a_dbc_without_the_protocols_messages(tmp_path: Path) -> None:
    database = Codec.load().database  # a real, valid DBC with only two of the messages
    database.messages[:] = [m for m in database.messages if m.name in ("SYNC", "NMT")]
    dbc = tmp_path / "short.dbc"
    dbc.write_text(database.as_dbc_string())
    [line] = problems(
        morca_pilot("--config", str(deployment(tmp_path, **{"can.dbc": f'"{dbc}"'})), cwd=tmp_path)
    )
    assert line.startswith(f"can.dbc: '{dbc}' lacks the protocol's messages ")
    assert "WHEEL_CMD_LF" in line


def test_a_key_file_readable_by_others(tmp_path: Path) -> None:
    config = deployment(tmp_path)
    (tmp_path / "mavlink.key").chmod(0o644)
    [line] = problems(morca_pilot("--config", str(config), cwd=tmp_path))
    assert line.startswith("mavlink.key_file: ")
    assert "mode 0644" in line
    assert "chmod 600" in line


def test_every_problem_at_once_one_line_each(tmp_path: Path) -> None:
    missing_key = tmp_path / "absent.key"
    a_file = tmp_path / "not-a-dir"
    a_file.write_text("")
    config = deployment(
        tmp_path,
        **{
            "mavlink.key_file": f'"{missing_key}"',
            "state.dir": f'"{a_file}"',
        },
    )
    found = problems(morca_pilot("--config", str(config), cwd=tmp_path))
    assert len(found) == 2
    assert found[0].startswith("mavlink.key_file: signing is 'required' but the key file")
    assert found[1].startswith(f"state.dir: '{a_file}' is not a directory")
    # Type and range problems are found before the files are looked at, each named.
    config = deployment(
        tmp_path,
        **{"cycle.rate_hz": "500", "cycle.clock": '"fast"', "can.bitrat": "5"},
    )
    found = problems(morca_pilot("--check-config", str(config), cwd=tmp_path))
    assert sorted(found) == [
        "can.bitrat: unknown key (did you mean 'bitrate'?)",
        "cycle.clock: must be one of wall, lockstep; got 'fast'",
        "cycle.rate_hz: must be <= 100, got 500",
    ]


def test_an_override_naming_no_key_and_a_missing_config_file(tmp_path: Path) -> None:
    config = deployment(tmp_path)
    found = problems(morca_pilot("--config", str(config), "--set", "cycle.rate=20", cwd=tmp_path))
    assert found == ["cycle.rate: unknown key (did you mean 'rate_hz'?)"]
    found = problems(morca_pilot("--config", str(tmp_path / "nope.toml"), cwd=tmp_path))
    assert len(found) == 1
    assert "nope.toml: cannot read: No such file or directory" in found[0]


def cannot_start(result: subprocess.CompletedProcess[str]) -> str:
    assert result.returncode == 1, result
    assert "Traceback" not in result.stderr, result.stderr
    assert "not properly shut down" not in result.stderr  # the bus was released
    [line] = result.stderr.splitlines()
    assert line.startswith("morca pilot: cannot start: "), line
    return line


def test_a_zenoh_endpoint_in_use_is_one_line_and_exit_1(tmp_path: Path) -> None:
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        endpoint = f"tcp/127.0.0.1:{taken.getsockname()[1]}"
        config = deployment(tmp_path, **{"zenoh.listen": f'["{endpoint}"]'})
        line = cannot_start(morca_pilot("--config", str(config), "--max-cycles", "1", cwd=tmp_path))
    assert endpoint in line
    assert "Address already in use" in line


def test_a_mavlink_port_in_use_is_one_line_and_exit_1(tmp_path: Path) -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as taken:
        taken.bind(("127.0.0.1", 0))
        address = f"udpin:127.0.0.1:{taken.getsockname()[1]}"
        config = deployment(tmp_path, **{"mavlink.address": f'"{address}"'})
        line = cannot_start(morca_pilot("--config", str(config), "--max-cycles", "1", cwd=tmp_path))
    assert address in line


def test_an_unreadable_signing_state_file_is_one_line_and_exit_1(tmp_path: Path) -> None:
    config = deployment(tmp_path)
    (tmp_path / "state" / "mavlink-signing.json").write_text("{not json")
    line = cannot_start(morca_pilot("--config", str(config), "--max-cycles", "1", cwd=tmp_path))
    assert "signing state file" in line
    assert "fix or remove it deliberately" in line
