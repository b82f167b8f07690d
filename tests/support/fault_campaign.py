"""The fault campaign's rig (``tests/hil/test_fault_campaign_*.py``): ``service_rig`` on a
scenario with ``[[faults]]`` entries, a *sniffer* on the rig's ``virtual`` channel (every
frame both sides put on the wire, decoded with the DBC codec), a log of every cycle, and,
with zenoh, a ground session on ``events``."""

from __future__ import annotations

import json
import math
import threading
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import can
import zenoh
from pymavlink.dialects.v20 import common as mavlink

from drivers.codec import Codec, Frame, Rejection
from drivers.protocol import NmtCommand
from gateway.config import ZenohSection
from gateway.cycle_clock import Tick
from gateway.mavlink.mission_codec import WireItem
from gateway.zenoh_link import rover_key, session_config
from pilot.outputs import CycleOutput, Mode
from pilot.reaction_table import ReactionState
from tests.support.service_rig import service_rig
from tests.support.waiting import wait_until
from vcan_sim.harness.in_process import InProcessRig
from vcan_sim.harness.rig import free_zenoh_endpoint
from vcan_sim.scenarios.reader import SCENARIO_SUFFIX, scenario_dir

ROVER = "rocky7"
SHORT_ANSWER_TIMEOUT_S = 0.15
"""Lockstep wait for a SYNC's answers in the cases where some never come (wall s)."""
ARM = mavlink.MAV_CMD_COMPONENT_ARM_DISARM
SET_MODE = mavlink.MAV_CMD_DO_SET_MODE
AUTO = 10
WHEEL_CMDS = tuple(f"WHEEL_CMD_{w}" for w in ("LF", "LM", "LR", "RF", "RM", "RR"))

NODES = ("WD_LF", "WD_LM", "WD_LR", "WD_RF", "WD_RM", "WD_RR", "SD_LF", "SD_RF", "IMU")
DEAD_START_S = 3.0
DEAD_END_S = 3.4
"""A wheel drive's silent window in the silent-node cases (sim s)."""
FRAME_FAULT_START_S = 1.0
FRAME_FAULT_END_S = 4.0
LOSSY_ANSWER_TIMEOUT_S = 0.05
"""Lockstep wait when ~40 % of the cycles lose an answer: well above the plant's ~2 ms."""

FaultEntry = Mapping[str, str | float]


def every_frame(kind: str, *, also: Sequence[str] = (), **options: float) -> list[FaultEntry]:
    """``kind`` on every node's frames (its answers, heartbeats, EMCY and the commands
    addressed to it) and on the messages ``also``, in the frame-fault window."""
    window = {"start_s": FRAME_FAULT_START_S, "end_s": FRAME_FAULT_END_S}
    return [{"kind": kind, "target": t, **window, **options} for t in (*NODES, *also)]


# --- the rig around service_rig -----------------------------------------------------------


def scenario_with_faults(base: str, faults: Sequence[FaultEntry], directory: Path) -> str:
    """A copy of shipped scenario ``base`` with ``faults`` appended as ``[[faults]]``."""
    lines = [(scenario_dir() / f"{base}{SCENARIO_SUFFIX}").read_text(encoding="utf-8")]
    for fault in faults:
        lines.append("\n[[faults]]")
        lines += [f"{key} = {json.dumps(value)}" for key, value in fault.items()]
    path = directory / f"{base}-faults{SCENARIO_SUFFIX}"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return str(path)


@dataclass(frozen=True)
class CycleRecord:
    """What one service cycle did: its SYNC counter, sim time, FSM state and events."""

    cycle: int
    sim_time_s: float
    fsm_state: ReactionState
    events: tuple[tuple[str, str], ...]
    """(kind, message) of every event of the cycle."""
    mode: Mode
    estimate_xy: tuple[float, float]
    """The pilot's estimate of the body origin (world frame, m)."""
    excluded_wheels: tuple[str, ...]
    stuck_wheels: tuple[str, ...]
    truth_roll_rad: float
    truth_pitch_rad: float
    truth_xy: tuple[float, float] = (0.0, 0.0)
    """The plant's body origin (world frame, m)."""

    @property
    def kinds(self) -> set[str]:
        return {kind for kind, _ in self.events}


@dataclass
class Sniffed:
    """A frame seen on the wire, with the SYNC cycle it was sent in (-1: before any)."""

    cycle: int
    frame: Frame | Rejection


@dataclass
class Campaign:
    rig: InProcessRig
    sniffer: can.BusABC
    codec: Codec
    log: list[CycleRecord] = field(default_factory=list)
    wire: list[Sniffed] = field(default_factory=list)
    zenoh_events: list[dict[str, Any]] = field(default_factory=list)
    zenoh_lock: threading.Lock = field(default_factory=threading.Lock)
    _cycle: int = -1

    def on_cycle(self, _tick: Tick, out: CycleOutput) -> None:
        assert self.rig.plant is not None
        truth = self.rig.plant.truth()
        pose = truth.pose
        tel, est = out.telemetry, out.telemetry.estimate
        self.log.append(
            CycleRecord(
                cycle=tel.cycle,
                sim_time_s=truth.sim_time_s,
                fsm_state=tel.fsm_state,
                events=tuple((e.kind, e.message) for e in out.events),
                mode=tel.mode,
                estimate_xy=(tel.pose.x_m, tel.pose.y_m),
                excluded_wheels=est.excluded_wheels if est is not None else (),
                stuck_wheels=est.stuck_wheels if est is not None else (),
                truth_roll_rad=pose.roll_rad,
                truth_pitch_rad=pose.pitch_rad,
                truth_xy=(pose.x_m, pose.y_m),
            )
        )

    def drain_wire(self) -> list[Sniffed]:
        """Decode every frame the sniffer holds; each SYNC starts the next cycle."""
        while (msg := self.sniffer.recv(timeout=0.0)) is not None:
            decoded = self.codec.decode(msg)
            if isinstance(decoded, Frame) and decoded.name == "SYNC":
                self._cycle += 1
            self.wire.append(Sniffed(self._cycle, decoded))
        return self.wire

    def frames(self, name: str) -> list[Sniffed]:
        self.drain_wire()
        return [s for s in self.wire if isinstance(s.frame, Frame) and s.frame.name == name]

    def first(self, kind: str, *, after_cycle: int = -1) -> CycleRecord:
        return next(r for r in self.log if r.cycle > after_cycle and kind in r.kinds)

    def has(self, kind: str) -> bool:
        return any(kind in r.kinds for r in self.log)

    def zenoh_kinds(self) -> list[str]:
        with self.zenoh_lock:
            return [m["kind"] for m in self.zenoh_events]

    def statustexts(self) -> list[str]:
        self.rig.gcs.collect()
        return [m.text for m in self.rig.gcs.inbox if m.get_type() == "STATUSTEXT"]

    def wait_for_event(self, kind: str, *, timeout_s: float = 60.0) -> CycleRecord:
        self.rig.gcs.wait_until(lambda: self.has(kind), timeout_s=timeout_s)
        return self.first(kind)


