r"""Flight envelope of a fixed-wing UAV: limits, presets, and the saturated input conversion.

A real autopilot never flies the raw command of a formation law. slaft's fixed-wing plants
take the controller's virtual inputs :math:`(\tau, \boldsymbol\omega)` through three steps
(docs/envelope.md gives the derivations and the sources of the presets):

1. **Guidance shaping** (speed and flight-path limits, eq. ``env_cbf`` of docs/envelope.md).
   The speed and the flight-path angle are kept inside
   :math:`[v_{min}, v_{max}]` and :math:`[-\gamma_{max}, \gamma_{max}]` by clamping their
   commanded rates with first-order barrier bounds of rate :math:`k` (``guidance_rate``):

   .. math::
      -k (v - v_{min}) \le \tau \le k (v_{max} - v), \qquad
      -k (\alpha + \gamma_{max}) \le \dot\alpha \le k (\gamma_{max} - \alpha),

   so that the sets :math:`v \ge v_{min}`, ... are invariant and are re-entered at rate
   :math:`k` from outside. :math:`\dot\alpha` is the part of :math:`\dot{\mathbf h}` along
   :math:`\mathbf e_\alpha = \partial\mathbf h/\partial\alpha`; the turn part along
   :math:`\mathbf e_\beta` is kept, and :math:`\boldsymbol\omega = \mathbf h \times
   \dot{\mathbf h}` is rebuilt (only :math:`\boldsymbol\omega \perp \mathbf h` matters).
2. **Conversion** to thrust, lift and bank, eqs. 3D_Trans1-3 (:func:`virtual_to_real`).
3. **Clipping** of :math:`(T, L, \varrho)`. The lift is first written with a sign so that
   :math:`|\varrho| \le 90°` (a push-over is negative lift, not a 180° roll: the same force).
   A bank beyond ``bank_max`` is clipped *keeping the lift's component in the vertical plane
   of the flight path* (:math:`L \cos\varrho`, the flight-path channel has priority, as in
   PX4's and ArduPlane's roll limit under TECS): :math:`\varrho' = \pm\varrho_{max}`,
   :math:`L' = L\cos\varrho / \cos\varrho'`. Then :math:`L'` is clipped to
   :math:`[n_{min}, n_{max}]\, m g` and :math:`T` to :math:`[T_{min}, T_{max}]`.
   With ``stall_prevention`` the bank limit also obeys ArduPlane's rule
   :math:`1/\cos\varrho \le (v/v_{min})^2`.

The plants fly the clipped inputs: the 6-state model (eq. 3d_unicycle) directly, the matrix
model (eq. 3D_unicycle_matrix) through :math:`(\tau, \boldsymbol\omega)` recomputed from
them by :func:`real_to_virtual`, the exact inverse of :func:`virtual_to_real` for
:math:`\boldsymbol\omega \perp \mathbf h`.

Every limit is optional; an :class:`Envelope` with no limit set changes nothing (the result
is bit-for-bit the unclipped conversion).
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from .._config import error_key, error_message
from .._jit import inline, jit, kernel
from ..errors import ModelError
from .airframe import Airframe
from .fixedwing import virtual_to_real

__all__ = [
    "AIRFRAME_PRESETS",
    "LIMIT_NAMES",
    "SAT_BITS",
    "Envelope",
    "EnvelopeLimits",
    "airframe_preset",
    "apply_envelope",
    "bank_limit",
    "clip_real_inputs",
    "flight_path_angle",
    "flown_virtual",
    "real_to_virtual",
    "shape_guidance",
]


#: The limits, in the order of their saturation bits (``SAT_BITS[name]``); the names are the
#: scenario keys of ``[plant.envelope]`` and the summary's ``saturation.<name>`` keys.
LIMIT_NAMES: tuple[str, ...] = (
    "thrust_min",
    "thrust_max",
    "bank_max_deg",
    "load_factor_min",
    "load_factor_max",
    "speed_min",
    "speed_max",
    "flight_path_max_deg",
)
SAT_BITS: dict[str, int] = {name: 1 << k for k, name in enumerate(LIMIT_NAMES)}
_B_TMIN, _B_TMAX, _B_BANK, _B_NMIN, _B_NMAX, _B_VMIN, _B_VMAX, _B_GAMMA = (
    SAT_BITS[n] for n in LIMIT_NAMES
)


class EnvelopeLimits(NamedTuple):
    """The limits as compiled code reads them (SI, radians; an absent limit is ±inf)."""

    thrust_min: float
    thrust_max: float
    bank_max: float
    n_min: float
    n_max: float
    speed_min: float
    speed_max: float
    gamma_max: float
    guidance_rate: float
    stall_prevention: float  # 1.0 or 0.0


class Envelope(BaseModel):
    """``[plant.envelope]``: limits of a fixed-wing UAV (all optional, off by default).

    Examples
    --------
    >>> env = Envelope(thrust_min=0.0, thrust_max=20.0, bank_max_deg=45.0)
    >>> env.limits().bank_max  # radians
    0.7853981633974483
    >>> Envelope().active
    False
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    thrust_min: float | None = Field(default=None, description="Least thrust T [N].")
    thrust_max: float | None = Field(default=None, description="Largest thrust T [N], ≥ 0.")
    bank_max_deg: float | None = Field(
        default=None, description="Largest |bank| ϱ [deg], in (0, 90)."
    )
    load_factor_min: float | None = Field(
        default=None, description="Least load factor n = L/(m g) [1] (negative: push-over)."
    )
    load_factor_max: float | None = Field(
        default=None, description="Largest load factor n = L/(m g) [1], > 0."
    )
    speed_min: float | None = Field(
        default=None,
        description="Guidance lower speed limit [m/s], > 0 (the stall stop stays sim.v_min).",
    )
    speed_max: float | None = Field(default=None, description="Guidance upper speed limit [m/s].")
    flight_path_max_deg: float | None = Field(
        default=None, description="Guidance limit of |flight-path angle| α [deg], in (0, 89)."
    )
    guidance_rate: float = Field(
        default=1.0,
        description="Rate k [1/s] of the speed and flight-path barrier bounds "
        "(docs/envelope.md, eq. env_cbf). Default: 1.",
    )
    stall_prevention: bool = Field(
        default=False,
        description="ArduPlane's stall prevention: also limit the bank so that "
        "1/cos ϱ ≤ (v/speed_min)² (needs speed_min). Default: false.",
    )

    @field_validator("*", mode="before")
    @classmethod
    def _real(cls, v: Any, info: Any) -> Any:
        if info.field_name == "stall_prevention":
            if not isinstance(v, bool):
                raise ValueError(f"must be true or false, got {v!r}")
            return v
        if v is None:
            return v
        if isinstance(v, bool) or not isinstance(v, int | float | np.integer | np.floating):
            raise ValueError(f"must be a number, got {v!r}")
        if not math.isfinite(float(v)):
            raise ValueError(f"must be finite, got {v!r}")
        return float(v)

    @field_validator("*")
    @classmethod
    def _ranges(cls, v: Any, info: Any) -> Any:
        """Each limit's range, and its order against the limits before it (``info.data``:
        an error is then keyed by the field, so a scenario error points at its line)."""
        name, before = info.field_name, info.data
        if name == "stall_prevention":
            if v and before.get("speed_min") is None:
                raise ValueError("needs speed_min")
            return v
        if v is None:
            return v
        low = {"thrust_max": "thrust_min", "load_factor_max": "load_factor_min",
               "speed_max": "speed_min"}.get(name)  # fmt: skip
        if low is not None and before.get(low) is not None and before[low] > v:
            raise ValueError(f"must be ≥ {low} = {before[low]:g}, got {v:g}")
        bounds = {
            "thrust_max": (0.0, None, "must be ≥ 0 N"),
            "bank_max_deg": (0.0, 90.0, "must lie in (0, 90) degrees"),
            "flight_path_max_deg": (0.0, 89.0, "must lie in (0, 89) degrees"),
            "load_factor_max": (0.0, None, "must be > 0"),
            "speed_min": (0.0, None, "must be > 0 m/s"),
            "speed_max": (0.0, None, "must be > 0 m/s"),
            "guidance_rate": (0.0, None, "must be > 0 1/s"),
        }.get(name)
        if bounds is not None:
            lo, hi, text = bounds
            bad = (v < lo) if name == "thrust_max" else (v <= lo)
            if bad or (hi is not None and v >= hi):
                raise ValueError(f"{text}, got {v:g}")
        return v

    @classmethod
    def make(cls, **kw: Any) -> Envelope:
        """Validated constructor raising :class:`ModelError` (one line naming the key)."""
        try:
            return cls(**kw)
        except ValidationError as exc:
            table = "plant.envelope"
            raise ModelError(error_message(exc, table), key=error_key(exc, table)) from None

    @property
    def active(self) -> bool:
        """True if any limit is set."""
        return any(getattr(self, n) is not None for n in LIMIT_NAMES)

    def limits(self) -> EnvelopeLimits:
        """The limits for compiled code: SI, radians, ±inf where absent."""
        inf = math.inf

        def get(name: str, default: float, scale: float = 1.0) -> float:
            v = getattr(self, name)
            return default if v is None else float(v) * scale

        rad = math.pi / 180.0
        return EnvelopeLimits(
            thrust_min=get("thrust_min", -inf),
            thrust_max=get("thrust_max", inf),
            bank_max=get("bank_max_deg", inf, rad),
            n_min=get("load_factor_min", -inf),
            n_max=get("load_factor_max", inf),
            speed_min=get("speed_min", -inf),
            speed_max=get("speed_max", inf),
            gamma_max=get("flight_path_max_deg", inf, rad),
            guidance_rate=float(self.guidance_rate),
            stall_prevention=1.0 if self.stall_prevention else 0.0,
        )


