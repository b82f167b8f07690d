"""The demo's Foxglove view: ``run.mcap`` beside ``report.json``, and ``--foxglove PORT``.

``open_view`` starts a ``gateway.viz.RoverView`` on sim time with the scenario's rocks and
start pose in a process of its own (``gateway.viz.offload``: the demo's process runs the
plant and the pilot, which must not share its interpreter with the recorder) with a zenoh
session of its own that the rig's plant and pilot reach (a subscriber like any other;
the first cycle waits until they match it), taps the CAN bus the pilot drives, records
to ``DIR/run.mcap`` (unless ``record_mcap`` is off) and serves live on loopback when
``foxglove_port`` is set;
``finish_view`` hands over what is queued and finishes the file. The file's metadata
names the scenario, seed, speed and Morca's version.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Protocol

import can

from gateway.config import ZenohSection
from vcan_sim.scenarios.model import Rock, RockShape, Scenario

if TYPE_CHECKING:
    from gateway.viz.offload import ViewProcess
    from gateway.viz.scene import SceneRock

MCAP_FILE = "run.mcap"
VIEW_READY_TIMEOUT_S = 20.0
DRAIN_TIMEOUT_S = 300.0
"""Longest wait at the end for the view to take in what is queued and finish."""


class ViewableRig(Protocol):
    """What the view needs of a rig: a zenoh session for it that reaches the plant and
    the pilot, a wait until their publishers match its subscribers, the pilot's CAN bus
    to listen to, and sim time."""

    def viz_zenoh(self) -> ZenohSection: ...

    def wait_for_view(self, rover_id: str, *, timeout_s: float) -> bool: ...

    def tap_can(self, listener: can.Listener) -> None: ...

    @property
    def sim_time_s(self) -> float: ...


def scene_rocks(rocks: Sequence[Rock]) -> list[SceneRock]:
    """The scenario's rocks as the view draws them."""
    from gateway.viz.scene import RockForm, SceneRock  # noqa: PLC0415 (the viz extra)

    return [
        SceneRock(
            name=rock.name,
            x_m=rock.x_m,
            y_m=rock.y_m,
            size_m=rock.size_m,
            yaw_rad=rock.yaw_rad,
            form=RockForm.BOX if rock.shape is RockShape.BOX else RockForm.ROUND,
            base_m=rock.base_m,
        )
        for rock in rocks
    ]


def open_view(
    *,
    scenario: Scenario,
    rig: ViewableRig,
    out_dir: Path,
    facts: dict[str, str],
    record_mcap: bool,
    foxglove_port: int | None,
    can_frames: bool = True,
) -> ViewProcess | None:
    """The view of the module docstring, subscribed and recording (None when neither
    recording nor serving); ``finish_view`` it after the rig is closed, so that it takes
    in everything the rig published. ``can_frames`` off: no CAN tap (the CiA 402 drives
    speak CANopen, which ``dbc/rocky7.dbc`` does not describe)."""
    if not record_mcap and foxglove_port is None:
        return None
    from gateway.viz.offload import ViewProcess, ViewSettings  # noqa: PLC0415 (viz extra)
    from gateway.viz.view import TimeBase  # noqa: PLC0415

    start = scenario.start
    view = ViewProcess(
        ViewSettings(
            time_base=TimeBase.SIM,
            rocks=scene_rocks(scenario.rocks),
            start_pose=(start.x_m, start.y_m, start.heading_rad),
            record=out_dir / MCAP_FILE if record_mcap else None,
            facts=facts,
            serve_port=foxglove_port,
            zenoh=rig.viz_zenoh(),
        )
    )
    try:
        if not rig.wait_for_view(view.rover_id, timeout_s=VIEW_READY_TIMEOUT_S):
            raise RuntimeError(
                f"the view's zenoh session was not matched within {VIEW_READY_TIMEOUT_S:g} s"
            )
        if view.port is not None:
            print(f"morca demo: Foxglove live view on ws://127.0.0.1:{view.port}", file=sys.stderr)
        if can_frames:
            rig.tap_can(view.can_tap(clock_ns=lambda: round(rig.sim_time_s * 1e9)))
    except BaseException:
        view.close()
        raise
    return view


def finish_view(view: ViewProcess | None) -> None:
    """Hand over what is queued and let the view finish the file (at most
    ``DRAIN_TIMEOUT_S``)."""
    if view is not None:
        view.close(timeout_s=DRAIN_TIMEOUT_S)


__all__ = ["MCAP_FILE", "ViewableRig", "finish_view", "open_view", "scene_rocks"]
