"""One demo run: fly the scenario's mission from a ground station, then write the outputs.

More: ``docs/demo.md`` (vcan_sim.demo.run).
"""

from __future__ import annotations

import csv
import dataclasses
import json
import logging
import math
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal, TextIO

import can

from pilot import events as pilot_events
from vcan_sim.demo.mission import PilotFrame, final_goal_xy, goal_tolerance_m
from vcan_sim.demo.plots import plot_trajectory
from vcan_sim.demo.progress import ProgressBar
from vcan_sim.demo.report import RunFacts, Track, build_report
from vcan_sim.demo.view import finish_view, open_view
from vcan_sim.harness.ground_station import GroundStation, GroundStationError
from vcan_sim.harness.in_process import InProcessRig, InProcessSettings
from vcan_sim.harness.processes import ProcessRig, ProcessSettings
from vcan_sim.harness.recording import Recording
from vcan_sim.harness.rig import Rig, RigError, free_zenoh_endpoint
from vcan_sim.plant.rovers import ROVERS
from vcan_sim.scenarios.model import Scenario

if TYPE_CHECKING:
    from gateway.viz.offload import ViewProcess
    from gateway.viz.view import ViewStats

LOG_FILE = "demo.log"
REPORT_FILE = "report.json"
PLOT_FILE = "trajectory.png"
CSV_FILE = "trajectory.csv"
CSV_RATE_HZ = 10.0
STOPPING_EVENTS = (pilot_events.SAFE_STOP, pilot_events.RECOVERY_HOLD)
"""Events that end a run; the end reason is their kind."""
MISSION_COMPLETE = pilot_events.MISSION_COMPLETE.kind
"""The end reason of a run whose last mission item was reached."""


@dataclass(frozen=True, slots=True, kw_only=True)
class DemoOptions:
    """One run: the scenario, the speed (m/s), the cycle rate (Hz), where to write.

    ``time_limit_s`` None takes the scenario's; ``progress`` is the stream of the progress
    bar (default standard error; drawn only on a terminal). ``processes`` runs the plant
    and the pilot as ``morca sim`` and ``morca pilot`` (``vcan_sim.harness.processes``),
    given ``scenario_file`` and ``seed`` (what ``scenario`` was loaded from).
    """

    scenario: Scenario
    out_dir: Path
    speed_m_s: float = 0.1
    rate_hz: float = 50.0
    pilot_overrides: tuple[str, ...] = ()
    """``--set`` overrides of the pilot's configuration (``docs/configuration.md``)."""
    latency_s: float = 0.3
    """Perception latency: a stereo pair reaches the pilot this long after it was taken."""
    time_limit_s: float | None = None
    command_line: tuple[str, ...] = ()
    progress: TextIO | None = None
    processes: bool = False
    scenario_file: Path | None = None
    seed: int | None = None
    drives: Literal["rocky7", "cia402"] = "rocky7"
    """The drive protocol of plant and pilot (``docs/drives.md``)."""
    rover: str = "rocky7"
    """The simulated rover (``vcan_sim.plant.rovers``)."""
    record_mcap: bool = True
    foxglove_port: int | None = None
    zenoh_listen: str | None = None
    """In one process: the endpoint the pilot's zenoh session listens on, printed on
    ``progress`` (None: a free one on 127.0.0.1), so ``morca telemetry`` can watch."""
    record_bus: Path | None = None
    """Write every CAN frame of the run there, in the format its suffix names (python-can's
    ``can.Logger``: ``.log`` candump, ``.asc``, ``.blf``, …)."""


@dataclass(frozen=True, slots=True)
class DemoResult:
    """The report (as written) and where the files are."""

    report: dict[str, Any]
    report_path: Path
    plot_path: Path
    csv_path: Path
    view_stats: ViewStats | None = None
    """What the Foxglove view took in (None without one)."""

    @property
    def success(self) -> bool:
        """Clean: the goal reached by the truth, the pilot arrived, no collision (the
        command's exit status 0)."""
        return bool(self.report["clean"])


@dataclass
class _Outcome:
    end_reason: str = "not_started"
    estimate_arrived: bool = False
    armed_at_s: float = 0.0
    end_at_s: float = 0.0
    wall_s: float = 0.0
    cpu_s: float = 0.0
    setup_wall_s: float = 0.0
    detail: str = ""


