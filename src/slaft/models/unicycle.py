r"""2-D unicycle model of Remark rema:2D (fixed altitude).

.. math::  \dot x = v\cos\theta,\qquad \dot y = v\sin\theta,\qquad \dot\theta = \omega,

state :math:`(x, y, \theta)` [m, m, rad], inputs speed :math:`v` [m/s] and turn rate
:math:`\omega` [rad/s]. θ is the heading from +x toward +y (counter-clockwise seen from
above, frame x east/forward, y north/left), so :math:`\mathbf h = [\cos\theta,
\sin\theta]^T` and :math:`\mathbf h^\perp = [-\sin\theta, \cos\theta]^T` as in the
remark. The model accepts any sign of v; a fixed-wing cannot fly v <= 0 (or below stall),
which the controller/engine must flag (docs/clarifications.md §5).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._jit import jit
from ..errors import ModelError

__all__ = ["Unicycle2D", "unicycle_rates"]


@jit
def unicycle_rates(v: float, theta: float, omega: float) -> tuple[float, float, float]:
    """Right-hand side of the 2-D unicycle (Remark rema:2D) for one agent.

    Parameters
    ----------
    v : float
        Speed [m/s].
    theta : float
        Heading [rad] from +x toward +y.
    omega : float
        Turn rate [rad/s].

    Returns
    -------
    xd, yd, thetad : float
    """
    return v * math.cos(theta), v * math.sin(theta), omega


class Unicycle2D:
    """2-D unicycle of Remark rema:2D (numpy, vectorised over agents).

    State ``(x, y, theta)``, inputs ``(v, omega)``.
    """

    state_names: tuple[str, ...] = ("x", "y", "theta")
    input_names: tuple[str, ...] = ("v", "omega")

    @property
    def n_states(self) -> int:
        return len(self.state_names)

    @property
    def n_inputs(self) -> int:
        return len(self.input_names)

    def rates(self, state: ArrayLike, inputs: ArrayLike) -> NDArray[np.float64]:
        """State derivative, shape (..., 3), of ``state`` (..., 3) under ``inputs`` (..., 2)."""
        s = np.asarray(state, dtype=float)
        u = np.asarray(inputs, dtype=float)
        if s.ndim == 0 or s.shape[-1] != 3:
            raise ModelError(f"state must have shape (..., 3), got {s.shape}", key="state")
        if u.ndim == 0 or u.shape[-1] != 2:
            raise ModelError(f"inputs must have shape (..., 2), got {u.shape}", key="inputs")
        theta = s[..., 2]
        v, omega = u[..., 0], u[..., 1]
        out = [v * np.cos(theta), v * np.sin(theta), omega]
        return np.stack(np.broadcast_arrays(*out), axis=-1)

    @staticmethod
    def heading(state: ArrayLike) -> NDArray[np.float64]:
        """Unit heading h = [cos θ, sin θ], shape (..., 2)."""
        theta = np.asarray(state, dtype=float)[..., 2]
        return np.stack([np.cos(theta), np.sin(theta)], axis=-1)
