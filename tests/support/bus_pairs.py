"""Bus pairs for the driver contract: the pilot's bus and somewhere to run the nodes.

A ``BusPair`` is what ``DriverContract`` needs from a backend: ``pilot`` (a python-can
bus the RoverBus under test uses) and ``nodes`` (starts the fake nodes of
``vcan_sim.harness.responder`` on the other end of that bus, in a thread or a process).

- ``thread_bus_pair(config)``: two buses of the same configuration in this process, the
  nodes in a thread (``virtual``; ``socketcan`` on vcan0, where two sockets see each
  other's frames).
- ``netns_udp_bus_pair(netns)``: ``udp_multicast`` with the nodes in a second process;
  both ends live in a private network namespace (``vcan_sim.harness.netns.PrivateNetns``)
  created for the test.
"""

from __future__ import annotations

import contextlib
import subprocess
import sys
import threading
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Protocol

import can

from drivers.bus_config import UDP_MULTICAST_GROUP, BusConfig, open_bus
from drivers.codec import Codec
from vcan_sim.harness.netns import PrivateNetns
from vcan_sim.harness.responder import ResponderSpec, serve

ROOT = Path(__file__).resolve().parents[2]


class NodeSide(Protocol):
    def start(self, spec: ResponderSpec) -> None: ...

    def stop(self) -> None: ...


@dataclass
class BusPair:
    pilot: can.BusABC
    nodes: NodeSide


class ThreadNodes:
    """The fake nodes in a thread of this process, on their own bus."""

    def __init__(self, bus: can.BusABC, codec: Codec) -> None:
        self._bus = bus
        self._codec = codec
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self, spec: ResponderSpec) -> None:
        if self._thread is not None:
            raise RuntimeError("nodes already started")
        self._thread = threading.Thread(
            target=serve,
            args=(self._bus, spec, self._stop),
            kwargs={"codec": self._codec},
            name="fake-nodes",
        )
        self._thread.start()

    def stop(self) -> None:
        if self._thread is not None:
            self._stop.set()
            self._thread.join(timeout=10)
            self._thread = None


@contextlib.contextmanager
def thread_bus_pair(config: BusConfig, *, codec: Codec | None = None) -> Iterator[BusPair]:
    """Pilot bus and node bus, both ``config``; nodes in a thread."""
    pilot = open_bus(config)
    node_bus = open_bus(config)
    nodes = ThreadNodes(node_bus, codec or Codec.load())
    try:
        yield BusPair(pilot, nodes)
    finally:
        nodes.stop()
        node_bus.shutdown()
        pilot.shutdown()


class ProcessNodes:
    """The fake nodes in a child process inside ``netns``, on ``bus_text``."""

    def __init__(self, netns: PrivateNetns, bus_text: str) -> None:
        self._netns = netns
        self._bus_text = bus_text
        self._process: subprocess.Popen[str] | None = None

    def start(self, spec: ResponderSpec) -> None:
        if self._process is not None:
            raise RuntimeError("nodes already started")
        argv = [sys.executable, "-m", "vcan_sim.harness.responder", "--bus", self._bus_text]
        self._process = subprocess.Popen(
            self._netns.command([*argv, "--spec", spec.to_json()]),
            cwd=ROOT,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        stdout: IO[str] | None = self._process.stdout
        assert stdout is not None
        line = stdout.readline().strip()
        if line != "ready":
            self.stop()
            raise RuntimeError(f"fake nodes did not start: {line!r}")

    def stop(self) -> None:
        process, self._process = self._process, None
        if process is None:
            return
        try:  # communicate() closes the child's stdin: its signal to stop
            _, stderr = process.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            process.kill()
            _, stderr = process.communicate()
        if process.returncode != 0:
            raise RuntimeError(f"fake nodes exited with {process.returncode}: {stderr}")


@contextlib.contextmanager
def netns_udp_bus_pair(netns: PrivateNetns) -> Iterator[BusPair]:
    """The pilot's ``udp_multicast`` bus in ``netns``; the nodes in a process there."""
    text = f"udp_multicast:{UDP_MULTICAST_GROUP}"
    with netns.entered():
        pilot = open_bus(BusConfig.parse(text))
    nodes = ProcessNodes(netns, text)
    try:
        yield BusPair(pilot, nodes)
    finally:
        try:
            nodes.stop()
        finally:
            pilot.shutdown()
