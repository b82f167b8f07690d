"""``clean_rate.png``: a campaign's clean rate against speed, one line a scenario, with the
Wilson 95 % intervals as error bars."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from matplotlib.figure import Figure


def plot_clean_rate(groups: Sequence[dict[str, Any]], path: Path) -> None:
    """Write the PNG (see the module docstring) to ``path``; groups without runs are left out."""
    figure = Figure(figsize=(6.4, 4.2), dpi=110)
    axes = figure.add_subplot()
    names = list(dict.fromkeys(g["scenario"] for g in groups))
    for i, name in enumerate(names):
        mine = sorted((g for g in groups if g["scenario"] == name and g["runs"]), key=_speed)
        if not mine:
            continue
        shift = (i - (len(names) - 1) / 2) * 0.004  # keep the error bars apart
        speeds = [g["speed_m_s"] + shift for g in mine]
        rates = [100 * g["clean_rate"] for g in mine]
        low = [max(0.0, 100 * (g["clean_rate"] - g["wilson_low"])) for g in mine]
        high = [max(0.0, 100 * (g["wilson_high"] - g["clean_rate"])) for g in mine]
        runs = "/".join(str(g["runs"]) for g in mine)
        axes.errorbar(
            speeds, rates, yerr=[low, high], marker="o", capsize=4, label=f"{name} (n = {runs})"
        )
    axes.set_xlabel("cruise speed (m/s)")
    axes.set_ylabel("clean runs (%), Wilson 95 % interval")
    axes.set_ylim(-2, 102)
    axes.set_xticks(sorted({g["speed_m_s"] for g in groups}))
    axes.grid(alpha=0.3)
    axes.legend(loc="best", fontsize="small")
    axes.set_title("clean: goal reached by the truth, the pilot arrived, no collision")
    figure.tight_layout()
    figure.savefig(path)


def _speed(group: dict[str, Any]) -> float:
    return float(group["speed_m_s"])


__all__ = ["plot_clean_rate"]
