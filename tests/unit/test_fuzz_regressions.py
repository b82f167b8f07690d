"""Inputs the fuzzers (``tests/*/test_fuzz_*.py``) found that broke a module, kept as
plain tests so they are checked on every run whatever the fuzzers draw.
``docs/fuzzing.md`` lists them with the fix each one led to."""

from __future__ import annotations

from pathlib import Path

import pytest

from gateway.config import ConfigError, load_config


@pytest.mark.parametrize("text", ["nan", "+nan", "-nan", "inf", "-inf"])
def test_config_refuses_non_finite_numbers(tmp_path: Path, text: str) -> None:
    """Found by test_fuzz_config: ``rate_hz = nan`` loaded, since every comparison
    with NaN is false, so the range check let it through."""
    path = tmp_path / "pilot.toml"
    path.write_text(f"[cycle]\nrate_hz = {text}\n[mavlink]\nsigning = 'off'\n")
    with pytest.raises(ConfigError) as info:
        load_config(path)
    assert info.value.problems == [f"cycle.rate_hz: expected a finite number, got {float(text)!r}"]
    with pytest.raises(ConfigError, match=r"pilot\.cruise_speed_m_s: expected a finite number"):
        load_config(None, overrides=[f"pilot.cruise_speed_m_s={text}", "mavlink.signing='off'"])


@pytest.mark.parametrize("value", ["[" * 5000 + "]" * 5000, "{a = " * 2000 + "1" + "}" * 2000])
def test_config_reports_values_nested_too_deeply(tmp_path: Path, value: str) -> None:
    """Found by test_fuzz_config: legal TOML nested a few thousand levels deep made
    tomllib raise RecursionError, which escaped ``load_config`` (file and ``--set``)."""
    path = tmp_path / "pilot.toml"
    path.write_text(f"[can]\noptions = {{deep = {value}}}\n")
    with pytest.raises(ConfigError) as info:
        load_config(path)
    assert info.value.problems == [f"{path}: values are nested too deeply"]
    with pytest.raises(ConfigError) as info:
        load_config(None, overrides=[f"can.options.deep={value}", "mavlink.signing='off'"])
    assert info.value.problems == ["--set can.options.deep: the value is nested too deeply"]
