"""Writing into scenario files: the stresses of ``slaft design``, everything else kept."""

from __future__ import annotations

import tomllib
from collections.abc import Sequence

import numpy as np

from ..errors import ScenarioError
from .toml_lines import TomlScanner, split_lines

__all__ = ["format_stresses", "replace_stresses"]


def format_stresses(stresses: Sequence[float], comment: str | None = None) -> list[str]:
    """The lines of ``stresses = [...]``: one line if short, else four values a line."""
    vals = [repr(float(v)) for v in stresses]
    tail = f"  # {comment}" if comment else ""
    one = f"stresses = [{', '.join(vals)}]"
    if len(one) <= 96:
        return [one + tail]
    out = ["stresses = [" + tail]
    for k in range(0, len(vals), 4):
        out.append("    " + ", ".join(vals[k : k + 4]) + ",")
    out.append("]")
    return out


def replace_stresses(text: str, stresses: Sequence[float], *, comment: str | None = None) -> str:
    """The scenario text with ``stresses = [...]`` in ``[formation]`` replaced (or inserted).

    Everything else (comments, layout) is kept.  The result is re-parsed to make sure it is
    valid TOML with exactly these stresses.

    Examples
    --------
    >>> t = '[formation]\\nedges = [[0, 1]]\\nstresses = "design"  # todo\\n[sim]\\n'
    >>> print(replace_stresses(t, [0.5]))
    [formation]
    edges = [[0, 1]]
    stresses = [0.5]
    [sim]
    <BLANKLINE>
    """
    sc = TomlScanner(text)
    lines = split_lines(text)
    new = format_stresses(stresses, comment)
    key = ("formation", "stresses")
    if key in sc.spans:
        a, b = sc.spans[key]
        lines[a - 1 : b] = new
    elif ("formation",) in sc.headers:
        ends = [s[1] for k, s in sc.spans.items() if len(k) >= 2 and k[0] == "formation"
                and not isinstance(k[1], int)]  # fmt: skip
        at = max(ends) if ends else sc.headers[("formation",)]
        lines[at:at] = new
    else:
        raise ScenarioError(
            "cannot place the stresses: the file has no [formation] table", key="formation"
        )
    out = "\n".join(lines) + ("\n" if text.endswith("\n") or not text else "")
    try:
        got = tomllib.loads(out)["formation"]["stresses"]
    except (tomllib.TOMLDecodeError, KeyError, TypeError) as exc:
        raise ScenarioError(
            f"could not write the stresses into the file: {exc}", key="formation.stresses"
        ) from None
    if not np.array_equal(np.array(got, dtype=float), np.array(stresses, dtype=float)):
        raise ScenarioError(
            "could not write the stresses into the file (re-read mismatch)",
            key="formation.stresses",
        )
    return out
