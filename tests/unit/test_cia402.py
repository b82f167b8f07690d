"""The CiA 402 profile's pieces that need no bus: the EDS files, the mixed bus's ids, the
402 state machine, the bus load from the PDO mapping, the ``[drives]`` configuration."""

from __future__ import annotations

import itertools
from pathlib import Path

import canopen
import pytest
from canopen.objectdictionary import ODVariable
from eds_utils.core.file_io.read_eds import read_eds

from drivers.bus_stats import nominal_load as rocky7_load
from drivers.cia402 import objects as co
from drivers.cia402.bus_load import frame_loads, nominal_load
from drivers.cia402.config import (
    DEFAULT_NODE_IDS,
    DrivesConfig,
    canopen_ids,
    default_wheel_spec,
    packaged_eds,
)
from drivers.cia402.drive import Cia402Steer, Cia402Wheel
from drivers.cia402.objects import emcy_class, emcy_text
from drivers.cia402.state_machine import (
    COMMAND_WORDS,
    TRANSITIONS,
    Command,
    State,
    apply,
    controlword_toward,
    decode_controlword,
    decode_statusword,
)
from drivers.codec import Codec
from gateway.config import ConfigError, load_config
from gateway.drive_profile import drives_config

EDS_FILES = ("morca_wheel_drive.eds", "morca_steer_drive.eds")
REQUIRED = {
    "morca_wheel_drive.eds": (
        0x1000, 0x1016, 0x1017, 0x1018, 0x1400, 0x1600, 0x1800, 0x1801, 0x1A00, 0x1A01,
        0x6007, 0x6040, 0x6041, 0x605A, 0x6060, 0x6061, 0x6064, 0x606C, 0x6085, 0x60FF,
    ),
    "morca_steer_drive.eds": (
        0x1000, 0x1016, 0x1017, 0x1018, 0x1400, 0x1600, 0x1800, 0x1A00,
        0x6007, 0x6040, 0x6041, 0x605A, 0x6060, 0x6061, 0x6064, 0x607A, 0x607F, 0x6085,
    ),
}  # fmt: skip
"""What docs/drives.md says a drive's EDS must offer for each kind."""


# --- the EDS files -------------------------------------------------------------------------


def entry(od: canopen.ObjectDictionary, index: int, subindex: int | None = None) -> ODVariable:
    found = od[index] if subindex is None else od[index][subindex]  # type: ignore[index]
    assert isinstance(found, ODVariable)
    return found


def default(od: canopen.ObjectDictionary, index: int, subindex: int | None = None) -> int:
    value = entry(od, index, subindex).default
    assert isinstance(value, int)
    return value


@pytest.mark.parametrize("name", EDS_FILES)
def test_the_shipped_eds_files_pass_an_eds_checker_and_load_with_canopen(name: str) -> None:
    path = packaged_eds(name)
    _, errors = read_eds(str(path))
    assert errors == [], errors
    od = canopen.import_od(str(path), 5)
    assert default(od, co.DEVICE_TYPE) & 0xFFFF == co.CIA402_DEVICE_PROFILE
    assert default(od, co.TPDO_COMMUNICATION, 1) == 0x185  # $NODEID resolved
    for index in REQUIRED[name]:
        assert index in od, f"{name} lacks 0x{index:04X}"
    for index in (co.STATUSWORD, co.CONTROLWORD, co.POSITION_ACTUAL):
        assert entry(od, index).pdo_mappable
    assert entry(od, co.STATUSWORD).access_type == "ro"  # the emulated drive refuses writes


# --- the mixed bus ---------------------------------------------------------------------------


