"""``morca pilot`` in the environment systemd gives it (``systemd.exec(5)``): the
configuration from ``$CONFIGURATION_DIRECTORY/pilot.toml``, the state directory from
``$STATE_DIRECTORY``, the signing key from ``LoadCredential=`` (``$CREDENTIALS_DIRECTORY``),
and the shipped example configuration checked as shipped. Each through the real command:
``--check-config`` and a bad configuration exit 78 (EX_CONFIG) with one line per problem."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from gateway.config import load_config

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "scripts" / "morca.example.toml"
MORCA = Path(sys.executable).with_name("morca")
KEY = bytes(range(32)).hex()
SYSTEMD_KEYS = ("STATE_DIRECTORY", "CREDENTIALS_DIRECTORY", "CONFIGURATION_DIRECTORY")


def morca_pilot(*args: str, cwd: Path, **env: str) -> subprocess.CompletedProcess[str]:
    environ = {k: v for k, v in os.environ.items() if k not in SYSTEMD_KEYS}
    return subprocess.run(
        [str(MORCA), "pilot", *args],
        cwd=cwd,
        env={**environ, **env},
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )


def systemd_dirs(tmp_path: Path, *, key: bytes | None = None) -> dict[str, str]:
    """A state directory and a credentials directory holding the key, as systemd makes."""
    state = tmp_path / "state"
    state.mkdir()
    credentials = tmp_path / "credentials"
    credentials.mkdir()
    key_file = credentials / "mavlink.key"
    key_file.write_bytes(key if key is not None else (KEY + "\n").encode())
    key_file.chmod(0o400)
    return {"STATE_DIRECTORY": str(state), "CREDENTIALS_DIRECTORY": str(credentials)}


def test_the_example_values_are_the_defaults() -> None:
    assert load_config(EXAMPLE, check_files=False) == load_config(None, check_files=False)


def test_the_example_checks_clean_where_systemd_gives_the_key_and_state(tmp_path: Path) -> None:
    done = morca_pilot("--check-config", str(EXAMPLE), cwd=tmp_path, **systemd_dirs(tmp_path))
    assert done.returncode == 0, done.stderr
    assert done.stdout == f"morca pilot: {EXAMPLE}: configuration is valid\n"


def test_the_example_elsewhere_names_what_its_first_line_says_it_needs(tmp_path: Path) -> None:
    if Path("/etc/morca/mavlink.key").exists() or Path("/var/lib/morca").exists():
        pytest.skip("this machine has a morca deployment: the example's defaults exist")
    first_line = EXAMPLE.read_text().splitlines()[0]
    assert "mavlink.key" in first_line
    assert "state directory" in first_line
    done = morca_pilot("--check-config", str(EXAMPLE), cwd=tmp_path)
    assert done.returncode == 78
    assert done.stderr.splitlines() == [
        "morca pilot: mavlink.key_file: signing is 'required' but the key file "
        "'/etc/morca/mavlink.key' does not exist",
        "morca pilot: state.dir: '/var/lib/morca' is not a directory (the signing timestamp "
        "is kept there)",
    ]


def test_the_configuration_comes_from_the_configuration_directory(tmp_path: Path) -> None:
    config_dir = tmp_path / "etc"
    config_dir.mkdir()
    (config_dir / "pilot.toml").write_text("[cycle]\nrate_hz = 500\n")
    done = morca_pilot(cwd=tmp_path, CONFIGURATION_DIRECTORY=str(config_dir))
    assert done.returncode == 78
    assert done.stderr == "morca pilot: cycle.rate_hz: must be <= 100, got 500\n"


def test_a_raw_32_byte_key_is_one_line_naming_the_format(tmp_path: Path) -> None:
    env = systemd_dirs(tmp_path, key=bytes(range(200, 232)))
    done = morca_pilot("--check-config", str(EXAMPLE), cwd=tmp_path, **env)
    key_file = Path(env["CREDENTIALS_DIRECTORY"]) / "mavlink.key"
    assert done.returncode == 78
    assert done.stderr == (
        f"morca pilot: mavlink.key_file: signing key file '{key_file}': expected 64 "
        "hexadecimal characters (a 32-byte key), e.g. from `openssl rand -hex 32`; it holds "
        "32 bytes of binary data\n"
    )
