"""Parts shared by the plants: the airframe keys of ``[plant]`` and the fixed-wing record."""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray
from pydantic import Field, field_validator, model_validator

from ..._config import ConfigModel
from ..._jit import inline
from ..airframe import Airframe
from ..envelope import AIRFRAME_PRESETS, LIMIT_NAMES, SAT_BITS, Envelope, EnvelopeLimits
from ..fixedwing import virtual_to_real_array
from .template import EVENT_NONE

__all__ = [
    "FIXEDWING_INPUTS",
    "FixedWingConfig",
    "FixedWingParams",
    "PlantConfigBase",
    "fixedwing_params",
    "fixedwing_result_variables",
    "fixedwing_start_event",
    "record_inputs",
]

#: Recorded input columns of the fixed-wing plants: the inputs flown (clipped to the
#: envelope), the demanded ones (before clipping) and the saturation bits (``SAT_BITS``).
FIXEDWING_INPUTS = (
    "thrust", "lift", "bank", "tau", "thrust_demand", "lift_demand", "bank_demand", "saturation",
)  # fmt: skip

#: The airframe keys of ``[plant]`` (a preset gives the ones a scenario leaves out).
AIRFRAME_KEYS = ("mass", "wing_area", "cd0", "rho", "g")


class PlantConfigBase(ConfigModel):
    """``[plant]``: keys common to every plant kind (the airframe, used by the 3-D plants)."""

    mass: float = Field(default=1.5, gt=0, description="Airframe mass [kg]. Default: 1.5.")
    wing_area: float = Field(
        default=0.3, gt=0, description="Wing (reference) area [m²]. Default: 0.3."
    )
    cd0: float = Field(
        default=0.03, ge=0, description="Constant drag coefficient [1]. Default: 0.03."
    )
    rho: float = Field(default=1.225, gt=0, description="Air density [kg/m³]. Default: 1.225.")
    g: float = Field(
        default=9.81, gt=0, description="Gravitational acceleration [m/s²]. Default: 9.81."
    )

    def make_airframe(self) -> Airframe:
        """The :class:`~slaft.models.Airframe` of these keys."""
        return Airframe(
            mass=self.mass, wing_area=self.wing_area, cd0=self.cd0, rho=self.rho, g=self.g
        )


class FixedWingConfig(PlantConfigBase):
    """``[plant]`` of the fixed-wing plants: the airframe keys, a preset and the envelope.

    ``airframe = "<preset>"`` (``slaft.models.envelope.AIRFRAME_PRESETS``, docs/envelope.md)
    gives the airframe keys and the ``[plant.envelope]`` limits the scenario leaves out; keys
    written in the scenario win, one by one.
    """

    airframe: str | None = Field(
        default=None,
        description="An airframe preset: "
        + ", ".join(f'"{k}"' for k in AIRFRAME_PRESETS)
        + " (docs/envelope.md). It fills the airframe keys and [plant.envelope] limits "
        "that are not given. Default: none (the keys' own defaults, no envelope).",
    )
    envelope: Envelope | None = Field(
        default=None,
        description="[plant.envelope]: thrust, bank, load-factor, speed and flight-path "
        "limits (docs/envelope.md). Default: none (the plant flies the raw command).",
    )

    @field_validator("airframe")
    @classmethod
    def _preset(cls, v: str | None) -> str | None:
        if v is not None and v not in AIRFRAME_PRESETS:
            raise ValueError(f"must be one of {sorted(AIRFRAME_PRESETS)}, got {v!r}")
        return v

    @model_validator(mode="before")
    @classmethod
    def _fill_from_preset(cls, data: Any) -> Any:
        if not isinstance(data, dict) or data.get("airframe") not in AIRFRAME_PRESETS:
            return data
        af, env = AIRFRAME_PRESETS[data["airframe"]]
        out = {**{k: getattr(af, k) for k in AIRFRAME_KEYS}, **data}
        given = data.get("envelope")
        if isinstance(given, Envelope):
            given = given.model_dump(exclude_unset=True)
        if given is None or isinstance(given, dict):  # anything else: left to the validation
            merged = {**env.model_dump(exclude_unset=True), **(given or {})}
            if merged:
                out["envelope"] = merged
        return out

    def limits(self) -> EnvelopeLimits:
        """The envelope for compiled code (no limit: every bound infinite)."""
        return (self.envelope or Envelope()).limits()

    @property
    def enveloped(self) -> bool:
        """True if any limit of ``[plant.envelope]`` is set."""
        return self.envelope is not None and self.envelope.active


#: Airframe constants and the envelope by name for the fixed-wing kernels: mass, g, drag,
#: then the fields of :class:`~slaft.models.envelope.EnvelopeLimits` flat (the kernels pass
#: ``par`` itself as the limits: numba's parallel loop cannot take a tuple nested in a tuple
#: argument), then ``enveloped``.
FixedWingParams = NamedTuple(  # type: ignore[misc]
    "FixedWingParams",
    [("mass", float), ("g", float), ("drag", float),
     *EnvelopeLimits.__annotations__.items(), ("enveloped", bool)],
)  # fmt: skip


def fixedwing_params(config: FixedWingConfig, cls: type = FixedWingParams) -> Any:
    """Mass, gravity, the drag constant k_D and the envelope of a fixed-wing plant config, as
    ``cls`` (a plant's own subclass of :data:`FixedWingParams`: the loop dispatches on it)."""
    af = config.make_airframe()
    return cls(af.mass, af.g, af.drag_coeff, *config.limits(), config.enveloped)


