r"""Airframe parameters of a fixed-wing UAV and its drag model.

The paper (eq. 3d_unicycle) calls the drag force the "air friction" :math:`F_i` and leaves
it unspecified. slaft uses the simplest physically sensible choice, a quadratic parasite
drag with a constant drag coefficient,

.. math::  F(v) = \tfrac12 \rho S C_D v^2 = k_D v^2, \qquad k_D = \tfrac12 \rho S C_D,

where :math:`\rho` is the air density, :math:`S` the wing area and :math:`C_D` a constant
drag coefficient. Induced drag (which grows with the lift coefficient) is neglected: with
the small load factors of formation flight it changes the thrust the conversion eq.
3D_Trans1 asks for by a few percent and none of the kinematics. The drag only enters the
real thrust :math:`T`; the matrix model (eq. 3D_unicycle_matrix) and everything the
controller sees are independent of it.

Units are SI throughout: kg, m², kg/m³, m/s², N.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import ModelError

__all__ = ["Airframe"]


def _check(name: str, value: object, *, allow_zero: bool) -> float:
    """Return ``value`` as a float; raise :class:`ModelError` naming ``Airframe.<name>``."""
    label = f"Airframe.{name}"
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise ModelError(f"{label} must be a real number, got {value!r}", key=name)
    x = float(value)
    if not math.isfinite(x):
        raise ModelError(f"{label} must be finite, got {x}", key=name)
    if allow_zero and x < 0.0:
        raise ModelError(f"{label} must be >= 0, got {x}", key=name)
    if not allow_zero and x <= 0.0:
        raise ModelError(f"{label} must be > 0, got {x}", key=name)
    return x


@dataclass(frozen=True, slots=True)
class Airframe:
    r"""Mass and aerodynamic constants of one fixed-wing UAV (point-mass model).

    Defaults describe a small electric UAV (about 1.5 kg, 1.3 m span) at sea level.

    Parameters
    ----------
    mass : float, default 1.5
        Mass :math:`m` [kg], > 0.
    wing_area : float, default 0.3
        Reference (wing) area :math:`S` [m²], > 0.
    cd0 : float, default 0.03
        Constant drag coefficient :math:`C_D` [-], >= 0 (0 gives a drag-free plant).
    rho : float, default 1.225
        Air density :math:`\rho` [kg/m³], > 0 (ISA sea level).
    g : float, default 9.81
        Gravitational acceleration [m/s²], > 0.

    Raises
    ------
    ModelError
        If a field is not a finite real number or is out of range; the message names the
        field, e.g. ``"Airframe.mass must be > 0, got -1.0"``.

    Notes
    -----
    The drag model is :math:`F(v) = k_D v^2` with :math:`k_D = \tfrac12\rho S C_D`
    (:attr:`drag_coeff`); see the module docstring for why. With the defaults
    :math:`k_D \approx 5.5\times10^{-3}` kg/m, i.e. 1.24 N of drag at 15 m/s.
    """

    mass: float = 1.5
    wing_area: float = 0.3
    cd0: float = 0.03
    rho: float = 1.225
    g: float = 9.81

    def __post_init__(self) -> None:
        for f in fields(self):
            value = _check(f.name, getattr(self, f.name), allow_zero=(f.name == "cd0"))
            object.__setattr__(self, f.name, value)

    @property
    def drag_coeff(self) -> float:
        r"""Quadratic drag constant :math:`k_D = \tfrac12 \rho S C_D` [kg/m], F = k_D v²."""
        return 0.5 * self.rho * self.wing_area * self.cd0

    @property
    def weight(self) -> float:
        """Weight :math:`m g` [N]."""
        return self.mass * self.g

    def drag(self, v: ArrayLike) -> NDArray[np.float64] | float:
        """Drag force :math:`F(v) = k_D v^2` [N] for airspeed(s) ``v`` [m/s] (vectorised).

        Returns a float for scalar input and an array of ``v``'s shape otherwise.
        """
        a = np.asarray(v, dtype=float)
        out = self.drag_coeff * a * a
        return float(out) if out.ndim == 0 else out

    def load_factor(self, lift: ArrayLike) -> NDArray[np.float64] | float:
        """Load factor :math:`n = L / (m g)` [-] for lift force(s) ``lift`` [N] (vectorised).

        Level, unbanked flight has n = 1; a level turn at bank ϱ has n = 1 / cos ϱ.
        """
        a = np.asarray(lift, dtype=float)
        out = a / self.weight
        return float(out) if out.ndim == 0 else out