# -------------------------------------------------------------------------------- presets
#: Named airframes with their envelopes (docs/envelope.md lists the sources of each value).
#: ``paper``: the paper gives no airframe; slaft's default airframe with no limit.
#: ``small-uav``: a 2.5 kg electric fixed-wing with PX4's default fixed-wing limits
#: (FW_AIRSPD_MIN 10, FW_AIRSPD_MAX 20 m/s, FW_R_LIM 50°, FW_T_CLMB_MAX / FW_T_SINK_MAX 5 m/s
#: at FW_AIRSPD_TRIM 15 m/s → |γ| ≤ asin(5/15) ≈ 19.5°) and ArduPlane's stall prevention.
AIRFRAME_PRESETS: dict[str, tuple[Airframe, Envelope]] = {
    "paper": (Airframe(), Envelope()),
    "small-uav": (
        Airframe(mass=2.5, wing_area=0.5, cd0=0.03),
        Envelope(
            thrust_min=0.0,
            thrust_max=20.0,
            bank_max_deg=50.0,
            load_factor_min=-1.0,
            load_factor_max=3.0,
            speed_min=10.0,
            speed_max=20.0,
            flight_path_max_deg=float(np.rad2deg(np.arcsin(5.0 / 15.0))),
            stall_prevention=True,
        ),
    ),
}