def test_the_mixed_bus_has_no_id_used_twice() -> None:
    """Every id on a CiA 402 rover, from the DBC (the IMU's frames, SYNC) and from the EDS
    files (each drive's PDOs as the pilot maps them, SDO, EMCY from 0x1014, heartbeat) and
    the pilot's heartbeat: one sender and one meaning each. Shared by design: SYNC 0x080
    (CiA 301's, with the counter the DBC's SYNC has) and NMT 0x000 (the pilot sends only
    CiA 301 NMT on this bus: never the DBC's NMT, which a drive would misread)."""
    codec = Codec.load()
    users: dict[int, list[str]] = {}
    imu = [m for m in codec.messages if m.node == "IMU" and m.sender == "IMU"]
    for message in imu:
        users.setdefault(message.frame_id, []).append(f"DBC {message.name}")
    config = DrivesConfig.default()
    for name, node_id in config.node_ids.items():
        eds = config.wheel.eds if name.startswith("WD_") else config.steer.eds
        od = canopen.import_od(str(eds), node_id)
        ids = {"EMCY (0x1014)": default(od, co.COB_ID_EMCY) & 0x7FF}
        for number in itertools.count(0):
            if co.TPDO_COMMUNICATION + number not in od:
                break
            ids[f"TPDO{number + 1}"] = default(od, co.TPDO_COMMUNICATION + number, 1) & 0x7FF
        for number in itertools.count(0):
            if co.RPDO_COMMUNICATION + number not in od:
                break
            ids[f"RPDO{number + 1}"] = default(od, co.RPDO_COMMUNICATION + number, 1) & 0x7FF
        ids |= {"SDO tx": 0x580 + node_id, "SDO rx": 0x600 + node_id}
        ids["heartbeat"] = 0x700 + node_id
        assert ids["EMCY (0x1014)"] == canopen_ids(node_id)["EMCY"]
        for what, frame_id in ids.items():
            users.setdefault(frame_id, []).append(f"{name} {what}")
    users.setdefault(0x700 + config.pilot_node_id, []).append("pilot heartbeat")
    twice = {f"0x{i:03X}": who for i, who in users.items() if len(who) > 1}
    assert twice == {}
    assert 0x080 not in users
    assert 0x000 not in users
    assert codec.info("SYNC").frame_id == 0x080
    assert codec.info("SYNC").length == 1


def test_the_pilot_maps_the_pdos_on_the_predefined_ids() -> None:
    config = DrivesConfig.default()
    for name, node_id in config.node_ids.items():
        cls = Cia402Wheel if name.startswith("WD_") else Cia402Steer
        eds = config.wheel.eds if cls is Cia402Wheel else config.steer.eds
        drive = cls(
            name,
            node_id=node_id,
            spec=config.wheel if cls is Cia402Wheel else config.steer,
            config=config,
            object_dictionary=canopen.import_od(str(eds), node_id),
            network=canopen.Network(),
        )
        for plan in drive.pdo_plan():
            assert co.TPDO_COMMUNICATION + plan.number - 1 in drive.od, (name, plan)
        assert drive.rpdo_id == canopen_ids(node_id)["RPDO1"]


def test_node_ids_must_be_distinct_and_leave_the_imu_its_own() -> None:
    ids = dict(DEFAULT_NODE_IDS)
    ids["WD_LM"] = ids["WD_LF"]
    with pytest.raises(ValueError, match="node ids repeat"):
        DrivesConfig(wheel=default_wheel_spec(), steer=DrivesConfig.default().steer, node_ids=ids)
    ids = dict(DEFAULT_NODE_IDS, SD_RF=9)
    with pytest.raises(ValueError, match="not 9 \\(the IMU\\)"):
        DrivesConfig(wheel=default_wheel_spec(), steer=DrivesConfig.default().steer, node_ids=ids)


# --- the 402 state machine -----------------------------------------------------------------


@pytest.mark.parametrize(
    ("statusword", "state"),
    [
        (0x0000, State.NOT_READY_TO_SWITCH_ON),
        (0x0240, State.SWITCH_ON_DISABLED),
        (0x0231, State.READY_TO_SWITCH_ON),
        (0x0233, State.SWITCHED_ON),
        (0x0637, State.OPERATION_ENABLED),
        (0x0217, State.QUICK_STOP_ACTIVE),
        (0x021F, State.FAULT_REACTION_ACTIVE),
        (0x0208, State.FAULT),
    ],
)
def test_statuswords_decode_to_their_state(statusword: int, state: State) -> None:
    assert decode_statusword(statusword) is state


def test_the_pilot_powers_a_drive_in_two_steps_and_off_in_one() -> None:
    state, previous, steps = State.SWITCH_ON_DISABLED, 0, []
    while state is not State.OPERATION_ENABLED:
        word = controlword_toward(state, want_power=True)
        state = apply(state, decode_controlword(word, previous=previous))
        previous = word
        steps.append(state)
        assert len(steps) < 5
    assert steps == [State.READY_TO_SWITCH_ON, State.OPERATION_ENABLED]
    word = controlword_toward(state, want_power=False)
    assert apply(state, decode_controlword(word, previous=previous)) is State.READY_TO_SWITCH_ON


