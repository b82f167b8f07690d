"""The stereo pair rendered in two processes beside the plant, one camera each.

More: ``docs/plant.md`` (vcan_sim.plant.render_workers).
"""

from __future__ import annotations

import contextlib
import logging
import os
import queue
import socket
import subprocess
import sys
import threading
from collections.abc import Callable
from multiprocessing.connection import Connection
from pathlib import Path

import numpy as np
import numpy.typing as npt
import pybullet as pb

from pilot.stereo_frame import StereoFrame
from vcan_sim.plant.cameras import StereoCameras
from vcan_sim.plant.params import RoverParams
from vcan_sim.plant.rover_model import StereoViews
from vcan_sim.plant.terrain import Terrain
from vcan_sim.scenarios.model import Scenario

LOG = logging.getLogger(__name__)

START_TIMEOUT_S = 120.0
"""A worker imports pybullet and builds the terrain (~2 s here; slow disks, big maps)."""
STOP_TIMEOUT_S = 5.0
RENDER_TIMEOUT_S = 30.0
"""A camera answers in ~20 ms; one silent this long is stuck and counts as failed (so
that stopping the plant, which waits for the frames in flight, is bounded)."""
EYES = ("left", "right")

MakeFrame = Callable[..., StereoFrame]
"""``StereoCameras.frame`` of the plant's rover: keywords ``cycle``, ``stamp_s``, ``left``,
``right``."""


class RenderWorkerError(RuntimeError):
    """A render worker failed: the frames must be drawn elsewhere."""


def _serve(conn: Connection) -> None:
    """A worker: one camera of the pair, for as long as the plant sends views."""
    scenario, params = conn.recv()
    client = pb.connect(pb.DIRECT)
    try:
        terrain = Terrain.build(
            client, scenario, contact=params.contact, render=params.terrain_render
        )
        rig = StereoCameras(client, params.camera)
        conn.send("ready")
        while (request := conn.recv()) is not None:
            view_centre, view = request
            terrain.prepare_view(*view_centre)
            conn.send_bytes(rig.render_eye(view).tobytes())
    except (EOFError, KeyboardInterrupt):  # the plant is gone or stopping
        return
    finally:
        pb.disconnect(physicsClientId=client)


def main(argv: list[str] | None = None) -> int:
    """``python -m vcan_sim.plant.render_workers FD``: serve the plant on socket ``FD``."""
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1 or not args[0].isdigit():
        print(
            "usage: python -m vcan_sim.plant.render_workers FD (started by the plant)",
            file=sys.stderr,
        )
        return 2
    with Connection(int(args[0])) as conn:
        _serve(conn)
    return 0


def _same_code_env() -> dict[str, str]:
    """This environment, with the folder this package was imported from first on the
    worker's path, so that it runs this very code whatever its working directory."""
    root = str(Path(__file__).resolve().parents[1])
    path = os.environ.get("PYTHONPATH")
    return {**os.environ, "PYTHONPATH": root if not path else f"{root}{os.pathsep}{path}"}


class RenderWorkers:
    """Two render processes and the thread that collects their images (module doc)."""

    def __init__(
        self,
        scenario: Scenario,
        params: RoverParams,
        *,
        make_frame: MakeFrame,
        deliver: Callable[[StereoFrame], None],
    ) -> None:
        self._shape = (params.camera.height_px, params.camera.width_px)
        self._make_frame = make_frame
        self._deliver = deliver
        self._requests: queue.Queue[tuple[int, float] | None] = queue.Queue()
        self._failed: str | None = None
        self._conns: list[Connection] = []
        self._procs: list[subprocess.Popen[bytes]] = []
        try:
            for _ in EYES:
                ours, theirs = socket.socketpair()
                with ours, theirs:
                    # A command line of its own rather than multiprocessing's spawn, which
                    # would import the parent's __main__ again (a script without a
                    # ``__name__`` guard would start a plant of its own).
                    self._procs.append(
                        subprocess.Popen(
                            [sys.executable, "-m", __name__, str(theirs.fileno())],
                            pass_fds=[theirs.fileno()],
                            stdin=subprocess.DEVNULL,
                            env=_same_code_env(),
                        )
                    )
                    self._conns.append(Connection(os.dup(ours.fileno())))
                self._conns[-1].send((scenario, params))
            for eye, conn in zip(EYES, self._conns, strict=True):
                if not conn.poll(START_TIMEOUT_S) or conn.recv() != "ready":
                    raise RenderWorkerError(f"the {eye} camera's render worker did not start")
        except (EOFError, OSError) as exc:
            self._stop_workers()
            raise RenderWorkerError(f"a render worker did not start: {exc}") from exc
        except BaseException:
            self._stop_workers()
            raise
        self._thread = threading.Thread(target=self._collect, name="plant-stereo", daemon=True)
        self._thread.start()

    @property
    def failed(self) -> str | None:
        """Why the workers are no longer used (None while they work)."""
        return self._failed

    @property
    def pids(self) -> tuple[int, ...]:
        """The workers' process ids (left camera first)."""
        return tuple(proc.pid for proc in self._procs)

    def alive(self) -> bool:
        """Whether every worker process still runs."""
        return all(proc.poll() is None for proc in self._procs)

    def submit(self, *, cycle: int, stamp_s: float, views: StereoViews) -> None:
        """Render the pair of ``views``; it is delivered when both images are back.

        Raises ``RenderWorkerError`` when a worker has failed or exited (checked before
        sending, so the caller can still draw this frame itself: only a worker that dies
        while it draws loses the frame in hand)."""
        if self._failed is None and not self.alive():
            self._fail("a render worker exited")
        if self._failed is not None:
            raise RenderWorkerError(self._failed)
        try:
            for conn, view in zip(self._conns, (views.left, views.right), strict=True):
                conn.send((views.view_centre, view))
        except OSError as exc:
            self._fail(f"a render worker is gone ({exc})")
            raise RenderWorkerError(self._failed) from exc
        self._requests.put((cycle, stamp_s))

    def close(self) -> None:
        """Deliver the frames in flight, then stop the workers (idempotent)."""
        if self._thread.is_alive():
            self._requests.put(None)
            self._thread.join()
        self._stop_workers()

    def _collect(self) -> None:
        while (request := self._requests.get()) is not None:
            if self._failed is not None:
                continue
            cycle, stamp_s = request
            try:
                left, right = (self._image(conn) for conn in self._conns)
            except (EOFError, OSError) as exc:
                self._fail(f"a render worker failed ({exc}); frame of SYNC {cycle} lost")
                continue
            try:
                frame = self._make_frame(cycle=cycle, stamp_s=stamp_s, left=left, right=right)
                self._deliver(frame)
            except Exception:
                LOG.exception("plant: could not deliver the stereo frame of SYNC %d", cycle)

    def _image(self, conn: Connection) -> npt.NDArray[np.uint8]:
        if not conn.poll(RENDER_TIMEOUT_S):
            raise TimeoutError(f"no image within {RENDER_TIMEOUT_S:g} s")
        data = conn.recv_bytes()
        return np.frombuffer(data, dtype=np.uint8).reshape(self._shape).copy()

    def _fail(self, why: str) -> None:
        if self._failed is None:
            self._failed = why
            LOG.error("plant: stereo render workers: %s; the plant renders itself", why)

    def _stop_workers(self) -> None:
        for conn in self._conns:
            with contextlib.suppress(OSError):
                conn.send(None)
        for proc in self._procs:
            try:
                proc.wait(STOP_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        for conn in self._conns:
            conn.close()
        self._conns.clear()
        self._procs.clear()


if __name__ == "__main__":
    sys.exit(main())
