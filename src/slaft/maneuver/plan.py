"""Staged, C² affine target formations ``p_i*(t) = A(t) r_i + b(t)``.

Implements Def. 1 (definition:target_formation) of the paper with the correction of
docs/clarifications.md §1: the paper prints ``p*(t) = (I_d ⊗ A(t)) r + 1_d ⊗ b(t)``, which only
type-checks for ``n = d``; it must read ``p*(t) = (I_n ⊗ A(t)) r + 1_n ⊗ b(t)``, i.e.
``p_i*(t) = A(t) r_i + b(t)`` for every agent ``i`` (the per-agent form the paper also gives).

A plan is an initial transformation ``(A0, b0)``, a constant cruise velocity and a list of
stages (:mod:`slaft.maneuver.stages`), each blended in with the quintic smoothstep

    σ(s) = 10 s³ - 15 s⁴ + 6 s⁵,   s = (t - t0) / (t1 - t0) clipped to [0, 1],

whose first and second derivatives vanish at both ends, so ``A``, ``b`` and hence ``p_i*`` are
C² in time (Assumption 3 (assu:Dp), item 1) with analytic ``ṗ_i*`` and ``p̈_i*``. With the
stages sorted by ``t0`` (ties keep their given order),

    A(t) = M_K(σ_K(t)) ··· M_1(σ_1(t)) A0,
    b(t) = b0 + v_cruise t + Σ_{translations k} σ_k(t) offset_k,

so a later stage acts on top of (is left-multiplied onto) the earlier ones, also while
windows overlap. ``A(t)`` is invertible for all ``t``: ``A0`` is checked and every stage factor
is invertible on [0, 1] by construction (rotations, positive scalings) or by the check of
:class:`~slaft.maneuver.stages.Shear`.

Frame and units: SI (m, s, rad), right-handed inertial frame, x east/forward, y north/left,
z up.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import as_finite_array, as_square_matrix, as_vector
from ..errors import ManeuverError
from . import compiled
from .compiled import smooth_all
from .stages import Rotation, Scaling, Shear, Stage, Translation

__all__ = [
    "AffineManeuver",
    "AffineState",
    "Maneuver",
    "paper_2d_maneuver",
    "paper_3d_maneuver",
    "smoothstep",
]

Float = np.float64


def smoothstep(s: ArrayLike) -> tuple[NDArray[Float], NDArray[Float], NDArray[Float]]:
    """Quintic smoothstep σ(s) = 10s³ - 15s⁴ + 6s⁵ and its derivatives σ'(s), σ''(s).

    Clipped outside [0, 1]: σ = 0 before, 1 after, derivatives 0 on both sides. Since
    σ'(0) = σ'(1) = σ''(0) = σ''(1) = 0, the clipped function is C² on the whole line.

    Parameters
    ----------
    s : array_like
        Normalised time(s); any shape.

    Returns
    -------
    sigma, dsigma, ddsigma : ndarray
        Same shape as ``s`` (numpy scalars for scalar input).

    Examples
    --------
    >>> [float(x) for x in smoothstep(0.5)]
    [0.5, 1.875, 0.0]
    >>> [float(x) for x in smoothstep(1.5)]
    [1.0, 0.0, 0.0]
    """
    s = np.asarray(s, dtype=float)
    out = tuple(np.empty(s.shape) for _ in range(3))
    smooth_all(s.reshape(-1), *(a.reshape(-1) for a in out))
    return out[0][()], out[1][()], out[2][()]


@dataclass(frozen=True, eq=False)
class AffineState:
    """The affine transformation and its first two time derivatives at ``T`` times.

    Attributes
    ----------
    t : ndarray, shape (T,)
        Times (s).
    A, dA, ddA : ndarray, shape (T, d, d)
        ``A(t)``, ``Ȧ(t)``, ``Ä(t)``.
    b, db, ddb : ndarray, shape (T, d)
        ``b(t)``, ``ḃ(t)``, ``b̈(t)``.
    stage : ndarray of int, shape (T,)
        Active stage label (see :meth:`AffineManeuver.stage_label`).
    """

    t: NDArray[Float]
    A: NDArray[Float]
    dA: NDArray[Float]
    ddA: NDArray[Float]
    b: NDArray[Float]
    db: NDArray[Float]
    ddb: NDArray[Float]
    stage: NDArray[np.int64]

    @property
    def d(self) -> int:
        """Space dimension."""
        return int(self.b.shape[-1])

    def __len__(self) -> int:
        return int(self.t.shape[0])


def _as_times(t: ArrayLike) -> NDArray[Float]:
    a = as_finite_array(t, "t", error=ManeuverError)
    if a.ndim > 1:
        raise ManeuverError(
            f"t must be a scalar or a 1-D array of times, got shape {a.shape}", key="t"
        )
    return np.atleast_1d(a)


class Maneuver(ABC):
    """A target formation ``p_i*(t) = A(t) r_i + b(t)``: what the simulator, the analysis and
    the figures use of a maneuver (Def. 1 (definition:target_formation), corrected as in
    docs/clarifications.md §1).

    Two forms: :class:`AffineManeuver` (``A(t)``, ``b(t)`` given by staged transformations)
    and :class:`slaft.maneuver.leaders.LeaderManeuver` (``A(t)``, ``b(t)`` solved from the
    leaders' prescribed motion).  A form gives :meth:`evaluate`; the stage bookkeeping
    (``stages``: objects with ``t0``, ``t1`` and ``name``, in ``t0`` order) and the targets
    are shared.

    Attributes
    ----------
    d : int
        Space dimension.
    stages : tuple
        The stages in ``t0`` order (stable), each with ``t0``, ``t1`` (s) and ``name``.
    stage_names : tuple of str
        ``("cruise", *names of the stages)``: index ``k`` of :meth:`stage_label`.
    A0, b0, cruise_velocity : ndarray
        ``A(0)`` (invertible), ``b(0)`` and the constant velocity the target starts with
        (read-only).
    STAGES_KEY : str
        The scenario key of the stages (``"stages"`` or ``"leader_stages"``): messages name
        ``maneuver.<STAGES_KEY>[k]``.
    """

    STAGES_KEY: ClassVar[str] = "stages"
    d: int
    stages: tuple[Any, ...]
    stage_names: tuple[str, ...]

    def _set_initial(
        self, d: int, A0: ArrayLike | None, b0: ArrayLike | None, v: ArrayLike | None
    ) -> None:
        """Check and set ``d``, ``A0`` (invertible; default I), ``b0`` and
        ``cruise_velocity`` (default 0), read-only."""
        if isinstance(d, bool) or not isinstance(d, int | np.integer) or int(d) not in (2, 3):
            raise ManeuverError(f"d (space dimension) must be 2 or 3, got {d!r}", key="d")
        d = int(d)
        self.d = d
        A0a = np.eye(d) if A0 is None else as_square_matrix(A0, "A0", d, error=ManeuverError)
        det = float(np.linalg.det(A0a))
        if not abs(det) > 1e-12 * max(1.0, float(np.abs(A0a).max())) ** d:
            raise ManeuverError(f"A0 is singular (det = {det:.6g})", key="A0")
        b0a = np.zeros(d) if b0 is None else as_vector(b0, "b0", d, error=ManeuverError)
        va = np.zeros(d) if v is None else as_vector(v, "cruise_velocity", d, error=ManeuverError)
        for a in (A0a, b0a, va):
            a.setflags(write=False)
        self.A0: NDArray[Float] = A0a
        self.b0: NDArray[Float] = b0a
        self.cruise_velocity: NDArray[Float] = va

    @property
    def t_end(self) -> float:
        """End of the last stage (s); 0 if there is none."""
        return max((s.t1 for s in self.stages), default=0.0)

    def stage_windows(self) -> list[tuple[str, float, float]]:
        """``(name, t0, t1)`` of every stage, in ``t0`` order (e.g. for shading figures)."""
        return [(s.name, s.t0, s.t1) for s in self.stages]

    def stage_label(self, t: ArrayLike) -> NDArray[np.int64]:
        """Active stage at each time: 0 = cruise, ``k`` = index + 1 into :attr:`stages`.

        A stage is active on ``t0 <= t < t1``. Where windows overlap, the latest-starting
        active stage wins (ties: the later one in :attr:`stages`).

        Examples
        --------
        >>> m = AffineManeuver(2, stages=[Scaling(5.0, 8.0, 0.5), Rotation(1.0, 6.0, 1.0)])
        >>> m.stage_label([0.0, 1.0, 5.5, 6.0, 8.0]).tolist()
        [0, 1, 2, 2, 0]
        """
        tt = _as_times(t)
        lab = np.zeros(tt.shape, dtype=np.int64)
        for k, s in enumerate(self.stages):
            lab[(tt >= s.t0) & (tt < s.t1)] = k + 1
        return lab

    @abstractmethod
    def evaluate(self, t: ArrayLike) -> AffineState:
        """``A, Ȧ, Ä, b, ḃ, b̈`` at the time(s) ``t`` (scalar or 1-D; vectorised)."""

    def targets(
        self, r: ArrayLike, t: ArrayLike
    ) -> tuple[NDArray[Float], NDArray[Float], NDArray[Float]]:
        """Desired positions ``p_i* = A r_i + b`` and their first two time derivatives.

        Parameters
        ----------
        r : array_like, shape (n, d)
            Nominal configuration.
        t : array_like
            Time(s), scalar or 1-D (``T`` values).

        Returns
        -------
        p, dp, ddp : ndarray, shape (T, n, d)
            ``p_i*(t)``, ``ṗ_i*(t) = Ȧ r_i + ḃ``, ``p̈_i*(t) = Ä r_i + b̈``.
        """
        ra = as_finite_array(r, "nominal configuration r", ndim=2, error=ManeuverError, key="r")
        if ra.shape[1] != self.d:
            raise ManeuverError(
                f"nominal configuration r must have d = {self.d} columns, got shape {ra.shape}",
                key="r",
            )
        st = self.evaluate(t)
        p = np.einsum("tij,nj->tni", st.A, ra) + st.b[:, None, :]
        dp = np.einsum("tij,nj->tni", st.dA, ra) + st.db[:, None, :]
        ddp = np.einsum("tij,nj->tni", st.ddA, ra) + st.ddb[:, None, :]
        return p, dp, ddp


class AffineManeuver(Maneuver):
    """A staged, C² affine target formation (Def. 1 (definition:target_formation)).

    ``p_i*(t) = A(t) r_i + b(t)`` — the corrected form of docs/clarifications.md §1, i.e.
    ``p* = (I_n ⊗ A) r + 1_n ⊗ b``, not the paper's ``(I_d ⊗ A) r + 1_d ⊗ b``.

    Parameters
    ----------
    d : int
        Space dimension, 2 or 3.
    A0 : array_like, shape (d, d), optional
        Initial (invertible) linear part; default the identity.
    b0 : array_like, shape (d,), optional
        Initial translation (m); default 0.
    cruise_velocity : array_like, shape (d,), optional
        Constant velocity of ``b`` (m/s), ``b(t) = b0 + v t + ...``; default 0.
    stages : sequence of Stage
        Rotation / Scaling / Shear / Translation stages, in any order; they are sorted by
        ``t0`` (stable) and may overlap. A later-starting stage is left-multiplied.

    Raises
    ------
    ManeuverError
        Bad ``d``, non-finite or wrongly shaped ``A0`` / ``b0`` / ``cruise_velocity``,
        singular ``A0``, a stage of the wrong kind or dimension.

    Examples
    --------
    >>> import numpy as np
    >>> m = AffineManeuver(2, A0=2 * np.eye(2), cruise_velocity=(1.0, 0.0),
    ...                    stages=[Rotation(0.0, 10.0, np.pi / 2)])
    >>> m.stage_names
    ('cruise', 'rotation')
    >>> p, dp, ddp = m.targets([[1.0, 0.0]], [0.0, 10.0])
    >>> np.round(p[:, 0], 12)
    array([[ 2.,  0.],
           [10.,  2.]])
    >>> np.round(dp[:, 0], 12)            # no rotation rate at the ends of a stage
    array([[1., 0.],
           [1., 0.]])
    """

    def __init__(
        self,
        d: int,
        *,
        A0: ArrayLike | None = None,
        b0: ArrayLike | None = None,
        cruise_velocity: ArrayLike | None = None,
        stages: Sequence[Stage] = (),
    ) -> None:
        self._set_initial(d, A0, b0, cruise_velocity)
        d = self.d

        if isinstance(stages, Stage | str | bytes):
            raise ManeuverError(
                f"stages must be a sequence of stages, got {stages!r}", key="stages"
            )
        try:
            given = list(stages)
        except TypeError:
            raise ManeuverError(
                f"stages must be a sequence of stages, got {stages!r}", key="stages"
            ) from None
        checked: list[Stage] = []
        for k, st in enumerate(given):
            if not isinstance(st, Stage) or type(st) is Stage:
                raise ManeuverError(
                    f"stages[{k}] must be a Rotation, Scaling, Shear or Translation, got {st!r}",
                    key=("stages", k),
                )
            if st.dim is not None and st.dim != d:
                what = {
                    Rotation: "a 2-D rotation has no axis, a 3-D rotation needs one",
                    Scaling: "per-axis factors must have d components",
                    Shear: "the matrix must be d x d",
                    Translation: "the offset must have d components",
                }[type(st)]
                raise ManeuverError(
                    f"stages[{k}] ({st.name}, {st.t0:g}-{st.t1:g} s) is {st.dim}-D but the "
                    f"maneuver is {d}-D ({what})",
                    key=("stages", k),
                )
            checked.append(st)
        order = sorted(range(len(checked)), key=lambda k: checked[k].t0)
        self.stages: tuple[Stage, ...] = tuple(checked[k] for k in order)
        self.stage_names: tuple[str, ...] = ("cruise", *(s.name for s in self.stages))
        # the stages as the compiled evaluation takes them: windows, kinds, terms, offsets
        terms = [st.factor_terms(d) for st in self.stages]
        self._terms = (
            np.array([st.t0 for st in self.stages], dtype=float),
            np.array([st.t1 for st in self.stages], dtype=float),
            np.array([k for k, _, _, _ in terms], dtype=np.int64),
            np.array([a for _, a, _, _ in terms], dtype=float),
            np.array([P for _, _, P, _ in terms], dtype=float).reshape(-1, d, d),
            np.array([Q for _, _, _, Q in terms], dtype=float).reshape(-1, d, d),
            np.array(
                [st.offset if isinstance(st, Translation) else np.zeros(d) for st in self.stages],
                dtype=float,
            ).reshape(-1, d),
        )

    # ------------------------------------------------------------------------------------
    def __repr__(self) -> str:
        st = ", ".join(f"{s.name} {s.t0:g}-{s.t1:g} s" for s in self.stages) or "none"
        return f"AffineManeuver(d={self.d}, stages: {st})"

    def evaluate(self, t: ArrayLike) -> AffineState:
        """``A, Ȧ, Ä, b, ḃ, b̈`` at the time(s) ``t`` (scalar or 1-D; vectorised).

        The derivatives are exact (analytic): per stage, ``Ṁ = M'(σ) σ̇`` and
        ``M̈ = M''(σ) σ̇² + M'(σ) σ̈`` with ``σ̇ = σ'(s)/(t1 - t0)``,
        ``σ̈ = σ''(s)/(t1 - t0)²``, and the running product ``P`` (starting at ``A0``) is
        updated by the product rule ``(P, Ṗ, P̈) ← (M P, Ṁ P + M Ṗ, M̈ P + 2 Ṁ Ṗ + M P̈)``.
        """
        tt = _as_times(t)
        T, d = tt.shape[0], self.d
        A, dA, ddA = (np.empty((T, d, d)) for _ in range(3))
        b, db, ddb = (np.empty((T, d)) for _ in range(3))
        compiled.evaluate(tt, self.A0, self.b0, self.cruise_velocity, *self._terms,
                          A, dA, ddA, b, db, ddb)  # fmt: skip
        return AffineState(
            t=tt, A=A, dA=dA, ddA=ddA, b=b, db=db, ddb=ddb, stage=self.stage_label(tt)
        )


# ----------------------------------------------------------------------------------------
# The paper's studies (reconstructions, docs/clarifications.md §9)


def paper_2d_maneuver() -> AffineManeuver:
    """The 2-D study's maneuver, as reconstructed in docs/clarifications.md §9 (the paper's
    figures of it are missing, so this is a plausible reconstruction, not the printed plan).

    ``A0 = 20 I`` (20 m edges on the unit hexagon), ``b0 = 0``, cruise 15 m/s along +x;
    rotate 45° (30-50 s), scale by 0.6 (60-80 s), shear ``[[1, 0.5], [0, 1]]`` (90-110 s),
    translate +40 m in y (120-140 s); hold to 170 s.

    Examples
    --------
    >>> paper_2d_maneuver().stage_names
    ('cruise', 'rotation', 'scaling', 'shear', 'translation')
    """
    return AffineManeuver(
        2,
        A0=20.0 * np.eye(2),
        b0=np.zeros(2),
        cruise_velocity=(15.0, 0.0),
        stages=(
            Rotation(30.0, 50.0, math.radians(45.0)),
            Scaling(60.0, 80.0, 0.6),
            Shear(90.0, 110.0, [[1.0, 0.5], [0.0, 1.0]]),
            Translation(120.0, 140.0, (0.0, 40.0)),
        ),
    )


def paper_3d_maneuver() -> AffineManeuver:
    """The 3-D study's maneuver, as reconstructed in docs/clarifications.md §9 (a substitute:
    the paper does not pin it down).

    ``A0 = 10 I`` (cube of half-side 10 m), ``b0 = (0, 0, 100)`` (100 m altitude), cruise
    15 m/s along +x; translate (0, 20, 20) m (30-50 s), shear x += 0.6 z (60-80 s), scale
    diag(1, 0.6, 0.6) (90-110 s), rotate 60° about x (120-140 s); hold to 170 s.

    Examples
    --------
    >>> paper_3d_maneuver().stage_names
    ('cruise', 'translation', 'shear', 'scaling', 'rotation')
    """
    return AffineManeuver(
        3,
        A0=10.0 * np.eye(3),
        b0=(0.0, 0.0, 100.0),
        cruise_velocity=(15.0, 0.0, 0.0),
        stages=(
            Translation(30.0, 50.0, (0.0, 20.0, 20.0)),
            Shear(60.0, 80.0, [[1.0, 0.0, 0.6], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]),
            Scaling(90.0, 110.0, (1.0, 0.6, 0.6)),
            Rotation(120.0, 140.0, math.radians(60.0), axis=(1.0, 0.0, 0.0)),
        ),
    )
