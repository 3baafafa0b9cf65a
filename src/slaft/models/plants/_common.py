"""Parts shared by the plants: the airframe keys of ``[plant]`` and the fixed-wing record."""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from ..._config import ConfigModel
from ..airframe import Airframe
from ..fixedwing import virtual_to_real_array

__all__ = ["AirframeParams", "PlantConfigBase", "fixedwing_result_variables"]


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

    def airframe(self) -> Airframe:
        """The :class:`~slaft.models.Airframe` of these keys."""
        return Airframe(
            mass=self.mass, wing_area=self.wing_area, cd0=self.cd0, rho=self.rho, g=self.g
        )


class AirframeParams(NamedTuple):
    """Airframe constants by name for compiled kernels."""

    mass: float
    g: float
    drag: float


def airframe_params(config: PlantConfigBase) -> AirframeParams:
    """Mass, gravity and the quadratic drag constant k_D of a plant config."""
    af = config.airframe()
    return AirframeParams(mass=af.mass, g=af.g, drag=af.drag_coeff)


def fixedwing_result_variables(
    recU: NDArray, vel: NDArray, speed: NDArray, star: tuple[NDArray, NDArray, NDArray],
    followers: NDArray, config: PlantConfigBase,
) -> dict[str, tuple[NDArray, dict[str, Any]]]:  # fmt: skip
    """Flight-path and heading angles, thrust, lift, bank, load factor and τ of every agent.

    Leaders fly p_i* exactly: τ = h·p̈*, ω = h × p̈* / v, converted by eqs. 3D_Trans1-3.
    """
    fol = followers
    a_star = star[2]
    B, R, n, d = vel.shape
    hvec = vel / np.maximum(speed, 1e-300)[..., None]
    alpha = np.arcsin(np.clip(hvec[..., 2], -1, 1))
    beta = np.arctan2(hvec[..., 1], hvec[..., 0])
    acc = np.broadcast_to(a_star, (B, R, n, d))
    tau = np.einsum("...c,...c->...", hvec, acc)
    w = np.cross(hvec, acc) / np.maximum(speed, 1e-300)[..., None]
    af = config.airframe()
    T, L, bank, _, _ = virtual_to_real_array(
        speed, alpha, beta, tau, w[..., 0], w[..., 1], w[..., 2], af.mass, af.g, af.drag_coeff,
    )  # fmt: skip
    T[:, :, fol], L[:, :, fol], bank[:, :, fol] = recU[..., 0], recU[..., 1], recU[..., 2]
    tau[:, :, fol] = recU[..., 3]
    return {
        "flight_path_angle": (alpha, {"units": "rad", "long_name": "α_i"}),
        "heading_angle": (beta, {"units": "rad", "long_name": "β_i"}),
        "thrust": (T, {"units": "N", "long_name": "thrust T_i"}),
        "lift": (L, {"units": "N", "long_name": "lift L_i"}),
        "bank": (bank, {"units": "rad", "long_name": "bank angle ϱ_i"}),
        "load_factor": (L / (af.mass * af.g), {"units": "1", "long_name": "L/(m g)"}),
        "tau": (tau, {"units": "m/s2", "long_name": "virtual thrust τ_i"}),
    }
