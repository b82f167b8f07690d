"""Which python-can bus to open, from configuration, and opening it.

The wire abstraction is python-can's own ``can.BusABC`` (``virtual``, ``socketcan``,
``udp_multicast``, or any other backend python-can knows); Morca writes no bus class.

A bus is named by a mapping (the ``[can]`` table of the service configuration) or by a
compact string ``INTERFACE:CHANNEL[,KEY=VALUE...]``:

>>> BusConfig.parse("socketcan:vcan0")
BusConfig(interface='socketcan', channel='vcan0', bitrate_bit_s=1000000, options={})
>>> BusConfig.parse("udp_multicast:239.74.163.2,port=43114").options
{'port': 43114}

``udp_multicast`` sends real IP multicast: it is refused where the network namespace has
any interface but loopback (it would leave the machine), unless the option
``allow_external_multicast=true`` says this is intended.
"""

from __future__ import annotations

import argparse
import errno
import socket
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import can

DEFAULT_BITRATE_BIT_S = 1_000_000
UDP_MULTICAST_GROUP = "239.74.163.2"
"""The IPv4 group Morca uses for ``udp_multicast`` (inside a private network namespace)."""

_GUARD_OPTION = "allow_external_multicast"


class BusConfigError(ValueError):
    """A bus configuration that cannot be opened, with the reason in the message."""


def _parse_value(text: str) -> str | int | float | bool:
    lowered = text.lower()
    if lowered in ("true", "yes", "on"):
        return True
    if lowered in ("false", "no", "off"):
        return False
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def known_interfaces() -> tuple[str, ...]:
    """Interface names python-can accepts (``virtual``, ``socketcan``, ...), sorted."""
    return tuple(sorted(can.interfaces.VALID_INTERFACES))


@dataclass(frozen=True, slots=True)
class BusConfig:
    """A python-can bus: ``interface``, ``channel``, bit rate (bit/s) and extra options.

    ``options`` are keyword arguments passed unchanged to ``can.Bus`` (for example
    ``port`` for ``udp_multicast`` or ``receive_own_messages``).
    """

    interface: str
    channel: str
    bitrate_bit_s: int = DEFAULT_BITRATE_BIT_S
    options: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.interface not in can.interfaces.VALID_INTERFACES:
            raise BusConfigError(
                f"unknown CAN interface {self.interface!r}; python-can knows: "
                + ", ".join(known_interfaces())
            )
        if not self.channel:
            raise BusConfigError(f"CAN interface {self.interface!r} needs a channel")
        if not 10_000 <= self.bitrate_bit_s <= 1_000_000:
            raise BusConfigError(
                f"CAN bit rate {self.bitrate_bit_s} bit/s is outside 10000..1000000"
            )
        for reserved in ("interface", "channel", "bitrate", "bustype"):
            if reserved in self.options:
                raise BusConfigError(f"option {reserved!r} is a field of its own, not an option")

    @classmethod
    def parse(cls, text: str) -> BusConfig:
        """Read ``INTERFACE:CHANNEL[,KEY=VALUE...]``; ``bitrate=`` sets the bit rate."""
        interface, sep, rest = text.strip().partition(":")
        if not sep or not rest:
            raise BusConfigError(
                f"bus {text!r}: expected INTERFACE:CHANNEL, e.g. virtual:morca0 or socketcan:vcan0"
            )
        channel, *pairs = rest.split(",")
        options: dict[str, Any] = {}
        for pair in pairs:
            key, eq, value = pair.partition("=")
            if not eq or not key:
                raise BusConfigError(f"bus {text!r}: option {pair!r} is not KEY=VALUE")
            options[key.strip()] = _parse_value(value.strip())
        bitrate = options.pop("bitrate", DEFAULT_BITRATE_BIT_S)
        if not isinstance(bitrate, int) or isinstance(bitrate, bool):
            raise BusConfigError(f"bus {text!r}: bitrate must be an integer in bit/s")
        return cls(interface.strip(), channel.strip(), bitrate, options)

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any]) -> BusConfig:
        """Read ``{"interface", "channel", "bitrate"?, "options"?}`` (a config table)."""
        unknown = set(data) - {"interface", "channel", "bitrate", "options"}
        if unknown:
            raise BusConfigError(f"unknown CAN bus keys: {', '.join(sorted(unknown))}")
        for key in ("interface", "channel"):
            if not isinstance(data.get(key), str):
                raise BusConfigError(f"CAN bus key {key!r} must be a string")
        bitrate = data.get("bitrate", DEFAULT_BITRATE_BIT_S)
        if not isinstance(bitrate, int) or isinstance(bitrate, bool):
            raise BusConfigError("CAN bus key 'bitrate' must be an integer in bit/s")
        options = data.get("options", {})
        if not isinstance(options, Mapping):
            raise BusConfigError("CAN bus key 'options' must be a table")
        return cls(data["interface"], data["channel"], bitrate, dict(options))

    def __str__(self) -> str:
        extra = "".join(f",{k}={v}" for k, v in self.options.items())
        rate = (
            "" if self.bitrate_bit_s == DEFAULT_BITRATE_BIT_S else f",bitrate={self.bitrate_bit_s}"
        )
        return f"{self.interface}:{self.channel}{rate}{extra}"


