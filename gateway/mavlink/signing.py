"""MAVLink 2 message signing: the key file, the persisted timestamp, incoming checks.

Key file: 64 hexadecimal characters (the 32-byte secret), surrounding whitespace allowed,
mode 0600 or stricter (refused if group or others have any permission). MAVProxy's
``signing key PASSPHRASE`` uses SHA-256(PASSPHRASE) as the secret, so
``printf %s PASSPHRASE | sha256sum | cut -c1-64 > mavlink.key`` makes the matching file.

Timestamps count 10 µs since 2015-01-01T00:00:00Z (the MAVLink definition). The
endpoint's own timestamp starts at max(persisted, wall clock) and never goes backwards;
it is persisted, with the last timestamp seen on every incoming signed stream, in a
JSON state file written atomically (mode 0600): periodically, soon after any accepted
command that could move the rover, and on close. Persisting the streams makes a replay
of a message captured before a restart fail like any other replay.

Incoming checks follow the MAVLink signing specification with one deliberate
difference from pymavlink's own check: the signature is verified before the stream's
timestamp is recorded, so a forged packet carrying a huge timestamp cannot lock out the
genuine sender.
"""

from __future__ import annotations

import contextlib
import enum
import hashlib
import hmac
import json
import os
import stat
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

EPOCH_2015_S = 1_420_070_400
TICKS_PER_S = 100_000
NEW_STREAM_WINDOW_TICKS = 60 * TICKS_PER_S
"""A stream never seen before is accepted if at most one minute behind our timestamp."""

MAX_STREAMS = 256
_SIGNED_FLAG = 0x01
_SIGNATURE_BLOCK_LEN = 13


class SigningPolicy(enum.Enum):
    """How incoming messages must be signed.

    OFF: no signing, nothing is checked, nothing is signed.
    UNSIGNED_TELEMETRY: outgoing messages are signed; anyone may watch (telemetry,
    parameter reads, mission download) but every message that could move the rover
    must carry a good signature.
    REQUIRED: every incoming message must carry a good signature; others are dropped,
    except that a refused command is still answered (DENIED) so the operator knows.
    """

    OFF = "off"
    UNSIGNED_TELEMETRY = "unsigned-telemetry"
    REQUIRED = "required"


class Verdict(enum.Enum):
    """The result of checking one incoming packet."""

    GOOD = "good"
    UNSIGNED = "unsigned"
    BAD_SIGNATURE = "bad signature"
    REPLAYED = "replayed"
    """Good signature but a timestamp not newer than the stream's last (or too old)."""


class SigningError(Exception):
    """The key file or the state file cannot be used; the message says which and why."""


def load_key(path: Path) -> bytes:
    """The 32-byte secret from the key file at ``path`` (format in the module doc)."""
    try:
        info = path.stat()
    except OSError as exc:
        raise SigningError(f"signing key file {str(path)!r}: {exc.strerror}") from exc
    if not stat.S_ISREG(info.st_mode):
        raise SigningError(f"signing key file {str(path)!r} is not a regular file")
    if info.st_mode & (stat.S_IRWXG | stat.S_IRWXO):
        raise SigningError(
            f"signing key file {str(path)!r} has mode {stat.S_IMODE(info.st_mode):04o};"
            " it must not be accessible by group or others (chmod 600)"
        )
    expected = (
        f"signing key file {str(path)!r}: expected 64 hexadecimal characters"
        " (a 32-byte key), e.g. from `openssl rand -hex 32`"
    )
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise SigningError(f"signing key file {str(path)!r}: cannot read: {exc.strerror}") from exc
    try:
        text = raw.decode("ascii").strip()
    except UnicodeDecodeError:
        raise SigningError(f"{expected}; it holds {len(raw)} bytes of binary data") from None
    try:
        key = bytes.fromhex(text)
    except ValueError:
        key = b""
    if len(key) != 32 or len(text) != 64:
        raise SigningError(expected)
    return key


def wall_to_ticks(wall_s: float) -> int:
    """Unix time in seconds -> MAVLink signing timestamp (10 µs since 2015)."""
    return max(0, int((wall_s - EPOCH_2015_S) * TICKS_PER_S))


StreamKey = tuple[int, int, int]
"""(link id, source system, source component) of an incoming signed stream."""


