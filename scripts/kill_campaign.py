"""The kill campaign's long form: ``morca pilot`` SIGKILLed ``--kills`` times at random
moments (``vcan_sim.harness.kill_campaign``, which says what is checked each round).

    scripts/kill-campaign                     # 100 kills
    scripts/kill-campaign --kills 20 --seed 3 --out kc.json

Needs root (the private network namespace of ``vcan_sim.harness.processes``). Prints one
line a round and the summary; writes the report as JSON to ``--out``. Exit status 0 when
every rule held (every restore exactly the checkpoint on disk, every state file whole,
every mission ended at its true goal), 1 otherwise.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import signal
import sys
from pathlib import Path
from types import FrameType

from vcan_sim.harness import kill_campaign

DEAD_RECKONING_M = 0.05


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--kills", type=int, default=100)
    parser.add_argument("--seed", type=int, default=18)
    parser.add_argument("--out", type=Path, default=Path("kill-campaign.json"))
    args = parser.parse_args()

    def stop(signum: int, _frame: FrameType | None) -> None:
        raise KeyboardInterrupt(f"signal {signum}")  # leave the rig: processes, namespace

    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, stop)
    try:
        report = kill_campaign.run(kills=args.kills, seed=args.seed, log=print)
    except kill_campaign.CampaignError as exc:
        print(f"kill-campaign: FAILED: {exc}", file=sys.stderr)
        return 1
    print(report.summary())
    args.out.write_text(json.dumps(dataclasses.asdict(report), indent=1) + "\n")
    bound = kill_campaign.RADIUS_M + DEAD_RECKONING_M
    passed_bound = kill_campaign.PASSED_RADIUS_M + DEAD_RECKONING_M
    ok = (
        report.exact_restores == report.kills
        and report.missions_completed > 0
        and max(report.completion_errors_m) < passed_bound
        and report.worst_pass_m < bound
        and report.worst_passed_m < passed_bound
    )
    verdict = "all rules held" if ok else "a target was missed"
    print(f"kill-campaign: {verdict} (bounds {bound:.2f} m, {passed_bound:.2f} m by goal.passed)")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