@contextmanager
def campaign(
    scenario: str,
    *,
    overrides: Sequence[str] = (),
    with_zenoh: bool = False,
    drives: Literal["rocky7", "cia402"] = "rocky7",
    can_key: bytes | None = None,
) -> Iterator[Campaign]:
    """``service_rig`` on ``scenario`` with a sniffer on its channel and a cycle log; with
    ``with_zenoh``, real zenoh sessions on loopback and a ground session on ``events``;
    plant and service on the drive protocol ``drives``."""
    # No state.dir: the pose checkpoint's disk writes (10 Hz, two fsyncs each) are no part
    # of a bus campaign, and on a loaded machine they shifted the lossy runs' answer
    # timing enough to make the missing-answer count differ from the sniffer's by one
    # (issue #19's rebase: 2 of 4 runs; none in 3 without). The restart tests cover them.
    keys = ['state.dir="/nonexistent"', *overrides]
    endpoint = free_zenoh_endpoint()
    if with_zenoh:
        keys += [f'zenoh.listen=["{endpoint}"]', "zenoh.connect=[]"]
    with service_rig(
        scenario, overrides=keys, zenoh=with_zenoh, drives=drives, can_key=can_key
    ) as rig:
        sniffer = can.Bus(interface="virtual", channel=rig.channel)
        c = Campaign(rig, sniffer, Codec.load())
        recorder = rig.service.on_cycle
        assert recorder is not None

        def on_cycle(tick: Tick, out: CycleOutput) -> None:
            recorder(tick, out)
            c.on_cycle(tick, out)

        rig.service.on_cycle = on_cycle
        ground: zenoh.Session | None = None
        subscriber: Any = None
        try:
            if with_zenoh:
                ground = zenoh.open(session_config(ZenohSection(listen=(), connect=(endpoint,))))

                def on_event(sample: zenoh.Sample) -> None:
                    with c.zenoh_lock:
                        c.zenoh_events.append(json.loads(sample.payload.to_bytes()))

                subscriber = ground.declare_subscriber(rover_key(ROVER, "events"), on_event)
                # Once the service answers ``status`` it knows the subscription too.
                wait_until(lambda: _answers(ground), timeout_s=20.0)
            yield c
        finally:
            if subscriber is not None:
                subscriber.undeclare()
            if ground is not None:
                ground.close()
            sniffer.shutdown()


def _answers(session: zenoh.Session) -> bool:
    replies = session.get(rover_key(ROVER, "status"), timeout=1.0)
    return any(r.ok is not None for r in replies)


def fly(c: Campaign, items: list[WireItem]) -> None:
    """Upload ``items``, AUTO, arm: the rover starts the mission."""
    gcs = c.rig.gcs
    gcs.hello()
    assert gcs.upload(items).type == mavlink.MAV_MISSION_ACCEPTED
    assert gcs.command(SET_MODE, 1, AUTO).result == mavlink.MAV_RESULT_ACCEPTED
    assert gcs.command(ARM, 1).result == mavlink.MAV_RESULT_ACCEPTED


def wheel_commands(c: Campaign, cycles: range) -> list[Frame]:
    return [
        s.frame
        for name in WHEEL_CMDS
        for s in c.frames(name)
        if s.cycle in cycles and isinstance(s.frame, Frame)
    ]


def nmt_frames(c: Campaign, command: NmtCommand) -> list[Sniffed]:
    return [
        s
        for s in c.frames("NMT")
        if isinstance(s.frame, Frame) and s.frame.signals["command"] == command
    ]


def truth_at(c: Campaign, sim_time_s: float) -> tuple[float, float]:
    point = next(p for p in c.rig.recording.truth if p.sim_time_s >= sim_time_s - 1e-9)
    return point.x_m, point.y_m


def moved_m(c: Campaign, start_s: float, end_s: float) -> float:
    (x0, y0), (x1, y1) = truth_at(c, start_s), truth_at(c, end_s)
    return math.hypot(x1 - x0, y1 - y0)


def reached(c: Campaign, goal: tuple[float, float], *, timeout_s: float = 60.0) -> float:
    """Wait for MISSION_ITEM_REACHED; the truth's distance to ``goal`` (m)."""
    assert c.rig.gcs.wait("MISSION_ITEM_REACHED", timeout_s=timeout_s).seq == 0
    last = c.rig.recording.truth[-1]
    return math.hypot(last.x_m - goal[0], last.y_m - goal[1])
