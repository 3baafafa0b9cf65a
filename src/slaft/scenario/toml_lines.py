"""Where each key of a TOML text is: key path → line number (a light reader, not a parser).

The scenario loader reads files with :mod:`tomllib`, which keeps no positions; this module
finds the line of every table header, every key (dotted keys and keys of inline tables too)
and every element of an array value (nested arrays too), under paths such as
``("maneuver", "stages", 1, "matrix", 0)``, and the line span of every top-level key's value
(:func:`slaft.scenario.writer.replace_stresses` rewrites one).  It runs on text that
:mod:`tomllib` has accepted, so it does not validate anything.

The scan is linear in the length of the text: strings, comments and bare values are consumed
by regular expressions (not character by character in Python), and paths deeper than
:data:`MAX_DEPTH` parts are not recorded (no scenario key is that deep), so a pathological
file (a megabyte-long key, thousands of nested arrays) costs no more than its size.
:attr:`TomlScanner.work` counts the Python-level steps of a scan (the tests bound it).
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass

__all__ = ["MAX_DEPTH", "Loc", "TomlScanner", "key_lines", "split_lines"]

#: A key path: table/key names and array indices.
Loc = tuple[str | int, ...]

#: Paths with more parts than this are not recorded (nor anything below them).
MAX_DEPTH = 64

_WS = re.compile(r"[ \t\r]*")
# one part of a (dotted) key: "basic", 'literal' or bare; then optional whitespace
_KEY_PART = re.compile(
    r"""[ \t]*(?:"([^"\\\n]*(?:\\.[^"\\\n]*)*)"|'([^'\n]*)'|([^\s.=\[\]{}"'#,]+))[ \t]*"""
)
# a value token: a one-line string, a bracket/brace/comma, or a bare run (number, word, date)
_BASIC = re.compile(r'"[^"\\\n]*(?:\\.[^"\\\n]*)*"?')
_LITERAL = re.compile(r"'[^'\n]*'?")
_BARE = re.compile(r"""[^\s\[\]{},#"'=]+""")
# array elements without nesting, each followed by a comma: "1.0, 2.5, 'x', "
_SCALAR = r"""(?:[^\s\[\]{},#"'=]+|"[^"\\\n]*(?:\\.[^"\\\n]*)*"|'[^'\n]*')"""
_SCALAR_ITEM = re.compile(_SCALAR + r"[ \t]*,")
_SCALAR_RUN = re.compile(r"(?:" + _SCALAR + r"[ \t]*,[ \t]*)+")
_FLAT_ROW = re.compile(r"\[[ \t]*(?:" + _SCALAR + r"[ \t]*,[ \t]*)*(?:" + _SCALAR + r"[ \t]*)?\]")


def split_lines(text: str) -> list[str]:
    """The lines of a TOML text as TOML counts them: split at ``\n`` (``\r\n``) only.

    Unlike :meth:`str.splitlines`, a U+2028 or U+0085 inside a string or a comment (valid
    TOML) does not start a new line, so line numbers agree with what an editor shows.
    """
    lines = text.split("\n")
    if lines and lines[-1] == "":
        lines.pop()
    return [ln[:-1] if ln.endswith("\r") else ln for ln in lines]


def _unescape(raw: str) -> str:
    """The value of a basic-string key part (TOML escapes; left as written if unusual)."""
    if "\\" not in raw:
        return raw
    try:
        return str(json.loads(f'"{raw}"'))
    except ValueError:
        return raw


@dataclass
class _Frame:
    """An open array (``table=False``) or inline table (``table=True``) of a value."""

    path: Loc | None  # None: too deep (or not recorded)
    table: bool
    index: int = 0  # arrays: index of the current element
    pending: bool = True  # arrays: the next token starts element ``index``
    expect_key: bool = True  # inline tables: the next token is a key
    value_path: Loc | None = None  # inline tables: path of the key whose value follows


