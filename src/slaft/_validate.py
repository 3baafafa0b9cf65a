"""Input checks, in one place.

Each function takes raw user input, returns it as a clean numpy array, and raises the given
exception type (a :class:`slaft.errors.SlaftError`) with a message naming the offending item
and its ``key`` (by default ``name`` when that is a key path such as ``"initial.positions"``).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from .errors import FormationError, Key, KeyLike, SlaftError, parse_key

__all__ = [
    "as_edges",
    "as_finite_array",
    "as_leaders",
    "as_nominal",
    "as_square_matrix",
    "as_vector",
]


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
    key: KeyLike | None = None,
) -> NDArray[np.float64]:
    """Return ``x`` as a float array; reject non-numeric input, wrong ``ndim``, NaN and inf."""
    k = _key(name, key)
    try:
        a = np.asarray(x, dtype=float)
    except (TypeError, ValueError) as exc:
        raise error(f"{name} must be numeric, got {x!r}", key=k) from exc
    if ndim is not None and a.ndim != ndim:
        raise error(f"{name} must be a {ndim}-D array, got shape {a.shape}", key=k)
    bad = ~np.isfinite(a)
    if bad.any():
        idx = tuple(int(i) for i in np.argwhere(bad)[0])
        at = None if k is None else (*k, *idx)
        raise error(f"{name} contains a non-finite value ({a[idx]}) at index {idx}", key=at)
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
    pairs = cKDTree(a).query_pairs(1e-9 * scale, output_type="ndarray")
    if pairs.size:
        i, j = sorted(int(v) for v in pairs[np.lexsort(pairs.T[::-1])][0])
        raise error(
            f"nominal positions of agents {i} and {j} coincide ({a[i].tolist()})",
            key=(*parse_key(key), j),
        )
    return a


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
