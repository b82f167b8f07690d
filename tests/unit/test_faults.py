"""The fault plan on its own: which frames a fault touches and what it does to them, and
the node faults' effect on the emulated electronics (``SimpleHardware``, see there)."""

from __future__ import annotations

import can
import numpy as np
import pytest

from drivers.codec import Codec, Frame, Rejection, RejectReason
from tests.support.ecu_bench import Bench
from vcan_sim.plant.faults import DelayLine, FaultPlan, FrameFaults, NodeFaults, Release
from vcan_sim.scenarios.fault_entries import parse_fault_option
from vcan_sim.scenarios.model import FaultKind, ScenarioError

CODEC = Codec.load()


def frame(name: str, sequence: int = 0) -> can.Message:
    info = CODEC.info(name)
    values = {s.name: 0 for s in info.signals}
    return CODEC.encode(name, values, sequence=sequence)


def faults(*options: str, seed: int = 0) -> FrameFaults:
    return FrameFaults(
        [parse_fault_option(o) for o in options], codec=CODEC, rng=np.random.default_rng(seed)
    )


def test_parse_fault_option_reads_every_kind() -> None:
    options = {
        "drop_frames:target=SYNC,start_s=1,end_s=2": FaultKind.DROP_FRAMES,
        "delay_frames:target=IMU,start_s=0,delay_s=0.05": FaultKind.DELAY_FRAMES,
        "duplicate_frames:target=WHEEL_CMD_LF,start_s=0,probability=0.5": (
            FaultKind.DUPLICATE_FRAMES
        ),
        "corrupt_frames:target=PILOT,start_s=3": FaultKind.CORRUPT_FRAMES,
        "dead_node:target=SD_RF,start_s=0": FaultKind.DEAD_NODE,
        "stuck_encoder:target=WD_LM,start_s=0": FaultKind.STUCK_ENCODER,
        "gyro_bias_step:target=IMU,start_s=0,axis=y,step_rad_s=-0.01": FaultKind.GYRO_BIAS_STEP,
        "overheat:target=WD_RR,start_s=0": FaultKind.OVERHEAT,
        "jammed_steering:target=SD_LF,start_s=10,end_s=20": FaultKind.JAMMED_STEERING,
    }
    for text, kind in options.items():
        assert parse_fault_option(text).kind is kind
    assert parse_fault_option("gyro_bias_step:target=IMU,start_s=0,step_rad_s=1").axis == "z"
    assert parse_fault_option("overheat:target=WD_RR,start_s=0").extra_heat_w == 10.0


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("dead_node", "expected KIND:KEY=VALUE"),
        ("dead_node:target=WD_LF,start_s", "not KEY=VALUE"),
        ("dead_node:target=WD_XX,start_s=0", "target"),
        ("stuck_encoder:target=SD_LF,start_s=0", "target"),
        ("drop_frames:target=WD_LF,start_s=5,end_s=1", "end_s"),
        ("drop_frames:target=WD_LF,start_s=0,probability=2", "probability"),
        ("delay_frames:target=WD_LF,start_s=0", "delay_s"),
    ],
)
def test_parse_fault_option_names_the_problem(text: str, message: str) -> None:
    with pytest.raises(ScenarioError, match=message):
        parse_fault_option(text)


def test_a_node_target_matches_its_frames_and_its_commands_only() -> None:
    ff = faults("drop_frames:target=WD_LF,start_s=0")
    for name in (
        "WHEEL_STATUS_LF",
        "WHEEL_DIAG_LF",
        "EMCY_WD_LF",
        "HEARTBEAT_WD_LF",
        "WHEEL_CMD_LF",
    ):
        assert ff.apply(frame(name), now_s=1.0) == []
    for name in ("WHEEL_STATUS_LM", "SYNC", "NMT", "IMU_RATE"):
        assert len(ff.apply(frame(name), now_s=1.0)) == 1


def test_a_fault_acts_only_inside_its_window() -> None:
    ff = faults("drop_frames:target=SYNC,start_s=1,end_s=2")
    sync = frame("SYNC")
    assert [len(ff.apply(sync, now_s=t)) for t in (0.99, 1.0, 1.99, 2.0)] == [1, 0, 0, 1]
    assert ff.applied["drop_frames"] == 2


