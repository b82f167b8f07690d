"""The rovers the plant can simulate: each a parameter set and the pilot configuration
that describes it to ``morca pilot`` (``[rover.geometry]``), docs/plant.md "Rovers".

- ``rocky7``: the paper's rover (``vcan_sim.plant.params.DEFAULT_PARAMS``); the pilot's
  defaults describe it, so it needs no configuration file.
- ``osr``: a larger six-wheel rocker-bogie with the wheel layout of NASA JPL's Open Source
  Rover (``osr.py``); its pilot configuration is ``osr.toml``.
"""

from __future__ import annotations

from pathlib import Path

from vcan_sim.plant.params import DEFAULT_PARAMS, RoverParams
from vcan_sim.plant.rovers.osr import OSR_PARAMS

ROVERS: dict[str, RoverParams] = {"rocky7": DEFAULT_PARAMS, "osr": OSR_PARAMS}
"""The plant's parameter set of each rover, by name."""

_HERE = Path(__file__).resolve().parent


def pilot_config(name: str) -> Path | None:
    """The pilot configuration file of rover ``name`` (None: the pilot's defaults)."""
    path = _HERE / f"{name}.toml"
    return path if path.is_file() else None


__all__ = ["ROVERS", "pilot_config"]
