"""The wire contract itself: ``dbc/rocky7.dbc`` loads cleanly and fits the bus budget."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

import dbc
from drivers.bus_stats import frame_bits_worst_case, nominal_frame_rates, nominal_load
from drivers.codec import Codec
from drivers.protocol import (
    ALL_NODES,
    NODE_IDS,
    DriveState,
    EmcyCode,
    NmtCommand,
    NmtState,
    SteerMode,
    WheelMode,
)

ROOT = Path(__file__).resolve().parents[2]
CANTOOLS = Path(sys.executable).with_name("cantools")
CODEC = Codec.load()


def test_cantools_dump_prints_without_warnings() -> None:
    result = subprocess.run(
        [str(CANTOOLS), "dump", str(dbc.rocky7_path())],
        capture_output=True,
        text=True,
        check=True,
        timeout=60,
    )
    assert "WHEEL_STATUS_LF" in result.stdout
    assert result.stderr == ""
    assert "warning:" not in result.stdout.lower()  # (overtemp_warning is a signal name)


def test_nominal_bus_load_at_50_hz_is_under_30_percent() -> None:
    load = nominal_load(CODEC.messages, cycle_rate_hz=50.0, bitrate_bit_s=1_000_000)
    # By hand: 1 SYNC (65 bit) + 8 commands + 10 answers at 50 Hz, 6 DIAG at 5 Hz,
    # 9 heartbeats at 5 Hz (135 bit each).
    by_hand = (50 * 65 + (50 * 18 + 5 * 6 + 5 * 9) * 135) / 1_000_000
    assert load == pytest.approx(by_hand)
    assert load < 0.30
    assert nominal_load(CODEC.messages, cycle_rate_hz=100.0) < 0.30  # the top of the range


def test_nominal_rates_follow_the_dbc_attributes() -> None:
    rates = nominal_frame_rates(CODEC.messages, cycle_rate_hz=20.0)
    assert rates["SYNC"] == 20.0
    assert rates["WHEEL_STATUS_RR"] == 20.0
    assert rates["WHEEL_CMD_LF"] == 20.0
    assert rates["WHEEL_DIAG_LF"] == 2.0  # every 10th SYNC
    assert rates["HEARTBEAT_IMU"] == 5.0  # its own timer
    assert rates["EMCY_WD_LF"] == 0.0
    assert rates["NMT"] == 0.0


def test_worst_case_frame_bits() -> None:
    assert [frame_bits_worst_case(n) for n in (0, 1, 8)] == [55, 65, 135]
    assert frame_bits_worst_case(8, extended_id=True) == 160


def test_node_ids_match_the_protocol() -> None:
    assert {n: CODEC.node_ids[n] for n in ALL_NODES} == NODE_IDS
    assert NODE_IDS == {
        "WD_LF": 1, "WD_LM": 2, "WD_LR": 3, "WD_RF": 4, "WD_RM": 5, "WD_RR": 6,
        "SD_LF": 7, "SD_RF": 8, "IMU": 9,
    }  # fmt: skip


def test_id_ranges_and_priorities() -> None:
    ids = {m.name: m.frame_id for m in CODEC.messages}
    assert ids["NMT"] == 0x000
    assert ids["SYNC"] == 0x080
    for node, node_id in NODE_IDS.items():
        assert ids[f"EMCY_{node}"] == 0x080 + node_id
        assert ids[f"HEARTBEAT_{node}"] == 0x700 + node_id
    assert max(v for k, v in ids.items() if "_CMD_" in k) < min(
        v for k, v in ids.items() if "_STATUS_" in k or k == "IMU_RATE"
    )


@pytest.mark.parametrize(
    ("enum", "message", "signal"),
    [
        (NmtCommand, "NMT", "command"),
        (NmtState, "HEARTBEAT_WD_LF", "nmt_state"),
        (EmcyCode, "EMCY_IMU", "error_code"),
        (WheelMode, "WHEEL_CMD_RR", "mode"),
        (SteerMode, "STEER_CMD_LF", "mode"),
        (DriveState, "WHEEL_STATUS_LM", "state"),
    ],
)
def test_enums_mirror_the_value_tables(enum: type, message: str, signal: str) -> None:
    choices = CODEC.database.get_message_by_name(message).get_signal_by_name(signal).choices
    assert {int(k): str(v) for k, v in choices.items()} == {m.value: m.name for m in enum}  # type: ignore[attr-defined]


def test_every_signal_range_fits_its_raw_bits() -> None:
    for message in CODEC.database.messages:
        for signal in message.signals:
            assert signal.minimum is not None
            assert signal.maximum is not None
            bits = signal.length
            raw_min = -(2 ** (bits - 1)) if signal.is_signed else 0
            raw_max = 2 ** (bits - 1) - 1 if signal.is_signed else 2**bits - 1
            low = raw_min * signal.scale + signal.offset
            high = raw_max * signal.scale + signal.offset
            name = f"{message.name}.{signal.name}"
            assert low - 1e-9 <= signal.minimum <= signal.maximum <= high + 1e-9, name


def test_every_frame_but_sync_is_e2e_protected() -> None:
    for info in CODEC.messages:
        if info.name == "SYNC":
            assert (info.has_crc, info.length, info.sequence_modulus) == (False, 1, 256)
            continue
        assert info.has_crc, info.name
        expected = (
            "sync_echo" if info.send_type == "OnSync" and info.sender != "PILOT" else "counter"
        )
        assert info.sequence_signal == expected, info.name
        assert info.sequence_modulus == (256 if expected == "sync_echo" else 16)