def test_delay_duplicate_and_corrupt() -> None:
    msg = frame("IMU_RATE", 7)
    delayed = faults("delay_frames:target=IMU_RATE,start_s=0,delay_s=0.1").apply(msg, now_s=1.0)
    assert len(delayed) == 1
    assert delayed[0].at_s == pytest.approx(1.1)
    assert delayed[0].message is msg
    doubled = faults("duplicate_frames:target=IMU_RATE,start_s=0").apply(msg, now_s=1.0)
    assert [r.message for r in doubled] == [msg, msg]
    (bad,) = faults("corrupt_frames:target=IMU_RATE,start_s=0").apply(msg, now_s=1.0)
    decoded = CODEC.decode(bad.message)
    assert isinstance(decoded, Rejection)
    assert decoded.reason is RejectReason.BAD_CRC


def test_probability_is_seeded() -> None:
    msg = frame("IMU_RATE")
    option = "drop_frames:target=IMU_RATE,start_s=0,probability=0.25"
    runs = []
    for _ in range(2):
        ff = faults(option, seed=5)
        runs.append([len(ff.apply(msg, now_s=1.0)) for _ in range(200)])
    assert runs[0] == runs[1]
    ff = faults(option, seed=9)
    kept = sum(len(ff.apply(msg, now_s=1.0)) for _ in range(4000))
    assert kept / 4000 == pytest.approx(0.75, abs=0.03)


def test_delay_line_releases_in_time_order() -> None:
    line = DelayLine()
    a, b, c = (frame("IMU_RATE", k) for k in range(3))
    line.push(Release(0.3, a))
    line.push(Release(0.1, b))
    line.push(Release(0.1, c))
    assert line.due(0.05) == []
    assert line.due(0.1) == [b, c]
    assert len(line) == 1
    assert line.due(1.0) == [a]


def test_node_faults_set_and_clear_the_hooks() -> None:
    bench = Bench()
    plan = NodeFaults(
        [
            parse_fault_option("dead_node:target=WD_RM,start_s=1,end_s=2"),
            parse_fault_option("stuck_encoder:target=WD_LR,start_s=1,end_s=2"),
            parse_fault_option("gyro_bias_step:target=IMU,start_s=1,end_s=2,step_rad_s=0.1"),
            parse_fault_option("overheat:target=WD_LF,start_s=1,end_s=2,extra_heat_w=7"),
            parse_fault_option("jammed_steering:target=SD_RF,start_s=1,end_s=2"),
        ]
    )
    nodes = bench.nodes

    def hooks() -> tuple[object, ...]:
        return (
            nodes.by_name("WD_RM").dead,
            nodes.wheels[2].encoder.stuck,
            nodes.imu.gyro.bias_step_rad_s,
            nodes.wheels[0].thermal.extra_heat_w,
            nodes.steering[1].jammed_at_rad,
        )

    plan.apply(nodes, now_s=1.5)
    assert hooks() == (True, True, (0.0, 0.0, 0.1), 7.0, 0.0)
    plan.apply(nodes, now_s=2.0)
    assert hooks() == (False, False, (0.0, 0.0, 0.0), 0.0, None)


def test_a_dead_node_neither_hears_nor_speaks() -> None:
    bench = Bench()
    node = bench.nodes.by_name("WD_RM")
    node.dead = True
    bench.command("NMT", {"command": 1, "node_id": 0})
    frames = bench.cycle()
    assert not [f for f in frames if isinstance(f, Frame) and f.name.endswith("_RM")]
    assert node.accepted == 0
    node.dead = False
    assert any(f.name == "WHEEL_STATUS_RM" for f in bench.cycle())


def test_fault_plan_splits_frame_and_node_faults() -> None:
    plan = FaultPlan(
        [
            parse_fault_option("drop_frames:target=SYNC,start_s=1"),
            parse_fault_option("dead_node:target=IMU,start_s=1"),
        ],
        codec=CODEC,
        rng=np.random.default_rng(0),
    )
    assert plan.frames
    assert not FrameFaults([], codec=CODEC, rng=np.random.default_rng(0))
    assert len(plan.specs) == 2
