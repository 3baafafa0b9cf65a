"""Checks of arguments that are not settings (arrays of a formation, a maneuver, initial
conditions; function options), in one place.  Settings are pydantic models
(:mod:`slaft._config`).

Each function takes raw user input, returns it clean (a Python number, or a numpy array), and
raises the given exception type (a :class:`slaft.errors.SlaftError`) with a message naming the
offending item and its ``key`` (by default ``name`` when that is a key path such as
``"initial.positions"``).  Booleans are never numbers.  Numbers given by a user (coordinates,
stresses, matrices, gains) are bounded by :data:`MAX_ABS` in magnitude, so that products of a
few of them stay finite instead of overflowing deep inside a computation.
"""

from __future__ import annotations

import re
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import FormationError, Key, KeyLike, SlaftError, parse_key

__all__ = [
    "MAX_ABS",
    "as_edges",
    "as_finite_array",
    "as_leaders",
    "as_nominal",
    "as_square_matrix",
    "as_vector",
    "check_int",
    "check_number",
    "check_run_name",
    "check_type",
    "long_number_error",
]

#: Largest magnitude accepted for a user-given number (1e15: 10^12 km as a coordinate in m).
MAX_ABS = 1e15


def _is_real(x: object) -> bool:
    return isinstance(x, int | float | np.integer | np.floating) and not isinstance(
        x, bool | np.bool_
    )


_RUN_NAME = re.compile(r"[A-Za-z0-9_-][A-Za-z0-9._-]{0,127}")


def check_run_name(name: object, what: str = "name", *,
                   error: type[SlaftError] = SlaftError) -> str:  # fmt: skip
    """A run name: a plain file name of letters, digits, ``-``, ``_``, ``.``, not starting with
    ``.``, at most 128 characters (it becomes the folder ``runs/<name>``).

    Examples
    --------
    >>> check_run_name("paper-2d")
    'paper-2d'
    >>> check_run_name("../x")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    slaft.errors.SlaftError: name '../x' is not a plain run name (letters, digits, ...)
    """
    if not isinstance(name, str) or not _RUN_NAME.fullmatch(name):
        raise error(
            f"{what} {_short(name)} is not a plain run name (letters, digits, '-', '_' and '.', "
            "not starting with '.', at most 128 characters)",
            key=_key(what, None),
        )
    return name


def check_number(
    x: object,
    name: str,
    *,
    error: type[SlaftError] = SlaftError,
    gt: float | None = None,
    ge: float | None = None,
    lt: float | None = None,
    le: float | None = None,
    max_abs: float = MAX_ABS,
    key: KeyLike | None = None,
) -> float:
    """A finite real number (not a bool, not a string) within the given bounds, as float.

    Examples
    --------
    >>> check_number(2, "k_v", gt=0)
    2.0
    >>> check_number("2", "k_v", gt=0)
    Traceback (most recent call last):
    ...
    slaft.errors.SlaftError: k_v must be a number, got '2'
    """
    if not _is_real(x):
        raise error(f"{name} must be a number, got {x!r}", key=_key(name, key))
    v = float(x)  # type: ignore[arg-type]
    if not np.isfinite(v):
        raise error(f"{name} must be finite, got {x!r}", key=_key(name, key))
    if abs(v) > max_abs:
        raise error(f"{name} = {v:g} is out of range (|{name}| ≤ {max_abs:g})", key=_key(name, key))
    for bound, ok, word in (
        (gt, lambda b: v > b, ">"),
        (ge, lambda b: v >= b, "≥"),
        (lt, lambda b: v < b, "<"),
        (le, lambda b: v <= b, "≤"),
    ):
        if bound is not None and not ok(bound):
            raise error(f"{name} must be {word} {bound:g}, got {v:g}", key=_key(name, key))
    return v


def check_int(
    x: object,
    name: str,
    *,
    error: type[SlaftError] = SlaftError,
    ge: int | None = None,
    le: int | None = None,
    key: KeyLike | None = None,
) -> int:
    """An integer (not a bool, not a float such as 2.5 or 2.0) within the given bounds."""
    if not isinstance(x, int | np.integer) or isinstance(x, bool | np.bool_):
        raise error(f"{name} must be an integer, got {x!r}", key=_key(name, key))
    v = int(x)
    if ge is not None and v < ge:
        raise error(f"{name} must be ≥ {ge}, got {v}", key=_key(name, key))
    if le is not None and v > le:
        raise error(f"{name} must be ≤ {le}, got {v}", key=_key(name, key))
    return v


def check_type(x: object, name: str, cls: type | tuple[type, ...], *,
               error: type[SlaftError] = SlaftError,
               key: KeyLike | None = None) -> None:  # fmt: skip
    """``x`` is an instance of ``cls`` (e.g. a :class:`SimConfig`, not a dict)."""
    if not isinstance(x, cls):
        want = " or ".join(c.__name__ for c in (cls if isinstance(cls, tuple) else (cls,)))
        raise error(
            f"{name} must be a {want}, got {type(x).__name__} {_short(x)}", key=_key(name, key)
        )