def add_can_argument(parser: argparse.ArgumentParser, *, default: str = "socketcan:can0") -> None:
    """The ``--can`` option of a bench command (``--bus``, its old name) into ``args.bus``."""
    parser.add_argument(
        "--can",
        "--bus",
        dest="bus",
        default=default,
        metavar="INTERFACE:CHANNEL",
        help=f"INTERFACE:CHANNEL[,KEY=VALUE...] (default {default}; --bus: its old name)",
    )


def only_loopback_here() -> bool:
    """True when the current network namespace has no interface but ``lo``."""
    return all(name == "lo" for _, name in socket.if_nameindex())


def open_bus(config: BusConfig) -> can.BusABC:
    """Open the python-can bus ``config`` names; the caller shuts it down.

    Raises ``BusConfigError`` for a configuration python-can rejects and for
    ``udp_multicast`` outside a private network namespace (see the module docstring).
    """
    options = dict(config.options)
    if config.interface == "udp_multicast":
        allowed = bool(options.pop(_GUARD_OPTION, False))
        if not allowed and not only_loopback_here():
            raise BusConfigError(
                "udp_multicast refused: this network namespace has interfaces besides lo, "
                "so the multicast would leave the machine; run it inside a private network "
                f"namespace (unshare --net) or set {_GUARD_OPTION}=true"
            )
        options.setdefault("fd", False)
    try:
        return can.Bus(
            interface=config.interface,
            channel=config.channel,
            bitrate=config.bitrate_bit_s,
            **options,
        )
    except (can.CanError, ImportError, OSError, TypeError, ValueError) as exc:
        raise BusConfigError(f"cannot open CAN bus {config}: {exc}{_hint(config, exc)}") from exc


NO_CAN_IN_KERNEL = errno.EAFNOSUPPORT
"""``socket(AF_CAN)`` on a kernel built without CAN (CONFIG_CAN unset): errno 97."""


def _hint(config: BusConfig, exc: Exception) -> str:
    """What to do about a failure to open ``config``, when the error alone does not say."""
    cause: BaseException | None = exc
    while cause is not None and not isinstance(cause, OSError):
        cause = cause.__cause__ or cause.__context__
    if config.interface == "socketcan" and isinstance(cause, OSError):
        if cause.errno == NO_CAN_IN_KERNEL:
            return (
                " (this kernel has no SocketCAN: load the can and can_raw modules, or use "
                "another interface, e.g. virtual:NAME; docs/vcan-vm.md)"
            )
        if cause.errno == errno.ENODEV:
            return f" (no network device {config.channel!r}: `ip link show` lists them)"
    return ""
