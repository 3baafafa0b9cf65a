"""The compiled evaluation of a staged affine maneuver (Def. 1 (definition:target_formation)).

One definition of the quintic smoothstep, of each stage factor ``M(σ)`` with its σ
derivatives, and of the running product ``A(t) = M_K(σ_K) ··· M_1(σ_1) A0`` with its exact
time derivatives (docs/clarifications.md §1): :class:`slaft.maneuver.plan.AffineManeuver`,
:func:`slaft.maneuver.plan.smoothstep` and :meth:`slaft.maneuver.stages.Stage.stage_factor`
call these kernels.

Every product is written out, summed in index order with plain IEEE multiplications and
additions (no fused multiply-add: numba compiles without ``fastmath``), so the numbers
depend neither on the BLAS numpy links nor on the processor's vector width.  A scenario's
maneuver is evaluated at every half step of a run (the engine's maneuver grid); as numpy
stacked products it cost about as much CPU as the compiled loop itself on the paper's
studies (docs/performance.md, "The maneuver grid").
"""

from __future__ import annotations

import numpy as np

from .._jit import jit

__all__ = ["FACTOR_LINEAR", "FACTOR_ROTATION_2D", "FACTOR_ROTATION_3D", "TRANSLATION"]

#: Kinds of stage (the ``kind`` of :meth:`slaft.maneuver.stages.Stage.factor_terms`):
#: ``M = I + σ P`` (scaling, shear: ``P = M(1) - I``); a 2-D rotation by ``σ a``,
#: ``M = cos(σ a) I + sin(σ a) P`` (``P`` the 90° rotation); a 3-D rotation by ``σ a``,
#: Rodrigues' ``M = I + sin(σ a) P + (1 - cos(σ a)) Q`` (``P = [axis]×``, ``Q = P P``); a
#: translation (``M = I``; it moves ``b`` by ``σ`` times its offset).
FACTOR_LINEAR, FACTOR_ROTATION_2D, FACTOR_ROTATION_3D, TRANSLATION = range(4)


@jit
def smooth(s):  # type: ignore[no-untyped-def]
    """σ(s) = 10s³ - 15s⁴ + 6s⁵ clipped to [0, 1], σ'(s), σ''(s) (0 outside (0, 1))."""
    x = min(max(s, 0.0), 1.0)
    x2 = x * x
    sig = x2 * x * (10.0 + x * (-15.0 + 6.0 * x))
    if not (s > 0.0 and s < 1.0):
        return sig, 0.0, 0.0
    return sig, 30.0 * x2 * ((1.0 - x) * (1.0 - x)), 60.0 * x * (1.0 - x) * (1.0 - 2.0 * x)


@jit
def smooth_all(s, sig, dsig, ddsig):  # type: ignore[no-untyped-def]
    """:func:`smooth` of every element of the 1-D ``s``, into the three outputs."""
    for k in range(s.shape[0]):
        sig[k], dsig[k], ddsig[k] = smooth(s[k])


@jit
def factor(kind, a, P, Q, sig, M, k):  # type: ignore[no-untyped-def]
    """A stage factor ``M(σ)`` and its σ derivatives ``M'``, ``M''`` into ``M[k]``,
    ``M[k + 1]``, ``M[k + 2]`` (``d x d``; :data:`FACTOR_LINEAR` ...: the kinds of the module
    text)."""
    d = M.shape[1]
    if kind == FACTOR_LINEAR:
        for i in range(d):
            for j in range(d):
                M[k, i, j] = (1.0 if i == j else 0.0) + sig * P[i, j]
                M[k + 1, i, j] = P[i, j]
                M[k + 2, i, j] = 0.0
        return
    th = sig * a
    c, sn = np.cos(th), np.sin(th)
    for i in range(d):
        for j in range(d):
            e = 1.0 if i == j else 0.0
            if kind == FACTOR_ROTATION_2D:  # dM/dθ = -sin I + cos P, d²M/dθ² = -M
                M[k, i, j] = c * e + sn * P[i, j]
                M[k + 1, i, j] = a * (-sn * e + c * P[i, j])
                M[k + 2, i, j] = -(a * a) * M[k, i, j]
            else:  # dM/dθ = cos P + sin Q, d²M/dθ² = -sin P + cos Q
                M[k, i, j] = e + sn * P[i, j] + (1.0 - c) * Q[i, j]
                M[k + 1, i, j] = a * (c * P[i, j] + sn * Q[i, j])
                M[k + 2, i, j] = (a * a) * (-sn * P[i, j] + c * Q[i, j])


@jit
def factor_all(kind, a, P, Q, s, M, M1, M2):  # type: ignore[no-untyped-def]
    """:func:`factor` at every σ of the 1-D ``s``, into ``(T, d, d)`` outputs."""
    W = np.empty((3, P.shape[0], P.shape[0]))
    for k in range(s.shape[0]):
        factor(kind, a, P, Q, s[k], W, 0)
        M[k], M1[k], M2[k] = W[0], W[1], W[2]


