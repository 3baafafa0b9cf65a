"""Errors against a scenario file: a key path → ``"key: what (file, line N)"``.

A :class:`Source` knows where each key of a file is (:mod:`slaft.scenario.toml_lines`) and
which keys ``--set`` overrode; it turns a key and a message into the one-line
:class:`~slaft.errors.ScenarioError`, whose :attr:`~slaft.errors.SlaftError.key` is that key.
Errors from the layers below (a :class:`~slaft.errors.SlaftError` raised while building the
formation, the maneuver, the run settings…) carry their own key; :meth:`Source.place` puts it
under the scenario table it came from.  No message is ever read to find a key.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

from pydantic import ValidationError

from ..errors import ScenarioError, SlaftError, format_key
from .schema import COMPONENT_TABLES, STAGE_KINDS
from .toml_lines import Loc

__all__ = ["Source", "display_key", "from_validation_error"]


def _clip(text: str, n: int = 60) -> str:
    return text if len(text) <= n else text[: n - 3] + "..."


def display_key(loc: Loc) -> str:
    """The dotted key for a message, each part clipped to 60 characters (a hostile file's
    megabyte-long key must not make a megabyte-long message; ``exc.key`` keeps it whole)."""
    return format_key([p if isinstance(p, int) else _clip(p) for p in loc])


@dataclass(frozen=True)
class Source:
    """Where a scenario came from, to put a key's line into an error message.

    Parameters
    ----------
    label : str
        The file's name (or ``"scenario"`` for a text).
    text : str
        The file's text.
    overridden : frozenset of key paths
        The keys set by ``--set``.
    lines : dict
        Key path → line (:func:`slaft.scenario.toml_lines.key_lines`).
    """

    label: str
    text: str
    overridden: frozenset[Loc] = frozenset()
    lines: dict[Loc, int] = field(default_factory=dict)

    def locate(self, loc: Loc) -> tuple[str, int | None]:
        """``("file, line N", N)`` of the key (or of its nearest recorded parent).

        ``N`` is None (and the text says so) when ``--set`` gave the key's value, or when no
        line of the key or of a parent is known.
        """
        for k in range(len(loc), 0, -1):
            if loc[:k] in self.overridden:
                return f"{self.label}, set by --set {display_key(loc[:k])}", None
        for k in range(len(loc), 0, -1):
            line = self.lines.get(loc[:k])
            if line is not None:
                return f"{self.label}, line {line}", line
        return self.label, None

    def where(self, loc: Loc) -> str:
        """``"file, line N"`` of the key (see :meth:`locate`)."""
        return self.locate(loc)[0]

    def error(self, loc: Loc, msg: str) -> ScenarioError:
        """The one-line ``"<key>: <msg> (<file>, line N)"`` :class:`ScenarioError`, keyed."""
        key = display_key(loc)
        msg = " ".join(str(msg).split())
        if key and msg.startswith(key):  # the message names the key already
            text = msg
        elif key:
            text = f"{key}: {msg}"
        else:
            text = msg
        where, line = self.locate(loc)
        return ScenarioError(f"{text} ({where})", key=loc or None, line=line)

    def place(
        self,
        exc: SlaftError,
        base: Loc,
        *,
        default: Loc | None = None,
        rename: Mapping[Loc, Loc] | None = None,
        prefix: str = "",
    ) -> ScenarioError:
        """The :class:`ScenarioError` of an error raised while building from table ``base``.

        The error's key is relative to ``base`` (``("edges", 3)`` under ``("formation",)``);
        a key that starts with one listed in ``rename`` has that start replaced by its
        (absolute) path instead (``{("angle",): ("maneuver", "stages", 0, "angle_deg")}``).
        An error without a key is reported at ``default`` (``base`` if not given).
        ``prefix`` goes before the message.
        """
        key = exc.key
        if key is None:
            loc = base if default is None else default
        else:
            loc = (*base, *key)
            for old, new in (rename or {}).items():
                if key[: len(old)] == old:
                    loc = (*new, *key[len(old) :])
                    break
        return self.error(loc, prefix + str(exc))


_PYDANTIC_MESSAGES = {
    "missing": "required key is missing",
    "extra_forbidden": "unknown key (not part of the scenario format; see docs/scenarios.md)",
}


def from_validation_error(src: Source, exc: ValidationError) -> ScenarioError:
    """The first problem pydantic found, at its key (pydantic reports locations as data)."""
    errors = exc.errors(include_url=False)
    err = errors[0]
    loc: list[str | int] = []
    raw = list(err["loc"])
    for k, part in enumerate(raw):
        # discriminated unions insert the tag ("shear") after the list index
        if isinstance(part, str) and part in STAGE_KINDS and k > 0 and isinstance(raw[k - 1], int):
            continue
        # ... and the component's kind after its table ([plant], [controller])
        if k == 1 and raw[0] in COMPONENT_TABLES and part in COMPONENT_TABLES[raw[0]]:
            continue
        loc.append(part)
    msg = _PYDANTIC_MESSAGES.get(err["type"], str(err["msg"]).removeprefix("Value error, "))
    if err["type"] == "union_tag_invalid":  # the tag is the key at fault: name it
        ctx = err.get("ctx", {})
        if tuple(loc) in {(t,) for t in COMPONENT_TABLES}:
            loc.append("scheme" if loc[0] == "controller" else "kind")
        else:  # a stage's kind (pydantic quotes the discriminator's name)
            tag = str(ctx.get("discriminator", "kind")).strip("'\"")
            loc.append(tag if tag.isidentifier() else "kind")
        msg = f"must be one of {ctx.get('expected_tags', '?')}, got {ctx.get('tag', '?')!r}"
    if err["type"] == "extra_forbidden":
        key = _clip(repr(loc[-1]))
        msg = f"unknown key {key} (not part of the scenario format; see docs/scenarios.md)"
    more = len(errors) - 1
    if more:
        msg += f" (and {more} more problem{'s' if more > 1 else ''})"
    return src.error(tuple(loc), msg)