#: Stall speed of a preset [m/s] (PX4's FW_AIRSPD_STALL for ``small-uav``): the speed floor
#: ``maneuver.feasibility`` checks when ``sim.v_min`` is not set (docs/envelope.md).
PRESET_STALL_SPEEDS: dict[str, float] = {"small-uav": 7.0}


def airframe_preset(name: str) -> tuple[Airframe, Envelope]:
    """The ``(Airframe, Envelope)`` of a preset name (``plant.airframe`` in a scenario).

    Examples
    --------
    >>> af, env = airframe_preset("small-uav")
    >>> af.mass, env.bank_max_deg, env.speed_max
    (2.5, 50.0, 20.0)
    """
    if not isinstance(name, str) or name not in AIRFRAME_PRESETS:
        raise ModelError(f"plant.airframe must be one of {sorted(AIRFRAME_PRESETS)}, got {name!r}")
    return AIRFRAME_PRESETS[name]


# ------------------------------------------------------------------------ compiled kernels
@jit
def real_to_virtual(v, alpha, beta, thrust, lift, bank, mass, g, drag_coeff):
    r"""Virtual inputs (τ, ω) that the real inputs (T, L, ϱ) produce (eq. 3d_unicycle).

    The inverse of :func:`virtual_to_real` (docs/envelope.md, eq. env_inverse):
    :math:`\tau = (T - k_D v^2)/m - g\sin\alpha`,
    :math:`\dot\alpha = (L\cos\varrho - m g\cos\alpha)/(m v)`,
    :math:`\dot\beta = L\sin\varrho / (m v \cos\alpha)`,
    :math:`\dot{\mathbf h} = \dot\alpha\,\mathbf e_\alpha + \cos\alpha\,\dot\beta\,\mathbf e_\beta`
    and :math:`\boldsymbol\omega = \mathbf h \times \dot{\mathbf h}` (the ω ⊥ h that gives
    :math:`\dot{\mathbf h} = \boldsymbol\omega\times\mathbf h`).

    Returns (τ, ω_x, ω_y, ω_z).
    """
    ca = math.cos(alpha)
    sa = math.sin(alpha)
    cb = math.cos(beta)
    sb = math.sin(beta)
    tau = (thrust - drag_coeff * v * v) / mass - g * sa
    alphad = (lift * math.cos(bank) - mass * g * ca) / (mass * v)
    turn = lift * math.sin(bank) / (mass * v)  # cos α · β̇
    hx = ca * cb
    hy = ca * sb
    hz = sa
    hdx = -sa * cb * alphad - sb * turn
    hdy = -sa * sb * alphad + cb * turn
    hdz = ca * alphad
    return hy * hdz - hz * hdy, hz * hdx - hx * hdz, hx * hdy - hy * hdx, tau


