"""The simulation engine: set-up validation, the chunked RK4 loop, and the result Dataset.

:func:`simulate` is one function over explicit parts: a formation (with stresses), a
maneuver, a plant, a controller configuration, initial conditions and run settings.  The
time loop runs compiled (:mod:`slaft.sim.kernel`), in chunks, so that progress can be
reported between chunks; one code path serves a single run and a batch of B runs.
"""

from __future__ import annotations

import json
import time as _time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Literal

import numpy as np
import xarray as xr
from numpy.typing import ArrayLike, NDArray

from .._validate import (
    as_finite_array,
    check_bool,
    check_choice,
    check_int,
    check_number,
    check_type,
)
from ..control.config import ControllerConfig
from ..control.laws import FF_FULL, FF_NONE, FF_PAPER
from ..errors import SimulationError
from ..formation.bearing import bearing_laplacian_ff
from ..formation.graph import Formation
from ..formation.stress import check_assumption1, stress_blocks
from ..maneuver.plan import AffineManeuver
from ..models.airframe import Airframe
from ..models.fixedwing import ALPHA_SINGULAR, virtual_to_real_array
from . import kernel as K
from .cost import check_memory, estimate_cost
from .status import RunStatus, StatusReport

__all__ = [
    "FIXED_WING_V_MIN",
    "InitialConditions",
    "PlantKind",
    "SimConfig",
    "default_v_min",
    "simulate",
]

PlantKind = Literal["unicycle", "matrix", "sixstate"]
_MODES = {"unicycle": K.MODE_UNICYCLE, "matrix": K.MODE_MATRIX, "sixstate": K.MODE_SIXSTATE}

#: Above this size of L_Bff (d·n_f) its eigenvalues are not recorded (dense eigvalsh cost).
MAX_EIG_SIZE = 300

#: Default stall speed of the fixed-wing plants [m/s] (``SimConfig.v_min``); the unicycle's is 0.
FIXED_WING_V_MIN = 3.0


def default_v_min(plant: str) -> float:
    """Default ``SimConfig.v_min`` of a plant: 0 for the unicycle, 3 m/s for fixed-wing."""
    return 0.0 if plant == "unicycle" else FIXED_WING_V_MIN


@dataclass(frozen=True)
class SimConfig:
    """Run settings.

    Parameters
    ----------
    t_end : float
        Final time [s].
    dt : float
        Fixed RK4 step [s] (the paper's studies: 0.01 in 2-D, 0.005 in 3-D).
    record_interval : float
        Decimation of the record [s] (rounded to a multiple of ``dt``).
    safety_distance : float
        Neighbours closer than this end the run with status ``collision`` [m].
    v_min : float or None
        Speed at or below which the run ends with status ``stall`` [m/s].  Default: 0 for the
        unicycle (a fixed-wing cannot fly backwards), 3 m/s for the fixed-wing plants.
    alpha_max_deg : float
        |flight-path angle| at which a 3-D run ends with status ``singular`` [deg].
    method : {"rk4", "solve_ivp"}
        Fixed-step compiled RK4 (default) or scipy's adaptive ``solve_ivp`` (single runs,
        for accuracy studies; events are checked at record times only).
    rtol, atol : float
        Tolerances of ``solve_ivp``.
    pe_window : float
        Window T of eq. PECondition used by the summary [s].
    record_eigenvalues : bool or None
        Record the eigenvalues of L_Bff(t) at every record step (variable ``eig_LBff``; only
        when d·n_f ≤ 300).  Default (None): single runs yes, batches no (a batch spends most
        of its post-processing here).
    chunk_steps : int
        Steps per compiled chunk (progress is reported between chunks).
    """

    t_end: float = 170.0
    dt: float = 0.01
    record_interval: float = 0.1
    safety_distance: float = 0.5
    v_min: float | None = None
    alpha_max_deg: float = 85.0
    method: Literal["rk4", "solve_ivp"] = "rk4"
    rtol: float = 1e-9
    atol: float = 1e-9
    pe_window: float = 10.0
    record_eigenvalues: bool | None = None
    chunk_steps: int = 5000

    def __post_init__(self) -> None:
        err = SimulationError
        for name in ("t_end", "dt", "record_interval", "safety_distance", "pe_window"):
            val = check_number(getattr(self, name), f"sim.{name}", gt=0, error=err)
            object.__setattr__(self, name, val)
        if self.dt > self.t_end:
            raise SimulationError(
                f"sim.dt = {self.dt} is larger than sim.t_end = {self.t_end}", key="sim.dt"
            )
        if self.record_interval < self.dt:
            raise SimulationError(
                f"sim.record_interval = {self.record_interval} must be ≥ sim.dt = {self.dt}",
                key="sim.record_interval",
            )
        if self.v_min is not None:
            object.__setattr__(self, "v_min", check_number(self.v_min, "sim.v_min", ge=0,
                                                           error=err))  # fmt: skip
        a_max = float(np.rad2deg(ALPHA_SINGULAR))
        alpha = check_number(self.alpha_max_deg, "sim.alpha_max_deg", gt=0, le=a_max, error=err)
        object.__setattr__(self, "alpha_max_deg", alpha)
        check_choice(self.method, "sim.method", ("rk4", "solve_ivp"), error=err)
        for name in ("rtol", "atol"):
            val = check_number(getattr(self, name), f"sim.{name}", gt=0, error=err)
            object.__setattr__(self, name, val)
        if self.record_eigenvalues is not None:  # None: single runs yes, batches no
            check_bool(self.record_eigenvalues, "sim.record_eigenvalues", error=err)
        check_int(self.chunk_steps, "sim.chunk_steps", ge=1, error=err)
        if self.t_end / self.dt > 2**62:
            raise SimulationError(f"sim.t_end / sim.dt = {self.t_end / self.dt:.3g} steps is "
                                  "out of range", key="sim.t_end")  # fmt: skip

    @property
    def n_steps(self) -> int:
        """Number of RK4 steps."""
        return round(self.t_end / self.dt)

    @property
    def record_every(self) -> int:
        """Steps between records."""
        return max(1, round(self.record_interval / self.dt))


