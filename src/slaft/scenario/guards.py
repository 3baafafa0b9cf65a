"""Resource guards on a scenario text and its parsed data, before anything costly reads them.

:func:`check_key_depth` refuses a dotted key of more than :data:`MAX_DOTTED_PARTS` parts before
:mod:`tomllib` reads the text (tomllib takes time quadratic in the parts of a key);
:func:`check_magnitudes` bounds every number of the parsed file by
:data:`slaft._validate.MAX_ABS` and its nesting by :data:`MAX_NESTING` (iteratively: no
recursion on hostile input).  Both are linear in their input.
"""

from __future__ import annotations

import math
import re
from typing import Any

from .._validate import MAX_ABS
from ..errors import ScenarioError
from .locate import Source
from .toml_lines import Loc, split_lines

__all__ = ["MAX_DOTTED_PARTS", "MAX_NESTING", "check_key_depth", "check_magnitudes"]

#: Most parts of a dotted key accepted (tomllib takes time quadratic in the parts).
MAX_DOTTED_PARTS = 64

#: Deepest nesting of arrays and tables a scenario may have (the format needs 4).
MAX_NESTING = 16

_VALUE_SPECIAL = re.compile(r"[\"'#\\=]")


def _find_equals(s: str) -> int:
    """Index of the first ``=`` of ``s`` outside quotes (-1 if none, or after a ``#``)."""
    quote = ""
    i = 0
    while True:
        m = _VALUE_SPECIAL.search(s, i)
        if m is None:
            return -1
        c, i = m.group(), m.start()
        if quote:
            if c == "\\" and quote == '"':
                i += 2
                continue
            if c == quote:
                quote = ""
        elif c in "\"'":
            quote = c
        elif c == "=":
            return i
        elif c == "#":
            return -1
        i += 1


def check_key_depth(text: str, label: str) -> None:
    """Refuse a key of more than :data:`MAX_DOTTED_PARTS` parts (before tomllib reads it)."""
    for no, line in enumerate(split_lines(text), 1):
        s = line.lstrip()
        if s.startswith("["):
            end = s.find("]")
            head = s[: end if end >= 0 else len(s)]
        else:
            eq = _find_equals(s)
            head = s[:eq] if eq >= 0 else ""
        if head.count(".") >= MAX_DOTTED_PARTS:
            raise ScenarioError(
                f"{label}, line {no}: a key of more than {MAX_DOTTED_PARTS} dotted parts "
                "(scenario keys have at most 5)",
                line=no,
            )


def check_magnitudes(src: Source, data: Any) -> None:
    """Every number in the file within ±MAX_ABS, nesting at most MAX_NESTING (iteratively)."""
    stack: list[tuple[Loc, Any]] = [((), data)]
    while stack:
        loc, node = stack.pop()
        if len(loc) > MAX_NESTING:
            raise src.error(loc[:MAX_NESTING], f"nested deeper than {MAX_NESTING} levels")
        if isinstance(node, dict):  # reversed: the first offending value in file order
            stack.extend(reversed([((*loc, k), v) for k, v in node.items()]))
        elif isinstance(node, list):
            stack.extend(reversed([((*loc, k), v) for k, v in enumerate(node)]))
        elif isinstance(node, int | float) and not isinstance(node, bool):
            if math.isfinite(node) and abs(node) > MAX_ABS:
                raise src.error(loc, f"{node:g} is out of range (|value| ≤ {MAX_ABS:g})")