@jit
def shape_guidance(v, alpha, beta, tau, wx, wy, wz, lim):
    r"""Speed and flight-path limits on the command (τ, ω), eq. env_cbf of docs/envelope.md.

    Returns (τ', ω_x', ω_y', ω_z', flags) with ``flags`` the saturation bits of
    ``speed_min``, ``speed_max`` and ``flight_path_max_deg`` that were active.  Without
    those limits the input is returned unchanged (bit for bit).
    """
    if lim.gamma_max < math.inf:
        ca, sa = math.cos(alpha), math.sin(alpha)
        cb, sb = math.cos(beta), math.sin(beta)
    else:  # unused without a flight-path limit
        ca = sa = cb = sb = 0.0
    return _shape(v, alpha, ca, sa, cb, sb, tau, wx, wy, wz, lim)


@inline
def _shape(v, alpha, ca, sa, cb, sb, tau, wx, wy, wz, lim):
    """:func:`shape_guidance` with the cos and sin of α and β given (read only with a
    flight-path limit): the one body of eq. env_cbf, also that of :func:`flown_virtual`."""
    flags = 0
    k = lim.guidance_rate
    lo = -k * (v - lim.speed_min)
    hi = k * (lim.speed_max - v)
    if tau < lo:
        tau = lo
        flags |= _B_VMIN
    elif tau > hi:
        tau = hi
        flags |= _B_VMAX
    if lim.gamma_max < math.inf:
        hx = ca * cb
        hy = ca * sb
        hz = sa
        # ḣ = ω × h, split into α̇ e_α + (cos α β̇) e_β
        hdx = wy * hz - wz * hy
        hdy = wz * hx - wx * hz
        hdz = wx * hy - wy * hx
        ex = -sa * cb
        ey = -sa * sb
        ez = ca
        alphad = ex * hdx + ey * hdy + ez * hdz
        turn = -sb * hdx + cb * hdy
        a_lo = -k * (alpha + lim.gamma_max)
        a_hi = k * (lim.gamma_max - alpha)
        if alphad < a_lo or alphad > a_hi:
            alphad = a_lo if alphad < a_lo else a_hi
            flags |= _B_GAMMA
            hdx = ex * alphad - sb * turn
            hdy = ey * alphad + cb * turn
            hdz = ez * alphad
            # keep ω's component along h (it does not move h)
            wh = wx * hx + wy * hy + wz * hz
            wx = hy * hdz - hz * hdy + wh * hx
            wy = hz * hdx - hx * hdz + wh * hy
            wz = hx * hdy - hy * hdx + wh * hz
    return tau, wx, wy, wz, flags


