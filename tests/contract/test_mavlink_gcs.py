"""A real pymavlink ground station against the real endpoint, over UDP on 127.0.0.1.

The link is ``tests.support.mavlink_link.open_link``: the harness's pymavlink ground
station and ``MavlinkVehicle`` over ``InMemoryVehicle``, polled by the test's own loop.

"""

from __future__ import annotations

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink

from gateway.mavlink import AddressError, LinkSettings, MavlinkVehicle, SigningPolicy
from pilot.outputs import Mode
from tests.support.mavlink_link import open_link
from vcan_sim.harness.ground_station import GCS_SYSTEM
from vcan_sim.harness.memory_vehicle import InMemoryVehicle

# -- the basic link ---------------------------------------------------------------------


def test_ground_station_sees_a_rover_heartbeat_with_mode_names() -> None:
    with open_link() as (_vehicle, gcs, _model):
        beat = gcs.hello()
        assert beat.type == mavlink.MAV_TYPE_GROUND_ROVER
        assert beat.autopilot == mavlink.MAV_AUTOPILOT_GENERIC
        assert beat.get_srcSystem() == 1
        assert beat.base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        assert not beat.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        assert mavutil.mode_string_v10(beat) == "HOLD"
        assert gcs.conn.mode_mapping()["AUTO"] == 10


def test_set_auto_and_arm_through_mavutil_helpers() -> None:
    with open_link() as (_vehicle, gcs, model):
        gcs.hello()
        gcs.conn.set_mode("AUTO")
        ack = gcs.wait("COMMAND_ACK", lambda m: m.command == mavlink.MAV_CMD_DO_SET_MODE)
        assert ack.result == mavlink.MAV_RESULT_ACCEPTED
        assert ack.target_system == GCS_SYSTEM
        assert model.mode is Mode.AUTO
        gcs.conn.arducopter_arm()
        ack = gcs.wait("COMMAND_ACK", lambda m: m.command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM)
        assert ack.result == mavlink.MAV_RESULT_ACCEPTED
        assert model.armed
        beat = gcs.wait("HEARTBEAT", lambda m: m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
        assert mavutil.mode_string_v10(beat) == "AUTO"


def test_a_port_already_in_use_is_a_clear_error() -> None:
    with open_link() as (vehicle, _gcs, _model):
        host, port = vehicle.local_address
        with pytest.raises(AddressError, match="udpin"):
            MavlinkVehicle(
                InMemoryVehicle(),
                LinkSettings(address=f"udpin:{host}:{port}", signing=SigningPolicy.OFF),
            )