def _short(x: object) -> str:
    text = repr(x)
    return text if len(text) <= 60 else text[:57] + "..."


def _key(name: str, key: KeyLike | None) -> Key | None:
    """The key of errors about ``name``: ``key`` if given, else ``name`` if it is a key path."""
    if key is not None:
        return parse_key(key)
    try:
        return parse_key(name)
    except ValueError:
        return None


def as_finite_array(
    x: ArrayLike,
    name: str,
    *,
    ndim: int | None = None,
    error: type[SlaftError] = SlaftError,
    max_abs: float = MAX_ABS,
    key: KeyLike | None = None,
) -> NDArray[np.float64]:
    """Return ``x`` as a float array; reject non-numeric input (strings, booleans), wrong
    ``ndim``, NaN, inf and magnitudes above ``max_abs``."""
    k = _key(name, key)
    if isinstance(x, str | bytes | bool | np.bool_):
        raise error(f"{name} must be numeric, got {_short(x)}", key=k)
    try:
        raw = np.asarray(x)
        if raw.dtype.kind not in "iuf":
            raise TypeError(raw.dtype)
        a = raw.astype(float)
    except (TypeError, ValueError, OverflowError, RecursionError) as exc:
        raise error(f"{name} must be numeric, got {_short(x)}", key=k) from exc
    if ndim is not None and a.ndim != ndim:
        raise error(f"{name} must be a {ndim}-D array, got shape {a.shape}", key=k)
    bad = ~np.isfinite(a)
    if bad.any():
        idx = tuple(int(i) for i in np.argwhere(bad)[0])
        at = None if k is None else (*k, *idx)
        raise error(f"{name} contains a non-finite value ({a[idx]}) at index {idx}", key=at)
    big = np.abs(a) > max_abs
    if big.any():
        idx = tuple(int(i) for i in np.argwhere(big)[0])
        at = None if k is None else (*k, *idx)
        raise error(
            f"{name} contains {a[idx]:g} at index {idx}: out of range (|x| ≤ {max_abs:g})", key=at
        )
    return a


def as_vector(
    x: ArrayLike,
    name: str,
    d: int,
    *,
    error: type[SlaftError] = SlaftError,
    key: KeyLike | None = None,
) -> NDArray[np.float64]:
    """A finite vector of length ``d``."""
    a = as_finite_array(x, name, error=error, key=key)
    if a.shape != (d,):
        raise error(f"{name} must have {d} components, got shape {a.shape}", key=_key(name, key))
    return a


def as_square_matrix(
    x: ArrayLike,
    name: str,
    d: int,
    *,
    error: type[SlaftError] = SlaftError,
    key: KeyLike | None = None,
) -> NDArray[np.float64]:
    """A finite ``d x d`` matrix."""
    a = as_finite_array(x, name, error=error, key=key)
    if a.shape != (d, d):
        raise error(f"{name} must be a {d}x{d} matrix, got shape {a.shape}", key=_key(name, key))
    return a


def as_nominal(
    r: ArrayLike, *, error: type[SlaftError] = FormationError, key: KeyLike = "nominal"
) -> NDArray[np.float64]:
    """Nominal configuration: ``n x d`` finite array, ``d`` in {2, 3}, no coincident points."""
    a = as_finite_array(r, "nominal configuration", ndim=2, error=error, key=key)
    n, d = a.shape
    if d not in (2, 3):
        raise error(
            f"nominal configuration must have 2 or 3 columns (d = 2 or 3), got {d}", key=key
        )
    if n < d + 2:
        raise error(f"nominal configuration needs at least d+2 = {d + 2} agents, got {n}", key=key)
    scale = max(float(np.abs(a).max()), 1.0)
    pairs = close_pairs(a, 1e-9 * scale)
    if pairs.size:
        i, j = sorted(int(v) for v in pairs[np.lexsort(pairs.T[::-1])][0])
        raise error(
            f"nominal positions of agents {i} and {j} coincide ({a[i].tolist()})",
            key=(*parse_key(key), j),
        )
    return a


#: Up to this many points :func:`close_pairs` compares all pairs with numpy (and scipy.spatial,
#: a third of a second to import, is not loaded).
DENSE_PAIRS_MAX = 256


def close_pairs(a: NDArray[np.float64], radius: float) -> NDArray[np.int64]:
    """The pairs (i, j), i < j, of rows of ``a`` at most ``radius`` apart, shape (k, 2).

    >>> close_pairs(np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 0.0]]), 1e-9).tolist()
    [[0, 2]]
    """
    n = a.shape[0]
    if n > DENSE_PAIRS_MAX:
        from scipy.spatial import cKDTree

        return cKDTree(a).query_pairs(radius, output_type="ndarray")
    i, j = np.triu_indices(n, 1)
    near = np.linalg.norm(a[j] - a[i], axis=1) <= radius
    return np.stack([i[near], j[near]], axis=1)