@jit
def clip_real_inputs(v, thrust, lift, bank, mass, g, lim):
    r"""Clip (T, L, ϱ) to the envelope (step 3 of the module docstring).

    Returns (T', L', ϱ', flags).  When a bank or load-factor limit is set, ``L'`` is signed
    with :math:`|\varrho'| \le 90°`; otherwise (L, ϱ) are returned as given.
    """
    flags = 0
    bmax = lim.bank_max
    if lim.stall_prevention > 0.0:
        ratio = lim.speed_min / v
        c = ratio * ratio  # cos ϱ ≥ (v_min/v)²
        bstall = math.acos(c) if c < 1.0 else 0.0
        if bstall < bmax:
            bmax = bstall
    weight = mass * g
    if bmax < math.inf or lim.n_min > -math.inf or lim.n_max < math.inf:
        # the same force with signed lift and |ϱ| ≤ 90° (inside a bank limit nothing flips,
        # so an input inside the envelope passes bit for bit)
        half = 0.5 * math.pi
        if bank > half:
            bank -= math.pi
            lift = -lift
        elif bank < -half:
            bank += math.pi
            lift = -lift
        if bank > bmax or bank < -bmax:
            vert = lift * math.cos(bank)
            bank = bmax if bank > 0.0 else -bmax
            lift = vert / math.cos(bank)
            flags |= _B_BANK
    # without a load-factor limit (n_min = -inf, n_max = inf) the lift passes as it is
    lift, thrust, flags = _clip_lift_thrust(lift, thrust, weight, lim, flags)
    return thrust, lift, bank, flags


@inline
def _clip_lift_thrust(lift, thrust, weight, lim, flags):
    """The load-factor and thrust limits of step 3 (:func:`clip_real_inputs`,
    :func:`flown_virtual`): (lift, thrust, flags) clipped."""
    if lift < lim.n_min * weight:
        lift = lim.n_min * weight
        flags |= _B_NMIN
    elif lift > lim.n_max * weight:
        lift = lim.n_max * weight
        flags |= _B_NMAX
    if thrust < lim.thrust_min:
        thrust = lim.thrust_min
        flags |= _B_TMIN
    elif thrust > lim.thrust_max:
        thrust = lim.thrust_max
        flags |= _B_TMAX
    return lift, thrust, flags


@jit
def apply_envelope(v, alpha, beta, tau, wx, wy, wz, mass, g, drag_coeff, lim):
    """Shape, convert and clip one agent's command (the three steps of the module docstring).

    Returns ``(T, L, ϱ, T_d, L_d, ϱ_d, flags)``: the clipped inputs the plant flies, the
    demanded ones (eqs. 3D_Trans1-3 of the shaped command, before clipping) and the
    saturation bits (:data:`SAT_BITS`).  ``lim``: an :class:`EnvelopeLimits`, or any named
    tuple with its fields (a fixed-wing plant passes its parameters).
    """
    tau, wx, wy, wz, flags = shape_guidance(v, alpha, beta, tau, wx, wy, wz, lim)
    td, ld, bd, _, _ = virtual_to_real(v, alpha, beta, tau, wx, wy, wz, mass, g, drag_coeff)
    thrust, lift, bank, f2 = clip_real_inputs(v, td, ld, bd, mass, g, lim)
    return thrust, lift, bank, td, ld, bd, flags | f2


# ------------------------------------------------ the flown inputs without trigonometry
@kernel
def bank_limit(lim):
    """cos and sin of ``lim.bank_max`` (cos -inf: no bank limit), for :func:`flown_virtual`.

    Run- and agent-invariant: a caller evaluates it once, outside its loops.
    """
    if lim.bank_max < math.inf:
        return math.cos(lim.bank_max), math.sin(lim.bank_max)
    return -math.inf, 1.0


