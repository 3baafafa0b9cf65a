"""Summary of a simulation result: errors, convergence times, PE, Theorem 1 bound vs measured.

Works on the :class:`xarray.Dataset` that :func:`slaft.sim.simulate` returns (or that was
read back from NetCDF), single run only (select a run of a batch with ``ds.isel(run=k)``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import xarray as xr

from ..errors import SlaftError
from ..formation.bearing import bearing_laplacian_ff
from ..sim.results import MAX_EIG_SIZE, ResultInfo, formation_from_result
from .theory import measured_decay_rate, pe_alpha, rate_bound

__all__ = [
    "DEFAULT_STEADY_WINDOW",
    "edge_availability",
    "formation_from_result",
    "steady_rms",
    "summarize",
]

#: Default of ``analysis.steady_window``: the final seconds the steady-state RMS covers [s].
DEFAULT_STEADY_WINDOW = 30.0


def _first_time_below(t: np.ndarray, err: np.ndarray, thr: float) -> float | None:
    """Earliest time after which ``err`` stays below ``thr`` (None if it never settles)."""
    above = np.flatnonzero(~(err < thr))
    if above.size == 0:
        return float(t[0])
    if above[-1] == err.size - 1:
        return None
    return float(t[above[-1] + 1])


def steady_rms(t: np.ndarray, err: np.ndarray, window: float) -> float:
    """RMS of ``err`` (time × followers) over the followers and the last ``window`` seconds.

    >>> t = np.arange(5.0)
    >>> steady_rms(t, np.array([[9, 9], [9, 9], [9, 9], [3, 4], [4, 3]]), 1.5)
    3.5355339059327378
    """
    keep = t >= t[-1] - window - 1e-9 * max(1.0, abs(t[-1]))
    return float(np.sqrt(np.mean(err[keep] ** 2)))


def edge_availability(ds: xr.Dataset) -> float:
    """Mean fraction of the followers' directed sensing-edge samples that were taken.

    From the variable ``edge_availability`` (docs/results.md); 1 for ideal sensing (every
    bearing is always present).
    """
    if "edge_availability" not in ds:
        return 1.0
    v = ds["edge_availability"].values
    return float(np.mean(v)) if v.size else 1.0


def _rng(ds: xr.Dataset, name: str, scale: float = 1.0) -> list[float] | None:
    if name not in ds:
        return None
    v = ds[name].values
    if not np.isfinite(v).any():
        return None
    return [float(np.nanmin(v)) * scale, float(np.nanmax(v)) * scale]


def summarize(
    ds: xr.Dataset,
    *,
    loc_threshold: float = 1e-3,
    track_threshold: float = 1e-2,
    pe_window: float | None = None,
    steady_window: float = DEFAULT_STEADY_WINDOW,
) -> dict[str, Any]:
    """Key figures of one run, JSON-ready.

    Parameters
    ----------
    ds : xarray.Dataset
        A single-run result.
    loc_threshold, track_threshold : float
        ``t_localized`` / ``t_tracked`` are the times after which max_i ‖δ_i‖ / max_i ‖p̃_i‖
        stay below these [m] (``None`` if never).
    pe_window : float, optional
        T of eq. PECondition [s]; default the run's ``sim.pe_window``.
    steady_window : float
        ``steady_tracking_rms`` / ``steady_localization_rms`` are the RMS over the followers
        and the last ``steady_window`` seconds of ‖p_i - p_i*‖ / ‖p̂_i - p_i‖ [m].

    Returns
    -------
    dict
        ``status``, ``status_message``, ``final_localization_error``,
        ``final_tracking_error``, ``max_tracking_error`` (followers, after t = 0),
        ``steady_tracking_rms``, ``steady_localization_rms``, ``steady_window``,
        ``edge_availability`` (mean fraction of the directed sensing edges' samples that were
        taken; 1 for ideal sensing),
        ``t_localized``, ``t_tracked``, ``min_neighbor_distance`` (+ ``_pair``, ``_time``),
        ``pe_alpha``, ``pe_window``, ``pe_holds``, ``l_bm``, ``rate_bound`` (Theorem 1, DESIGN
        §3.7), ``measured_rate`` (fitted decay of ‖δ_f‖), ``wall_time_s``, ``steps``, and
        ranges ``speed_range`` [m/s], ``flight_path_angle_range_deg``, ``bank_range_deg``,
        ``thrust_range`` [N], ``lift_range`` [N], ``negative_thrust`` (bool).
    """
    if "run" in ds.dims:
        raise SlaftError("summarize() takes one run: select it with ds.isel(run=k)")
    f = formation_from_result(ds)
    fol = f.followers
    t = ds["time"].values
    loc = ds["loc_error"].values[:, fol]
    trk = ds["track_error"].values[:, fol]
    loc_max = loc.max(axis=1)
    trk_max = trk.max(axis=1)
    pos = ds["position"].values
    e = f.edges
    dist = np.linalg.norm(pos[:, e[:, 1]] - pos[:, e[:, 0]], axis=-1)
    k_t, k_e = np.unravel_index(int(np.argmin(dist)), dist.shape)
    info = ResultInfo.of(ds)
    window = float(pe_window if pe_window is not None else info.sim["pe_window"])
    out: dict[str, Any] = {
        "status": info.status,
        "status_message": info.status_message,
        "final_localization_error": float(loc_max[-1]),
        "final_tracking_error": float(trk_max[-1]),
        "max_tracking_error": float(trk_max.max()),
        "steady_tracking_rms": steady_rms(t, trk, steady_window),
        "steady_localization_rms": steady_rms(t, loc, steady_window),
        "steady_window": float(steady_window),
        "edge_availability": edge_availability(ds),
        "t_localized": _first_time_below(t, loc_max, loc_threshold),
        "t_tracked": _first_time_below(t, trk_max, track_threshold),
        "loc_threshold": loc_threshold,
        "track_threshold": track_threshold,
        "min_neighbor_distance": float(dist[k_t, k_e]),
        "min_neighbor_distance_pair": [int(e[k_e, 0]), int(e[k_e, 1])],
        "min_neighbor_distance_time": float(t[k_t]),
    }
    # PE condition and Theorem 1 on L_Bff(t) of the recorded positions (dense: small teams)
    if t[-1] - t[0] >= window and f.d * f.n_f <= MAX_EIG_SIZE:
        pe = pe_alpha(t, bearing_laplacian_ff(f, pos), window)
        out.update(
            pe_alpha=pe.alpha,
            pe_window=window,
            pe_holds=bool(pe.holds),
            pe_t_worst=pe.t_worst,
            l_bm=pe.l_bm,
            rate_bound=rate_bound(
                pe.alpha if pe.holds else 0.0, window, pe.l_bm, info.controller["k_delta"]
            ),
        )
    out.setdefault("pe_alpha", None)
    out.setdefault("pe_window", window)
    out.setdefault("pe_holds", None)
    out.setdefault("rate_bound", None)
    delta_f = np.sqrt((loc**2).sum(axis=1))
    out["measured_rate"] = measured_decay_rate(t, delta_f)
    if not np.isfinite(out["measured_rate"]):
        out["measured_rate"] = None
    out["wall_time_s"] = info.wall_time_s
    out["steps"] = info.steps
    out["speed_range"] = _rng(ds, "speed")
    deg = float(np.rad2deg(1.0))
    out["flight_path_angle_range_deg"] = _rng(ds, "flight_path_angle", deg)
    out["bank_range_deg"] = _rng(ds, "bank", deg)
    out["thrust_range"] = _rng(ds, "thrust")
    out["lift_range"] = _rng(ds, "lift")
    out["load_factor_range"] = _rng(ds, "load_factor")
    out["negative_thrust"] = bool(out["thrust_range"] is not None and out["thrust_range"][0] < 0)
    if "speed_command" in ds:
        out["speed_command_range"] = _rng(ds, "speed_command")
        out["negative_speed_command"] = bool(np.nanmin(ds["speed_command"].values) <= 0)
    return out
