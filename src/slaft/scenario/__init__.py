"""Scenario files: validated TOML → formation, maneuver, plant, controller, initial state.

A scenario file is data (TOML, read with :mod:`tomllib`, validated with pydantic v2; nothing
in it is executed).  Only ``[formation]`` is required; every other key has a documented
default (``docs/scenarios.md``; JSON Schema in ``docs/scenario-schema.json``).

>>> from slaft.scenario import load_scenario
>>> scn = load_scenario("paper-2d", overrides=["sim.t_end=1"])
>>> scn.formation.n, scn.plant
(6, 'unicycle')
"""

from .loader import (
    ADVISORY_CHECKS,
    Scenario,
    apply_overrides,
    bundled_scenarios,
    key_lines,
    load_scenario,
    parse_scenario,
    replace_stresses,
    resolve_scenario,
)
from .schema import ScenarioConfig, scenario_json_schema

__all__ = [
    "ADVISORY_CHECKS",
    "Scenario",
    "ScenarioConfig",
    "apply_overrides",
    "bundled_scenarios",
    "key_lines",
    "load_scenario",
    "parse_scenario",
    "replace_stresses",
    "resolve_scenario",
    "scenario_json_schema",
]