# Cephes' atan (S. L. Moshier, Cephes Math Library, atan.c: relative error ~2e-16 in IEEE
# double): P/Q on [0, 0.66] after the reductions to tan(3π/8) < x and 0.66 < x ≤ tan(3π/8)
_ATAN_P = (-8.750608600031904122785e-1, -1.615753718733365076637e1,
           -7.500855792314704667340e1, -1.228866684490136173410e2,
           -6.485021904942025371773e1)  # fmt: skip
_ATAN_Q = (2.485846490142306297962e1, 1.650270098316988542046e2, 4.328810604912902668951e2,
           4.853903996359136964868e2, 1.945506571482613964425e2)  # fmt: skip
_T3P8 = 2.41421356237309504880  # tan(3π/8)
_MOREBITS = 6.123233995736765886130e-17  # π/2 - fl(π/2)


@inline
def flight_path_angle(hz, hxy):
    """α = atan2(h_z, |h_xy|) for |h_xy| ≥ 0, within an ulp or two of ``math.atan2``.

    Branch-free (selects), so that a loop over runs that calls it vectorises (``math.atan2``
    is a libm call per element).  Cephes' reduction and rational approximation, with the
    reduced argument formed as one quotient of h_z and |h_xy|.
    """
    az = abs(hz)
    big = az > _T3P8 * hxy  # atan(x) = π/2 + atan(-1/x), x = |h_z|/|h_xy|
    mid = az > 0.66 * hxy  # atan(x) = π/4 + atan((x - 1)/(x + 1))
    num = -hxy if big else (az - hxy if mid else az)
    den = az if big else (az + hxy if mid else hxy)
    x = num / den if den > 0.0 else 0.0
    y = 0.5 * math.pi if big else (0.25 * math.pi if mid else 0.0)
    extra = _MOREBITS if big else (0.5 * _MOREBITS if mid else 0.0)
    z = x * x
    p = (((_ATAN_P[0] * z + _ATAN_P[1]) * z + _ATAN_P[2]) * z + _ATAN_P[3]) * z + _ATAN_P[4]
    q = ((((z + _ATAN_Q[0]) * z + _ATAN_Q[1]) * z + _ATAN_Q[2]) * z + _ATAN_Q[3]) * z + _ATAN_Q[4]
    a = y + ((x * (z * p / q) + x) + extra)
    return -a if hz < 0.0 else a