@dataclass(frozen=True, eq=False)
class InitialConditions:
    """Follower initial states (leaders start on their targets).

    Arrays may carry a leading batch axis B; followers are in ascending agent order.

    Parameters
    ----------
    positions : array_like, shape ([B,] n_f, d)
        p_i(0) [m].
    estimates : array_like, shape ([B,] n_f, d)
        p̂_i(0) [m].
    headings : array_like
        2-D: θ_i(0), shape ([B,] n_f) [rad].  3-D: (α_i, β_i), shape ([B,] n_f, 2) [rad].
    speeds : array_like, shape ([B,] n_f), optional
        3-D only: v_i(0) [m/s] (> 0).  The unicycle's speed is an input.
    """

    positions: NDArray[np.float64]
    estimates: NDArray[np.float64]
    headings: NDArray[np.float64]
    speeds: NDArray[np.float64] | None = None
    batched: bool = field(init=False, default=False)

    def __post_init__(self) -> None:
        p = as_finite_array(self.positions, "initial.positions", error=SimulationError)
        object.__setattr__(self, "batched", p.ndim == 3)
        if p.ndim == 2:
            p = p[None]
        if p.ndim != 3 or p.shape[-1] not in (2, 3):
            raise SimulationError(
                f"initial.positions must have shape ([B,] n_f, d), got {p.shape}",
                key="initial.positions",
            )
        B, nf, d = p.shape
        if B == 0 or nf == 0:
            raise SimulationError(f"initial.positions is empty (shape {p.shape}): at least one run "
                                  "and one follower", key="initial.positions")  # fmt: skip

        def fit(x: ArrayLike, name: str, shape: tuple[int, ...]) -> NDArray[np.float64]:
            a = as_finite_array(x, f"initial.{name}", error=SimulationError)
            try:
                return np.broadcast_to(a, (B, *shape)).copy()
            except ValueError:
                raise SimulationError(
                    f"initial.{name} must have shape {shape} (or with a leading batch axis "
                    f"{B}), got {a.shape}",
                    key=("initial", name),
                ) from None

        e = fit(self.estimates, "estimates", (nf, d))
        h = fit(self.headings, "headings", (nf,) if d == 2 else (nf, 2))
        s = None
        if self.speeds is not None:
            s = fit(self.speeds, "speeds", (nf,))
            if (s <= 0).any():
                raise SimulationError(
                    "initial.speeds must be positive (fixed-wing)", key="initial.speeds"
                )
        elif d == 3:
            raise SimulationError("initial.speeds are required in 3-D", key="initial.speeds")
        object.__setattr__(self, "positions", p)
        object.__setattr__(self, "estimates", e)
        object.__setattr__(self, "headings", h)
        object.__setattr__(self, "speeds", s)

    @property
    def batch(self) -> int:
        """Number of runs B."""
        return int(self.positions.shape[0])

    @classmethod
    def from_target(
        cls,
        formation: Formation,
        maneuver: AffineManeuver,
        *,
        position_offset: ArrayLike | None = None,
        position_std: float = 0.0,
        estimate_offset: ArrayLike | None = None,
        estimate_std: float = 0.0,
        seed: int | None = 0,
        batch: int | None = None,
    ) -> InitialConditions:
        """Start at the target p_f*(0) plus offsets, heading along ṗ_f*(0), at |ṗ_f*(0)|.

        ``position_offset`` / ``estimate_offset`` (n_f, d) are added to every run; the
        ``*_std`` Gaussian perturbations (seeded) differ between runs of a batch.
        """
        f = formation
        p0, v0, _ = maneuver.targets(f.nominal[f.followers], [0.0])
        p0, v0 = p0[0], v0[0]
        B = 1 if batch is None else check_int(batch, "batch", ge=1, error=SimulationError)
        for name, std in (("position_std", position_std), ("estimate_std", estimate_std)):
            check_number(std, name, ge=0, error=SimulationError)
        rng = np.random.default_rng(seed)
        off = np.zeros_like(p0) if position_offset is None else np.asarray(position_offset, float)
        eoff = np.zeros_like(p0) if estimate_offset is None else np.asarray(estimate_offset, float)
        pos = p0 + off + position_std * rng.standard_normal((B, *p0.shape))
        est = pos + eoff + estimate_std * rng.standard_normal((B, *p0.shape))
        speed = np.linalg.norm(v0, axis=-1)
        if np.any(speed <= 0):
            raise SimulationError(
                "the target is at rest at t = 0: give initial headings and speeds explicitly"
            )
        if f.d == 2:
            head = np.broadcast_to(np.arctan2(v0[:, 1], v0[:, 0]), (B, f.n_f)).copy()
            spd = None
        else:
            al = np.arcsin(np.clip(v0[:, 2] / speed, -1, 1))
            be = np.arctan2(v0[:, 1], v0[:, 0])
            head = np.broadcast_to(np.stack([al, be], -1), (B, f.n_f, 2)).copy()
            spd = np.broadcast_to(speed, (B, f.n_f)).copy()
        if batch is None:
            pos, est, head = pos[0], est[0], head[0]
            spd = None if spd is None else spd[0]
        return cls(pos, est, head, spd)