def as_edges(
    edges: ArrayLike | Sequence[Sequence[int]],
    n: int,
    *,
    name: str = "edges",
    error: type[SlaftError] = FormationError,
    allow_empty: bool = False,
    key: KeyLike | None = None,
) -> NDArray[np.int64]:
    """Edge list ``m x 2`` of agent indices in ``[0, n)``; no self or repeated edges."""
    kk = _key(name, key)

    def at(k: int) -> Key | None:
        return None if kk is None else (*kk, k)

    raw = np.asarray(edges, dtype=object)
    if raw.size == 0:
        if allow_empty:
            return np.zeros((0, 2), dtype=np.int64)
        raise error(f"{name} is empty", key=kk)
    if raw.ndim != 2 or raw.shape[1] != 2:
        raise error(f"{name} must be a list of [i, j] pairs, got shape {raw.shape}", key=kk)
    flat = raw.ravel()
    is_int = np.array(
        [
            (isinstance(v, int | np.integer) and not isinstance(v, bool))
            or (isinstance(v, float | np.floating) and float(v).is_integer())
            for v in flat
        ]
    )
    if not is_int.all():
        k = int(np.flatnonzero(~is_int)[0]) // 2
        raise error(f"{name}[{k}] = {list(raw[k])}: agent indices must be integers", key=at(k))
    out = np.array(flat.tolist(), dtype=float).astype(np.int64).reshape(raw.shape)
    bad = ((out < 0) | (out >= n)).any(axis=1)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        raise error(
            f"{name}[{k}] = {out[k].tolist()}: agent index out of range 0..{n - 1}", key=at(k)
        )
    self_e = out[:, 0] == out[:, 1]
    if self_e.any():
        k = int(np.flatnonzero(self_e)[0])
        raise error(f"{name}[{k}] = {out[k].tolist()} is a self edge", key=at(k))
    key = np.sort(out, axis=1)
    _, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
    inverse = inverse.ravel()
    dup = first[inverse] != np.arange(out.shape[0])
    if dup.any():
        k = int(np.flatnonzero(dup)[0])
        raise error(
            f"{name}[{k}] = {out[k].tolist()} repeats {name}[{int(first[inverse[k]])}]", key=at(k)
        )
    return out


def as_leaders(
    leaders: ArrayLike,
    n: int,
    d: int,
    *,
    error: type[SlaftError] = FormationError,
    key: KeyLike = "leaders",
) -> NDArray[np.int64]:
    """Sorted leader indices: integers in ``[0, n)``, no repeats, at least ``d+1``, not all."""
    kk = parse_key(key)
    raw = np.atleast_1d(np.asarray(leaders, dtype=object))
    if raw.ndim != 1:
        raise error(f"leaders must be a flat list of agent indices, got shape {raw.shape}", key=kk)
    vals: list[int] = []
    for k, v in enumerate(raw):
        ok = isinstance(v, int | np.integer) and not isinstance(v, bool)
        if not ok and not (isinstance(v, float | np.floating) and float(v).is_integer()):
            raise error(f"leaders: {v!r} is not an agent index", key=(*kk, k))
        vals.append(int(v))
    for k, v in enumerate(vals):
        if not 0 <= v < n:
            raise error(f"leaders: agent {v} out of range 0..{n - 1}", key=(*kk, k))
    if len(set(vals)) != len(vals):
        dup = next(v for v in vals if vals.count(v) > 1)
        k = vals.index(dup, vals.index(dup) + 1)
        raise error(f"leaders: agent {dup} is listed twice", key=(*kk, k))
    if len(vals) < d + 1:
        raise error(
            f"at least d+1 = {d + 1} leaders are needed to affinely span R^{d}, got {len(vals)}",
            key=kk,
        )
    if len(vals) >= n:
        raise error("every agent is a leader: at least one follower is needed", key=kk)
    return np.array(sorted(vals), dtype=np.int64)


_LONG_DIGITS = re.compile(r"[0-9][0-9_]{3000,}")


def long_number_error(
    text: str, label: str, *, error: type[SlaftError] = SlaftError, what: str | None = None
) -> SlaftError:
    """The one-line error for TOML ``text`` holding an integer too long for Python to convert
    (more than ``sys.get_int_max_str_digits()`` digits; tomllib raises a bare ValueError):
    it names the key and line of the first such number, or ``what``."""
    m = _LONG_DIGITS.search(text)
    where = what or label
    if m is not None and what is None:
        line = text.count("\n", 0, m.start()) + 1
        start = text.rfind("\n", 0, m.start()) + 1
        key = text[start : m.start()].partition("=")[0].strip() or "a value"
        where = f"{key} ({label}, line {line})"
    digits = f"{len(m.group().replace('_', ''))} digits" if m else "too many digits"
    return error(f"{where}: a number of {digits}, too long to read (numbers above 1e15 in "
                 "magnitude are refused anyway)")  # fmt: skip
