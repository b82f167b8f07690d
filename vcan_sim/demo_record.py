"""What the demo records while it runs: the plant's truth and the pilot's view, per cycle.

Two writers, one per side of the bus, each on its own thread:

- the plant side is a ``vcan_sim.plant.PlantOutput``: after every physics cycle (on the
  plant's thread, inside its cycle, so pybullet is never called from two threads) it
  records the true pose and which rocks touch the rover, and whether only its wheels
  touch them (a rocker-bogie rolls over low rocks) or some other part does (the body,
  a rocker, a bogie, a steering drive: a collision whatever the rock's height);
- the pilot side is the service's ``on_cycle`` hook (the demo's main thread): the
  estimated pose, the odometer, the commanded body motion, the FSM state and every event.

Both are keyed by the extended SYNC counter (the plant's truth for SYNC k is the state the
pilot's cycle k sees). Lists are only appended to, which is safe across the two threads.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import pybullet as pb

from gateway.cycle_clock import Tick
from pilot.piloting import CycleOutput
from pilot.stereo_frame import StereoFrame
from pilot.types import Event
from vcan_sim.plant import TruthSample
from vcan_sim.rover_model import WHEEL_JOINTS, RoverModel


@dataclass(frozen=True, slots=True)
class TruthRow:
    """The plant after the physics cycle of SYNC ``cycle`` (world frame, m, rad)."""

    cycle: int
    sim_time_s: float
    x_m: float
    y_m: float
    yaw_rad: float
    roll_rad: float
    pitch_rad: float


@dataclass(frozen=True, slots=True)
class ContactChange:
    """From ``sim_time_s`` on, the rover touches exactly the rocks ``rocks`` (indices into
    ``scenario.rocks``), ``body_rocks`` of them with a part other than a wheel."""

    cycle: int
    sim_time_s: float
    rocks: tuple[int, ...]
    body_rocks: tuple[int, ...] = ()


@dataclass(frozen=True, slots=True)
class PilotRow:
    """The pilot's cycle ``cycle``: its estimate (body origin, in the pilot's frame),
    odometer, commanded speed (m/s along body x), FSM state and the queued item driving
    (its ``describe()``; None when none)."""

    cycle: int
    time_s: float
    x_m: float
    y_m: float
    heading_rad: float
    odometer_m: float
    speed_m_s: float
    fsm_state: str
    activity: str | None
    distance_to_goal_m: float | None


@dataclass
class Recording:
    """Everything recorded in one run (see the module docstring)."""

    truth: list[TruthRow] = field(default_factory=list)
    contacts: list[ContactChange] = field(default_factory=list)
    pilot: list[PilotRow] = field(default_factory=list)
    events: list[Event] = field(default_factory=list)
    stereo_frames: int = 0


class PlantRecorder:
    """The plant-side writer: a ``PlantOutput`` that records truth and rock contacts.

    ``attach(model)`` once the plant is built (the plant calls ``truth`` only from its
    first physics cycle on). Contacts are read with pybullet's ``getContactPoints`` on the
    model's own client and body (what ``RoverModel.contact_with_rocks`` reads, here with
    the link of the rover that touches), after the last substep of the cycle.
    """

    def __init__(self, recording: Recording) -> None:
        self._recording = recording
        self._model: RoverModel | None = None
        self._wheel_links: frozenset[int] = frozenset()
        self._touching: tuple[tuple[int, ...], tuple[int, ...]] = ((), ())

    def attach(self, model: RoverModel) -> None:
        """Read contacts from ``model`` (its wheel links found by joint name)."""
        client, body = model.client_id, model.body_id
        links = {}
        for joint in range(pb.getNumJoints(body, physicsClientId=client)):
            info = pb.getJointInfo(body, joint, physicsClientId=client)
            links[info[1].decode()] = joint  # a joint's child link has the joint's index
        self._wheel_links = frozenset(links[name] for name in WHEEL_JOINTS)
        self._model = model

    def _contacts(self, model: RoverModel) -> tuple[tuple[int, ...], tuple[int, ...]]:
        rocks: set[int] = set()
        body: set[int] = set()
        points = pb.getContactPoints(bodyA=model.body_id, physicsClientId=model.client_id)
        for point in points:
            rock = model.terrain.rock_of_body(int(point[2]))
            if rock is None:
                continue
            rocks.add(rock)
            if int(point[3]) not in self._wheel_links:
                body.add(rock)
        return tuple(sorted(rocks)), tuple(sorted(body))

    def truth(self, sample: TruthSample) -> None:
        p = sample.pose
        self._recording.truth.append(
            TruthRow(
                sample.cycle,
                sample.sim_time_s,
                p.x_m,
                p.y_m,
                p.yaw_rad,
                p.roll_rad,
                p.pitch_rad,
            )
        )
        if self._model is None:
            return
        touching = self._contacts(self._model)
        if touching != self._touching:
            self._touching = touching
            self._recording.contacts.append(
                ContactChange(sample.cycle, sample.sim_time_s, *touching)
            )

    def stereo(self, frame: StereoFrame) -> None:
        self._recording.stereo_frames += 1


class PilotRecorder:
    """The pilot-side writer, installed as ``PilotService.on_cycle``."""

    def __init__(self, recording: Recording) -> None:
        self._recording = recording

    def __call__(self, tick: Tick, out: CycleOutput) -> None:
        tel = out.telemetry
        self._recording.pilot.append(
            PilotRow(
                cycle=tel.cycle,
                time_s=tick.now_s,
                x_m=tel.pose.x_m,
                y_m=tel.pose.y_m,
                heading_rad=tel.pose.heading_rad,
                odometer_m=tel.odometer_m,
                speed_m_s=tel.motion.speed_m_s,
                fsm_state=tel.fsm_state,
                activity=tel.activity,
                distance_to_goal_m=tel.distance_to_goal_m,
            )
        )
        self._recording.events.extend(out.events)


__all__ = [
    "ContactChange",
    "PilotRecorder",
    "PilotRow",
    "PlantRecorder",
    "Recording",
    "TruthRow",
]