@dataclass
class _Setup:
    formation: Formation
    maneuver: AffineManeuver
    plant: str
    airframe: Airframe
    controller: ControllerConfig
    sim: SimConfig
    mode: int
    X0: NDArray[np.float64]  # (B, n_f, S)
    arrays: dict[str, NDArray]  # graph and index arrays of the kernel
    par: NDArray[np.float64]  # float parameters (kernel.P_*)
    opt: NDArray[np.int64]  # integer options (kernel.O_*)
    lim: NDArray[np.float64]  # safety distance, v_min, sin(alpha_max)


def _prepare(
    formation: Formation,
    maneuver: AffineManeuver,
    plant: str,
    airframe: Airframe | None,
    controller: ControllerConfig,
    initial: InitialConditions,
    sim: SimConfig,
) -> _Setup:
    f = formation
    if plant not in _MODES:
        raise SimulationError(f"plant must be one of {sorted(_MODES)}, got {plant!r}", key="plant")
    mode = _MODES[plant]
    if (f.d == 2) != (mode == K.MODE_UNICYCLE):
        raise SimulationError(
            f"plant {plant!r} does not fit a {f.d}-D formation "
            "(2-D uses 'unicycle', 3-D 'matrix' or 'sixstate')",
            key="plant",
        )
    if maneuver.d != f.d:
        raise SimulationError(
            f"maneuver is {maneuver.d}-D but the formation is {f.d}-D", key="maneuver"
        )
    stresses = f.require_stresses()
    report = check_assumption1(f)
    if not report.ok:
        bad = report.failed[0]
        raise SimulationError(f"Assumption 1 fails ({bad.name}): {bad.detail}")
    B, nf, d = initial.positions.shape
    if (nf, d) != (f.n_f, f.d):
        raise SimulationError(
            f"initial conditions are for {nf} followers in {d}-D, the formation has "
            f"{f.n_f} followers in {f.d}-D",
            key="initial",
        )
    if sim.method == "solve_ivp" and B != 1:
        raise SimulationError(
            "sim.method = 'solve_ivp' runs one run at a time (batch = 1)", key="sim.method"
        )
    S = K.STATE_SIZE[mode]
    X0 = np.zeros((B, nf, S))
    X0[..., :d] = initial.positions
    X0[..., K.PHAT_COL[mode] : K.PHAT_COL[mode] + d] = initial.estimates
    if mode == K.MODE_UNICYCLE:
        X0[..., 2] = np.cos(initial.headings)
        X0[..., 3] = np.sin(initial.headings)
    else:
        al, be = initial.headings[..., 0], initial.headings[..., 1]
        if np.any(np.abs(al) >= np.deg2rad(sim.alpha_max_deg)):
            raise SimulationError(
                f"an initial flight-path angle is beyond ±{sim.alpha_max_deg}° (sim.alpha_max_deg)",
                key="initial.headings",
            )
        if mode == K.MODE_MATRIX:
            X0[..., 3] = np.cos(al) * np.cos(be)
            X0[..., 4] = np.cos(al) * np.sin(be)
            X0[..., 5] = np.sin(al)
            X0[..., 6] = initial.speeds
        else:
            X0[..., 3] = initial.speeds
            X0[..., 4] = al
            X0[..., 5] = be
    _check_step(f, maneuver, initial, controller, sim, mode)
    sens = f.sensing_edges
    on = stresses != 0
    arrays = {
        "r": np.ascontiguousarray(f.nominal, dtype=float),
        "is_leader": f.is_leader.copy(),
        "followers": f.followers.copy(),
        "sens_i": np.ascontiguousarray(sens[:, 0]),
        "sens_j": np.ascontiguousarray(sens[:, 1]),
        "str_i": np.ascontiguousarray(f.edges[on, 0]),
        "str_j": np.ascontiguousarray(f.edges[on, 1]),
        "str_w": np.ascontiguousarray(stresses[on], dtype=float),
        "all_i": np.ascontiguousarray(f.edges[:, 0]),
        "all_j": np.ascontiguousarray(f.edges[:, 1]),
    }
    af = airframe if airframe is not None else Airframe()
    c = controller
    par = np.zeros(K.N_PAR)
    par[K.P_KDELTA], par[K.P_KP], par[K.P_KV] = c.k_delta, c.k_p, c.k_v
    par[K.P_KSCALE], par[K.P_KDECAY] = c.kappa_scale, c.kappa_decay
    par[K.P_EPS] = 0.0 if c.sign_epsilon is None else c.sign_epsilon
    par[K.P_OMEGAR] = c.omega_r
    par[K.P_MASS], par[K.P_G], par[K.P_DRAG] = af.mass, af.g, af.drag_coeff
    opt = np.zeros(K.N_OPT, dtype=np.int64)
    opt[K.O_MODE] = mode
    opt[K.O_SCHEME] = K.SCHEME_PERTURBED if c.scheme == "perturbed" else K.SCHEME_SLAFT
    opt[K.O_FF] = {"full": FF_FULL, "paper": FF_PAPER, "none": FF_NONE}[c.feedforward]
    opt[K.O_HFF] = K.HFF_DESIRED if c.heading_feedforward == "desired" else K.HFF_PAPER
    opt[K.O_EXTRA] = int(c.extra_estimator_term)
    v_min = sim.v_min if sim.v_min is not None else default_v_min(plant)
    if mode != K.MODE_UNICYCLE and np.any(initial.speeds <= v_min):
        raise SimulationError(
            f"an initial speed is at or below sim.v_min = {v_min} m/s", key="initial.speeds"
        )
    lim = np.array([sim.safety_distance, v_min, np.sin(np.deg2rad(sim.alpha_max_deg))])
    return _Setup(f, maneuver, plant, af, c, sim, mode, X0, arrays, par, opt, lim)


