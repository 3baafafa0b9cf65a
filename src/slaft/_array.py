"""Small array helpers shared by the layers (no slaft imports)."""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
from numpy.typing import NDArray

__all__ = ["edge_lengths", "norm_last"]


def _root_sum_squares(parts: Iterable[NDArray[np.float64]]) -> NDArray[np.float64]:
    """sqrt(x_0² + x_1² + ...), added in this order (as numpy's reduction over an axis)."""
    s: NDArray[np.float64] | None = None
    for x in parts:
        s = x * x if s is None else s + x * x
    assert s is not None
    return np.sqrt(s)


def norm_last(a: NDArray[np.float64]) -> NDArray[np.float64]:
    """Euclidean norm over the last (short) axis: ``np.linalg.norm(a, axis=-1)``, bit for bit.

    The squares are added coordinate by coordinate, in the order numpy's reduction adds
    them, without its slow reduction over a 2- or 3-long axis (about 4× faster on a
    batch's record).

    >>> norm_last(np.array([[3.0, 4.0], [6.0, 8.0]]))
    array([ 5., 10.])
    """
    return _root_sum_squares(a[..., c] for c in range(a.shape[-1]))


def edge_lengths(pos: NDArray[np.float64], edges: NDArray[np.int64]) -> NDArray[np.float64]:
    """‖p_j − p_i‖ of every edge (i, j): ``pos`` (..., agent, coordinate) → (..., edge).

    :func:`norm_last` of the differences (the same numbers), indexing the agents of one
    coordinate at a time: several times faster on a batch's record than indexing them
    across the coordinates.

    >>> edge_lengths(np.array([[0.0, 0.0], [3.0, 4.0], [6.0, 8.0]]), np.array([[0, 1], [0, 2]]))
    array([ 5., 10.])
    """
    i, j = edges[:, 0], edges[:, 1]
    return _root_sum_squares(
        pos[..., c][..., j] - pos[..., c][..., i] for c in range(pos.shape[-1])
    )
