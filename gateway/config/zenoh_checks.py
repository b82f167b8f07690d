"""The zenoh side of the checks: the zenoh configuration file as zenoh sees it, and the
endpoints the configuration accepts."""

from __future__ import annotations

import json
import re
import stat
from pathlib import Path

import zenoh

_ZENOH_ERROR_LOCATION = re.compile(r"\s*at \S+\.rs:\d+\.?")


def _zenoh_reason(exc: Exception) -> str:
    """A zenoh error on one line, without the Rust source locations it appends."""
    return " ".join(_ZENOH_ERROR_LOCATION.sub("", str(exc)).split()) or type(exc).__name__


def _secret_file_problem(what: str, path: str) -> str | None:
    """Why the file at ``path`` holding secrets is unfit (None if it is fine)."""
    try:
        info = Path(path).stat()
    except OSError as exc:
        return f"{what} {path!r}: {exc.strerror}"
    if not stat.S_ISREG(info.st_mode):
        return f"{what} {path!r} is not a regular file"
    if info.st_mode & (stat.S_IRWXG | stat.S_IRWXO):
        return (
            f"{what} {path!r} has mode {stat.S_IMODE(info.st_mode):04o}; it holds passwords "
            "and must not be accessible by group or others (chmod 600)"
        )
    return None


def check_zenoh_file(path: str, *, name: str = "zenoh.config_file") -> list[str]:
    """Problems with the zenoh configuration file at ``path``, as zenoh itself sees them,
    each a line starting with ``name`` (the key or option that named the file).

    The file is parsed by zenoh, the files holding passwords are checked like the MAVLink
    key, and an isolated session (no endpoints, no scouting) is opened and closed once, so
    what zenoh would refuse only at start (an incomplete access-control block, a missing
    password dictionary) is reported now.
    """
    try:
        Path(path).read_bytes()
    except OSError as exc:
        return [f"{name}: cannot read zenoh configuration {path!r}: {exc.strerror}"]
    try:
        conf = zenoh.Config.from_file(path)
    except zenoh.ZError as exc:
        return [f"{name}: {path!r} is not a valid zenoh configuration: {_zenoh_reason(exc)}"]
    problems = []
    usrpwd = json.loads(conf.get_json("transport/auth/usrpwd"))
    if usrpwd.get("password") is not None and (
        problem := _secret_file_problem("zenoh configuration", path)
    ):
        problems.append(f"{name}: {problem}")
    dictionary = usrpwd.get("dictionary_file")
    if dictionary is not None and (
        problem := _secret_file_problem("zenoh password dictionary", dictionary)
    ):
        problems.append(f"{name}: {problem}")
    if problems:
        return problems
    for key, value in (
        ("mode", '"peer"'),
        ("listen/endpoints", "[]"),
        ("connect/endpoints", "[]"),
        ("scouting/multicast/enabled", "false"),
        ("scouting/gossip/enabled", "false"),
    ):
        conf.insert_json5(key, value)
    try:
        zenoh.open(conf).close()
    except zenoh.ZError as exc:
        return [f"{name}: zenoh refuses {path!r}: {_zenoh_reason(exc)}"]
    return []


_ZENOH_ENDPOINT = re.compile(r"^(tcp|udp|tls|quic|ws|unixsock-stream)/\S+$")


def is_zenoh_endpoint(text: str) -> bool:
    """Whether ``text`` is a zenoh endpoint as the configuration accepts them
    (``tcp/127.0.0.1:7447``, ``udp/…``, ``unixsock-stream/…``)."""
    return _ZENOH_ENDPOINT.match(text) is not None
