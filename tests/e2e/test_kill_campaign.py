"""The kill campaign's short form (issue #18): ``morca pilot`` SIGKILLed at random
moments, restarted, re-localized by the operator; every restore is the checkpoint on
disk and every mission ends at its true goal (``vcan_sim.harness.kill_campaign``; the long form
of 100 kills is ``scripts/kill-campaign``)."""

from __future__ import annotations

import pytest

from vcan_sim.harness import kill_campaign

pytestmark = [pytest.mark.sim, pytest.mark.netns]
KILLS = 4
DEAD_RECKONING_M = 0.05
"""What the estimate may drift over the legs since the last re-localization."""


def test_random_kills_restore_the_checkpoint_and_missions_end_at_their_true_goal() -> None:
    report = kill_campaign.run(kills=KILLS, seed=19)
    print("\n" + report.summary())
    assert report.kills == report.restores == report.exact_restores == KILLS
    assert report.missions_completed >= 1
    passed_bound = kill_campaign.PASSED_RADIUS_M + DEAD_RECKONING_M
    assert max(report.completion_errors_m) < passed_bound
    assert report.items_done >= len(kill_campaign.MISSION)
    assert report.worst_pass_m < kill_campaign.RADIUS_M + DEAD_RECKONING_M
    assert report.worst_passed_m < passed_bound