class TomlScanner:
    """Maps the key paths of a TOML text to line numbers.

    Attributes
    ----------
    lines : dict
        1-based line of every table header, key (and each prefix of a dotted key) and array
        element; the first occurrence wins for a table, a key's own line for an element.
    spans : dict
        ``(first, last)`` line of the value of each key written as ``key = value``.
    headers : dict
        Line of each table header (``[a.b]``; ``[[a]]`` under ``("a", k)``).
    work : int
        Python-level steps of the scan: lines, tokens and path parts built; at most a small
        multiple of the length of the text, whatever its shape.
    """

    def __init__(self, text: str) -> None:
        self.lines: dict[Loc, int] = {}
        self.spans: dict[Loc, tuple[int, int]] = {}
        self.headers: dict[Loc, int] = {}
        self.work = 0
        self._aot: dict[Loc, int] = {}
        self._stack: list[_Frame] = []
        self._ml = ""  # the delimiter of an open multi-line string
        self._key: Loc | None = None  # the top-level key whose value is being read
        self.current: Loc = ()
        for no, line in enumerate(split_lines(text), 1):
            self.work += 1
            if self._ml or self._stack:
                self._value(no, line, 0)
            else:
                self._line(no, line)

    # ------------------------------------------------------------------ paths
    def _join(self, base: Loc | None, parts: list[str] | tuple[str | int, ...]) -> Loc | None:
        """``base + parts``, or None when that would be deeper than :data:`MAX_DEPTH`."""
        if base is None or len(base) + len(parts) > MAX_DEPTH:
            return None
        self.work += len(base) + len(parts)
        return (*base, *parts)

    def _record(self, path: Loc | None, no: int) -> None:
        if path is not None:
            self.lines.setdefault(path, no)

    def _record_prefixes(self, base: Loc | None, keys: list[str], no: int) -> Loc | None:
        """Record ``base + keys[:k]`` for each k; return the full path (None if too deep)."""
        if base is None:
            return None
        for k in range(1, min(len(keys), MAX_DEPTH - len(base)) + 1):
            self._record(self._join(base, keys[:k]), no)
        return self._join(base, keys)

    def _resolve(self, keys: list[str]) -> Loc | None:
        """The path of a header's keys, with the index of each array of tables it passes."""
        if len(keys) > MAX_DEPTH:
            return None
        res: list[str | int] = []
        for k, key in enumerate(keys):
            res.append(key)
            t = tuple(res)
            self.work += len(t)
            if t in self._aot and k < len(keys) - 1:
                res.append(self._aot[t] - 1)
        return tuple(res) if len(res) <= MAX_DEPTH else None

    def _keys(self, s: str, i: int) -> tuple[list[str], int] | None:
        """Parse a (dotted) key at ``s[i:]``; the parts and the index after it, or None."""
        parts: list[str] = []
        while True:
            m = _KEY_PART.match(s, i)
            if m is None:
                return None
            self.work += 1
            basic, literal, bare = m.groups()
            parts.append(_unescape(basic) if basic is not None else literal or bare or "")
            i = m.end()
            if i < len(s) and s[i] == ".":
                i += 1
                continue
            return parts, i

    # ------------------------------------------------------------------ lines
    def _line(self, no: int, line: str) -> None:
        i = _WS.match(line).end()  # type: ignore[union-attr]
        if i >= len(line) or line[i] == "#":
            return
        if line[i] == "[":
            aot = line.startswith("[[", i)
            got = self._keys(line, i + (2 if aot else 1))
            if got is None:
                return
            path = self._resolve(got[0])
            if path is None:
                self.current = ()
                return
            if aot:
                idx = self._aot.get(path, 0)
                self._aot[path] = idx + 1
                self._record(path, no)
                cur = self._join(path, (idx,))
                if cur is None:
                    return
                self.current = cur
                self.lines[cur] = no
            else:
                self.current = path
                self._record(path, no)
            self.headers[self.current] = no
            return
        got = self._keys(line, i)
        if got is None or got[1] >= len(line) or line[got[1]] != "=":
            return
        keys, j = got
        full = self._record_prefixes(self.current, keys, no)
        self._key = full
        if full is not None:
            self.spans[full] = (no, no)
        self._value(no, line, j + 1, full)

    def _value(self, no: int, s: str, i: int, path: Loc | None = None) -> None:
        """Scan value text ``s[i:]``; ``path`` is the key of a top-level value starting here."""
        n = len(s)
        while i < n:
            self.work += 1
            if self._ml:
                i = self._close_ml(s, i)
                continue
            i = _WS.match(s, i).end()  # type: ignore[union-attr]
            if i >= n or s[i] == "#":
                break
            c = s[i]
            top = self._stack[-1] if self._stack else None
            if top is not None and top.table and top.expect_key and c not in ",}":
                got = self._keys(s, i)
                if got is None:
                    i += 1
                    continue
                keys, i = got
                if i < n and s[i] == "=":
                    i += 1
                top.value_path = self._record_prefixes(top.path, keys, no)
                top.expect_key = False
                continue
            if c in "]}":
                if self._stack:
                    self._stack.pop()
                i += 1
                continue
            if top is not None and not top.table and top.pending and c == "[":
                m = _FLAT_ROW.match(s, i)
                if m is not None:  # fast path: a one-line row of scalars "[1.0, 2.0, 3.0]"
                    body = m.group()[1:-1]
                    k = len(_SCALAR_ITEM.findall(body + ","))
                    self.work += 1
                    if top.path is not None and len(top.path) + 2 <= MAX_DEPTH:
                        self.work += k + 1
                        row = (*top.path, top.index)
                        self.lines.setdefault(row, no)
                        for idx in range(k):
                            self.lines.setdefault((*row, idx), no)
                    top.pending = False
                    i = m.end()
                    continue
            if top is not None and not top.table and top.pending and c != ",":
                m = _SCALAR_RUN.match(s, i)
                if m is not None:  # fast path: "1.0, 2.0, 'x', " -- elements without nesting
                    k = m.group().count(",") if '"' not in m.group() and "'" not in m.group() \
                        else len(_SCALAR_ITEM.findall(m.group()))  # fmt: skip
                    self.work += 1
                    if top.path is not None and len(top.path) < MAX_DEPTH:
                        self.work += k
                        for idx in range(top.index, top.index + k):
                            self.lines.setdefault((*top.path, idx), no)
                    top.index += k
                    i = m.end()
                    continue
                self._record(self._join(top.path, (top.index,)), no)
                top.pending = False
            if c == ",":
                if top is not None:
                    if top.table:
                        top.expect_key = True
                    else:
                        top.index += 1
                        top.pending = True
                i += 1
                continue
            if c in "[{":
                if top is None:
                    where = path if path is not None else self._key
                elif top.table:
                    where = top.value_path
                else:
                    where = self._join(top.path, (top.index,))
                self._stack.append(_Frame(where, table=c == "{"))
                i += 1
            elif s.startswith('"""', i) or s.startswith("'''", i):
                self._ml = s[i : i + 3]
                i += 3
            elif c == '"':
                i = _BASIC.match(s, i).end()  # type: ignore[union-attr]
            elif c == "'":
                i = _LITERAL.match(s, i).end()  # type: ignore[union-attr]
            else:
                m = _BARE.match(s, i)
                i = m.end() if m else i + 1
        if self._key is not None and self._key in self.spans:
            self.spans[self._key] = (self.spans[self._key][0], no)
        if not self._stack and not self._ml:
            self._key = None

    def _close_ml(self, s: str, i: int) -> int:
        """Index after the closing delimiter of the open multi-line string (or ``len(s)``)."""
        delim = self._ml
        while True:
            j = s.find(delim, i)
            if j < 0:
                return len(s)
            self.work += 1
            if delim == '"""':
                k = j
                while k > i and s[k - 1] == "\\":
                    k -= 1
                if (j - k) % 2:  # an escaped quote: not the end
                    i = j + 1
                    continue
            end = j + 3
            extra = 0
            while end < len(s) and s[end] == delim[0] and extra < 2:  # """"" ends a string too
                end += 1
                extra += 1
            self._ml = ""
            return end


def key_lines(text: str) -> dict[Loc, int]:
    """Line number (1-based) of every table, key and array element of a TOML text.

    Examples
    --------
    >>> lines = key_lines('dim = 2\\n[formation]\\nedges = [\\n  [0, 1],\\n  [1, 2],\\n]\\n')
    >>> lines[("formation", "edges")], lines[("formation", "edges", 1)]
    (3, 5)
    >>> key_lines('x = {a = 1, b = [\\n  2,\\n  3]}\\n')[("x", "b", 1)]
    3
    """
    return TomlScanner(text).lines
