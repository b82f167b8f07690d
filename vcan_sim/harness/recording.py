"""What the demo records while it runs: the plant's truth and the pilot's view, per cycle.

More: ``docs/harness.md`` (vcan_sim.harness.recording).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from gateway.cycle_clock import Tick
from pilot.outputs import CycleOutput
from pilot.stereo_frame import StereoFrame
from pilot.types import Event
from vcan_sim.plant.loop import TruthSample
from vcan_sim.plant.outputs import RockContacts
from vcan_sim.plant.rover_model import RoverModel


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
    first physics cycle on); contacts are read after the last substep of the cycle.
    """

    def __init__(self, recording: Recording) -> None:
        self._recording = recording
        self._contacts: RockContacts | None = None

    def attach(self, model: RoverModel) -> None:
        """Read contacts from ``model``."""
        self._contacts = RockContacts(model)

    def truth(self, sample: TruthSample) -> None:
        self._recording.truth.append(truth_row(sample.as_json()))
        touching = self._contacts.changed() if self._contacts is not None else None
        if touching is not None:
            self._recording.contacts.append(
                ContactChange(sample.cycle, sample.sim_time_s, *touching)
            )

    def stereo(self, frame: StereoFrame) -> None:
        self._recording.stereo_frames += 1


def truth_row(message: Mapping[str, Any]) -> TruthRow:
    """A ``TruthRow`` from the ``rover/<id>/sim/truth`` JSON object (``TruthSample.as_json``)."""
    return TruthRow(
        int(message["cycle"]),
        float(message["sim_time_s"]),
        float(message["x_m"]),
        float(message["y_m"]),
        float(message["yaw_rad"]),
        float(message["roll_rad"]),
        float(message["pitch_rad"]),
    )


def contact_change(message: Mapping[str, Any]) -> ContactChange:
    """A ``ContactChange`` from a ``rover/<id>/sim/contacts`` JSON object."""
    return ContactChange(
        int(message["cycle"]),
        float(message["sim_time_s"]),
        tuple(int(r) for r in message["rocks"]),
        tuple(int(r) for r in message["body_rocks"]),
    )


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
                fsm_state=tel.fsm_state.value,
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
    "contact_change",
    "truth_row",
]
