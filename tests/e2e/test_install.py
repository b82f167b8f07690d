"""scripts/install lays out a deployment into a destination root, and the systemd unit it
installs passes ``systemd-analyze verify`` (DESIGN §10)."""

from __future__ import annotations

import shutil
import stat
import subprocess
import sys
from pathlib import Path

import pytest

from gateway.config import check_zenoh_file

ROOT = Path(__file__).resolve().parents[2]
UNIT = "morca-pilot.service"
CAMERA_UNIT = "morca-camera.service"
TEMPLATE = "morca-pilot@.service"
TEMPLATE_INSTANCE = "morca-pilot@can0.service"
"""The template as systemd loads it: an instance (its file is the template's)."""


@pytest.fixture(scope="module")
def installed(tmp_path_factory: pytest.TempPathFactory) -> Path:
    dest = tmp_path_factory.mktemp("root")
    subprocess.run(
        [
            str(ROOT / "scripts" / "install"),
            "--root",
            str(dest),
            "--no-deps",
            "--python",
            sys.executable,
        ],
        check=True,
        capture_output=True,
        text=True,
        timeout=300,
    )
    return dest


def mode(path: Path) -> int:
    return stat.S_IMODE(path.stat().st_mode)


def test_layout_and_modes(installed: Path) -> None:
    assert (installed / "opt/morca/venv/bin/morca").is_file()
    assert (installed / f"etc/systemd/system/{UNIT}").is_file()
    assert (installed / f"etc/systemd/system/{TEMPLATE}").is_file()
    assert mode(installed / "etc/morca/mavlink.key") == 0o600
    assert mode(installed / "etc/morca/pilot.toml") == 0o640
    assert mode(installed / "var/lib/morca") == 0o750
    key = (installed / "etc/morca/mavlink.key").read_text().strip()
    assert len(bytes.fromhex(key)) == 32


def test_zenoh_access_control_is_installed_with_fresh_passwords(installed: Path) -> None:
    """The pilot's ACL and a dictionary without the example's passwords, which the
    pilot's own check accepts (docs/security.md)."""
    users = installed / "etc/morca/zenoh-users.txt"
    assert mode(users) == 0o600
    accounts = dict(line.split(":") for line in users.read_text().splitlines())
    assert sorted(accounts) == ["camera", "ground", "pilot"]
    assert all(len(bytes.fromhex(p)) == 16 for p in accounts.values())
    acl = installed / "etc/morca/zenoh-acl.json5"
    assert mode(acl) == 0o644
    local = acl.with_name("zenoh-acl-local.json5")
    local.write_text(acl.read_text().replace("/etc/morca/zenoh-users.txt", str(users)))
    assert check_zenoh_file(str(local)) == []


def test_reinstall_keeps_the_operators_files(installed: Path) -> None:
    config = installed / "etc/morca/pilot.toml"
    key = installed / "etc/morca/mavlink.key"
    config.write_text("[rover]\nid = 'rocky8'\n")
    before = key.read_bytes()
    # An installed module changed behind pip's back stands for an older build of the
    # same version: a re-install must replace it.
    (installed_module,) = (installed / "opt/morca/venv/lib").glob("python3*/site-packages/dbc")
    (installed_module / "__init__.py").write_text("raise RuntimeError('stale build')\n")
    subprocess.run(
        [
            str(ROOT / "scripts" / "install"),
            "--root",
            str(installed),
            "--no-deps",
            "--python",
            sys.executable,
        ],
        check=True,
        capture_output=True,
        timeout=300,
    )
    assert config.read_text() == "[rover]\nid = 'rocky8'\n"
    assert key.read_bytes() == before
    assert "stale build" not in (installed_module / "__init__.py").read_text()


def test_the_wheel_finds_its_dbc_outside_the_checkout(installed: Path, tmp_path: Path) -> None:
    python = installed / "opt/morca/venv/bin/python"
    out = subprocess.run(
        [str(python), "-c", "import dbc; p = dbc.rocky7_path(); print(p, p.is_file())"],
        check=True,
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=60,
    ).stdout.split()
    assert out[1] == "True"
    assert str(installed) in out[0]


@pytest.mark.skipif(shutil.which("systemd-analyze") is None, reason="systemd-analyze not installed")
@pytest.mark.parametrize("unit_name", [UNIT, TEMPLATE_INSTANCE, CAMERA_UNIT])
def test_unit_verifies_and_is_hardened(installed: Path, unit_name: str) -> None:
    # verify --root resolves the targets the unit names inside the root: give it the host's.
    if not (installed / "usr/lib/systemd/system").exists():  # once per installed root
        shutil.copytree(
            "/usr/lib/systemd/system", installed / "usr/lib/systemd/system", symlinks=True
        )
    verify = subprocess.run(
        ["systemd-analyze", "verify", f"--root={installed}", unit_name],
        check=False,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert verify.returncode == 0, verify.stderr
    assert verify.stderr.strip() == "", verify.stderr
    file_name = TEMPLATE if unit_name == TEMPLATE_INSTANCE else unit_name
    unit = (installed / f"etc/systemd/system/{file_name}").read_text()
    for line in (
        "Type=notify",
        "WatchdogSec=",
        "Restart=on-failure",
        "User=morca",
        "NoNewPrivileges=yes",
        "ProtectSystem=strict",
    ):
        assert line in unit
    if unit_name != CAMERA_UNIT:  # the pilot's: no restart loop on a bad config, the key
        assert "RestartPreventExitStatus=78" in unit
        assert "LoadCredential=mavlink.key:/etc/morca/mavlink.key" in unit
    security = subprocess.run(
        ["systemd-analyze", "security", "--offline=true", f"--root={installed}", unit_name],
        check=True,
        capture_output=True,
        text=True,
        timeout=60,
    )
    score = float(security.stdout.rsplit("exposure level for", 1)[1].split(":")[1].split()[0])
    assert score <= 2.0, security.stdout[-400:]


def test_the_template_unit_is_the_unit_bound_to_its_can_device() -> None:
    """``morca-pilot@.service`` differs from ``morca-pilot.service`` only where it names
    its instance %i (the CAN device): the same hardening, watchdog and restart rules."""
    unit = (ROOT / "scripts" / UNIT).read_text().splitlines()
    template = (ROOT / "scripts" / TEMPLATE).read_text().splitlines()
    settings = [line for line in template if line and not line.startswith("#")]
    assert [line for line in settings if "%i" not in line] == [
        line
        for line in unit
        if line
        and not line.startswith(("#", "Description=", "After="))
        and line not in ("ExecStart=/opt/morca/venv/bin/morca pilot", "StateDirectory=morca")
    ]
    assert "BindsTo=sys-subsystem-net-devices-%i.device" in template
    assert "After=sys-subsystem-net-devices-%i.device network-online.target" in template
    assert "ExecStart=/opt/morca/venv/bin/morca pilot --set can.channel=%i" in template
    assert "StateDirectory=morca/%i" in template


def test_the_wheel_carries_the_telemetry_schemas(installed: Path, tmp_path: Path) -> None:
    """The recorder gives every JSON channel its schema: package data of the wheel."""
    python = installed / "opt/morca/venv/bin/python"
    code = (
        "from importlib import resources; "
        "print(sorted(p.name for p in resources.files('gateway').joinpath('schemas').iterdir()))"
    )
    out = subprocess.run(
        [str(python), "-c", code],
        check=True,
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=60,
    ).stdout
    assert "pose.schema.json" in out
    assert "truth.schema.json" in out
