"""Exception types of slaft.

Every error that bad input can cause is one of these, each a subclass of :class:`ValueError`,
with a message that names the offending item (an agent, an edge, a key, a stage) and, where
the item is a parameter or a scenario key, the same item as data: :attr:`SlaftError.key`, a
tuple path such as ``("sim", "dt")`` or ``("edges", 3)``.  Code that reports errors against
a file (the scenario loader) maps that key to a line without reading the message.

Examples
--------
>>> exc = SimulationError("sim.dt must be a positive number, got -1", key="sim.dt")
>>> exc.key, exc.key_str
(('sim', 'dt'), 'sim.dt')
>>> SlaftError("x", key=("maneuver", "stages", 1, "t1")).key_str
'maneuver.stages[1].t1'
>>> parse_key("formation.edges[3]")
('formation', 'edges', 3)
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from typing import Any

__all__ = [
    "FormationError",
    "Key",
    "KeyLike",
    "ManeuverError",
    "ModelError",
    "OutputError",
    "ResourceError",
    "ScenarioError",
    "SimulationError",
    "SlaftError",
    "SweepError",
    "format_key",
    "parse_key",
]

#: A key path: names of tables/parameters and indices of array elements.
Key = tuple[str | int, ...]
#: A key path or its dotted form (``"maneuver.stages[1].t1"``; ``"stages.1"`` also indexes).
KeyLike = str | Sequence[str | int]

_PART = re.compile(r"([^.\[\]\s]+)|\[(\d+)\]")


def parse_key(key: KeyLike) -> Key:
    """The tuple form of a key given as a tuple or as a dotted string.

    Dotted parts that are all digits, and ``[k]`` suffixes, are array indices.

    Raises
    ------
    ValueError
        ``key`` is empty or not a key path.
    """
    if isinstance(key, str):
        parts: list[str | int] = []
        pos = 0
        for m in _PART.finditer(key):
            gap = key[pos : m.start()]
            if (
                gap not in ("", ".")
                or (gap == "" and m.group(1) is not None and parts)
                or (gap == "." and not parts)
            ):
                raise ValueError(f"not a key path: {key!r}")
            name, index = m.group(1), m.group(2)
            if name is not None:
                parts.append(int(name) if name.isdigit() else name)
            else:
                parts.append(int(index))
            pos = m.end()
        if pos != len(key) or not parts:
            raise ValueError(f"not a key path: {key!r}")
        return tuple(parts)
    out = tuple(key)
    if not out or not all(
        isinstance(p, str) or (isinstance(p, int) and not isinstance(p, bool)) for p in out
    ):
        raise ValueError(f"not a key path: {key!r}")
    return out


def format_key(key: Sequence[str | int]) -> str:
    """The dotted form of a key path: ``("formation", "edges", 3)`` → ``"formation.edges[3]"``."""
    out = ""
    for part in key:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + part
    return out


class SlaftError(ValueError):
    """Base class of every error raised by slaft for bad input.

    Parameters
    ----------
    message : str
        One line naming the offending item.
    key : str or tuple, optional
        The item the error is about, a dotted string or a tuple path (stored as a tuple in
        :attr:`key`): a parameter of the function or class that raised, with the indices the
        message names (``"edges[3]"``, ``"t1"``, ``"mass"``), or the scenario-style key that
        the message starts with (``"sim.dt"``, ``"controller.k_p"``, ``"initial.speeds"``:
        the run settings are named so everywhere).  ``None``: not about one key (e.g. a
        formation that is not localizable).
    """

    key: Key | None

    def __init__(self, message: Any = "", *, key: KeyLike | None = None) -> None:
        super().__init__(message)
        self.key = None if key is None else parse_key(key)

    @property
    def key_str(self) -> str | None:
        """The dotted form of :attr:`key` (``None`` if no key)."""
        return None if self.key is None else format_key(self.key)

    def __reduce__(self) -> tuple[Any, ...]:  # keep key (and line) through pickling
        return (_rebuild, (type(self), self.args, dict(self.__dict__)))


def _rebuild(cls: type[SlaftError], args: tuple[Any, ...], state: dict[str, Any]) -> SlaftError:
    exc = cls(*args)
    exc.__dict__.update(state)
    return exc


class FormationError(SlaftError):
    """A formation (nominal configuration, graph, leaders, stresses) is invalid."""


class ManeuverError(SlaftError):
    """An affine maneuver (initial transform, stages, cruise) is invalid."""


class ModelError(SlaftError):
    """A plant or airframe parameter is invalid."""


class ScenarioError(SlaftError):
    """A scenario file is invalid; the message names the key (and line where possible).

    :attr:`key` is the scenario key (``("formation", "edges", 3)``) and :attr:`line` its
    1-based line in the file (``None`` when not known, or when ``--set`` gave the value).
    """

    line: int | None

    def __init__(
        self, message: Any = "", *, key: KeyLike | None = None, line: int | None = None
    ) -> None:
        super().__init__(message, key=key)
        self.line = line


class SimulationError(SlaftError):
    """A simulation set-up (initial conditions, step, options) is invalid."""


class ResourceError(SlaftError):
    """A run would cost more (steps, memory, disk) than the limits allow; the message says
    the figure and how to proceed."""


class OutputError(SlaftError):
    """An output location is unusable (bad run name, symbolic link, not writable, locked by
    another run, disk full)."""


class SweepError(SlaftError):
    """A sweep file, a sweep store or a sweep's options are invalid."""
