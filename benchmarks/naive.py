"""A plain-numpy baseline of the paper's 2-D and 3-D studies ("typical research code").

This is an independent implementation of the same closed loop that
:func:`slaft.sim.simulate` integrates — it does *not* call slaft's kernels; slaft is only
used to build the inputs (``Formation``, the maneuver's ``evaluate``/``targets``).  It is
what a straightforward research script looks like: a Python loop over fixed RK4 steps,
and per right-hand-side evaluation

- the maneuver evaluated at that stage time (``maneuver.evaluate([t])``),
- the dense bearing Laplacian L_B = H̄ᵀ diag(I - g gᵀ) H̄ (projections by ``einsum``),
- the dense Ω̄ = Ω ⊗ I_d (``np.kron``),
- the estimator eq. pos_esti, p̂̇ = -k_δ (L_B p̂)_i + ṗ_i (leaders: p̂ = p = p*),
- 3-D: eq. SLAF_ori with "full" feedforward, f = k_p (Ω̄ p̂)_i + k_v (Ω̄ ṗ)_i,
  u = p̈* - f, τ = h·u, ω = h × u / v on the matrix model ṗ = v h, ḣ = ω × h, v̇ = τ
  (h renormalised after each step);
- 2-D: eq. 2D_LAF with the "desired" heading feedforward, q = -k_p (Ω̄ p̂)_i + ṗ_i*,
  v = h·q, ω = h⊥·q + (ẋ*ÿ* - ẏ*ẍ*)/|ṗ*|² on the unicycle ṗ = v h, θ̇ = ω.

Leaders follow p*(t) exactly.  The state is recorded every ``record_interval`` like slaft.

Run ``python benchmarks/naive.py`` to print the wall time of both studies.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _studies import Study, study_2d, study_3d

__all__ = ["run_naive", "run_naive_2d", "run_naive_3d"]


class _Problem:
    """Constant inputs of the closed loop, taken from a :class:`Study`."""

    def __init__(self, study: Study) -> None:
        f = study.formation
        self.man = study.maneuver
        self.r = np.asarray(f.nominal, float)
        self.n, self.d = f.n, f.d
        self.fol = np.asarray(f.followers)
        w = np.asarray(f.require_stresses(), float)
        om = np.zeros((self.n, self.n))
        for (i, j), wk in zip(f.edges, w, strict=True):
            om[i, j] -= wk
            om[j, i] -= wk
            om[i, i] += wk
            om[j, j] += wk
        self.omega = om
        sens = np.asarray(f.sensing_edges)
        H = np.zeros((sens.shape[0], self.n))  # incidence of the sensing graph, i -> j
        H[np.arange(sens.shape[0]), sens[:, 0]] = -1.0
        H[np.arange(sens.shape[0]), sens[:, 1]] = 1.0
        self.H = H
        c = study.controller
        self.k_delta, self.k_p, self.k_v = c.k_delta, c.k_p, c.k_v

    def targets(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        st = self.man.evaluate([t])
        ps = self.r @ st.A[0].T + st.b[0]
        vs = self.r @ st.dA[0].T + st.db[0]
        acs = self.r @ st.ddA[0].T + st.ddb[0]
        return ps, vs, acs

    def bearing_laplacian(self, p: np.ndarray) -> np.ndarray:
        """Dense L_B(p) of the sensing graph, (d n, d n)."""
        e = self.H @ p  # p_j - p_i per edge
        g = e / np.linalg.norm(e, axis=1, keepdims=True)
        P = np.eye(self.d)[None] - np.einsum("ka,kb->kab", g, g)
        n, d = self.n, self.d
        return np.einsum("ki,kab,kj->iajb", self.H, P, self.H).reshape(n * d, n * d)

    def omega_bar(self) -> np.ndarray:
        return np.kron(self.omega, np.eye(self.d))


def _rhs_2d(X: np.ndarray, tg: tuple[np.ndarray, ...], pb: _Problem) -> np.ndarray:
    """X rows: followers; columns x, y, θ, p̂x, p̂y.  ``tg`` = (p*, ṗ*, p̈*) of all agents."""
    ps, vs, acs = tg
    fol = pb.fol
    p = ps.copy()
    p[fol] = X[:, 0:2]
    phat = ps.copy()
    phat[fol] = X[:, 3:5]
    LB = pb.bearing_laplacian(p)
    Ob = pb.omega_bar()
    q = -pb.k_p * (Ob @ phat.ravel()).reshape(pb.n, 2)[fol] + vs[fol]
    th = X[:, 2]
    h = np.stack([np.cos(th), np.sin(th)], axis=1)
    hp = np.stack([-np.sin(th), np.cos(th)], axis=1)
    vf, af = vs[fol], acs[fol]
    sp2 = (vf**2).sum(axis=1)
    wff = np.where(
        sp2 > 1e-12, (vf[:, 0] * af[:, 1] - vf[:, 1] * af[:, 0]) / np.maximum(sp2, 1e-300), 0.0
    )
    v = (h * q).sum(axis=1)
    om = (hp * q).sum(axis=1) + wff
    vel = vs.copy()
    vel[fol] = v[:, None] * h
    dphat = -pb.k_delta * (LB @ phat.ravel()).reshape(pb.n, 2) + vel
    return np.column_stack([vel[fol], om, dphat[fol]])


def _rhs_3d(X: np.ndarray, tg: tuple[np.ndarray, ...], pb: _Problem) -> np.ndarray:
    """X rows: followers; columns x, y, z, hx, hy, hz, v, p̂x, p̂y, p̂z (matrix model)."""
    ps, vs, acs = tg
    fol = pb.fol
    p = ps.copy()
    p[fol] = X[:, 0:3]
    phat = ps.copy()
    phat[fol] = X[:, 7:10]
    h = X[:, 3:6]
    v = X[:, 6]
    vel = vs.copy()
    vel[fol] = v[:, None] * h
    LB = pb.bearing_laplacian(p)
    Ob = pb.omega_bar()
    f = (pb.k_p * (Ob @ phat.ravel()) + pb.k_v * (Ob @ vel.ravel())).reshape(pb.n, 3)[fol]
    u = acs[fol] - f  # full feedforward: p̈ = u
    tau = (h * u).sum(axis=1)
    w = np.cross(h, u) / v[:, None]
    dh = np.cross(w, h)
    dphat = -pb.k_delta * (LB @ phat.ravel()).reshape(pb.n, 3) + vel
    return np.column_stack([vel[fol], dh, tau, dphat[fol]])


def run_naive(study: Study, *, precompute_maneuver: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Integrate ``study`` with a Python RK4 loop; returns (t (R,), positions (R, n, d)).

    By default the maneuver is evaluated at every RK stage (``maneuver.evaluate([t])``, what
    typical code does).  ``precompute_maneuver=True`` evaluates it once, vectorised, at all
    half-step times (a stronger baseline: about half of the default's time is spent there).
    """
    pb = _Problem(study)
    ic = study.initial
    d = pb.d
    p0, e0, h0 = ic.positions[0], ic.estimates[0], ic.headings[0]
    if d == 2:
        X = np.column_stack([p0, h0, e0])
        rhs, renorm = _rhs_2d, False
    else:
        al, be = h0[:, 0], h0[:, 1]
        hv = np.column_stack([np.cos(al) * np.cos(be), np.cos(al) * np.sin(be), np.sin(al)])
        X = np.column_stack([p0, hv, ic.speeds[0], e0])
        rhs, renorm = _rhs_3d, True
    sim = study.sim
    dt = sim.dt
    N = round(sim.t_end / dt)
    every = max(1, round(sim.record_interval / dt))
    if precompute_maneuver:
        grid = study.maneuver.targets(pb.r, 0.5 * dt * np.arange(2 * N + 1))

        def tg(k: int, t: float) -> tuple[np.ndarray, ...]:
            return grid[0][k], grid[1][k], grid[2][k]
    else:

        def tg(k: int, t: float) -> tuple[np.ndarray, ...]:
            return pb.targets(t)

    rec, rec_steps = [], []
    for s in range(N + 1):
        if s % every == 0 or s == N:  # like slaft: every `every` steps, and t_end always
            rec.append(X[:, :d].copy())
            rec_steps.append(s)
        if s == N:
            break
        t = s * dt
        k1 = rhs(X, tg(2 * s, t), pb)
        k2 = rhs(X + 0.5 * dt * k1, tg(2 * s + 1, t + 0.5 * dt), pb)
        k3 = rhs(X + 0.5 * dt * k2, tg(2 * s + 1, t + 0.5 * dt), pb)
        k4 = rhs(X + dt * k3, tg(2 * s + 2, t + dt), pb)
        X = X + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        if renorm:
            X[:, 3:6] /= np.linalg.norm(X[:, 3:6], axis=1, keepdims=True)
    t_rec = np.array(rec_steps) * dt
    pos, _, _ = study.maneuver.targets(pb.r, t_rec)
    pos[:, pb.fol] = np.stack(rec)
    return t_rec, pos


def run_naive_2d(**kw: float) -> tuple[np.ndarray, np.ndarray]:
    """The 2-D study (dt 0.01, 170 s unless overridden); (t, positions (R, 6, 2))."""
    return run_naive(study_2d(**kw))


def run_naive_3d(**kw: float) -> tuple[np.ndarray, np.ndarray]:
    """The 3-D study (dt 0.005, 170 s unless overridden); (t, positions (R, 9, 3))."""
    return run_naive(study_3d(**kw))


def main() -> None:
    for name, mk in (("2-D", study_2d), ("3-D", study_3d)):
        for pre in (False, True):
            study = mk()
            t0 = time.perf_counter()
            t, _pos = run_naive(study, precompute_maneuver=pre)
            wall = time.perf_counter() - t0
            how = "maneuver precomputed" if pre else "maneuver.evaluate per RK stage"
            print(f"naive {name} ({how}): {wall:7.2f} s wall, {t.size} records to "
                  f"t = {t[-1]:.1f} s, dt = {study.sim.dt}")  # fmt: skip


if __name__ == "__main__":
    main()
