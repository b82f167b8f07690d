"""Opening python-can buses from configuration."""

from __future__ import annotations

import can
import pytest

from drivers.bus_config import BusConfig, BusConfigError, only_loopback_here, open_bus


def test_parse_compact_strings() -> None:
    assert BusConfig.parse("virtual:morca0") == BusConfig("virtual", "morca0")
    assert BusConfig.parse("socketcan:vcan0,bitrate=500000") == BusConfig(
        "socketcan", "vcan0", 500_000
    )
    udp = BusConfig.parse("udp_multicast:239.74.163.2,port=43114,receive_own_messages=false")
    assert udp.channel == "239.74.163.2"
    assert udp.options == {"port": 43114, "receive_own_messages": False}
    assert str(udp) == "udp_multicast:239.74.163.2,port=43114,receive_own_messages=False"


def test_from_mapping_reads_the_config_table() -> None:
    config = BusConfig.from_mapping(
        {
            "interface": "socketcan",
            "channel": "can0",
            "bitrate": 1_000_000,
            "options": {"fd": False},
        }
    )
    assert config == BusConfig("socketcan", "can0", 1_000_000, {"fd": False})


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("vcan0", "expected INTERFACE:CHANNEL"),
        ("virtual:", "expected INTERFACE:CHANNEL"),
        ("canbus:vcan0", "unknown CAN interface 'canbus'.*socketcan"),
        ("virtual:x,flag", "not KEY=VALUE"),
        ("virtual:x,bitrate=fast", "bitrate must be an integer"),
        ("virtual:x,bitrate=5", "outside 10000..1000000"),
        ("virtual:x,channel=y", "field of its own"),
    ],
)
def test_bad_strings_get_clear_errors(text: str, match: str) -> None:
    with pytest.raises(BusConfigError, match=match):
        BusConfig.parse(text)


@pytest.mark.parametrize(
    ("data", "match"),
    [
        ({"interface": "virtual"}, "'channel' must be a string"),
        ({"interface": "virtual", "channel": "x", "speed": 1}, "unknown CAN bus keys: speed"),
        ({"interface": "virtual", "channel": "x", "bitrate": "1M"}, "integer"),
        ({"interface": "virtual", "channel": "x", "options": 3}, "must be a table"),
        ({"interface": "nope", "channel": "x"}, "unknown CAN interface"),
    ],
)
def test_bad_mappings_get_clear_errors(data: dict[str, object], match: str) -> None:
    with pytest.raises(BusConfigError, match=match):
        BusConfig.from_mapping(data)


def test_open_bus_opens_python_can_backends() -> None:
    first = open_bus(BusConfig.parse("virtual:test-open-bus"))
    second = open_bus(BusConfig.parse("virtual:test-open-bus"))
    try:
        assert isinstance(first, can.BusABC)
        first.send(can.Message(arbitration_id=0x80, data=b"\x01", is_extended_id=False))
        received = second.recv(timeout=1.0)
        assert received is not None
        assert received.arbitration_id == 0x80
    finally:
        first.shutdown()
        second.shutdown()


def test_open_bus_wraps_backend_errors() -> None:
    with pytest.raises(BusConfigError, match="cannot open CAN bus"):
        open_bus(BusConfig("socketcan", "no-such-can-device"))


@pytest.mark.skipif(only_loopback_here(), reason="this namespace has only loopback")
def test_udp_multicast_is_refused_outside_a_private_namespace() -> None:
    with pytest.raises(BusConfigError, match="private network namespace"):
        open_bus(BusConfig.parse("udp_multicast:239.74.163.2"))
