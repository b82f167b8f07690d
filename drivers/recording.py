"""Recording the bus to a candump log (``candump -L`` format) with python-can's writer.

>>> import tempfile, pathlib
>>> path = pathlib.Path(tempfile.mkdtemp()) / "bus.log"
>>> recording = open_recording(path)
>>> import can; recording.on_message_received(can.Message(arbitration_id=0x80, data=b"\\x05",
...     is_extended_id=False, timestamp=1.0))
>>> recording.stop(); path.read_text()
'(1.000000) can0 080#05 R\\n'

Attach it with ``RoverBus.add_listener`` (sees every frame received and sent) or to a
``can.Notifier``; ``cantools decode dbc/rocky7.dbc < bus.log`` decodes the file, and
``can.LogReader`` / ``canplayer`` replay it.
"""

from __future__ import annotations

from pathlib import Path

import can

DEFAULT_CHANNEL = "can0"


def open_recording(
    path: Path, *, channel: str = DEFAULT_CHANNEL, append: bool = False
) -> can.CanutilsLogWriter:
    """A ``CanutilsLogWriter`` on ``path``; ``channel`` names frames that carry none.

    The caller calls ``stop()`` to flush and close the file.
    """
    return can.CanutilsLogWriter(path, channel=channel, append=append)
