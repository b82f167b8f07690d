"""The service's own figures: telemetry throughput at 50 Hz in ``wall`` mode, and the
cycle time of ``PilotService.run_cycle`` in lockstep with the plant's time taken out.

More: ``docs/benchmarks.md`` (scripts.benches.bench_service).
"""

from __future__ import annotations

import statistics
import threading
import time
from collections.abc import Callable
from typing import Any

import zenoh

from gateway.config import ZenohSection
from gateway.cycle_clock import Tick
from gateway.runtime import PilotService
from gateway.zenoh_link import rover_key, session_config
from pilot.commands import MoveTo
from pilot.outputs import CycleOutput, Mode
from scripts.benches.figure import Figure
from vcan_sim.harness.in_process import InProcessRig, InProcessSettings
from vcan_sim.harness.rig import Clock, free_zenoh_endpoint
from vcan_sim.scenarios.reader import load_scenario

WALL_S = 8.0
WARMUP_CYCLES = 100  # 2 s: armed at cycle 25, driving well before the window opens
LOCKSTEP_CYCLES = 1500


def settings(clock: Clock, *, telemetry_rate_hz: float = 10.0, **rig: Any) -> InProcessSettings:
    """fig11 without stereo or signing; the service's zenoh on a free loopback endpoint."""
    return InProcessSettings(
        scenario=load_scenario("fig11"),
        clock=clock,
        stereo=False,
        signing=False,
        pilot_overrides=(
            f'zenoh.listen=["{free_zenoh_endpoint()}"]',
            f"zenoh.telemetry_rate_hz={telemetry_rate_hz}",
        ),
        **rig,
    )


def arm_at(cycle: int, service: PilotService) -> Callable[[Tick, CycleOutput], None]:
    """An ``on_cycle`` hook that loads a long MOVE_TO, selects AUTO and arms from ``cycle``
    on, until the pilot accepts (its nodes must be healthy), on the service's own thread,
    through the MAVLink model as a ground station would."""

    def hook(_tick: Tick, out: CycleOutput) -> None:
        tel = out.telemetry
        if tel.cycle < cycle or service.pilot.armed:
            return
        vehicle = service.vehicle
        if not service.pilot.mission:
            vehicle.load_mission([MoveTo(50.0, 0.0)])
            vehicle.set_mode(Mode.AUTO)
        armed = vehicle.arm(True)
        if not armed.accepted and tel.cycle > WARMUP_CYCLES // 2:
            raise RuntimeError(f"the pilot refused to arm: {armed.reason}")

    return hook


def telemetry_rate(telemetry_rate_hz: float) -> tuple[float, float, int]:
    """(published/s, received/s, overruns) in the window after warm-up, wall clock."""
    with InProcessRig(settings("wall", telemetry_rate_hz=telemetry_rate_hz)) as rig:
        service = rig.service
        endpoint = service.config.zenoh.listen[0]
        ground = zenoh.open(session_config(ZenohSection(listen=(), connect=(endpoint,))))
        received = [0]
        subscriber = ground.declare_subscriber(
            rover_key("rocky7", "**"), lambda _s: received.__setitem__(0, received[0] + 1)
        )
        marks: dict[str, Any] = {}
        arm = arm_at(25, service)
        window_cycles = round(WALL_S * 50)

        def on_cycle(tick: Tick, out: CycleOutput) -> None:
            arm(tick, out)
            if service.cycles == WARMUP_CYCLES - 1:
                marks["start"] = (time.perf_counter(), _published(service), received[0])
                marks["overruns"] = service.clock.overruns

        service.on_cycle = on_cycle
        first = service.cycles
        try:
            service.run(threading.Event(), max_cycles=first + WARMUP_CYCLES + window_cycles)
            end = (time.perf_counter(), _published(service), received[0])
        finally:
            subscriber.undeclare()
            ground.close()
    t0, published0, received0 = marks["start"]
    elapsed = end[0] - t0
    return (
        (end[1] - published0) / elapsed,
        (end[2] - received0) / elapsed,
        service.clock.overruns - marks["overruns"],
    )


def _published(service: PilotService) -> int:
    return service.zenoh.published if service.zenoh is not None else 0


def lockstep_cycle_ms() -> tuple[list[float], list[float]]:
    """(own ms, whole ms) of each lockstep cycle, the plant stepped in the same thread."""
    with InProcessRig(settings("lockstep", plant="caller")) as rig:
        plant, service = rig.plant, rig.service
        plant_s = [0.0]
        rover = service.rover
        send_sync, send_setpoints = rover.send_sync, rover.send_setpoints

        def stepped(send: Callable[..., Any]) -> Callable[..., Any]:
            def wrapper(*args: Any) -> Any:
                result = send(*args)
                t0 = time.perf_counter()
                plant.poll()
                plant_s[0] += time.perf_counter() - t0
                return result

            return wrapper

        rover.send_sync = stepped(send_sync)  # type: ignore[method-assign]  # bench probe
        rover.send_setpoints = stepped(send_setpoints)  # type: ignore[method-assign]  # probe
        service.on_cycle = arm_at(25, service)
        own, whole = [], []
        plant.poll()  # the NMT START
        for _ in range(LOCKSTEP_CYCLES):
            plant_s[0] = 0.0
            t0 = time.perf_counter()
            service.run_cycle()
            total = time.perf_counter() - t0
            whole.append(total * 1e3)
            own.append((total - plant_s[0]) * 1e3)
        if not service.pilot.armed:
            raise RuntimeError("the pilot did not drive during the benchmark")
    return own[WARMUP_CYCLES:], whole[WARMUP_CYCLES:]


def p99(values: list[float]) -> float:
    return statistics.quantiles(values, n=100)[98]


def run() -> list[Figure]:
    figures: list[Figure] = []
    for suffix, rate_hz in (("", 10.0), ("_at_cycle_rate", 50.0)):
        published, received, overruns = telemetry_rate(rate_hz)
        name = f"telemetry_msgs_per_s{suffix}"
        figures += [
            Figure(
                name,
                published,
                "msg/s",
                target=f"{rate_hz:g} Hz x 4 topics + events, no overrun at 50 Hz",
            ),
            Figure(f"{name}_received_per_s", received, "msg/s", target="= published"),
            Figure(f"{name}_overruns", float(overruns), "cycles", target="0"),
        ]
    own, whole = lockstep_cycle_ms()
    figures += [
        Figure(
            "service_cycle_ms_median",
            statistics.median(own),
            "ms",
            target="well under 20 ms (50 Hz)",
            baseline=statistics.median(whole),
            baseline_name="the whole lockstep cycle, plant included",
        ),
        Figure(
            "service_cycle_ms_p99",
            p99(own),
            "ms",
            target="under 20 ms",
            baseline=p99(whole),
            baseline_name="p99 of the whole lockstep cycle, plant included",
        ),
    ]
    return figures


if __name__ == "__main__":
    for figure in run():
        base = "" if figure.baseline is None else f"  (baseline {figure.baseline:.4g})"
        print(f"{figure.name:44} {figure.value:10.4g} {figure.unit}{base}")
