"""The in-process rig as the service's HIL tests use it: the plant of a shipped scenario on
a thread, ``PilotService`` on the same python-can ``virtual`` channel in lockstep, and the
rig's pymavlink ground station, whose waiting runs the service's cycles (sim time moves
only while a test waits for something). No zenoh, no stereo and no signing unless asked.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Literal

from gateway.config import ZenohSection
from vcan_sim.harness.in_process import InProcessRig, InProcessSettings
from vcan_sim.harness.rig import Rig
from vcan_sim.plant.loop import PlantOutput
from vcan_sim.scenarios.reader import load_scenario


@contextmanager
def service_rig(
    scenario: str = "fig11",
    *,
    overrides: Sequence[str] = (),
    stereo_period_s: float | None = None,
    plant_outputs: Sequence[PlantOutput] = (),
    zenoh: bool = False,
    plant_zenoh: ZenohSection | None = None,
    key: bytes | None = None,
    state_dir: Path | None = None,
    drives: Literal["rocky7", "cia402"] = "rocky7",
    can_key: bytes | None = None,
) -> Iterator[InProcessRig]:
    """``InProcessRig`` on ``scenario`` (a shipped name or a file): stereo every
    ``stereo_period_s`` (None: none), zenoh sessions with ``zenoh`` (the plant's as
    ``plant_zenoh`` says), signing with ``key`` (None: off), plant and service on the drive
    protocol ``drives`` (``docs/drives.md``), ``overrides`` applied after the rig's own
    ``--set`` lines."""
    settings = InProcessSettings(
        scenario=load_scenario(scenario),
        stereo=stereo_period_s is not None,
        stereo_period_s=stereo_period_s,
        render_workers=False,
        zenoh=zenoh,
        plant_zenoh=plant_zenoh,
        signing=key is not None,
        key=key,
        state_dir=state_dir,
        plant_outputs=tuple(plant_outputs),
        pilot_overrides=tuple(overrides),
        drives=drives,
        can_key=can_key,
    )
    with InProcessRig(settings) as rig:
        yield rig


def speed_m_s(rig: Rig, window_s: float) -> float:
    """The rover's mean ground speed (truth) over the last ``window_s`` of sim time."""
    truth = rig.recording.truth
    last = truth[-1]
    recent = [row for row in truth if row.sim_time_s >= last.sim_time_s - window_s]
    distance = sum(math.hypot(b.x_m - a.x_m, b.y_m - a.y_m) for a, b in itertools.pairwise(recent))
    return distance / max(last.sim_time_s - recent[0].sim_time_s, 1e-9)


def moved_m(rig: Rig, since: int) -> float:
    """How far the rover is (truth) from where it was at truth row ``since``."""
    truth = rig.recording.truth
    a, b = truth[since], truth[-1]
    return math.hypot(b.x_m - a.x_m, b.y_m - a.y_m)
