"""Inputs the fuzzers (``tests/*/test_fuzz_*.py``) found that broke a module, kept as
plain tests so they are checked on every run whatever the fuzzers draw.
``docs/fuzzing.md`` lists them with the fix each one led to."""

from __future__ import annotations

from dataclasses import fields
from pathlib import Path

import pytest

from gateway.config import CanSection, ConfigError, ServiceConfig, load_config
from gateway.perception import Perception
from pilot.elevation.mapper import ElevationMapper
from pilot.types import Event
from tests.support.stereo_payloads import valid_payload
from vcan_sim.scenarios.model import ScenarioError
from vcan_sim.scenarios.reader import parse_scenario


@pytest.mark.parametrize("text", ["nan", "+nan", "-nan", "inf", "-inf"])
def test_config_refuses_non_finite_numbers(tmp_path: Path, text: str) -> None:
    """A number key refuses NaN and infinities (a range check alone lets NaN through)."""
    path = tmp_path / "pilot.toml"
    path.write_text(f"[cycle]\nrate_hz = {text}\n[mavlink]\nsigning = 'off'\n")
    with pytest.raises(ConfigError) as info:
        load_config(path)
    assert info.value.problems == [f"cycle.rate_hz: expected a finite number, got {float(text)!r}"]
    with pytest.raises(ConfigError, match=r"pilot\.cruise_speed_m_s: expected a finite number"):
        load_config(None, overrides=[f"pilot.cruise_speed_m_s={text}", "mavlink.signing='off'"])


@pytest.mark.parametrize("value", ["[" * 5000 + "]" * 5000, "{a = " * 2000 + "1" + "}" * 2000])
def test_config_reports_values_nested_too_deeply(tmp_path: Path, value: str) -> None:
    """TOML nested thousands of levels deep is one problem, in a file or a ``--set``."""
    path = tmp_path / "pilot.toml"
    path.write_text(f"[can]\noptions = {{deep = {value}}}\n")
    with pytest.raises(ConfigError) as info:
        load_config(path)
    assert info.value.problems == [f"{path}: values are nested too deeply"]
    with pytest.raises(ConfigError) as info:
        load_config(None, overrides=[f"can.options.deep={value}", "mavlink.signing='off'"])
    assert info.value.problems == ["--set can.options.deep: the value is nested too deeply"]


def test_config_problems_stay_one_line_whatever_the_key(tmp_path: Path) -> None:
    """A key that is not a bare TOML key is named quoted, so its problem stays one line."""
    path = tmp_path / "pilot.toml"
    path.write_text(
        '"a\\nb" = 1\n[can]\n"x y" = 2\n[mavlink]\nsigning = "off"\n'
        'stream_rates_hz = { "\\n" = 1.0 }\n'
    )
    with pytest.raises(ConfigError) as info:
        load_config(path)
    can_keys = ", ".join(sorted(f.name for f in fields(CanSection)))
    top_keys = ", ".join(sorted(f.name for f in fields(ServiceConfig)))
    assert info.value.problems == [
        f"can.'x y': unknown key (known here: {can_keys})",
        f"'a\\nb': unknown key (known here: {top_keys})",
    ]
    path.write_text(
        '[mavlink]\nsigning = "off"\nstream_rates_hz = { "\\n" = 1.0, "ATTITUD" = 1 }\n'
    )
    with pytest.raises(ConfigError) as info:
        load_config(path)
    assert [p.split(":")[0] for p in info.value.problems] == [
        "mavlink.stream_rates_hz.'\\n'",
        "mavlink.stream_rates_hz.ATTITUD",
    ]
    with pytest.raises(ConfigError) as info:
        load_config(None, overrides=["can.channel=vcan0", "can.channel.a\nb=1"])
    assert info.value.problems == ["--set can.channel.'a\\nb': channel is not a table"]


def test_config_reads_integer_literals_of_any_length(tmp_path: Path) -> None:
    """An integer too large for a float, or longer than Python reads, is one problem."""
    path = tmp_path / "pilot.toml"
    path.write_text(f"[cycle]\nrate_hz = {'9' * 400}\n[mavlink]\nsigning = 'off'\n")
    with pytest.raises(ConfigError) as info:
        load_config(path)
    assert info.value.problems == [
        "cycle.rate_hz: expected a finite number, got an integer too large for a float"
    ]
    path.write_text(f"[cycle]\nrate_hz = {'9' * 5000}\n")
    with pytest.raises(ConfigError, match="a value cannot be read: Exceeds the limit"):
        load_config(path)
    with pytest.raises(ConfigError) as info:
        load_config(None, overrides=[f"cycle.rate_hz={'9' * 5000}", "mavlink.signing='off'"])
    assert info.value.problems[0].startswith("--set cycle.rate_hz: the value cannot be read: ")


# -- vcan_sim.scenarios.reader ------------------------------------------------------------------


