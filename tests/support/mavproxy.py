"""Stock MAVProxy as a process driven through its standard input, as a user types."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path


def mavproxy() -> str:
    """The stock ``mavproxy.py`` to run (see the module docstring)."""
    beside = Path(sys.executable).with_name("mavproxy.py")
    found = (
        os.environ.get("MORCA_MAVPROXY")
        or (str(beside) if beside.exists() else None)
        or shutil.which("mavproxy.py")
    )
    assert found, "MAVProxy is not installed: pip install -c constraints.txt -e '.[test]'"
    return found


class MavProxy:
    """A MAVProxy process whose printed lines are collected by a reader thread."""

    def __init__(
        self,
        executable: str,
        port: int,
        cwd: Path,
        *,
        modules: str = "wp,mode,arm,signing",
        wrap: Callable[[list[str]], list[str]] = list,
    ) -> None:
        """``wrap`` turns the command into the one to run (e.g. inside a namespace)."""
        self.process = subprocess.Popen(
            wrap(
                [
                    executable,
                    f"--master=udpout:127.0.0.1:{port}",
                    "--nowait",
                    "--no-state",
                    f"--default-modules={modules}",
                ]
            ),
            cwd=cwd,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )
        self.lines: list[str] = []
        self._lock = threading.Lock()
        self._reader = threading.Thread(target=self._read, name="mavproxy-reader")
        self._reader.start()

    def _read(self) -> None:
        assert self.process.stdout is not None
        for line in self.process.stdout:
            with self._lock:
                self.lines.append(line.rstrip())

    def send(self, command: str) -> None:
        assert self.process.stdin is not None
        self.process.stdin.write(command + "\n")
        self.process.stdin.flush()

    def wait_for(self, text: str, *, after: int = 0, timeout_s: float = 60.0) -> int:
        """Index of the first printed line from ``after`` on containing ``text``."""
        deadline = time.monotonic() + timeout_s
        while True:
            with self._lock:
                for i in range(after, len(self.lines)):
                    if text in self.lines[i]:
                        return i
            assert self.process.poll() is None, "MAVProxy exited:\n" + "\n".join(self.lines)
            assert time.monotonic() < deadline, f"MAVProxy never printed {text!r}:\n" + "\n".join(
                self.lines[-40:]
            )
            threading.Event().wait(0.02)

    def command(self, command: str, answer: str) -> int:
        mark = len(self.lines)
        self.send(command)
        return self.wait_for(answer, after=mark)

    def close(self) -> None:
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        self._reader.join(timeout=10)
        if self.process.stdin is not None:
            self.process.stdin.close()