@inline
def fixedwing_start_event(U, k, b, vmin, sin_amax):
    """No event at a step start (the ``start_event`` of both fixed-wing plants: their speed
    is a state, checked after the step)."""
    return EVENT_NONE


@inline
def record_inputs(U, k, b, thrust, lift, bank, tau, t_d, l_d, b_d, flags):
    """Write follower k's recorded inputs of run b (:data:`FIXEDWING_INPUTS`) into ``U``."""
    U[k, 0, b] = thrust
    U[k, 1, b] = lift
    U[k, 2, b] = bank
    U[k, 3, b] = tau
    U[k, 4, b] = t_d
    U[k, 5, b] = l_d
    U[k, 6, b] = b_d
    U[k, 7, b] = flags


def fixedwing_result_variables(
    recX: NDArray, recU: NDArray, star: tuple[NDArray, NDArray, NDArray],
    followers: NDArray, stopped: NDArray, speed: NDArray, vel: NDArray, config: FixedWingConfig,
) -> dict[str, tuple[NDArray, dict[str, Any]]]:  # fmt: skip
    """Flight-path and heading angles, thrust, lift, bank, load factor and τ of every agent
    (the ``result_variables`` of both fixed-wing plants).

    Leaders fly p_i* exactly: τ = h·p̈*, ω = h × p̈* / v, converted by eqs. 3D_Trans1-3.
    With an envelope, also the demanded inputs (``thrust_demand``, ``lift_demand``,
    ``bank_demand``, ``load_factor_demand``: before clipping, lift signed so that
    |ϱ| ≤ 90°) and one ``saturated_<limit>`` flag per limit set (docs/results.md); the
    leaders are never clipped.
    """
    fol = followers
    B, R, n, _ = vel.shape
    hvec = vel / np.maximum(speed, 1e-300)[..., None]
    alpha = np.arcsin(np.clip(hvec[..., 2], -1, 1))
    beta = np.arctan2(hvec[..., 1], hvec[..., 0])
    # the conversion for the leaders only (elementwise: the followers' inputs are recorded);
    # a leader flies its target in every run, so once for the record, not per run
    lead = np.setdiff1d(np.arange(n), fol)
    v_l = star[1][:, lead]  # (R, leaders): what vel holds for them in every run
    spd_l = np.linalg.norm(v_l, axis=-1)
    h_l = v_l / np.maximum(spd_l, 1e-300)[..., None]
    acc = star[2][:, lead]
    tau_l = np.einsum("...c,...c->...", h_l, acc)
    w = np.cross(h_l, acc) / np.maximum(spd_l, 1e-300)[..., None]
    af = config.make_airframe()
    T_l, L_l, bank_l, _, _ = virtual_to_real_array(
        spd_l, np.arcsin(np.clip(h_l[..., 2], -1, 1)), np.arctan2(h_l[..., 1], h_l[..., 0]),
        tau_l, w[..., 0], w[..., 1], w[..., 2], af.mass, af.g, af.drag_coeff,
    )  # fmt: skip
    T, L, bank, tau = (np.empty((B, R, n)) for _ in range(4))
    T[:, :, lead], L[:, :, lead], bank[:, :, lead], tau[:, :, lead] = T_l, L_l, bank_l, tau_l
    for arr in (T, L, bank, tau):  # a run that stopped has no state afterwards
        arr[stopped] = np.nan
    T[:, :, fol], L[:, :, fol], bank[:, :, fol] = recU[..., 0], recU[..., 1], recU[..., 2]
    tau[:, :, fol] = recU[..., 3]
    weight = af.mass * af.g
    out = {
        "flight_path_angle": (alpha, {"units": "rad", "long_name": "α_i"}),
        "heading_angle": (beta, {"units": "rad", "long_name": "β_i"}),
        "thrust": (T, {"units": "N", "long_name": "thrust T_i"}),
        "lift": (L, {"units": "N", "long_name": "lift L_i"}),
        "bank": (bank, {"units": "rad", "long_name": "bank angle ϱ_i"}),
        "load_factor": (L / (af.mass * af.g), {"units": "1", "long_name": "L/(m g)"}),
        "tau": (tau, {"units": "m/s2", "long_name": "virtual thrust τ_i"}),
    }
    if not config.enveloped:
        return out
    Td, Ld, bd = T.copy(), L.copy(), bank.copy()
    Td[:, :, fol], Ld[:, :, fol], bd[:, :, fol] = recU[..., 4], recU[..., 5], recU[..., 6]
    flip = np.abs(bd) > 0.5 * np.pi  # the same force with signed lift, |ϱ| ≤ 90°
    bd = np.where(flip, bd - np.copysign(np.pi, bd), bd)
    Ld = np.where(flip, -Ld, Ld)
    out["thrust_demand"] = (Td, {"units": "N", "long_name": "demanded thrust (before clipping)"})
    out["lift_demand"] = (Ld, {"units": "N", "long_name": "demanded lift (signed, |ϱ| ≤ 90°)"})
    out["bank_demand"] = (bd, {"units": "rad", "long_name": "demanded bank angle"})
    out["load_factor_demand"] = (Ld / weight, {"units": "1", "long_name": "demanded L/(m g)"})
    bits = np.nan_to_num(recU[..., 7], nan=0.0).astype(np.int64)
    assert config.envelope is not None
    for name in LIMIT_NAMES:
        if getattr(config.envelope, name) is None:
            continue
        flag = np.zeros((B, R, n), dtype=np.int8)
        flag[:, :, fol] = (bits & SAT_BITS[name]) != 0
        out[f"saturated_{name}"] = (
            flag, {"units": "1", "long_name": f"1 while the {name} limit is active"},
        )  # fmt: skip
    return out