def test_scenario_refuses_integers_too_large_for_a_float() -> None:
    """An integer too large for a float is refused, alone or in a list."""
    big = "9" * 400
    with pytest.raises(ScenarioError, match=r"^s\.toml: start\.x_m: expected a finite number"):
        parse_scenario(f"[start]\nx_m = {big}\n", source="s.toml")
    with pytest.raises(ScenarioError, match=r"^s\.toml: terrain\.extent_m\[2\]: expected a finite"):
        parse_scenario(f"[terrain]\nextent_m = [0, 0, {big}, 1]\n", source="s.toml")


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("seed = " + "9" * 5000, "s.toml: a value cannot be read: Exceeds the limit"),
        ("a = " + "[" * 3000 + "]" * 3000, "s.toml: values are nested too deeply"),
    ],
)
def test_scenario_toml_that_python_cannot_read_is_a_scenario_error(text: str, message: str) -> None:
    """TOML that tomllib cannot read (too long an integer, too deep) is a ScenarioError."""
    with pytest.raises(ScenarioError, match=message):
        parse_scenario(text, source="s.toml")


def test_scenario_heightfield_file_names_and_empty_files(tmp_path: Path) -> None:
    """A heightfield file name holding NUL, and an empty ``.npy``, are problems of ``file``."""
    (tmp_path / "empty.npy").write_bytes(b"")
    for name, message in (("a\\u0000.npy", "NUL character"), ("empty.npy", "cannot read heights")):
        text = f'[terrain.heightfield]\nfile = "{name}"\ncell_m = 0.1\n'
        with pytest.raises(ScenarioError, match=message):
            parse_scenario(text, source="s.toml", base_dir=tmp_path)


def test_scenario_unknown_keys_that_are_not_bare_are_quoted() -> None:
    """An unknown key that is not a bare TOML key is named quoted (one line)."""
    with pytest.raises(ScenarioError) as info:
        parse_scenario('[start]\n"a\\nb" = 1\n', source="s.toml")
    assert str(info.value).startswith("s.toml: start.'a\\nb': unknown key (known here: ")


def test_scenario_rock_field_count_is_bounded() -> None:
    """A rock field asks for at most MAX_FIELD_ROCKS rocks (placement is quadratic)."""
    text = "[rock_field]\ncount = 1000000000\nregion_m = [0, 0, 10, 10]\ndiameter_m = [0.1, 0.2]\n"
    with pytest.raises(ScenarioError, match=r"s\.toml: rock_field\.count: must be <= 500, got"):
        parse_scenario(text, source="s.toml")


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            "[start]\nx_m = 1e17\n",
            r"s\.toml: terrain\.extent_m: the terrain \(1e\+17, -4\.0, 1e\+17",
        ),
        ("[[mission]]\ncommand = 'MOVE_TO'\nx_m = 1e6\ny_m = 1e6\n", r"s\.toml: terrain\.extent_m"),
        ("[terrain]\nextent_m = [0, 0, 1e4, 1e4]\n", r"is 1e\+10 grid cells, the plant builds at"),
    ],
)
def test_scenario_terrain_grid_is_bounded_and_never_empty(text: str, message: str) -> None:
    """The terrain grid is never empty and at most MAX_TERRAIN_CELLS cells."""
    with pytest.raises(ScenarioError, match=message):
        parse_scenario(text, source="s.toml")


def test_scenario_rock_field_errors_name_the_file() -> None:
    """A rock field's region too large for numpy, or too crowded, is a problem naming the file."""
    base = "[rock_field]\ncount = 3\ndiameter_m = [0.1, 0.2]\nregion_m = "
    with pytest.raises(ScenarioError, match=r"s\.toml: rock_field\.region_m: too large"):
        parse_scenario(base + "[-1e308, -1, 1e308, 1]\n", source="s.toml")
    with pytest.raises(ScenarioError, match=r"^s\.toml: rock_field\.count: could place only"):
        parse_scenario(base.replace("3", "400") + "[1, 1, 2, 2]\n", source="s.toml")


def test_scenario_roughness_octaves_are_bounded() -> None:
    """Roughness has at most MAX_OCTAVES octaves (each is sampled onto the whole grid)."""
    text = "[terrain.roughness]\namplitude_m = 0.1\nwavelength_m = 2.0\noctaves = 1000000000000\n"
    with pytest.raises(ScenarioError, match=r"terrain\.roughness\.octaves: must be <= 16"):
        parse_scenario(text, source="s.toml")


# -- gateway.perception -----------------------------------------------------------------


def test_lockstep_perception_rejects_frames_from_a_sync_not_sent() -> None:
    """In lockstep, a frame tagged with a cycle not sent yet is rejected, not kept."""
    perception = Perception(
        ElevationMapper(), lockstep=True, latency_cycles=0, stereo_period_s=0.02, dt_s=0.02
    )
    try:
        for cycle in range(3):
            perception.submit(valid_payload(10**9 + cycle, seed=cycle))
            perception.submit(valid_payload(cycle, seed=cycle))
            events: list[Event] = []
            result = perception.for_cycle(cycle, events, now_s=cycle * 0.02)
            assert result is not None
            assert result.cycle == cycle
            assert [e.kind for e in events] == ["perception.frame_rejected"]
            assert f"SYNC {10**9 + cycle}" in events[0].message
    finally:
        perception.stop()  # its mapping thread
    assert perception.rejected == 3
