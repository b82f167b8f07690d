"""Fuzzing the scenario loader (``vcan_sim.scenarios.reader``): mutated scenario files.

Inputs: the shipped scenarios (``vcan_sim/scenarios/*.toml``) read as data and mutated
1..3 times (a value replaced by any TOML value: wrong types, huge integers, NaN and
infinities, ±1e308, zero, negatives, strings, arrays, tables; a key deleted; an unknown
key added; an array entry duplicated; a section added with any content), then written
back as TOML text; heightfield files of any dtype, shape and content (``.npy`` and
``.csv``) referenced by any path; and random text.

Properties: ``parse_scenario`` / ``load_scenario`` give a ``Scenario`` or raise
``ScenarioError`` whose problems are one line each naming the file, and nothing else
escapes; it finishes within the deadline (a hang is a failure); a loaded scenario holds
only finite numbers and can be turned into its terrain grid. Example counts:
``tests/support/fuzz_profiles.py``.
"""

from __future__ import annotations

import dataclasses
import enum
import math
import tempfile
import tomllib
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import event, given
from hypothesis import strategies as st

from tests.support.fuzz_profiles import fuzz
from tests.support.toml_text import toml_string, toml_value
from vcan_sim.scenarios.model import Scenario, ScenarioError
from vcan_sim.scenarios.reader import (
    available_scenarios,
    load_scenario,
    parse_scenario,
    scenario_dir,
)

SOURCE = "fuzz.toml"
SHIPPED = {
    name: tomllib.loads((scenario_dir() / f"{name}.toml").read_text())
    for name in available_scenarios()
}

# -- writing data back as TOML ------------------------------------------------------------


def toml_text(data: dict[str, Any]) -> str:
    """Every top-level key as ``key = value`` (tables inline): the same data for tomllib."""
    return "".join(f"{toml_string(k)} = {toml_value(v)}\n" for k, v in data.items())


# -- mutations ------------------------------------------------------------------------------

_numbers = st.one_of(
    st.floats(),
    st.integers(),
    st.integers(-(10**400), 10**400),
    st.sampled_from([0, -1, 0.0, -0.0, 1e308, -1e308, math.inf, -math.inf, math.nan, 10**20]),
)
_text = st.text(st.characters(codec="utf-8"), max_size=12)
_scalars = st.one_of(_numbers, st.booleans(), _text)
_values = st.recursive(
    _scalars,
    lambda inner: st.one_of(st.lists(inner, max_size=4), st.dictionaries(_text, inner, max_size=3)),
    max_leaves=10,
)


def _paths(node: Any, prefix: tuple[Any, ...] = ()) -> Iterator[tuple[Any, ...]]:
    """Every path to a value under ``node`` (dict keys and list indices)."""
    children: list[tuple[Any, Any]] = []
    if isinstance(node, dict):
        children = list(node.items())
    elif isinstance(node, list):
        children = list(enumerate(node))
    for key, child in children:
        yield (*prefix, key)
        yield from _paths(child, (*prefix, key))


def _parent(data: Any, path: tuple[Any, ...]) -> Any:
    for key in path[:-1]:
        data = data[key]
    return data


@st.composite
def mutated_scenarios(draw: st.DrawFn) -> dict[str, Any]:
    data: dict[str, Any] = _copy(SHIPPED[draw(st.sampled_from(sorted(SHIPPED)))])
    for _ in range(draw(st.integers(1, 3))):
        paths = list(_paths(data))
        op = draw(st.sampled_from(["replace", "replace", "number", "delete", "add", "dup"]))
        path = draw(st.sampled_from(paths)) if paths else ()
        if not path:
            op = "add"
        parent = _parent(data, path) if path else data
        if op in ("replace", "number"):
            parent[path[-1]] = draw(_values if op == "replace" else _numbers)
        elif op == "delete":
            del parent[path[-1]]
        elif op == "dup" and isinstance(parent, list):
            parent.append(_copy(parent[path[-1]]))
        else:
            table = parent if isinstance(parent, dict) else data
            table[draw(_text)] = draw(_values)
        event(f"mutation: {op}")
    return data