#: RK4's stability region {|R(z)| ≤ 1} meets the negative real axis at -2.785 and lies in the
#: disc |z| ≤ 2.96: a real mode with λ·dt beyond the first, any mode beyond the second grows.
RK4_REAL_LIMIT = 2.785
RK4_STABILITY_RADIUS = 2.96


def _check_step(f: Formation, maneuver: AffineManeuver, initial: InitialConditions,
                c: ControllerConfig, sim: SimConfig, mode: int) -> None:  # fmt: skip
    """Refuse a step for which the linearised closed loop at t = 0 is RK4-unstable.

    The estimator error obeys δ̇ = -k_δ L_Bff δ (eq. pos_esti) and the tracking error
    p̃̇ = -k_p Ω_ff p̃ (2-D), p̃̈ = -k_p Ω_ff p̃ - k_v Ω_ff p̃̇ (3-D): with gains this stiff the
    run would blow up in its first steps and end with a misleading event.
    """
    if f.d * f.n_f > MAX_EIG_SIZE:
        return
    pos = maneuver.targets(f.nominal, [0.0])[0][0]  # leaders on their targets at t = 0
    pos[f.followers] = initial.positions[0]
    with np.errstate(all="ignore"):
        lam_b = float(np.linalg.eigvalsh(bearing_laplacian_ff(f, pos[None])[0])[-1])
        mu = float(np.linalg.eigvalsh(stress_blocks(f)[3])[-1])
    # (name, |λ|, limit of |λ|·dt): the symmetric L_Bff and Ω_ff have real modes
    rates = [("k_δ·λ_max(L_Bff)", c.k_delta * lam_b, RK4_REAL_LIMIT)]
    if mode == K.MODE_UNICYCLE:
        rates.append(("k_p·λ_max(Ω_ff)", c.k_p * mu, RK4_REAL_LIMIT))
    else:
        disc = (c.k_v * mu) ** 2 - 4 * c.k_p * mu
        root = abs((-c.k_v * mu - complex(disc) ** 0.5) / 2)
        rates.append(("the fastest root of s² + k_v μ s + k_p μ (μ = λ_max(Ω_ff))", root,
                      RK4_REAL_LIMIT if disc >= 0 else RK4_STABILITY_RADIUS))  # fmt: skip
    what, rate, limit = max(rates, key=lambda x: x[1] * sim.dt / x[2])
    if np.isfinite(rate) and rate * sim.dt > limit:
        raise SimulationError(
            f"sim.dt = {sim.dt:g} s is too large for the gains: the fastest mode of the "
            f"closed loop, {what} = {rate:.3g} 1/s, gives |λ|·dt = {rate * sim.dt:.3g} > "
            f"{limit} (RK4 is unstable there); use sim.dt < {limit / rate:.2g} s or smaller "
            "gains",
            key="sim.dt",
        )


