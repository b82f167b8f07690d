"""What the command queue holds: planner commands and recovery directives.

- ``base``: the queued-item base (``QueuedCommand``: start / verify / motion), its
  context, status and kind.
- ``specs``: the planner commands as the mission keeps them (``MoveTo``, ``Follow``,
  ``Border``, ``Reach``, ``Climb``).
- ``planner``: their queue items, steered by fuzzy controllers (``build``).
- ``directives``: the recovery directives (``ObstacleBackup``, ``ArcTurn``,
  ``SlopeBackDown``, ``WaitCool``).
- ``tuning``: ``ForwardTuning``, what the controllers are built with.
"""

from pilot.commands.base import (
    CommandContext,
    CommandKind,
    ObstacleGate,
    QueuedCommand,
    Status,
)
from pilot.commands.directives import (
    ArcTurn,
    BackwardDrive,
    ObstacleBackup,
    SlopeBackDown,
    WaitCool,
)
from pilot.commands.planner import (
    BorderCommand,
    ClimbCommand,
    FollowCommand,
    MoveToCommand,
    QueuedPlannerCommand,
    ReachCommand,
    build,
)
from pilot.commands.specs import (
    Border,
    Cardinal,
    Climb,
    Follow,
    Landmark,
    MoveTo,
    PlannerCommand,
    Reach,
)
from pilot.commands.tuning import ForwardTuning

__all__ = [
    "ArcTurn",
    "BackwardDrive",
    "Border",
    "BorderCommand",
    "Cardinal",
    "Climb",
    "ClimbCommand",
    "CommandContext",
    "CommandKind",
    "Follow",
    "FollowCommand",
    "ForwardTuning",
    "Landmark",
    "MoveTo",
    "MoveToCommand",
    "ObstacleBackup",
    "ObstacleGate",
    "PlannerCommand",
    "QueuedCommand",
    "QueuedPlannerCommand",
    "Reach",
    "ReachCommand",
    "SlopeBackDown",
    "Status",
    "WaitCool",
    "build",
]
