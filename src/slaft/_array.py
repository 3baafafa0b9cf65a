"""Small array helpers shared by the layers (no slaft imports)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["norm_last"]


def norm_last(a: NDArray[np.float64]) -> NDArray[np.float64]:
    """Euclidean norm over the last (short) axis: ``np.linalg.norm(a, axis=-1)``, bit for bit.

    The squares are added coordinate by coordinate, in the order numpy's reduction adds
    them, without its slow reduction over a 2- or 3-long axis (about 4× faster on a
    batch's record).

    >>> norm_last(np.array([[3.0, 4.0], [6.0, 8.0]]))
    array([ 5., 10.])
    """
    s = np.zeros(a.shape[:-1])
    for c in range(a.shape[-1]):
        s += a[..., c] * a[..., c]
    return np.sqrt(s)