@jit
def _mul(X, x, Y, y, Z, z):  # type: ignore[no-untyped-def]
    """``Z[z] = X[x] Y[y]`` (``d x d`` matrices of stacks), each element summed in index
    order (indices, not views: a view costs reference counts)."""
    d = X.shape[1]
    for i in range(d):
        for j in range(d):
            acc = X[x, i, 0] * Y[y, 0, j]
            for e in range(1, d):
                acc += X[x, i, e] * Y[y, e, j]
            Z[z, i, j] = acc


@jit
def evaluate(t, A0, b0, v, t0, t1, kind, amp, P, Q, offset, A, dA, ddA, b, db, ddb):  # type: ignore[no-untyped-def]
    """``A, Ȧ, Ä`` ``(T, d, d)`` and ``b, ḃ, b̈`` ``(T, d)`` at the times ``t`` (written).

    Stage ``k`` (in ``t0`` order): window ``t0[k] .. t1[k]``, ``kind[k]``, amplitude
    ``amp[k]`` (a rotation's angle), terms ``P[k], Q[k]`` and, for a translation,
    ``offset[k]``.  With ``σ̇ = σ'/(t1 - t0)``, ``σ̈ = σ''/(t1 - t0)²``,
    ``Ṁ = M' σ̇``, ``M̈ = M'' σ̇² + M' σ̈``, the product rule
    ``(A, Ȧ, Ä) ← (M A, Ṁ A + M Ȧ, M̈ A + 2 Ṁ Ȧ + M Ä)``; before a window (``M = I``) and
    after one whose ``M(1) = I`` the stage leaves them as they are.

    The running products after each stage are kept from one time to the next: where the
    stages up to ``k`` are outside their windows with the same σ as at the previous time
    (before: σ = 0, after: σ = 1), the product after stage ``k`` is the same computation
    on the same numbers, and is taken over instead of repeated.
    """
    T, d, m = t.shape[0], A0.shape[0], t0.shape[0]
    # M, M', M'', Ṁ, M̈ and three products
    W = np.empty((8, d, d))
    F, F1, F2, FD, FDD, Y1, Y2, Y3 = range(8)
    # the running product (A, Ȧ, Ä) after the first k stages, k = 0 .. m
    C, dC, ddC = np.zeros((m + 1, d, d)), np.zeros((m + 1, d, d)), np.zeros((m + 1, d, d))
    C[0] = A0
    sig_ = np.zeros(m)
    sd_ = np.zeros(m)
    sdd_ = np.zeros(m)
    last = np.full(m, np.nan)  # σ of each stage at the previous time (nan: none yet)
    for k in range(T):
        tk = t[k]
        for i in range(d):
            b[k, i] = b0[i] + tk * v[i]
            db[k, i] = v[i]
            ddb[k, i] = 0.0
        first = m if k > 0 else 0  # the first stage whose product is computed at t[k]
        for st in range(m):
            dur = t1[st] - t0[st]
            sig, s1, s2 = smooth((tk - t0[st]) / dur)
            sd = s1 / dur
            sdd = s2 / (dur * dur)
            if kind[st] == TRANSLATION:
                for i in range(d):
                    b[k, i] += sig * offset[st, i]
                    db[k, i] += sd * offset[st, i]
                    ddb[k, i] += sdd * offset[st, i]
                continue
            sig_[st], sd_[st], sdd_[st] = sig, sd, sdd
            if first == m and (sd != 0.0 or sdd != 0.0 or sig != last[st]):
                first = st
            last[st] = sig if sd == 0.0 and sdd == 0.0 else np.nan
        for st in range(first, m):
            sig, sd, sdd = sig_[st], sd_[st], sdd_[st]
            inside = sd != 0.0 or sdd != 0.0
            same = kind[st] == TRANSLATION or (sig == 0.0 and not inside)  # M = I
            if not same:
                factor(kind[st], amp[st], P[st], Q[st], sig, W, F)
                if not inside:
                    same = True
                    for i in range(d):
                        for j in range(d):
                            same = same and W[F, i, j] == (1.0 if i == j else 0.0)
            n = st + 1
            if same:
                for i in range(d):
                    for j in range(d):
                        C[n, i, j] = C[st, i, j]
                        dC[n, i, j] = dC[st, i, j]
                        ddC[n, i, j] = ddC[st, i, j]
                continue
            _mul(W, F, C, st, C, n)
            _mul(W, F, dC, st, dC, n)
            _mul(W, F, ddC, st, ddC, n)
            if inside:
                for i in range(d):
                    for j in range(d):
                        W[FD, i, j] = W[F1, i, j] * sd
                        W[FDD, i, j] = W[F2, i, j] * (sd * sd) + W[F1, i, j] * sdd
                _mul(W, FD, C, st, W, Y1)
                _mul(W, FDD, C, st, W, Y2)
                _mul(W, FD, dC, st, W, Y3)
                for i in range(d):
                    for j in range(d):
                        dC[n, i, j] = W[Y1, i, j] + dC[n, i, j]
                        ddC[n, i, j] = W[Y2, i, j] + 2.0 * W[Y3, i, j] + ddC[n, i, j]
        for i in range(d):
            for j in range(d):
                A[k, i, j] = C[m, i, j]
                dA[k, i, j] = dC[m, i, j]
                ddA[k, i, j] = ddC[m, i, j]
