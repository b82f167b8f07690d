"""The examples in the drivers' docstrings run."""

from __future__ import annotations

import doctest
import importlib
import pkgutil

import pytest

import drivers

MODULES = sorted(m.name for m in pkgutil.iter_modules(drivers.__path__, "drivers."))


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name: str) -> None:
    result = doctest.testmod(importlib.import_module(name), optionflags=doctest.ELLIPSIS)
    assert result.failed == 0