@kernel
def flown_virtual(hx, hy, hz, v, tau, wx, wy, wz, mass, g, drag_coeff, lim, cbm, sbm):
    r"""The (τ, ω) a matrix plant flies under the envelope, without trigonometry.

    The same map as :func:`apply_envelope` followed (when a limit acted) by
    :func:`real_to_virtual`, written in the direction cosines of h instead of its angles
    (docs/envelope.md): :math:`\cos\alpha = |h_{xy}|/|h|`, :math:`\sin\alpha = h_z/|h|`,
    :math:`\cos\beta = h_x/|h_{xy}|`, :math:`\sin\beta = h_y/|h_{xy}|`; the bank enters
    only through :math:`L\cos\varrho = m\,\mathrm{den}` and :math:`L\sin\varrho =
    m\,\mathrm{num}` of eqs. 3D_Trans2-3, a bank limit through :math:`\cos\varrho_{max}`,
    :math:`\sin\varrho_{max}` (``cbm``, ``sbm`` of :func:`bank_limit`; with stall
    prevention :math:`\cos\varrho_{stall} = (v_{min}/v)^2`).  The results equal the
    angle form's up to round-off (tests/test_envelope_plant.py); the branches are selects,
    so a loop over runs of this function vectorises (the flight-path angle of a flight-path
    limit comes from :func:`flight_path_angle`).  Inside the envelope the command is
    returned as given (bit for bit).

    Returns (τ', ω_x', ω_y', ω_z', T, ℓ, cos ϱ, sin ϱ, T_d, num, den, flags): the flown
    virtual inputs, then what the plant records (:func:`apply_envelope`'s outputs are T,
    ℓ, ϱ = atan2(sin ϱ, cos ϱ) with the signed lift ℓ and |ϱ| ≤ 90°, the demands T_d,
    m·hypot(num, den), atan2(num, den)) and the saturation bits.
    """
    # reciprocals instead of repeated divisions (the divider is a loop's bottleneck)
    hxy = math.sqrt(hx * hx + hy * hy)
    nh = math.sqrt(hxy * hxy + hz * hz)
    inv_nh = 1.0 / nh
    inv_xy = 1.0 / hxy
    ca = hxy * inv_nh
    sa = hz * inv_nh
    level = hxy > 0.0  # vertical h: β = 0 by convention (angles_from_heading)
    cb = hx * inv_xy if level else 1.0
    sb = hy * inv_xy if level else 0.0
    ux = ca * cb  # the unit heading of (α, β)
    uy = ca * sb
    # 1. guidance shaping (shape_guidance, eq. env_cbf)
    inv_v = 1.0 / v
    inv_m = 1.0 / mass  # loop-invariant: hoisted
    alpha = flight_path_angle(hz, hxy) if lim.gamma_max < math.inf else 0.0
    t_s, w_x, w_y, w_z, flags = _shape(v, alpha, ca, sa, cb, sb, tau, wx, wy, wz, lim)
    # 2. eqs. 3D_Trans1-3 (virtual_to_real): T, and L (cos ϱ, sin ϱ) = m (den, num)
    alphad = w_x * sb - w_y * cb
    betad = w_z - sa * (w_x * cb + w_y * sb) * (nh * inv_xy)  # 1/cos α = |h|/|h_xy|
    thrust = mass * t_s + drag_coeff * v * v + mass * g * sa
    t_d = thrust
    num = v * ca * betad
    den = g * ca + v * alphad
    r = math.sqrt(num * num + den * den)
    # 3. clipping (clip_real_inputs): signed lift ℓ with |ϱ| ≤ 90°, i.e. cos ϱ ≥ 0
    sg = -1.0 if den < 0.0 else 1.0
    ell = sg * mass * r
    inv_r = sg / r
    cr = den * inv_r if r > 0.0 else 1.0
    sr = num * inv_r if r > 0.0 else 0.0
    cmax = cbm
    smax = sbm
    if lim.stall_prevention > 0.0:
        ratio = lim.speed_min * inv_v
        c = ratio * ratio  # cos ϱ_stall = (v_min/v)², ϱ_stall = 0 when c ≥ 1
        cst = c if c < 1.0 else 1.0
        if cst > cmax:
            cmax = cst
            smax = math.sqrt((1.0 - cst) * (1.0 + cst))
    if cr < cmax:  # |ϱ| > ϱ_max: keep L cos ϱ
        ell = ell * cr / cmax
        sr = smax if sr > 0.0 else -smax
        cr = cmax
        flags |= _B_BANK
    ell, thrust, flags = _clip_lift_thrust(ell, thrust, mass * g, lim, flags)
    # the (τ, ω) of the clipped inputs (real_to_virtual, eq. env_inverse)
    inv_mv = inv_m * inv_v
    t_f = (thrust - drag_coeff * v * v) * inv_m - g * sa
    a_f = (ell * cr - mass * g * ca) * inv_mv
    turn_f = ell * sr * inv_mv
    hdx = -sa * cb * a_f - sb * turn_f
    hdy = -sa * sb * a_f + cb * turn_f
    hdz = ca * a_f
    rec = (thrust, ell, cr, sr, t_d, num, den, flags)
    if flags == 0:
        return (tau, wx, wy, wz, *rec)
    return (t_f, uy * hdz - sa * hdy, sa * hdx - ux * hdz, ux * hdy - uy * hdx, *rec)


#: :func:`flown_virtual` inlined into its caller (numba IR), for the plant's loop over runs:
#: a call in that loop keeps it from vectorising (docs/performance.md, "Run time").
flown_virtual_inline = inline(flown_virtual.py_func)
