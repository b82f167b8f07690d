"""Driving blind is refused: with no new elevation map for ``perception.max_map_age_s``
the service holds the rover and says so (the plant renders no stereo here, standing for
a dead camera or a broken zenoh link)."""

from __future__ import annotations

import pytest
from pymavlink.dialects.v20 import common as mavlink

from tests.support.service_rig import service_rig, speed_m_s
from vcan_sim.harness.ground_station import waypoints

pytestmark = pytest.mark.sim


def test_no_map_for_too_long_holds_the_rover_and_tells_the_operator() -> None:
    with service_rig("fig11", overrides=["perception.max_map_age_s=2.0"]) as rig:
        gcs = rig.gcs
        gcs.hello()
        assert gcs.upload(waypoints((5.0, 0.0))).type == mavlink.MAV_MISSION_ACCEPTED
        assert gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 10).result == 0
        assert gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == 0
        rig.gcs.run_for(1.5)
        assert speed_m_s(rig, 0.5) > 0.05  # driving within the allowed age
        text = gcs.wait("STATUSTEXT", lambda m: "perception.stale" in m.text, timeout_s=30.0)
        assert "holding" in text.text
        assert rig.service.pilot.mode.value == "HOLD"
        rig.gcs.run_for(2.0)
        assert speed_m_s(rig, 1.0) < 0.005  # held
