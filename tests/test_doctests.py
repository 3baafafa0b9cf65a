"""Every docstring example of the package runs (numpy-style ``Examples`` sections)."""

from __future__ import annotations

import doctest
import importlib
import pkgutil

import pytest

import slaft

MODULES = sorted(
    m.name for m in pkgutil.walk_packages(slaft.__path__, prefix="slaft.") if not m.ispkg
)


@pytest.mark.parametrize("name", MODULES)
def test_module_examples(name: str) -> None:
    module = importlib.import_module(name)
    flags = doctest.NORMALIZE_WHITESPACE | doctest.ELLIPSIS
    res = doctest.testmod(module, optionflags=flags, verbose=False)
    assert res.failed == 0


def test_examples_exist_where_the_math_is() -> None:
    """The math modules carry runnable examples (not a vacuous pass of the test above)."""
    counts = {
        name: doctest.testmod(
            importlib.import_module(name),
            optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE,
        ).attempted
        for name in MODULES
    }
    for name in (
        "slaft.formation.graph",
        "slaft.formation.stress",
        "slaft.formation.bearing",
        "slaft.formation.design",
        "slaft.analysis.theory",
        "slaft.maneuver.plan",
        "slaft.checks",
    ):
        assert counts[name] > 0, name