def record_times(sim: SimConfig) -> NDArray[np.float64]:
    """Record times: every ``record_every`` steps, and the last step (t_end) always."""
    N, re = sim.n_steps, sim.record_every
    steps = np.arange(0, N + 1, re)
    if steps[-1] != N:
        steps = np.append(steps, N)
    return steps * sim.dt


def _grid(maneuver: AffineManeuver, t: NDArray[np.float64]) -> tuple[NDArray, ...]:
    st = maneuver.evaluate(t)
    return tuple(np.ascontiguousarray(a) for a in (st.A, st.dA, st.ddA, st.b, st.db, st.ddb))


def _blocks(B: int) -> tuple[int, int]:
    """Blocks of runs for the compiled loop: (number of blocks, runs per block)."""
    if B == 1:
        return 1, 1
    import numba

    nblk = max(1, min(numba.get_num_threads(), B // 8))
    return nblk, -(-B // nblk)


def _run_rk4(
    s: _Setup, progress: Callable[[int, int], None] | None
) -> tuple[NDArray, NDArray, NDArray, NDArray, NDArray, NDArray]:
    sim = s.sim
    N, re = sim.n_steps, sim.record_every
    t_rec = record_times(sim)
    R = t_rec.size
    B, nf, S = s.X0.shape
    nblk, Bb = _blocks(B)
    pad = nblk * Bb - B
    X0 = np.concatenate([s.X0, np.repeat(s.X0[-1:], pad, axis=0)]) if pad else s.X0
    # runs innermost: (blocks, followers, state, runs of the block)
    X = X0.reshape(nblk, Bb, nf, S).transpose(0, 2, 3, 1).copy()  # C order, never a view
    recX = np.full((nblk, R, nf, S, Bb), np.nan)
    recU = np.full((nblk, R, nf, 4, Bb), np.nan)
    status = np.zeros(nblk * Bb, dtype=np.int64)
    status[B:] = K.ST_PAD
    status = status.reshape(nblk, Bb)
    ev_t = np.full((nblk, Bb), np.nan)
    ev_i = np.full((nblk, Bb), -1, dtype=np.int64)
    ev_j = np.full((nblk, Bb), -1, dtype=np.int64)
    a = s.arrays
    done = 0
    while done < N:
        steps = min(sim.chunk_steps, N - done)
        final = done + steps == N
        t0 = done * sim.dt
        grid = _grid(s.maneuver, t0 + 0.5 * sim.dt * np.arange(2 * steps + 1))
        K.run_chunk(
            X, t0, sim.dt, steps, done, re, final, *grid,
            a["r"], a["is_leader"], a["followers"], a["sens_i"], a["sens_j"],
            a["str_i"], a["str_j"], a["str_w"], a["all_i"], a["all_j"],
            s.par, s.opt, s.lim, recX, recU, status, ev_t, ev_i, ev_j,
        )  # fmt: skip
        done += steps
        if progress is not None:
            progress(done, N)
        if (status != K.ST_OK).all():
            break

    def runs_first(a: NDArray) -> NDArray:  # (blk, R, nf, c, Bb) -> (B, R, nf, c)
        return a.transpose(0, 4, 1, 2, 3).reshape(nblk * Bb, *a.shape[1:4])[:B]

    ev = np.stack([ev_i.ravel()[:B], ev_j.ravel()[:B]], -1)
    return t_rec, runs_first(recX), runs_first(recU), status.ravel()[:B], ev_t.ravel()[:B], ev


def _run_solve_ivp(
    s: _Setup, progress: Callable[[int, int], None] | None
) -> tuple[NDArray, NDArray, NDArray, NDArray, NDArray, NDArray]:
    from scipy.integrate import solve_ivp

    sim = s.sim
    t_rec = record_times(sim)
    X0 = s.X0[0]
    shape = X0.shape
    a = s.arrays

    def fun(t: float, y: NDArray) -> NDArray:
        grid = _grid(s.maneuver, np.array([t]))
        dX, _ = K.rhs_single(
            t, y.reshape(shape), *(g[0] for g in grid), a["r"], a["is_leader"],
            a["followers"], a["sens_i"], a["sens_j"], a["str_i"], a["str_j"], a["str_w"],
            s.par, s.opt,
        )  # fmt: skip
        return dX.ravel()

    sol = solve_ivp(
        fun,
        (0.0, t_rec[-1]),
        X0.ravel(),
        t_eval=t_rec,
        rtol=sim.rtol,
        atol=sim.atol,
        method="DOP853",
    )
    R = t_rec.size
    recX = np.full((1, R, *shape), np.nan)
    recU = np.full((1, R, shape[0], 4), np.nan)
    recX[0, : sol.y.shape[1]] = sol.y.T.reshape(-1, *shape)
    status = np.zeros(1, dtype=np.int64)
    ev_t = np.full(1, np.nan)
    ev = np.full((1, 2), -1, dtype=np.int64)
    for k in range(sol.y.shape[1]):
        grid = _grid(s.maneuver, t_rec[k : k + 1])
        _, U = K.rhs_single(
            t_rec[k], recX[0, k], *(g[0] for g in grid), a["r"], a["is_leader"], a["followers"],
            a["sens_i"], a["sens_j"], a["str_i"], a["str_j"], a["str_w"], s.par, s.opt,
        )  # fmt: skip
        recU[0, k] = U
        code, ei, ej = K.events_single(
            recX[0, k], grid[0][0], grid[3][0], a["r"], a["is_leader"], a["followers"],
            a["all_i"], a["all_j"], s.mode, U, s.lim,
        )  # fmt: skip
        if code != K.ST_OK:
            status[0], ev_t[0], ev[0] = code, t_rec[k], (ei, ej)
            recX[0, k + 1 :] = np.nan
            recU[0, k + 1 :] = np.nan
            break
    if not sol.success and status[0] == K.ST_OK:
        status[0], ev_t[0] = K.ST_DIVERGED, float(sol.t[-1])
    if progress is not None:
        progress(sim.n_steps, sim.n_steps)
    return t_rec, recX, recU, status, ev_t, ev


def simulate(
    formation: Formation,
    maneuver: AffineManeuver,
    initial: InitialConditions,
    *,
    plant: PlantKind | None = None,
    airframe: Airframe | None = None,
    controller: ControllerConfig | None = None,
    sim: SimConfig | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> xr.Dataset:
    """Simulate the SLAFT closed loop (estimator + controller + plant) of a formation.

    Parameters
    ----------
    formation : Formation
        With stresses satisfying Assumption 1.
    maneuver : AffineManeuver
        The target p_i*(t) = A(t) r_i + b(t); leaders follow it exactly.
    initial : InitialConditions
        Follower initial states; a leading batch axis B runs B runs at once.
    plant : {"unicycle", "matrix", "sixstate"}, optional
        Default: ``"unicycle"`` in 2-D, ``"matrix"`` (eq. 3D_unicycle_matrix) in 3-D;
        ``"sixstate"`` integrates eq. 3d_unicycle driven by (T, L, ϱ) from eqs. 3D_Trans1-3.
    airframe : Airframe, optional
        Mass and drag (3-D).
    controller : ControllerConfig, optional
        Scheme, gains and options; default eq. SLAF_ori / eq. 2D_LAF with full feedforward.
    sim : SimConfig, optional
        Step, duration, recording, limits.
    progress : callable, optional
        Called as ``progress(steps_done, steps_total)`` between compiled chunks.

    Returns
    -------
    xarray.Dataset
        Dims ``time``, ``agent``, ``axis`` (and ``run`` for a batch), see
        ``docs/results.md``; ``attrs["status"]`` says how the run ended.
    """
    err = SimulationError
    check_type(formation, "formation", Formation, error=err)
    check_type(maneuver, "maneuver", AffineManeuver, error=err)
    check_type(initial, "initial", InitialConditions, error=err)
    controller = ControllerConfig() if controller is None else controller
    sim = SimConfig() if sim is None else sim
    check_type(controller, "controller", ControllerConfig, error=err)
    check_type(sim, "sim", SimConfig, error=err)
    if airframe is not None:
        check_type(airframe, "airframe", Airframe, error=err)
    if progress is not None and not callable(progress):
        raise SimulationError(
            f"progress must be a callable, got {type(progress).__name__}", key="progress"
        )
    plant = plant or ("unicycle" if formation.d == 2 else "matrix")
    if not isinstance(plant, str) or plant not in _MODES:
        raise SimulationError(f"plant must be one of {sorted(_MODES)}, got {plant!r}", key="plant")
    cost = estimate_cost(formation.n, formation.d, formation.n_f, plant, sim.t_end, sim.dt,
                         sim.record_interval, initial.batch,
                         record_eigenvalues=sim.record_eigenvalues)  # fmt: skip
    check_memory(cost)
    s = _prepare(formation, maneuver, plant, airframe, controller, initial, sim)
    t_start = _time.perf_counter()
    runner = _run_rk4 if sim.method == "rk4" else _run_solve_ivp
    t_rec, recX, recU, status, ev_t, ev = runner(s, progress)
    wall = _time.perf_counter() - t_start
    return _to_dataset(s, t_rec, recX, recU, status, ev_t, ev, wall, batched=initial.batched)


def _to_dataset(
    s: _Setup,
    t: NDArray,
    recX: NDArray,
    recU: NDArray,
    status: NDArray,
    ev_t: NDArray,
    ev: NDArray,
    wall: float,
    *,
    batched: bool,
) -> xr.Dataset:
    f, d, mode = s.formation, s.formation.d, s.mode
    B, R = recX.shape[:2]
    n, fol, lead = f.n, f.followers, f.leaders
    st = s.maneuver.evaluate(t)
    r = f.nominal
    p_star = np.einsum("tce,ae->tac", st.A, r) + st.b[:, None, :]
    v_star = np.einsum("tce,ae->tac", st.dA, r) + st.db[:, None, :]
    a_star = np.einsum("tce,ae->tac", st.ddA, r) + st.ddb[:, None, :]
    pos = np.broadcast_to(p_star, (B, R, n, d)).copy()
    est = pos.copy()
    vel = np.broadcast_to(v_star, (B, R, n, d)).copy()
    pos[:, :, fol] = recX[..., :d]
    pc = K.PHAT_COL[mode]
    est[:, :, fol] = recX[..., pc : pc + d]
    if mode == K.MODE_UNICYCLE:
        vel[:, :, fol] = recU[..., 0:1] * recX[..., 2:4]
    elif mode == K.MODE_MATRIX:
        vel[:, :, fol] = recX[..., 6:7] * recX[..., 3:6]
    else:
        al, be = recX[..., 4], recX[..., 5]
        h = np.stack([np.cos(al) * np.cos(be), np.cos(al) * np.sin(be), np.sin(al)], -1)
        vel[:, :, fol] = recX[..., 3:4] * h
    # a run that stopped at an event has no state afterwards: leaders' rows too
    stopped = ~np.isfinite(recX).all(axis=(2, 3))  # (B, R)
    for arr in (pos, est, vel):
        arr[stopped] = np.nan
    speed = np.linalg.norm(vel, axis=-1)
    axes = ["x", "y", "z"][:d]
    coords: dict[str, object] = {"time": t, "agent": np.arange(n), "axis": axes}
    lead_dims = ("run",) if batched else ()
    sq = (lambda a: a) if batched else (lambda a: a[0])
    dims3 = (*lead_dims, "time", "agent", "axis")
    dims2 = (*lead_dims, "time", "agent")
    data: dict[str, tuple] = {
        "position": (dims3, sq(pos), {"units": "m", "long_name": "true position p_i"}),
        "estimate": (dims3, sq(est), {"units": "m", "long_name": "estimated position p̂_i"}),
        "target": (("time", "agent", "axis"), p_star, {"units": "m", "long_name": "target p_i*"}),
        "velocity": (dims3, sq(vel), {"units": "m/s", "long_name": "velocity ṗ_i"}),
        "speed": (dims2, sq(speed), {"units": "m/s", "long_name": "speed v_i"}),
        "loc_error": (
            dims2, sq(np.linalg.norm(est - pos, axis=-1)),
            {"units": "m", "long_name": "localization error ‖δ_i‖ = ‖p̂_i - p_i‖"},
        ),
        "track_error": (
            dims2, sq(np.linalg.norm(pos - p_star, axis=-1)),
            {"units": "m", "long_name": "tracking error ‖p̃_i‖ = ‖p_i - p_i*‖"},
        ),
        "stage": (("time",), st.stage, {"long_name": "active stage (index into stage_names)"}),
        "is_leader": (("agent",), f.is_leader.astype(np.int8), {"long_name": "1 for leaders"}),
    }  # fmt: skip
    if mode == K.MODE_UNICYCLE:
        theta = np.broadcast_to(np.arctan2(v_star[..., 1], v_star[..., 0]), (B, R, n)).copy()
        theta[:, :, fol] = np.arctan2(recX[..., 3], recX[..., 2])
        omega = np.zeros((B, R, n))
        sp2 = np.maximum((v_star**2).sum(-1), 1e-300)
        omega[:] = (v_star[..., 0] * a_star[..., 1] - v_star[..., 1] * a_star[..., 0]) / sp2
        omega[:, :, fol] = recU[..., 1]
        theta[stopped] = np.nan
        omega[stopped] = np.nan
        data["heading"] = (dims2, sq(theta), {"units": "rad", "long_name": "heading θ_i"})
        data["turn_rate"] = (dims2, sq(omega), {"units": "rad/s", "long_name": "input ω_i"})
        vcmd = speed.copy()
        vcmd[:, :, fol] = recU[..., 0]
        vcmd[stopped] = np.nan
        data["speed_command"] = (
            dims2, sq(vcmd), {"units": "m/s", "long_name": "input v_i = h_i·q_i (signed)"},
        )  # fmt: skip
    else:
        hvec = vel / np.maximum(speed, 1e-300)[..., None]
        alpha = np.arcsin(np.clip(hvec[..., 2], -1, 1))
        beta = np.arctan2(hvec[..., 1], hvec[..., 0])
        # leaders fly p_i* exactly: τ = h·p̈*, ω = h × p̈* / v
        acc = np.broadcast_to(a_star, (B, R, n, d))
        tau = np.einsum("...c,...c->...", hvec, acc)
        w = np.cross(hvec, acc) / np.maximum(speed, 1e-300)[..., None]
        af = s.airframe
        T, L, bank, _, _ = virtual_to_real_array(
            speed, alpha, beta, tau, w[..., 0], w[..., 1], w[..., 2], af.mass, af.g,
            af.drag_coeff,
        )  # fmt: skip
        T[:, :, fol], L[:, :, fol], bank[:, :, fol] = recU[..., 0], recU[..., 1], recU[..., 2]
        tau[:, :, fol] = recU[..., 3]
        data["flight_path_angle"] = (dims2, sq(alpha), {"units": "rad", "long_name": "α_i"})
        data["heading_angle"] = (dims2, sq(beta), {"units": "rad", "long_name": "β_i"})
        data["thrust"] = (dims2, sq(T), {"units": "N", "long_name": "thrust T_i"})
        data["lift"] = (dims2, sq(L), {"units": "N", "long_name": "lift L_i"})
        data["bank"] = (dims2, sq(bank), {"units": "rad", "long_name": "bank angle ϱ_i"})
        data["load_factor"] = (
            dims2,
            sq(L / (af.mass * af.g)),
            {"units": "1", "long_name": "L/(m g)"},
        )
        data["tau"] = (dims2, sq(tau), {"units": "m/s2", "long_name": "virtual thrust τ_i"})
    q = d * f.n_f
    eig_on = s.sim.record_eigenvalues
    if q <= MAX_EIG_SIZE and (not batched if eig_on is None else eig_on):
        eig = np.full((B * R, q), np.nan)
        flat = pos.reshape(B * R, n, d)
        ok = np.flatnonzero(np.isfinite(flat).all(axis=(-1, -2)))
        step = max(1, int(2e7 // (d * n) ** 2))  # bound the dense stack of L_B
        for k0 in range(0, ok.size, step):
            sel = ok[k0 : k0 + step]
            eig[sel] = np.linalg.eigvalsh(bearing_laplacian_ff(f, flat[sel]))
        eig = eig.reshape(B, R, q)
        coords["eig"] = np.arange(q)
        data["eig_LBff"] = (
            (*lead_dims, "time", "eig"), sq(eig),
            {"units": "1", "long_name": "eigenvalues of L_Bff(t), ascending"},
        )  # fmt: skip
    ds = xr.Dataset({k: xr.Variable(*v) for k, v in data.items()}, coords=coords)
    ds["time"].attrs.update(units="s", long_name="time")
    reports = [
        StatusReport(
            RunStatus.from_code(status[bb]),
            None if status[bb] == K.ST_OK else float(ev_t[bb]),
            None if ev[bb, 0] < 0 else int(ev[bb, 0]),
            None if ev[bb, 1] < 0 else int(ev[bb, 1]),
            _limit(s, int(status[bb])),
            s.plant,
        )
        for bb in range(B)
    ]
    ctrl = asdict(s.controller)
    ctrl["sign_epsilon"] = -1.0 if ctrl["sign_epsilon"] is None else ctrl["sign_epsilon"]
    ds.attrs.update(
        title="slaft simulation",
        dimension=d,
        plant=s.plant,
        controller=json.dumps(ctrl),
        sim=json.dumps(asdict(s.sim)),
        airframe=json.dumps(asdict(s.airframe)),
        stage_names=json.dumps(list(s.maneuver.stage_names)),
        stage_windows=json.dumps(s.maneuver.stage_windows()),
        leaders=json.dumps(lead.tolist()),
        edges=json.dumps(f.edges.tolist()),
        stresses=json.dumps(f.require_stresses().tolist()),
        sensing=json.dumps(f.sensing.astype(int).tolist()),
        nominal=json.dumps(f.nominal.tolist()),
        dt=s.sim.dt,
        steps=s.sim.n_steps,
        wall_time_s=wall,
        frame="inertial, right-handed: x east/forward, y north/left, z up; SI units",
    )
    if batched:
        ds["status"] = (("run",), np.array([rp.status.value for rp in reports]))
        ds["status_message"] = (("run",), np.array([rp.message for rp in reports]))
        ds["event_time"] = (
            ("run",),
            np.array([np.nan if rp.time is None else rp.time for rp in reports]),
        )
        ds.attrs["status"] = "ok" if all(rp.status is RunStatus.OK for rp in reports) else "mixed"
    else:
        rp = reports[0]
        ds.attrs.update(status=rp.status.value, status_message=rp.message)
        if rp.time is not None:
            ds.attrs["event_time"] = rp.time
            ds.attrs["event_agents"] = json.dumps(
                [a for a in (rp.agent, rp.other) if a is not None]
            )
            keep = np.isfinite(ds["position"]).all(("agent", "axis")).values
            ds = ds.isel(time=np.flatnonzero(keep))
    return ds


def _limit(s: _Setup, code: int) -> float | None:
    if code == K.ST_COLLISION:
        return float(s.lim[0])
    if code == K.ST_STALL:
        return float(s.lim[1])
    if code == K.ST_SINGULAR:
        return float(s.sim.alpha_max_deg)
    return None
