"""Parameters set at run time, kept in ``state.dir`` with their metadata.

``params.json`` holds every tunable whose value differs from its configured default,
with that default, range and unit, so a restart comes up with what the operator set
(``docs/deployment.md``, "What a restart keeps"); it is rewritten atomically after each
accepted PARAM_SET. ``params.pdef.xml`` describes every tunable (name, description,
range, unit) in ArduPilot's parameter-documentation format, which MAVProxy reads
(``param set_xml_filepath FILE``, then ``param help NAME``) and QGroundControl's
ArduPilot parameter metadata uses; ``morca pilot --param-metadata`` prints it.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from xml.etree import ElementTree

from gateway.mavlink.model import ParamSpec

VERSION = 1
VEHICLE = "Rover"
_LIBRARY_PREFIXES = {
    "WP_": "waypoint",
    "VEC_": "vector",
    "LINE_": "line",
    "BDR_": "border",
    "AVOID_": "avoidance",
    "OBST_": "elevation map",
}


def encode_values(specs: Sequence[ParamSpec], values: Mapping[str, float]) -> bytes:
    """``params.json``: the values that differ from their spec's default."""
    kept = {
        spec.name: {
            "value": values[spec.name],
            "default": spec.default,
            "min": spec.min_value,
            "max": spec.max_value,
            "unit": spec.unit,
        }
        for spec in specs
        if spec.name in values and values[spec.name] != spec.default
    }
    return json.dumps({"version": VERSION, "params": kept}, indent=1, sort_keys=True).encode()


def decode_values(data: bytes) -> dict[str, float]:
    """The kept values by name; ValueError for a file that is not ``encode_values``'s."""
    try:
        raw = json.loads(data)
        if raw.get("version") != VERSION:
            raise ValueError(f"version {raw.get('version')!r}, expected {VERSION}")
        values = {str(name): float(entry["value"]) for name, entry in raw["params"].items()}
    except (ValueError, KeyError, TypeError, AttributeError) as exc:
        raise ValueError(f"not a parameter file: {exc!r}") from exc
    bad = [name for name, value in values.items() if not math.isfinite(value)]
    if bad:
        raise ValueError(f"not a parameter file: {', '.join(bad)} not finite")
    return values


def metadata_xml(specs: Sequence[ParamSpec]) -> bytes:
    """The tunables in ArduPilot's ``apm.pdef.xml`` format (see the module docstring):
    the cruise speed and the monitors under the vehicle, the controllers' and
    avoidance's tunables as libraries by prefix."""
    root = ElementTree.Element("paramfile")
    vehicles = ElementTree.SubElement(root, "vehicles")
    vehicle = ElementTree.SubElement(vehicles, "parameters", name=VEHICLE)
    libraries = ElementTree.SubElement(root, "libraries")
    groups: dict[str, ElementTree.Element] = {}
    for spec in specs:
        prefix = next((p for p in _LIBRARY_PREFIXES if spec.name.startswith(p)), None)
        if prefix is None:
            parent, name = vehicle, f"{VEHICLE}:{spec.name}"
        else:
            if prefix not in groups:
                groups[prefix] = ElementTree.SubElement(
                    libraries, "parameters", name=_LIBRARY_PREFIXES[prefix]
                )
            parent, name = groups[prefix], spec.name
        param = ElementTree.SubElement(
            parent,
            "param",
            humanName=spec.name.replace("_", " ").title(),
            name=name,
            documentation=spec.description,
            user="Standard",
        )
        field = ElementTree.SubElement(param, "field", name="Range")
        field.text = f"{spec.min_value:g} {spec.max_value:g}"
        if spec.unit:
            units = ElementTree.SubElement(param, "field", name="Units")
            units.text = spec.unit
        default = ElementTree.SubElement(param, "field", name="Default")
        default.text = f"{spec.default:g}"
    if not groups:  # MAVProxy reads at least one library group
        ElementTree.SubElement(libraries, "parameters", name="none")
    ElementTree.indent(root)
    return bytes(ElementTree.tostring(root, encoding="utf-8", xml_declaration=True)) + b"\n"


__all__ = ["decode_values", "encode_values", "metadata_xml"]