def _copy(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _copy(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_copy(v) for v in value]
    return value


# -- the oracle -----------------------------------------------------------------------------


def finite_everywhere(value: Any, where: str = "scenario") -> None:
    """Every number reachable from ``value`` (dataclasses, tuples) is finite."""
    if isinstance(value, bool | int | str | enum.Enum | Path) or value is None:
        return  # an integer (a seed, a count) is finite whatever its size
    if isinstance(value, float):
        assert math.isfinite(value), where
    elif isinstance(value, tuple | list):
        for i, item in enumerate(value):
            finite_everywhere(item, f"{where}[{i}]")
    elif dataclasses.is_dataclass(value):
        for f in dataclasses.fields(value):
            finite_everywhere(getattr(value, f.name), f"{where}.{f.name}")


def parsed(text: str, *, base_dir: Path | None = None) -> Scenario | ScenarioError:
    try:
        scenario = parse_scenario(text, source=SOURCE, base_dir=base_dir)
    except ScenarioError as error:
        problems = error.problems
        assert problems, "a ScenarioError lists its problems"
        event("rejected: " + problems[0].split(":")[1].strip().split("[")[0].split(".")[0])
        for problem in problems:
            assert problem.startswith(f"{SOURCE}: "), problem
            assert "\n" not in problem, f"a problem is one line: {problem!r}"
        return error
    event("accepted")
    finite_everywhere(scenario)
    x0, y0, x1, y1 = scenario.terrain.extent_m
    assert x1 > x0
    assert y1 > y0
    return scenario


# -- the properties -------------------------------------------------------------------------


@fuzz(400)
@given(mutated_scenarios())
def test_a_mutated_scenario_loads_or_is_a_scenario_error_naming_the_file(
    data: dict[str, Any],
) -> None:
    parsed(toml_text(data))


@fuzz(200)
@given(st.text(st.characters(codec="utf-8"), max_size=300))
def test_random_text_is_a_scenario_error_or_a_scenario(text: str) -> None:
    parsed(text)


@contextmanager
def folder() -> Iterator[Path]:
    with tempfile.TemporaryDirectory(prefix="morca-fuzz-") as tmp:
        yield Path(tmp)


_dtypes = st.sampled_from(
    ["<f8", "<f4", "<i4", "|u1", "<c16", "|b1", "<U3", "|S2", "O", "[('a','<i4')]"]
)


@st.composite
def heightfield_files(draw: st.DrawFn, where: Path) -> str:
    """A heightfield file in ``where`` (any dtype, shape and values), or a path that is
    not one; returns the ``file`` value to put in the scenario."""
    kind = draw(st.sampled_from(["npy", "csv", "raw", "path"]))
    if kind == "path":
        return draw(
            st.one_of(_text, st.sampled_from(["../x.npy", "/dev/null.npy", "a\x00.npy", "."]))
        )
    name = f"h{draw(st.integers(0, 9))}.{'csv' if kind == 'csv' else 'npy'}"
    path = where / name
    if kind == "raw":
        path.write_bytes(draw(st.binary(max_size=300)))
    elif kind == "csv":
        path.write_text(draw(st.text(st.sampled_from("0123456789.,-e\n nai"), max_size=200)))
    else:
        shape = tuple(draw(st.lists(st.integers(0, 5), max_size=3)))
        dtype = draw(_dtypes)
        descr: Any = eval(dtype) if dtype.startswith("[") else dtype
        size = int(np.prod(shape)) if shape else 1
        if descr == "O":
            array = np.array([None] * size, dtype=object).reshape(shape)
        else:
            array = np.zeros(shape, dtype=descr)
            if array.dtype.kind in "fc" and size:
                values = draw(st.lists(st.floats(), min_size=size, max_size=size))
                with np.errstate(over="ignore"):  # 1e300 as float32 is inf: wanted here
                    array = np.array(values, dtype=descr).reshape(shape)
        np.save(path, array, allow_pickle=True)
    return name


# numpy warns on an empty CSV and on complex heights (the loader keeps the real part).
@pytest.mark.filterwarnings("ignore:loadtxt:UserWarning", "ignore::numpy.exceptions.ComplexWarning")
@fuzz(200, io=True)
@given(st.data())
def test_heightfield_files_of_any_content_load_or_are_a_scenario_error(
    data: st.DataObject,
) -> None:
    with folder() as where:
        file = data.draw(heightfield_files(where), label="file")
        cell = data.draw(st.one_of(st.just(0.1), _numbers), label="cell_m")
        scenario = {
            "terrain": {
                "extent_m": [-2.0, -2.0, 2.0, 2.0],
                "heightfield": {"file": file, "cell_m": cell, "origin_m": [-2.0, -2.0]},
            }
        }
        result = parsed(toml_text(scenario), base_dir=where)
        if isinstance(result, Scenario):
            assert result.terrain.heightfield is not None


@fuzz(20, io=True)
@given(st.sampled_from(available_scenarios()))
def test_a_shipped_scenario_loads_by_name_and_by_path(name: str) -> None:
    """The unmutated base of the fuzzing loads (so rejections above are the mutation's)."""
    by_name = load_scenario(name)
    assert by_name == load_scenario(scenario_dir() / f"{name}.toml")
    finite_everywhere(by_name)


@fuzz(60)
@given(st.integers(1, 6000), st.integers(1, 4000), st.sampled_from(["seed", "[start]\nx_m"]))
def test_toml_python_cannot_read_is_a_scenario_error(digits: int, depth: int, key: str) -> None:
    """An integer literal of any length (Python reads at most 4,300 digits) and nesting
    of any depth (tomllib recurses per level) give a Scenario or a ScenarioError."""
    parsed(f"{key} = {'9' * digits}\n")
    parsed(f"{key} = {'[' * depth}{']' * depth}\n")


_counts = st.one_of(st.integers(1, 40), st.integers(-3, 0), st.integers(501, 10**30))
_coordinates = st.one_of(st.floats(-50, 50), _numbers)


@fuzz(60)
@given(
    count=_counts,
    region=st.lists(_coordinates, min_size=4, max_size=4),
    diameter=st.lists(st.one_of(st.floats(0.05, 2.0), _numbers), min_size=2, max_size=2),
    gap=st.one_of(st.floats(0, 2), _numbers),
)
def test_rock_fields_of_any_size_load_quickly_or_are_refused(
    count: int, region: list[Any], diameter: list[Any], gap: Any
) -> None:
    """Placement is bounded: a field too large or too crowded is refused, never a hang
    (the deadline of ``tests/support/fuzz_profiles.py`` fails a slow example)."""
    field = {"count": count, "region_m": region, "diameter_m": diameter, "min_gap_m": gap}
    result = parsed(toml_text({"rock_field": field}))
    if isinstance(result, Scenario):
        assert len([r for r in result.rocks if r.name.startswith("field-")]) == count


_GRID_CELLS_BUILT = 300_000
"""Largest terrain grid built here per example (marsyard's is 68,000 cells, 20 ms)."""


@fuzz(150)
@given(mutated_scenarios())
def test_a_loaded_scenario_builds_its_terrain_grid(data: dict[str, Any]) -> None:
    """What the loader accepts, the plant can build: the height grid of every layer
    (roughness octaves, slopes) comes out finite within the deadline."""
    terrain = pytest.importorskip(
        "vcan_sim.plant.heights", reason="the terrain needs the sim extra"
    )
    result = parsed(toml_text(data))
    if not isinstance(result, Scenario):
        return
    spec = result.terrain
    x0, y0, x1, y1 = spec.extent_m
    cells = ((x1 - x0) / spec.cell_m + 1) * ((y1 - y0) / spec.cell_m + 1)
    if cells > _GRID_CELLS_BUILT:
        event("grid too large to build here")
        return
    grid = terrain.build_height_grid(spec, seed=result.seed)
    assert np.all(np.isfinite(grid.heights))
    assert min(grid.heights.shape) >= 2


_layer_numbers = st.one_of(st.floats(0.01, 5.0), st.integers(1, 20), _numbers)


@fuzz(150)
@given(
    amplitude=_layer_numbers,
    wavelength=_layer_numbers,
    octaves=st.one_of(st.integers(1, 8), st.integers(-2, 10**12), _numbers),
    angle=_layer_numbers,
    cell=st.one_of(st.sampled_from([0.05, 0.1, 0.5]), _numbers),
)
def test_terrain_layers_of_any_value_build_or_are_refused(
    amplitude: Any, wavelength: Any, octaves: Any, angle: Any, cell: Any
) -> None:
    """Roughness and slope parameters of any value: refused by the loader, or a terrain
    the plant builds within the deadline (a 10 × 10 m yard)."""
    terrain = pytest.importorskip(
        "vcan_sim.plant.heights", reason="the terrain needs the sim extra"
    )
    data = {
        "terrain": {
            "extent_m": [-5.0, -5.0, 5.0, 5.0],
            "cell_m": cell,
            "roughness": {"amplitude_m": amplitude, "wavelength_m": wavelength, "octaves": octaves},
            "slopes": [{"heading_deg": 30.0, "angle_deg": angle, "length_m": 3.0}],
        }
    }
    result = parsed(toml_text(data))
    if isinstance(result, Scenario):
        grid = terrain.build_height_grid(result.terrain, seed=result.seed)
        assert np.all(np.isfinite(grid.heights))
