"""``--set key.path=value``: overrides applied to a parsed scenario before validation."""

from __future__ import annotations

import tomllib
from collections.abc import Sequence
from typing import Any

from .._validate import long_number_error
from ..errors import ScenarioError, format_key
from .toml_lines import Loc

__all__ = ["apply_overrides", "override_path", "parse_value"]


def parse_value(raw: str) -> Any:
    """A ``--set`` value: a TOML value, or else the text itself as a string."""
    try:
        return tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        return raw  # a bare word: take it as a string (--set controller.scheme=perturbed)


def override_path(key: str) -> Loc:
    """The key path of a ``--set`` key: dotted parts, an all-digit part indexes an array."""
    parts: list[str | int] = []
    for p in key.split("."):
        p = p.strip()
        if not p:
            raise ScenarioError(f"--set {key}: empty part in the key path")
        parts.append(int(p) if p.isdigit() else p)
    return tuple(parts)


def apply_overrides(data: dict[str, Any], overrides: Sequence[str]) -> set[Loc]:
    """Apply ``key.path=value`` overrides (value parsed as a TOML value) to parsed TOML data.

    Missing tables are created; an integer part indexes an array (``maneuver.stages.0.t1``).
    A value that is not valid TOML is taken as a string.  Returns the overridden paths.
    Errors are :class:`~slaft.errors.ScenarioError` keyed by the path being set.

    Examples
    --------
    >>> d = {"sim": {"t_end": 170}}
    >>> sorted(apply_overrides(d, ["sim.t_end=20", "controller.scheme=perturbed"]))
    [('controller', 'scheme'), ('sim', 't_end')]
    >>> d
    {'sim': {'t_end': 20}, 'controller': {'scheme': 'perturbed'}}
    """
    done: set[Loc] = set()
    for item in overrides:
        key, sep, raw = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ScenarioError(f"--set {item}: expected KEY=VALUE, e.g. sim.t_end=20")
        path = override_path(key)
        try:
            value = parse_value(raw.strip())
        except ValueError:  # an integer too long to convert (Python's 4300-digit limit)
            raise long_number_error(raw, "", error=ScenarioError, what=f"--set {key}") from None
        node: Any = data
        for k, part in enumerate(path[:-1]):
            here = format_key(path[: k + 1])
            if isinstance(node, dict):
                if isinstance(part, int):
                    raise ScenarioError(
                        f"--set {key}: {format_key(path[:k])} is a table, not an array", key=path
                    )
                node = node.setdefault(part, {})
            elif isinstance(node, list):
                if not isinstance(part, int) or not 0 <= part < len(node):
                    raise ScenarioError(f"--set {key}: {here} does not exist", key=path)
                node = node[part]
            if not isinstance(node, dict | list):
                raise ScenarioError(f"--set {key}: {here} is not a table", key=path)
        last = path[-1]
        if isinstance(node, dict) and isinstance(last, str):
            node[last] = value
        elif isinstance(node, list) and isinstance(last, int) and 0 <= last < len(node):
            node[last] = value
        else:
            raise ScenarioError(f"--set {key}: cannot set {format_key(path)} here", key=path)
        done.add(path)
    return done