def run_demo(options: DemoOptions) -> DemoResult:
    """Run the demo (see the module docstring) and write its outputs."""
    scenario = options.scenario
    frame = PilotFrame(scenario.start)
    mission = tuple(frame.command_to_pilot(c) for c in scenario.mission)
    limit_s = options.time_limit_s if options.time_limit_s is not None else scenario.time_limit_s
    recording = Recording()
    outcome = _Outcome()
    link: dict[str, Any] = {}
    bar = ProgressBar(scenario.name, time_limit_s=limit_s, stream=options.progress)
    options.out_dir.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    view: ViewProcess | None = None
    bus_log: can.Listener | None = None
    try:
        with _log_to(options.out_dir / LOG_FILE), _rig(options, recording) as rig:
            view = open_view(
                scenario=scenario,
                rig=rig,
                out_dir=options.out_dir,
                facts=_facts(options),
                record_mcap=options.record_mcap,
                foxglove_port=options.foxglove_port,
                can_frames=options.drives == "rocky7",
            )
            if isinstance(rig, InProcessRig):
                (endpoint,) = rig.settings.pilot_listen
                print(
                    f"morca demo: zenoh on {endpoint}; watch with: morca telemetry -e {endpoint}",
                    file=options.progress or sys.stderr,
                    flush=True,
                )
            if options.record_bus is not None:
                bus_log = can.Logger(str(options.record_bus))
                rig.tap_can(bus_log)
            outcome.setup_wall_s = time.perf_counter() - started
            gcs = rig.gcs
            first_cycle, first_cpu = time.perf_counter(), rig.cpu_s()
            try:
                _fly(
                    rig=rig,
                    gcs=gcs,
                    mission=mission,
                    options=options,
                    limit_s=limit_s,
                    recording=recording,
                    outcome=outcome,
                    bar=bar,
                )
            finally:
                outcome.end_at_s = rig.sim_time_s
                outcome.wall_s = time.perf_counter() - first_cycle
                outcome.cpu_s = rig.cpu_s() - first_cpu
                bar.close()
                link = _link_summary(rig, gcs)
    except RigError as exc:
        outcome.end_reason, outcome.detail = "rig_error", str(exc)
    finally:
        finish_view(view)  # after the rig: it has taken in all the rig published
        if bus_log is not None:
            bus_log.stop()
    result = _write_outputs(
        options=options, recording=recording, outcome=outcome, link=link, frame=frame
    )
    return dataclasses.replace(result, view_stats=view.stats if view is not None else None)


def _facts(options: DemoOptions) -> dict[str, str]:
    """The recording's metadata beside its time base and Morca's version."""
    return {
        "scenario": options.scenario.name,
        "seed": str(options.scenario.seed),
        "speed_m_s": f"{options.speed_m_s:g}",
        "rate_hz": f"{options.rate_hz:g}",
        "source": "morca demo" + (" --processes" if options.processes else ""),
        "drives": options.drives,
        "rover": options.rover,
    }


def _rig(options: DemoOptions, recording: Recording) -> Rig:
    """The in-process rig, or with ``processes`` ``morca sim`` + ``morca pilot``; both
    signed, lockstep, stereo as the scenario says."""
    if not options.processes:
        return InProcessRig(
            InProcessSettings(
                scenario=options.scenario,
                rate_hz=options.rate_hz,
                latency_s=options.latency_s,
                drives=options.drives,
                rover=options.rover,
                pilot_overrides=options.pilot_overrides,
                pilot_listen=(options.zenoh_listen or free_zenoh_endpoint(),),
            ),
            recording,
        )
    return ProcessRig(
        ProcessSettings(
            scenario=options.scenario,
            rate_hz=options.rate_hz,
            latency_s=options.latency_s,
            pilot_overrides=options.pilot_overrides,
            scenario_file=options.scenario_file,
            seed=options.seed,
            log_dir=options.out_dir,
            drives=options.drives,
            rover=options.rover,
        ),
        recording,
    )


@contextmanager
def _log_to(path: Path) -> Iterator[None]:
    """Send the run's log records (the service's journal of events, warnings) to
    ``path`` for the duration, so that they do not break the progress bar."""
    root = logging.getLogger()
    handler = logging.FileHandler(path, mode="w", encoding="utf-8")
    handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s"))
    saved_level = root.level
    root.addHandler(handler)
    root.setLevel(min(saved_level, logging.INFO) if saved_level else logging.INFO)
    try:
        yield
    finally:
        root.removeHandler(handler)
        root.setLevel(saved_level)
        handler.close()


