"""Input checks, in one place.

Each function takes raw user input, returns it as a clean numpy array, and raises the given
exception type (a :class:`slaft.errors.SlaftError`) with a message naming the offending item.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from .errors import FormationError, SlaftError

__all__ = [
    "as_edges",
    "as_finite_array",
    "as_leaders",
    "as_nominal",
    "as_square_matrix",
    "as_vector",
]


def as_finite_array(
    x: ArrayLike, name: str, *, ndim: int | None = None, error: type[SlaftError] = SlaftError
) -> NDArray[np.float64]:
    """Return ``x`` as a float array; reject non-numeric input, wrong ``ndim``, NaN and inf."""
    try:
        a = np.asarray(x, dtype=float)
    except (TypeError, ValueError) as exc:
        raise error(f"{name} must be numeric, got {x!r}") from exc
    if ndim is not None and a.ndim != ndim:
        raise error(f"{name} must be a {ndim}-D array, got shape {a.shape}")
    bad = ~np.isfinite(a)
    if bad.any():
        idx = tuple(int(i) for i in np.argwhere(bad)[0])
        raise error(f"{name} contains a non-finite value ({a[idx]}) at index {idx}")
    return a


def as_vector(
    x: ArrayLike, name: str, d: int, *, error: type[SlaftError] = SlaftError
) -> NDArray[np.float64]:
    """A finite vector of length ``d``."""
    a = as_finite_array(x, name, error=error)
    if a.shape != (d,):
        raise error(f"{name} must have {d} components, got shape {a.shape}")
    return a


def as_square_matrix(
    x: ArrayLike, name: str, d: int, *, error: type[SlaftError] = SlaftError
) -> NDArray[np.float64]:
    """A finite ``d x d`` matrix."""
    a = as_finite_array(x, name, error=error)
    if a.shape != (d, d):
        raise error(f"{name} must be a {d}x{d} matrix, got shape {a.shape}")
    return a


def as_nominal(r: ArrayLike, *, error: type[SlaftError] = FormationError) -> NDArray[np.float64]:
    """Nominal configuration: ``n x d`` finite array, ``d`` in {2, 3}, no coincident points."""
    a = as_finite_array(r, "nominal configuration", ndim=2, error=error)
    n, d = a.shape
    if d not in (2, 3):
        raise error(f"nominal configuration must have 2 or 3 columns (d = 2 or 3), got {d}")
    if n < d + 2:
        raise error(f"nominal configuration needs at least d+2 = {d + 2} agents, got {n}")
    scale = max(float(np.abs(a).max()), 1.0)
    pairs = cKDTree(a).query_pairs(1e-9 * scale, output_type="ndarray")
    if pairs.size:
        i, j = sorted(int(v) for v in pairs[np.lexsort(pairs.T[::-1])][0])
        raise error(f"nominal positions of agents {i} and {j} coincide ({a[i].tolist()})")
    return a


def as_edges(
    edges: ArrayLike | Sequence[Sequence[int]],
    n: int,
    *,
    name: str = "edges",
    error: type[SlaftError] = FormationError,
    allow_empty: bool = False,
) -> NDArray[np.int64]:
    """Edge list ``m x 2`` of agent indices in ``[0, n)``; no self or repeated edges."""
    raw = np.asarray(edges, dtype=object)
    if raw.size == 0:
        if allow_empty:
            return np.zeros((0, 2), dtype=np.int64)
        raise error(f"{name} is empty")
    if raw.ndim != 2 or raw.shape[1] != 2:
        raise error(f"{name} must be a list of [i, j] pairs, got shape {raw.shape}")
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
        raise error(f"{name}[{k}] = {list(raw[k])}: agent indices must be integers")
    out = np.array(flat.tolist(), dtype=float).astype(np.int64).reshape(raw.shape)
    bad = ((out < 0) | (out >= n)).any(axis=1)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        raise error(f"{name}[{k}] = {out[k].tolist()}: agent index out of range 0..{n - 1}")
    self_e = out[:, 0] == out[:, 1]
    if self_e.any():
        k = int(np.flatnonzero(self_e)[0])
        raise error(f"{name}[{k}] = {out[k].tolist()} is a self edge")
    key = np.sort(out, axis=1)
    _, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
    inverse = inverse.ravel()
    dup = first[inverse] != np.arange(out.shape[0])
    if dup.any():
        k = int(np.flatnonzero(dup)[0])
        raise error(f"{name}[{k}] = {out[k].tolist()} repeats {name}[{int(first[inverse[k]])}]")
    return out


def as_leaders(
    leaders: ArrayLike, n: int, d: int, *, error: type[SlaftError] = FormationError
) -> NDArray[np.int64]:
    """Sorted leader indices: integers in ``[0, n)``, no repeats, at least ``d+1``, not all."""
    raw = np.atleast_1d(np.asarray(leaders, dtype=object))
    if raw.ndim != 1:
        raise error(f"leaders must be a flat list of agent indices, got shape {raw.shape}")
    vals: list[int] = []
    for v in raw:
        ok = isinstance(v, int | np.integer) and not isinstance(v, bool)
        if not ok and not (isinstance(v, float | np.floating) and float(v).is_integer()):
            raise error(f"leaders: {v!r} is not an agent index")
        vals.append(int(v))
    for v in vals:
        if not 0 <= v < n:
            raise error(f"leaders: agent {v} out of range 0..{n - 1}")
    if len(set(vals)) != len(vals):
        dup = next(v for v in vals if vals.count(v) > 1)
        raise error(f"leaders: agent {dup} is listed twice")
    if len(vals) < d + 1:
        raise error(
            f"at least d+1 = {d + 1} leaders are needed to affinely span R^{d}, got {len(vals)}"
        )
    if len(vals) >= n:
        raise error("every agent is a leader: at least one follower is needed")
    return np.array(sorted(vals), dtype=np.int64)
