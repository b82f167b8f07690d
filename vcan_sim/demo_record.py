"""What the demo records while it runs: the plant's truth and the pilot's view, per cycle.

Two writers, one per side of the bus, each on its own thread:

- the plant side is a ``vcan_sim.plant.PlantOutput``: after every physics cycle (on the
  plant's thread, inside its cycle, so pybullet is never called from two threads) it
  records the true pose and which rocks touch the rover;
- the pilot side is the service's ``on_cycle`` hook (the demo's main thread): the
  estimated pose, the odometer, the commanded body motion, the FSM state and every event.

Both are keyed by the extended SYNC counter (the plant's truth for SYNC k is the state the
pilot's cycle k sees). Lists are only appended to, which is safe across the two threads.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from gateway.cycle_clock import Tick
from pilot.piloting import CycleOutput
from pilot.stereo_frame import StereoFrame
from pilot.types import Event
from vcan_sim.plant import TruthSample
from vcan_sim.rover_model import RoverModel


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
    ``scenario.rocks``)."""

    cycle: int
    sim_time_s: float
    rocks: tuple[int, ...]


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

    ``model`` is set once the plant is built (the plant calls ``truth`` only from its
    first physics cycle on).
    """

    def __init__(self, recording: Recording) -> None:
        self._recording = recording
        self.model: RoverModel | None = None
        self._touching: tuple[int, ...] = ()

    def truth(self, sample: TruthSample) -> None:
        p = sample.pose
        self._recording.truth.append(
            TruthRow(
                sample.cycle, sample.sim_time_s, p.x_m, p.y_m, p.yaw_rad, p.roll_rad, p.pitch_rad
            )
        )
        if self.model is None:
            return
        touching = self.model.contact_with_rocks()
        if touching != self._touching:
            self._touching = touching
            self._recording.contacts.append(
                ContactChange(sample.cycle, sample.sim_time_s, touching)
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
