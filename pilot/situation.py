"""``Situation``: what the pilot knows at this point of its cycle.

The facade (``pilot.layer``) updates it — the parameters and settings when an operator
changes them, the world model from the nominal-feedback FIFO each cycle — and the
reactions (``pilot.reactions``) read it; both add to the cycle's events.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from pilot.commands import CommandContext, ForwardTuning
from pilot.params import PilotParams
from pilot.types import Event, Pose2D


@dataclass(slots=True, kw_only=True)
class Situation:
    """The pilot's parameters, the operator's settings, and this cycle's world model.

    ``pose`` is the body origin in the world frame, ``odometer_m`` the path driven,
    ``roll_rad`` / ``pitch_rad`` the tilt, all from the last estimate; ``context`` what
    the commands see this cycle; ``events`` what the cycle has raised so far.
    """

    params: PilotParams
    tuning: ForwardTuning
    cruise_speed_m_s: float
    now_s: float = 0.0
    cycle: int = 0
    pose: Pose2D = field(default_factory=lambda: Pose2D(0.0, 0.0, 0.0))
    odometer_m: float = 0.0
    roll_rad: float = 0.0
    pitch_rad: float = 0.0
    context: CommandContext | None = None
    events: list[Event] = field(default_factory=list)

    def emit(self, event: Event) -> None:
        """Add ``event`` to this cycle's output."""
        self.events.append(event)

    def new_context(self, *, motors_hot: bool, final_condition: bool) -> CommandContext:
        """This cycle's ``context``, from the world model and the monitors' two flags."""
        self.context = CommandContext(
            now_s=self.now_s,
            pose=self.pose,
            odometer_m=self.odometer_m,
            roll_rad=self.roll_rad,
            pitch_rad=self.pitch_rad,
            cruise_speed_m_s=self.cruise_speed_m_s,
            motors_hot=motors_hot,
            final_condition=final_condition,
        )
        return self.context

    def reference_xy(self) -> tuple[float, float]:
        """World position of the rover's reference point (``ForwardTuning.reference_xy``)."""
        return self.tuning.reference_xy(self.pose)
