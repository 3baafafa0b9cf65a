r"""Fixed-wing UAV plants: the 6-state point-mass model, its matrix form, and the conversion.

Two parameterisations of the same motion are provided (Section 3.1 of the paper):

* **6-state model, eq. 3d_unicycle** — state :math:`(x, y, z, v, \alpha, \beta)`, real
  inputs thrust :math:`T`, lift :math:`L`, bank angle :math:`\varrho`:

  .. math::
     \dot x = v\cos\alpha\cos\beta,\quad \dot y = v\cos\alpha\sin\beta,\quad
     \dot z = v\sin\alpha,\quad \dot v = -g\sin\alpha + \frac{T-F(v)}{m},

     \dot\alpha = \frac{L\cos\varrho - m g\cos\alpha}{m v},\qquad
     \dot\beta = \frac{L\sin\varrho}{m v\cos\alpha}.

* **Matrix model, eq. 3D_unicycle_matrix** — state :math:`(\mathbf p, \mathbf h, v)`,
  virtual inputs :math:`\tau` (virtual thrust, m/s²) and :math:`\boldsymbol\omega`
  (angular velocity in the inertial frame, rad/s):
  :math:`\dot{\mathbf p} = R\mathbf u = v\mathbf h`,
  :math:`\dot{\mathbf h} = \boldsymbol\omega^\wedge\mathbf h = \boldsymbol\omega\times\mathbf h`,
  :math:`\dot v = \tau`, with the heading :math:`\mathbf h = R e_1 =
  [\cos\alpha\cos\beta, \cos\alpha\sin\beta, \sin\alpha]^T` (first column of
  :math:`R`, eq. Dot_Rotation, :math:`\chi = -\alpha`).

The controller commands :math:`(\tau, \boldsymbol\omega)`; the real inputs follow from
eqs. 3D_Trans1-3, done right (docs/clarifications.md §3): the paper writes :math:`\omega^z` for
:math:`\dot\beta`, which holds only for its particular :math:`\boldsymbol\omega`
(eq. Dot_Rotation). A controller's :math:`\boldsymbol\omega` is a general 3-vector, so the
angle rates are taken from :math:`\dot{\mathbf h} = \boldsymbol\omega\times\mathbf h`:

.. math::
   \dot\alpha = \dot h_z / \cos\alpha = \omega_x\sin\beta - \omega_y\cos\beta,\qquad
   \dot\beta = \frac{-\sin\beta\,\dot h_x + \cos\beta\,\dot h_y}{\cos\alpha}
             = \omega_z - \tan\alpha\,(\omega_x\cos\beta + \omega_y\sin\beta),

and then, with :math:`\chi = -\alpha`,

.. math::
   T = m\tau + F(v) - m g\sin\chi \quad\text{(eq. 3D\_Trans1)},\qquad
   L = m\sqrt{(v\cos\chi\,\dot\beta)^2 + (g\cos\chi - v\dot\chi)^2}
   \quad\text{(eq. 3D\_Trans2)},

   \varrho = \operatorname{atan2}(v\cos\chi\,\dot\beta,\; g\cos\chi - v\dot\chi)
   \quad\text{(eq. 3D\_Trans3, atan2 instead of } \tan^{-1}\text{)}.

Substituting these into eq. 3d_unicycle gives :math:`\dot v = \tau` and exactly the
:math:`\dot\alpha, \dot\beta` above, i.e. the same :math:`\dot{\mathbf h}`; only the
component of :math:`\boldsymbol\omega` perpendicular to :math:`\mathbf h` matters. With
:math:`\tan^{-1}` the bank would be wrong by π whenever :math:`g\cos\chi < v\dot\chi`
(a push-over harder than 1 g); atan2 keeps :math:`L\cos\varrho` and :math:`L\sin\varrho`
right for all signs, with :math:`L \ge 0`.

Conventions
-----------
Right-handed inertial frame: x east/forward, y north/left, z up. :math:`\alpha` is the
flight-path angle, positive climbing; :math:`\beta` the heading, measured from +x toward +y
(counter-clockwise seen from above). A positive bank :math:`\varrho` therefore turns toward
+y (a left turn, :math:`\dot\beta > 0`) — the opposite sign of the aviation NED habit.
SI units: m, m/s, m/s², rad, rad/s, N, kg.

Singularities
-------------
Eq. 3d_unicycle divides by :math:`v` and by :math:`\cos\alpha`; the conversion divides by
:math:`\cos\alpha` (through :math:`\tan\alpha`). The kernels do **not** check: at
:math:`v = 0` they return inf/nan, and as :math:`|\alpha| \to 90°` they return huge or
non-finite values (numba ``error_model="numpy"``, so nothing raises inside compiled code).
The caller (the simulation engine) must stop a run with a clear status when
:math:`v \le v_{min}` or :math:`|\alpha| \ge` :data:`ALPHA_SINGULAR`. The matrix model
has no such singularity (but :math:`\boldsymbol\omega` from the controller has 1/v).

Kernels vs classes
------------------
The ``@njit`` scalar kernels (:func:`fixedwing_rates`, :func:`virtual_to_real`,
:func:`matrix_rates`, :func:`heading_from_angles`, :func:`angles_from_heading`,
:func:`load_factor`) handle one agent and are callable from other numba code: the engine's
compiled step calls them per agent. The classes :class:`FixedWingPointMass` and
:class:`FixedWingMatrixModel` and :func:`virtual_to_real_array` are plain-numpy twins,
vectorised over agents, written independently of the kernels as the reference
implementation for analysis and tests.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._jit import jit
from ..errors import ModelError
from .airframe import Airframe

__all__ = [
    "ALPHA_SINGULAR",
    "FixedWingMatrixModel",
    "FixedWingPointMass",
    "angles_from_heading",
    "fixedwing_rates",
    "heading_from_angles",
    "load_factor",
    "matrix_rates",
    "virtual_to_real",
    "virtual_to_real_array",
]

#: Largest |flight-path angle| [rad] (89°) at which the 6-state model and the conversion are
#: still evaluated; the engine stops a run before |α| reaches it (1/cos α in eq. 3d_unicycle).
ALPHA_SINGULAR: float = float(np.deg2rad(89.0))


# --------------------------------------------------------------------------------------------
# compiled scalar kernels (one agent)
# --------------------------------------------------------------------------------------------


@jit
def heading_from_angles(alpha: float, beta: float) -> tuple[float, float, float]:
    r"""Unit heading :math:`\mathbf h = [\cos\alpha\cos\beta, \cos\alpha\sin\beta,
    \sin\alpha]` — the first column of :math:`R` (eq. Dot_Rotation with χ = -α).

    Parameters
    ----------
    alpha, beta : float
        Flight-path angle and heading [rad].

    Returns
    -------
    hx, hy, hz : float
    """
    ca = math.cos(alpha)
    return ca * math.cos(beta), ca * math.sin(beta), math.sin(alpha)


@jit
def angles_from_heading(hx: float, hy: float, hz: float) -> tuple[float, float]:
    r"""Flight-path angle and heading [rad] of a heading vector.

    :math:`\alpha = \operatorname{atan2}(h_z, \sqrt{h_x^2+h_y^2})`, which equals
    :math:`\arcsin h_z` (clipped to ±π/2) for a unit vector but is exact for any length and
    well conditioned near ±90° (the matrix model's :math:`\mathbf h` drifts from unit length
    by the integration error). :math:`\beta = \operatorname{atan2}(h_y, h_x) \in (-π, π]`.
    At :math:`h_x = h_y = 0` (vertical flight) β is 0 by convention.
    """
    return math.atan2(hz, math.hypot(hx, hy)), math.atan2(hy, hx)


@jit
def fixedwing_rates(
    v: float,
    alpha: float,
    beta: float,
    T: float,
    L: float,
    bank: float,
    mass: float,
    g: float,
    drag_coeff: float,
) -> tuple[float, float, float, float, float, float]:
    r"""Right-hand side of the 6-state fixed-wing model, eq. 3d_unicycle, for one agent.

    Parameters
    ----------
    v : float
        Airspeed [m/s] (> 0; the rates have 1/v).
    alpha, beta : float
        Flight-path angle (positive up) and heading (from +x toward +y) [rad].
    T, L : float
        Thrust and lift [N].
    bank : float
        Bank angle ϱ [rad]; positive turns toward +y.
    mass, g : float
        Mass [kg] and gravitational acceleration [m/s²].
    drag_coeff : float
        :math:`k_D` [kg/m] of the drag :math:`F(v) = k_D v^2`
        (:attr:`Airframe.drag_coeff`).

    Returns
    -------
    xd, yd, zd, vd, alphad, betad : float
        :math:`\dot x, \dot y, \dot z` [m/s], :math:`\dot v` [m/s²],
        :math:`\dot\alpha, \dot\beta` [rad/s].

    Notes
    -----
    No checks: v = 0 gives inf/nan, |α| → 90° makes :math:`\dot\beta` blow up
    (see :data:`ALPHA_SINGULAR`).
    """
    ca = math.cos(alpha)
    sa = math.sin(alpha)
    drag = drag_coeff * v * v
    xd = v * ca * math.cos(beta)
    yd = v * ca * math.sin(beta)
    zd = v * sa
    vd = -g * sa + (T - drag) / mass
    alphad = (L * math.cos(bank) - mass * g * ca) / (mass * v)
    betad = L * math.sin(bank) / (mass * v * ca)
    return xd, yd, zd, vd, alphad, betad


@jit
def virtual_to_real(
    v: float,
    alpha: float,
    beta: float,
    tau: float,
    wx: float,
    wy: float,
    wz: float,
    mass: float,
    g: float,
    drag_coeff: float,
) -> tuple[float, float, float, float, float]:
    r"""Real inputs (T, L, ϱ) that realise the virtual inputs (τ, ω), eqs. 3D_Trans1-3.

    The angle rates come from :math:`\dot{\mathbf h} = \boldsymbol\omega\times\mathbf h`
    (not from :math:`\omega_z` as the paper's literal text reads, docs/clarifications.md §3):
    :math:`\dot\alpha = \dot h_z/\cos\alpha = \omega_x\sin\beta - \omega_y\cos\beta`,
    :math:`\dot\beta = (-\sin\beta\,\dot h_x + \cos\beta\,\dot h_y)/\cos\alpha =
    \omega_z - \tan\alpha\,(\omega_x\cos\beta + \omega_y\sin\beta)` (closed forms of
    the same expressions, fewer roundings). Then with χ = -α:
    :math:`T = m\tau + F(v) - m g \sin\chi` (eq. 3D_Trans1),
    :math:`L = m\sqrt{(v\cos\chi\,\dot\beta)^2 + (g\cos\chi - v\dot\chi)^2}`
    (eq. 3D_Trans2), :math:`\varrho = \operatorname{atan2}(v\cos\chi\,\dot\beta,
    g\cos\chi - v\dot\chi)` (eq. 3D_Trans3 with atan2).

    Feeding (T, L, ϱ) into :func:`fixedwing_rates` gives :math:`\dot v = \tau` and the
    returned ``alphad, betad``, so the 6-state model follows the matrix model
    (eq. 3D_unicycle_matrix). Only the part of ω perpendicular to h matters.

    Parameters
    ----------
    v : float
        Airspeed [m/s].
    alpha, beta : float
        Flight-path angle and heading [rad].
    tau : float
        Virtual thrust :math:`\dot v` [m/s²].
    wx, wy, wz : float
        Angular velocity ω in the inertial frame [rad/s].
    mass, g, drag_coeff : float
        [kg], [m/s²], :math:`k_D` [kg/m] (drag :math:`F = k_D v^2`).

    Returns
    -------
    T : float
        Thrust [N]. Can be **negative** when the commanded deceleration exceeds what drag
        and gravity give; no exception — the engine reports (and may saturate) it.
    L : float
        Lift [N], >= 0.
    bank : float
        Bank angle ϱ [rad] in (-π, π]; 0 when L = 0.
    alphad, betad : float
        :math:`\dot\alpha, \dot\beta` [rad/s] implied by ω.

    Notes
    -----
    No checks: as |α| → 90° ``betad`` (and so L, ϱ) blow up (:data:`ALPHA_SINGULAR`).
    """
    ca = math.cos(alpha)
    sa = math.sin(alpha)
    cb = math.cos(beta)
    sb = math.sin(beta)
    alphad = wx * sb - wy * cb
    betad = wz - sa * (wx * cb + wy * sb) / ca
    # chi = -alpha: cos chi = cos alpha, sin chi = -sin alpha, chi_dot = -alpha_dot
    thrust = mass * tau + drag_coeff * v * v + mass * g * sa
    num = v * ca * betad  # v cos(chi) beta_dot           = L sin(bank) / m
    den = g * ca + v * alphad  # g cos(chi) - v chi_dot  = L cos(bank) / m
    lift = mass * math.hypot(num, den)
    bank = math.atan2(num, den)
    return thrust, lift, bank, alphad, betad


@jit
def matrix_rates(
    hx: float,
    hy: float,
    hz: float,
    v: float,
    tau: float,
    wx: float,
    wy: float,
    wz: float,
) -> tuple[float, float, float, float, float, float, float]:
    r"""Right-hand side of the matrix model, eq. 3D_unicycle_matrix, for one agent.

    :math:`\dot{\mathbf p} = R\mathbf u = v\mathbf h`,
    :math:`\dot{\mathbf h} = \boldsymbol\omega^\wedge\mathbf h =
    \boldsymbol\omega\times\mathbf h`, :math:`\dot v = \tau`.

    Parameters
    ----------
    hx, hy, hz : float
        Heading (unit vector; not renormalised here).
    v : float
        Airspeed [m/s].
    tau : float
        Virtual thrust [m/s²].
    wx, wy, wz : float
        Angular velocity in the inertial frame [rad/s].

    Returns
    -------
    pdx, pdy, pdz, hdx, hdy, hdz, vd : float
    """
    hdx = wy * hz - wz * hy
    hdy = wz * hx - wx * hz
    hdz = wx * hy - wy * hx
    return v * hx, v * hy, v * hz, hdx, hdy, hdz, tau


@jit
def load_factor(L: float, mass: float, g: float) -> float:
    """Load factor :math:`n = L/(m g)` [-]."""
    return L / (mass * g)


# --------------------------------------------------------------------------------------------
# numpy reference implementations (vectorised over agents)
# --------------------------------------------------------------------------------------------


def _as_rows(x: ArrayLike, width: int, name: str) -> NDArray[np.float64]:
    a = np.asarray(x, dtype=float)
    if a.ndim == 0 or a.shape[-1] != width:
        raise ModelError(f"{name} must have shape (..., {width}), got {a.shape}", key=name)
    return a


def virtual_to_real_array(
    v: ArrayLike,
    alpha: ArrayLike,
    beta: ArrayLike,
    tau: ArrayLike,
    wx: ArrayLike,
    wy: ArrayLike,
    wz: ArrayLike,
    mass: ArrayLike,
    g: ArrayLike,
    drag_coeff: ArrayLike,
) -> tuple[NDArray[np.float64], ...]:
    r"""Vectorised :func:`virtual_to_real` (eqs. 3D_Trans1-3), plain numpy.

    docs/clarifications.md §3.

    All arguments broadcast against each other; returns ``(T, L, bank, alphad, betad)``,
    each an array of the broadcast shape. Written independently of the kernel, with the
    :math:`\dot{\mathbf h} = \boldsymbol\omega\times\mathbf h` route literally, so the
    two cross-check each other.
    """
    v, alpha, beta, tau, wx, wy, wz, mass, g, kd = np.broadcast_arrays(
        *(
            np.asarray(a, dtype=float)
            for a in (v, alpha, beta, tau, wx, wy, wz, mass, g, drag_coeff)
        )
    )
    h = np.stack(
        [np.cos(alpha) * np.cos(beta), np.cos(alpha) * np.sin(beta), np.sin(alpha)], axis=-1
    )
    hd = np.cross(np.stack([wx, wy, wz], axis=-1), h)
    ca = np.cos(alpha)
    with np.errstate(divide="ignore", invalid="ignore"):
        alphad = hd[..., 2] / ca
        betad = (-np.sin(beta) * hd[..., 0] + np.cos(beta) * hd[..., 1]) / ca
    chi = -alpha
    chid = -alphad
    T = mass * tau + kd * v**2 - mass * g * np.sin(chi)
    num = v * np.cos(chi) * betad
    den = g * np.cos(chi) - v * chid
    L = mass * np.hypot(num, den)
    bank = np.arctan2(num, den)
    return T, L, bank, alphad, betad


class FixedWingPointMass:
    r"""6-state fixed-wing point-mass model, eq. 3d_unicycle (numpy, vectorised over agents).

    State :math:`(x, y, z, v, \alpha, \beta)` [m, m, m, m/s, rad, rad]; inputs
    :math:`(T, L, \varrho)` [N, N, rad]. See the module docstring for the frame and the
    singularities (1/v, 1/cos α).

    Parameters
    ----------
    airframe : Airframe, optional
        Mass, gravity and drag; the default :class:`Airframe` if omitted.
    """

    state_names: tuple[str, ...] = ("x", "y", "z", "v", "alpha", "beta")
    input_names: tuple[str, ...] = ("T", "L", "bank")

    def __init__(self, airframe: Airframe | None = None) -> None:
        if airframe is None:
            airframe = Airframe()
        if not isinstance(airframe, Airframe):
            raise ModelError(
                f"airframe must be an Airframe, got {type(airframe).__name__}", key="airframe"
            )
        self.airframe = airframe

    @property
    def n_states(self) -> int:
        return len(self.state_names)

    @property
    def n_inputs(self) -> int:
        return len(self.input_names)

    def rates(self, state: ArrayLike, inputs: ArrayLike) -> NDArray[np.float64]:
        r"""State derivative, eq. 3d_unicycle.

        Parameters
        ----------
        state : array_like, shape (..., 6)
        inputs : array_like, shape (..., 3)
            ``(T, L, bank)``; broadcasts against ``state``'s leading shape.

        Returns
        -------
        ndarray, shape (..., 6)
            :math:`(\dot x, \dot y, \dot z, \dot v, \dot\alpha, \dot\beta)`.
        """
        s = _as_rows(state, 6, "state")
        u = _as_rows(inputs, 3, "inputs")
        af = self.airframe
        m, g = af.mass, af.g
        _, _, _, v, alpha, beta = np.moveaxis(s, -1, 0)
        T, L, bank = np.moveaxis(u, -1, 0)
        with np.errstate(divide="ignore", invalid="ignore"):
            out = [
                v * np.cos(alpha) * np.cos(beta),
                v * np.cos(alpha) * np.sin(beta),
                v * np.sin(alpha),
                -g * np.sin(alpha) + (T - af.drag_coeff * v**2) / m,
                (L * np.cos(bank) - m * g * np.cos(alpha)) / (m * v),
                L * np.sin(bank) / (m * v * np.cos(alpha)),
            ]
        return np.stack(np.broadcast_arrays(*out), axis=-1)

    def inputs_from_virtual(
        self, state: ArrayLike, tau: ArrayLike, omega: ArrayLike
    ) -> NDArray[np.float64]:
        """Real inputs ``(T, L, bank)``, shape (..., 3), realising (τ, ω), eqs. 3D_Trans1-3.

        ``tau`` has the leading shape of ``state`` (or broadcasts), ``omega`` shape (..., 3).
        """
        s = _as_rows(state, 6, "state")
        w = _as_rows(omega, 3, "omega")
        af = self.airframe
        T, L, bank, _, _ = virtual_to_real_array(
            s[..., 3],
            s[..., 4],
            s[..., 5],
            tau,
            w[..., 0],
            w[..., 1],
            w[..., 2],
            af.mass,
            af.g,
            af.drag_coeff,
        )
        return np.stack([T, L, bank], axis=-1)

    def load_factor(self, inputs: ArrayLike) -> NDArray[np.float64]:
        """Load factor :math:`L/(m g)` of inputs shape (..., 3)."""
        u = _as_rows(inputs, 3, "inputs")
        return u[..., 1] / self.airframe.weight

    @staticmethod
    def heading(state: ArrayLike) -> NDArray[np.float64]:
        """Unit heading h, shape (..., 3), of states shape (..., 6)."""
        s = _as_rows(state, 6, "state")
        a, b = s[..., 4], s[..., 5]
        return np.stack([np.cos(a) * np.cos(b), np.cos(a) * np.sin(b), np.sin(a)], axis=-1)

    @classmethod
    def to_matrix_state(cls, state: ArrayLike) -> NDArray[np.float64]:
        """Matrix-model state ``(x, y, z, hx, hy, hz, v)`` of 6-state states (..., 6)."""
        s = _as_rows(state, 6, "state")
        return np.concatenate([s[..., :3], cls.heading(s), s[..., 3:4]], axis=-1)


class FixedWingMatrixModel:
    r"""Matrix form of the fixed-wing model, eq. 3D_unicycle_matrix (numpy, vectorised).

    State :math:`(\mathbf p, \mathbf h, v)` = ``(x, y, z, hx, hy, hz, v)`` [m, -, m/s];
    inputs :math:`(\tau, \boldsymbol\omega)` = ``(tau, wx, wy, wz)`` [m/s², rad/s].
    Purely kinematic (no airframe): :math:`\dot{\mathbf p} = v\mathbf h`,
    :math:`\dot{\mathbf h} = \boldsymbol\omega\times\mathbf h`, :math:`\dot v = \tau`.
    The exact flow keeps :math:`|\mathbf h| = 1`; a numerical integrator does not quite,
    hence :meth:`renormalize`.
    """

    state_names: tuple[str, ...] = ("x", "y", "z", "hx", "hy", "hz", "v")
    input_names: tuple[str, ...] = ("tau", "wx", "wy", "wz")

    @property
    def n_states(self) -> int:
        return len(self.state_names)

    @property
    def n_inputs(self) -> int:
        return len(self.input_names)

    def rates(self, state: ArrayLike, inputs: ArrayLike) -> NDArray[np.float64]:
        """State derivative, eq. 3D_unicycle_matrix.

        Parameters
        ----------
        state : array_like, shape (..., 7)
        inputs : array_like, shape (..., 4)
            ``(tau, wx, wy, wz)``; broadcasts against ``state``'s leading shape.

        Returns
        -------
        ndarray, shape (..., 7)
        """
        s = _as_rows(state, 7, "state")
        u = _as_rows(inputs, 4, "inputs")
        h = s[..., 3:6]
        v = s[..., 6:7]
        tau = u[..., 0:1]
        hd = np.cross(u[..., 1:4], h)
        pd = v * h
        pd, hd, tau = np.broadcast_arrays(pd, hd, tau)
        return np.concatenate([pd, hd, tau[..., :1]], axis=-1)

    @staticmethod
    def renormalize(h: ArrayLike) -> NDArray[np.float64]:
        """``h / |h|`` along the last axis (shape (..., 3)); raises on a zero vector."""
        a = _as_rows(h, 3, "h")
        n = np.linalg.norm(a, axis=-1, keepdims=True)
        if np.any(~(n > 0.0)) or not np.all(np.isfinite(n)):
            raise ModelError(
                "heading vector h must be finite and nonzero to renormalize", key="heading"
            )
        return a / n

    @staticmethod
    def to_point_mass_state(state: ArrayLike) -> NDArray[np.float64]:
        """6-state ``(x, y, z, v, alpha, beta)`` of matrix states (..., 7).

        α = atan2(h_z, |h_xy|) (= asin h_z for unit h), β = atan2(h_y, h_x).
        """
        s = _as_rows(state, 7, "state")
        h = s[..., 3:6]
        alpha = np.arctan2(h[..., 2], np.hypot(h[..., 0], h[..., 1]))
        beta = np.arctan2(h[..., 1], h[..., 0])
        return np.concatenate([s[..., :3], s[..., 6:7], alpha[..., None], beta[..., None]], axis=-1)
