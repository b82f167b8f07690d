"""The ``morca`` command finds its subcommands through entry points, and a subcommand
whose module cannot be imported says why instead of breaking the whole command."""

from __future__ import annotations

import argparse
import logging
import sys
from importlib.metadata import version
from pathlib import Path

import pytest

from gateway.cli import _unavailable, build_parser, main
from gateway.exit_codes import ExitCode
from gateway.pilot_cli import JournalFormatter


def test_installed_subcommands_are_listed() -> None:
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    assert {"pilot", "telemetry", "bus"} <= set(sub.choices)


def test_a_broken_subcommand_reports_itself(capsys: pytest.CaptureFixture[str]) -> None:
    configure = _unavailable("sim", ModuleNotFoundError("No module named 'pybullet'"))
    run = configure(argparse.ArgumentParser())
    assert run(argparse.Namespace()) == 1
    assert "morca sim: unavailable" in capsys.readouterr().err
    assert "pybullet" in (configure.__doc__ or "")


def test_check_config_of_a_broken_file_exits_78(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """EX_CONFIG, which the unit's ``RestartPreventExitStatus=`` names."""
    path = tmp_path / "bad.toml"
    path.write_text("[cycle]\nrate_hz = 500\n")
    assert main(["pilot", "--check-config", str(path)]) == 78
    assert ExitCode.CONFIG.value == 78
    err = capsys.readouterr().err
    assert "morca pilot: cycle.rate_hz: must be <= 100, got 500" in err


def test_the_foxglove_view_without_foxglove_sdk_says_what_to_install(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    """A rover installed without the viz extra: ``--foxglove`` and ``--record x.mcap``
    exit 2 with one line naming the extra, before opening anything."""
    for module in ("foxglove", "gateway.viz.view", "gateway.viz.watch"):
        monkeypatch.setitem(sys.modules, module, None)  # import fails as if not installed
    assert main(["telemetry", "--foxglove", "0"]) == 2
    assert "pip install 'morca[viz]'" in capsys.readouterr().err
    assert main(["telemetry", "--record", str(tmp_path / "run.mcap")]) == 2
    assert "pip install 'morca[viz]'" in capsys.readouterr().err
    assert not (tmp_path / "run.mcap").exists()


def test_param_metadata_prints_every_tunable(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["pilot", "--param-metadata", "--set", 'mavlink.signing="off"']) == 0
    text = capsys.readouterr().out
    assert text.startswith("<?xml")
    assert 'name="Rover:CRUISE_SPEED"' in text
    assert '<field name="Units">m/s</field>' in text


def test_version_names_the_installed_distribution(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_info:
        main(["--version"])
    assert exit_info.value.code == 0
    assert capsys.readouterr().out == f"morca {version('morca')}\n"


def test_journal_lines_carry_their_syslog_level() -> None:
    """Under systemd, ``<N>`` prefixes let ``journalctl -p warning`` filter (sd-daemon(3))."""
    formatter = JournalFormatter("%(name)s: %(message)s")
    levels = {logging.ERROR: "<3>", logging.WARNING: "<4>", logging.INFO: "<6>"}
    for level, prefix in levels.items():
        record = logging.LogRecord("gateway.runtime", level, __file__, 1, "x", None, None)
        assert formatter.format(record) == f"{prefix}gateway.runtime: x"


@pytest.mark.parametrize("flags", [["-e", "bogus"], ["-l", "127.0.0.1:7447"]])
def test_telemetry_refuses_what_is_not_a_zenoh_endpoint(
    flags: list[str], capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["telemetry", *flags]) == ExitCode.USAGE
    err = capsys.readouterr().err
    flag, value = flags
    assert err == (
        f"morca telemetry: {flag} {value!r} is not a zenoh endpoint (e.g. tcp/127.0.0.1:7447)\n"
    )
