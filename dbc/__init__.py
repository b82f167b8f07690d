"""The Rocky 7 CAN wire specification, shipped as package data."""

from __future__ import annotations

from importlib import resources
from pathlib import Path


def rocky7_path() -> Path:
    """Path of ``rocky7.dbc`` inside the installed package (works from a wheel too)."""
    return Path(str(resources.files(__name__) / "rocky7.dbc"))