def test_a_fault_is_reset_only_when_asked_and_on_the_rising_edge() -> None:
    assert controlword_toward(State.FAULT, want_power=True) == 0  # no reset of its own
    word = controlword_toward(State.FAULT, want_power=True, reset_fault=True)
    assert word == COMMAND_WORDS[Command.FAULT_RESET]
    assert decode_controlword(word, previous=0) is Command.FAULT_RESET
    assert decode_controlword(word, previous=word) is not Command.FAULT_RESET
    assert TRANSITIONS[(State.FAULT, Command.FAULT_RESET)] is State.SWITCH_ON_DISABLED


def test_a_quick_stop_is_left_through_switch_on_disabled() -> None:
    word = controlword_toward(State.QUICK_STOP_ACTIVE, want_power=True)
    next_state = apply(State.QUICK_STOP_ACTIVE, decode_controlword(word, previous=0x0F))
    assert next_state is State.SWITCH_ON_DISABLED
    quick = decode_controlword(COMMAND_WORDS[Command.QUICK_STOP], previous=0x0F)
    assert apply(State.OPERATION_ENABLED, quick) is State.QUICK_STOP_ACTIVE


def test_emcy_codes_read_as_the_cia_402_tables_say() -> None:
    assert emcy_text(0x8130) == "heartbeat consumer timeout (life guard error)"
    assert emcy_text(0x4310) == "excess temperature drive (motor winding)"
    assert emcy_text(0x2311) == "continuous over-current (0x2311)"
    assert emcy_class(0x4310) == "temperature"
    assert emcy_text(0x5432).startswith("error 0x5432") or "0x5432" in emcy_text(0x5432)


# --- the bus load ------------------------------------------------------------------------------


def test_the_cia402_rover_loads_the_bus_under_40_percent_at_50_hz() -> None:
    codec = Codec.load()
    config = DrivesConfig.default()
    load = nominal_load(config, codec=codec, cycle_rate_hz=50.0)
    assert load < 0.40
    assert load > rocky7_load(codec.messages, cycle_rate_hz=50.0)  # more frames than rocky7
    frames = frame_loads(config, codec=codec, cycle_rate_hz=50.0)
    per_cycle = [f for f in frames if f.per_s == 50.0]
    assert len(per_cycle) == 2 + 8 + 6 * 2 + 2 + 2  # SYNC, heartbeat, RPDOs, TPDOs, IMU
    assert nominal_load(config, codec=codec, cycle_rate_hz=100.0) < 0.40


# --- the configuration ------------------------------------------------------------------------


def test_the_drives_section_builds_the_profile(tmp_path: Path) -> None:
    config = load_config(
        None,
        overrides=[
            'mavlink.signing="off"',
            'drives.profile="cia402"',
            "drives.node_ids={ WD_LF = 21 }",
            'drives.wheel_mode="cyclic_synchronous_velocity"',
            "drives.wheel_gear_ratio=120.0",
        ],
    )
    drives = drives_config(config.drives)
    assert drives.node_ids["WD_LF"] == 21
    assert drives.node_ids["WD_LM"] == 2
    assert drives.wheel.mode is co.Mode.CYCLIC_SYNCHRONOUS_VELOCITY
    assert drives.wheel.units.gear_ratio == 120.0
    assert drives.steer.mode is co.Mode.CYCLIC_SYNCHRONOUS_POSITION


@pytest.mark.parametrize(
    ("override", "problem"),
    [
        (
            'drives.wheel_mode="profile_position"',
            "drives.wheel_mode: must be one of profile_velocity, cyclic_synchronous_velocity;"
            " got 'profile_position'",
        ),
        ("drives.node_ids={ WD_XX = 3 }", "node_ids.WD_XX: not a drive"),
        ('drives.steer_eds="/nonexistent.eds"', "drives.steer_eds: cannot load EDS file"),
        ("drives.pilot_node_id=3", "pilot_node_id 3 is a drive's"),
    ],
)
def test_a_bad_drives_section_is_one_line_naming_the_key(override: str, problem: str) -> None:
    with pytest.raises(ConfigError) as caught:
        load_config(None, overrides=['mavlink.signing="off"', 'drives.profile="cia402"', override])
    assert len(caught.value.problems) == 1
    assert problem in caught.value.problems[0]
