"""Applying a fault plan: the scenario's ``[[faults]]`` entries (``FaultSpec``) plus any
given on the command line, each active for ``start_s <= t < end_s`` of sim time.

More: ``docs/plant.md`` (vcan_sim.plant.faults).
"""

from __future__ import annotations

import heapq
import itertools
from collections import Counter
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import can
import numpy as np

from drivers.codec import Codec
from vcan_sim.plant.ecus.rover_nodes import AnyRoverNodes
from vcan_sim.scenarios.model import FRAME_FAULTS, FaultKind, FaultSpec

AXES = {"x": 0, "y": 1, "z": 2}


@dataclass(frozen=True, slots=True)
class Release:
    """A frame to put on the wire (or hand to the nodes) at sim time ``at_s``."""

    at_s: float
    message: can.Message


class FrameFaults:
    """The frame faults of a plan, applied to one frame at a time; counts what it did."""

    def __init__(
        self,
        specs: Iterable[FaultSpec],
        *,
        codec: Codec,
        rng: np.random.Generator,
        owners: Mapping[int, tuple[str, str]] | None = None,
    ):
        self._specs = tuple(s for s in specs if s.kind in FRAME_FAULTS)
        self._codec = codec
        self._owners = dict(owners or {})
        """CANopen ids (CiA 402 drives) -> (the node that sends or receives them, the
        frame's name)."""
        self._rng = rng
        self.applied: Counter[str] = Counter()
        """How many frames each fault kind acted on (``drop_frames`` → 12, …)."""

    def __bool__(self) -> bool:
        return bool(self._specs)

    def _matches(self, spec: FaultSpec, msg: can.Message) -> bool:
        owner = self._owners.get(msg.arbitration_id)
        if owner is not None:
            return spec.target in owner
        info = self._codec.info_by_id(msg.arbitration_id)
        if info is None:
            return False
        return spec.target in (info.name, info.node, info.sender)

    def apply(self, msg: can.Message, *, now_s: float) -> list[Release]:
        """What becomes of ``msg`` sent or received at ``now_s``: zero, one or more frames."""
        out = [Release(now_s, msg)]
        for spec in self._specs:
            if not spec.active_at(now_s) or not self._matches(spec, msg):
                continue
            if spec.probability < 1.0 and self._rng.random() >= spec.probability:
                continue
            self.applied[spec.kind.value] += 1
            if spec.kind is FaultKind.DROP_FRAMES:
                return []
            if spec.kind is FaultKind.DELAY_FRAMES:
                delay_s = spec.delay_s or 0.0
                out = [Release(r.at_s + delay_s, r.message) for r in out]
            elif spec.kind is FaultKind.DUPLICATE_FRAMES:
                out = [r for r in out for _ in range(2)]
            elif spec.kind is FaultKind.CORRUPT_FRAMES:
                out = [Release(r.at_s, self._corrupt(r.message)) for r in out]
        return out

    def _corrupt(self, msg: can.Message) -> can.Message:
        bit = int(self._rng.integers(8 * len(msg.data))) if msg.data else 0
        return self._codec.corrupted(msg, bit_index=bit) if msg.data else msg


class DelayLine:
    """Frames held back by ``delay_frames``, released in time order (FIFO on ties)."""

    def __init__(self) -> None:
        self._heap: list[tuple[float, int, can.Message]] = []
        self._order = itertools.count()

    def __len__(self) -> int:
        return len(self._heap)

    def push(self, release: Release) -> None:
        heapq.heappush(self._heap, (release.at_s, next(self._order), release.message))

    def due(self, now_s: float) -> list[can.Message]:
        """Pop every frame whose time has come by ``now_s``."""
        out: list[can.Message] = []
        while self._heap and self._heap[0][0] <= now_s + 1e-9:
            out.append(heapq.heappop(self._heap)[2])
        return out


class NodeFaults:
    """The node faults of a plan, applied to the emulated electronics at each cycle."""

    def __init__(self, specs: Iterable[FaultSpec]) -> None:
        self._specs = tuple(s for s in specs if s.kind not in FRAME_FAULTS)

    def apply(self, nodes: AnyRoverNodes, *, now_s: float) -> None:
        """Set every node's fault hooks to what the plan says at ``now_s``."""
        active = [s for s in self._specs if s.active_at(now_s)]

        def targets(kind: FaultKind) -> set[str]:
            return {s.target for s in active if s.kind is kind}

        dead = targets(FaultKind.DEAD_NODE)
        for node in nodes:
            node.dead = node.name in dead
        stuck = targets(FaultKind.STUCK_ENCODER)
        for wheel in nodes.wheels:
            wheel.encoder.stuck = wheel.name in stuck
            wheel.thermal.extra_heat_w = sum(
                s.extra_heat_w or 0.0
                for s in active
                if s.kind is FaultKind.OVERHEAT and s.target == wheel.name
            )
        jammed = targets(FaultKind.JAMMED_STEERING)
        for steer in nodes.steering:
            if steer.name in jammed:
                steer.jam()
            else:
                steer.unjam()
        step = [0.0, 0.0, 0.0]
        for s in active:
            if s.kind is FaultKind.GYRO_BIAS_STEP and s.target == nodes.imu.name:
                step[AXES[s.axis or "z"]] += s.step_rad_s or 0.0
        nodes.imu.gyro.bias_step_rad_s = (step[0], step[1], step[2])


class FaultPlan:
    """A whole plan: frame faults on the bus edge and node faults in the electronics."""

    def __init__(
        self,
        specs: Sequence[FaultSpec],
        *,
        codec: Codec,
        rng: np.random.Generator,
        owners: Mapping[int, tuple[str, str]] | None = None,
    ) -> None:
        self.specs = tuple(specs)
        self.frames = FrameFaults(self.specs, codec=codec, rng=rng, owners=owners)
        self.nodes = NodeFaults(self.specs)