def _fly(
    *,
    rig: Rig,
    gcs: GroundStation,
    mission: tuple[Any, ...],
    options: DemoOptions,
    limit_s: float,
    recording: Recording,
    outcome: _Outcome,
    bar: ProgressBar,
) -> None:
    try:
        gcs.fly(mission, speed_m_s=options.speed_m_s)
        outcome.armed_at_s = rig.sim_time_s
        outcome.end_reason = _drive(
            rig=rig, gcs=gcs, items=len(mission), limit_s=limit_s, recording=recording, bar=bar
        )
        outcome.estimate_arrived = outcome.end_reason == MISSION_COMPLETE
        gcs.disarm()
    except GroundStationError as exc:
        if outcome.end_reason == "not_started":
            outcome.end_reason = "ground_station_error"
        outcome.detail = str(exc)
    except KeyboardInterrupt:
        outcome.end_reason = "interrupted"


def _drive(
    *,
    rig: Rig,
    gcs: GroundStation,
    items: int,
    limit_s: float,
    recording: Recording,
    bar: ProgressBar,
) -> str:
    """Cycle until an end condition (module docstring); returns its name."""
    last_item = items - 1
    seen_events = 0
    while True:
        gcs.step()
        sim_s = rig.sim_time_s
        pilot = recording.pilot[-1] if recording.pilot else None
        bar.update(sim_s=sim_s, distance_to_goal_m=pilot.distance_to_goal_m if pilot else None)
        if last_item in gcs.reached:
            return MISSION_COMPLETE
        for event in recording.events[seen_events:]:
            if event.spec in STOPPING_EVENTS:
                return event.kind
        seen_events = len(recording.events)
        if sim_s >= limit_s:
            return "time_limit"


def _link_summary(rig: Rig, gcs: GroundStation) -> dict[str, Any]:
    return {
        "mavlink_received_by_gcs": gcs.received,
        "mavlink_signed_by_vehicle": gcs.signed,
        "statustexts": len(gcs.texts),
        "items_reached": list(gcs.reached),
        **rig.link_summary(),
    }


def _write_outputs(
    *,
    options: DemoOptions,
    recording: Recording,
    outcome: _Outcome,
    link: dict[str, Any],
    frame: PilotFrame,
) -> DemoResult:
    scenario = options.scenario
    facts = RunFacts(
        scenario=scenario,
        speed_m_s=options.speed_m_s,
        rate_hz=options.rate_hz,
        latency_s=options.latency_s,
        estimate_arrived=outcome.estimate_arrived,
        end_reason=outcome.end_reason,
        armed_at_s=outcome.armed_at_s,
        end_at_s=outcome.end_at_s,
        wall_s=outcome.wall_s,
        cpu_s=outcome.cpu_s,
        setup_wall_s=outcome.setup_wall_s,
        geometry=ROVERS[options.rover].geometry,
        command_line=options.command_line,
        link=link,
    )
    report = build_report(recording, facts, frame)
    if outcome.detail:
        report["end_detail"] = outcome.detail
    out = options.out_dir
    out.mkdir(parents=True, exist_ok=True)
    report_path = out / REPORT_FILE
    report_path.write_text(json.dumps(_finite(report), indent=2, allow_nan=False) + "\n")
    track = Track.of(recording, frame)
    plot_path = out / PLOT_FILE
    plot_trajectory(
        track,
        scenario,
        report,
        plot_path,
        goal_xy=final_goal_xy(scenario.mission),
        goal_tolerance_m=goal_tolerance_m(scenario.mission),
        geometry=ROVERS[options.rover].geometry,
    )
    csv_path = out / CSV_FILE
    _write_csv(track, csv_path, rate_hz=options.rate_hz)
    return DemoResult(report, report_path, plot_path, csv_path)


def _write_csv(track: Track, path: Path, *, rate_hz: float) -> None:
    every = max(1, round(rate_hz / CSV_RATE_HZ))
    with path.open("w", newline="") as out:
        writer = csv.writer(out)
        writer.writerow(
            [
                "sim_time_s",
                "true_x_m",
                "true_y_m",
                "true_yaw_rad",
                "est_x_m",
                "est_y_m",
                "est_heading_rad",
                "odometer_m",
                "activity",
            ]
        )
        for i in range(0, len(track), every):
            writer.writerow(
                [
                    f"{track.time_s[i]:.3f}",
                    f"{track.true_xy[i, 0]:.4f}",
                    f"{track.true_xy[i, 1]:.4f}",
                    f"{track.true_yaw[i]:.5f}",
                    f"{track.est_xy[i, 0]:.4f}",
                    f"{track.est_xy[i, 1]:.4f}",
                    f"{track.est_heading[i]:.5f}",
                    f"{track.odometer_m[i]:.4f}",
                    track.activity[i] or "",
                ]
            )


def _finite(value: Any) -> Any:
    """JSON has no NaN or infinity: such numbers become null."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_finite(v) for v in value]
    return value


__all__ = ["DemoOptions", "DemoResult", "run_demo"]