@dataclass
class _State:
    timestamp: int
    streams: dict[StreamKey, int]


def _read_state(path: Path) -> _State:
    if not path.exists():
        return _State(0, {})
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        streams = {
            (int(link), int(system), int(component)): int(ts)
            for link, system, component, ts in data["streams"]
        }
        return _State(int(data["timestamp"]), streams)
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise SigningError(
            f"signing state file {str(path)!r} is unreadable ({exc}); it protects against"
            " replays across restarts: fix or remove it deliberately"
        ) from exc


def _write_state(path: Path, state: _State) -> None:
    newest = sorted(state.streams.items(), key=lambda kv: kv[1], reverse=True)[:MAX_STREAMS]
    body = {
        "timestamp": state.timestamp,
        "streams": [[*key, ts] for key, ts in newest],
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            json.dump(body, f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


class Signing:
    """Signing for one link: checks incoming packets, signs outgoing ones.

    Outgoing signing is pymavlink's: ``attach(mav)`` gives a ``MAVLink`` encoder the key
    and this object's timestamp (pymavlink adds one per signed message). The timestamp
    lives in that encoder, so there is one counter for both directions.
    """

    def __init__(
        self,
        key: bytes,
        *,
        state_path: Path,
        link_id: int = 0,
        wall_clock_s: Callable[[], float],
    ) -> None:
        if len(key) != 32:
            raise SigningError("a MAVLink signing key is 32 bytes")
        self._key = key
        self._state_path = state_path
        self._link_id = link_id
        self._wall_clock_s = wall_clock_s
        state = _read_state(state_path)
        self._streams = state.streams
        self._initial_timestamp = max(state.timestamp, wall_to_ticks(wall_clock_s()))
        self._signing: Any = None
        self._saved: tuple[int, int] | None = None

    def attach(self, mav: Any) -> None:
        """Make ``mav`` (a pymavlink ``MAVLink``) sign what it sends with this key."""
        mav.signing.secret_key = self._key
        mav.signing.link_id = self._link_id
        mav.signing.sign_outgoing = True
        mav.signing.timestamp = self._initial_timestamp
        self._signing = mav.signing

    @property
    def timestamp(self) -> int:
        """Our current signing timestamp (10 µs ticks since 2015)."""
        return int(self._signing.timestamp) if self._signing else self._initial_timestamp

    def _raise_timestamp(self, ticks: int) -> None:
        if self._signing is None:
            self._initial_timestamp = max(self._initial_timestamp, ticks)
        elif ticks > self._signing.timestamp:
            self._signing.timestamp = ticks

    def advance(self) -> None:
        """Bring our timestamp up to the wall clock (it never goes backwards)."""
        self._raise_timestamp(wall_to_ticks(self._wall_clock_s()))

    def check(self, packet: bytes | bytearray, src_system: int, src_component: int) -> Verdict:
        """Check one complete incoming packet (header to signature)."""
        if len(packet) < 12 or packet[0] != 0xFD or not packet[2] & _SIGNED_FLAG:
            return Verdict.UNSIGNED
        if len(packet) < 10 + 2 + _SIGNATURE_BLOCK_LEN:
            return Verdict.BAD_SIGNATURE
        link_id = packet[-13]
        ts = int.from_bytes(packet[-12:-6], "little")
        expected = hashlib.sha256(self._key + bytes(packet[:-6])).digest()[:6]
        if not hmac.compare_digest(expected, bytes(packet[-6:])):
            return Verdict.BAD_SIGNATURE
        key = (link_id, src_system, src_component)
        last = self._streams.get(key)
        if last is not None and ts <= last:
            return Verdict.REPLAYED
        if last is None and ts + NEW_STREAM_WINDOW_TICKS < self.timestamp:
            return Verdict.REPLAYED
        self._streams[key] = ts
        self._raise_timestamp(ts)
        return Verdict.GOOD

    def save(self) -> None:
        """Persist the timestamp and the streams (atomically); no-op if unchanged."""
        marker = (self.timestamp, hash(frozenset(self._streams.items())))
        if marker == self._saved:
            return
        try:
            _write_state(self._state_path, _State(self.timestamp, dict(self._streams)))
        except OSError as exc:
            raise SigningError(
                f"signing state file {str(self._state_path)!r}: cannot write: {exc}"
            ) from exc
        self._saved = marker
