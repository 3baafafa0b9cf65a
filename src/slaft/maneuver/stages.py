"""Stages of an affine maneuver: rotation, scaling, shear, translation.

A stage is active on a time window ``[t0, t1]`` and blends, with the C² quintic smoothstep
σ(t) of :func:`slaft.maneuver.plan.smoothstep`, from the identity transformation to its
target. Each stage is a frozen dataclass validated on construction; a bad value raises
:class:`slaft.errors.ManeuverError` whose message names the stage and the field.

The *stage factor* ``M(s)`` (``s`` being the blend parameter σ ∈ [0, 1], not time) is the
matrix the stage multiplies the running transformation with, ``M(0) = I``:

=============  ==========================================  ===============================
stage          ``M(s)``                                    target ``M(1)``
=============  ==========================================  ===============================
Rotation       ``R(s · angle)`` (2-D, or Rodrigues, 3-D)   rotation by ``angle`` (rad)
Scaling        ``I + s (diag(f) - I)``                     ``diag(f)``, ``f > 0``
Shear          ``I + s (S - I)``                           ``S`` (``det S > 0``)
Translation    ``I`` (it moves ``b``: ``s · offset``)      --
=============  ==========================================  ===============================

:meth:`Stage.factor_terms` says how ``M`` depends on ``s`` (the kinds of
:mod:`slaft.maneuver.compiled`, whose kernels compute it);
:meth:`Stage.stage_factor` returns ``(M, dM/ds, d²M/ds²)`` vectorised over ``s`` (each
``(T, d, d)``); :meth:`Translation.path` returns the offset path ``(s·offset, offset, 0)``
(each ``(T, d)``). The chain rule to time derivatives is done by
:class:`slaft.maneuver.plan.AffineManeuver`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import as_finite_array
from ..errors import ManeuverError
from .compiled import (
    FACTOR_LINEAR,
    FACTOR_ROTATION_2D,
    FACTOR_ROTATION_3D,
    TRANSLATION,
    factor_all,
)

__all__ = ["Rotation", "Scaling", "Shear", "Stage", "Translation"]

Float = np.float64
#: ``(kind, a, P, Q)`` of :meth:`Stage.factor_terms`
Terms = tuple[int, float, NDArray[Float], NDArray[Float]]


def _number(x: Any, what: str, key: str) -> float:
    """A finite real number (bools and strings rejected); errors carry ``key``."""
    if isinstance(x, bool) or not isinstance(x, int | float | np.integer | np.floating):
        raise ManeuverError(f"{what} must be a real number, got {x!r}", key=key)
    v = float(x)
    if not math.isfinite(v):
        raise ManeuverError(f"{what} must be finite, got {v}", key=key)
    return v


def _frozen_array(a: NDArray[Float]) -> NDArray[Float]:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


def _as_s(s: ArrayLike) -> NDArray[Float]:
    """Blend parameter as a 1-D float array (a scalar becomes length 1)."""
    return np.atleast_1d(np.asarray(s, dtype=float)).reshape(-1)


@dataclass(frozen=True, eq=False)
class Stage:
    """Base of all stages: an active window ``[t0, t1]`` with ``t1 > t0 >= 0`` (seconds).

    Stages compare equal when they are of the same kind with equal fields, and are hashable.
    """

    t0: float
    t1: float

    name: ClassVar[str] = "stage"

    # -- validation ---------------------------------------------------------------------
    def _label(self) -> str:
        return f"{self.name} stage (t0={self.t0!r}, t1={self.t1!r})"

    def _fail(self, field: str, msg: str) -> ManeuverError:
        return ManeuverError(f"{self._label()}: {field} {msg}", key=field)

    def __post_init__(self) -> None:
        t0 = _number(self.t0, f"{self._label()}: t0", "t0")
        t1 = _number(self.t1, f"{self._label()}: t1", "t1")
        object.__setattr__(self, "t0", t0)
        object.__setattr__(self, "t1", t1)
        if t0 < 0.0:
            raise self._fail("t0", f"must be >= 0 s, got {t0}")
        if not t1 > t0:
            raise self._fail("t1", f"must be greater than t0 = {t0} s, got {t1}")

    # -- equality on values (fields may hold read-only arrays) --------------------------
    def _key(self) -> tuple[Any, ...]:
        out: list[Any] = [type(self).__name__]
        for f in fields(self):
            v = getattr(self, f.name)
            out.append(tuple(np.ravel(v).tolist()) if isinstance(v, np.ndarray) else v)
        return tuple(out)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Stage):
            return NotImplemented
        return self._key() == other._key()

    def __hash__(self) -> int:
        return hash(self._key())

    # -- common API ---------------------------------------------------------------------
    def describe(self) -> str:
        """The stage named by its kind and window, ``"rotation stage (t0=120.0, t1=140.0)"``."""
        return self._label()

    def bearing_change(self) -> str | None:
        """Why the stage changes the bearings g_ij = e_ij/‖e_ij‖ of a formation, or None if it
        keeps them all: a translation, or a linear factor that is a positive multiple of I
        at every σ (docs/baselines.md, "bearing-only").

        Examples
        --------
        >>> Scaling(0.0, 10.0, 0.5).bearing_change() is None
        True
        >>> Scaling(0.0, 10.0, (1.0, 0.6, 0.6)).bearing_change()
        'it scales the axes by different factors [1.0, 0.6, 0.6]'
        """
        return None

    @property
    def duration(self) -> float:
        """``t1 - t0`` in seconds."""
        return self.t1 - self.t0

    @property
    def dim(self) -> int | None:
        """Dimension the stage is fixed to (2 or 3), or ``None`` if it fits both."""
        return None

    def _check_d(self, d: int | None) -> int:
        own = self.dim
        if d is None:
            if own is None:
                raise ManeuverError(f"{self._label()}: the dimension d must be given", key="d")
            return own
        if own is not None and own != d:
            raise ManeuverError(f"{self._label()}: is {own}-D, the maneuver is {d}-D", key="d")
        return d

    def factor_terms(self, d: int | None = None) -> Terms:
        """How the stage factor depends on σ: ``(kind, a, P, Q)``, each ``P, Q`` ``d x d``
        (the kinds of :mod:`slaft.maneuver.compiled`).

        Parameters
        ----------
        d : int, optional
            Space dimension; needed only when the stage fits both (uniform scaling,
            translation).
        """
        raise NotImplementedError  # pragma: no cover

    def stage_factor(
        self, s: ArrayLike, d: int | None = None
    ) -> tuple[NDArray[Float], NDArray[Float], NDArray[Float]]:
        """Stage factor ``M(s)`` and ``dM/ds``, ``d²M/ds²``, each ``(T, d, d)``.

        Parameters
        ----------
        s : array_like
            Blend parameter(s) σ ∈ [0, 1] (scalar or 1-D, ``T`` values).
        d : int, optional
            Space dimension; needed only when the stage fits both (uniform scaling,
            translation).
        """
        kind, a, P, Q = self.factor_terms(d)
        s = _as_s(s)
        n = P.shape[0]
        M, M1, M2 = (np.empty((s.shape[0], n, n)) for _ in range(3))
        if kind == TRANSLATION:
            M[:] = np.eye(n)
            M1[:] = M2[:] = 0.0
        else:
            factor_all(kind, a, P, Q, s, M, M1, M2)
        return M, M1, M2


@dataclass(frozen=True, eq=False)
class Rotation(Stage):
    """Rotate by ``angle`` radians (counter-clockwise / right-hand rule about ``axis``).

    In 2-D ``axis`` must be ``None``; in 3-D ``axis`` is required and is normalised
    (Rodrigues' formula ``R(θ) = I + sin θ K + (1 - cos θ) K²``, ``K = [axis]×``).

    Examples
    --------
    >>> import numpy as np
    >>> M, dM, ddM = Rotation(0.0, 10.0, np.pi / 2).stage_factor(1.0)
    >>> np.round(M[0], 12)
    array([[ 0., -1.],
           [ 1.,  0.]])
    >>> Rotation(0.0, 10.0, 1.0, axis=(0, 0, 2)).axis
    array([0., 0., 1.])
    """

    angle: float
    axis: ArrayLike | None = None

    name: ClassVar[str] = "rotation"

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "angle", _number(self.angle, f"{self._label()}: angle", "angle"))
        if self.axis is None:
            return
        ax = as_finite_array(self.axis, f"{self._label()}: axis", error=ManeuverError, key="axis")
        if ax.shape != (3,):
            raise self._fail(
                "axis",
                f"must have 3 components (3-D rotation; omit it in 2-D), got shape {ax.shape}",
            )
        nrm = float(np.linalg.norm(ax))
        if not nrm > 1e-12 * max(1.0, float(np.abs(ax).max())):
            raise self._fail("axis", f"must be nonzero, got {ax.tolist()}")
        object.__setattr__(self, "axis", _frozen_array(ax / nrm))

    @property
    def dim(self) -> int:
        return 2 if self.axis is None else 3

    def bearing_change(self) -> str | None:
        if self.angle == 0.0:
            return None
        return f"it rotates the formation by {math.degrees(self.angle):.6g}°"

    def factor_terms(self, d: int | None = None) -> Terms:
        # 2-D: R(θ) = cos θ I + sin θ K; 3-D: Rodrigues' I + sin θ K + (1 - cos θ) K²
        if self._check_d(d) == 2:
            K = np.array([[0.0, -1.0], [1.0, 0.0]])
            return FACTOR_ROTATION_2D, self.angle, K, np.zeros((2, 2))
        k = np.asarray(self.axis, dtype=float)
        K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
        return FACTOR_ROTATION_3D, self.angle, K, K @ K


@dataclass(frozen=True, eq=False)
class Scaling(Stage):
    """Scale by ``factor``: a positive number (uniform) or one per axis, shape ``(d,)``.

    The factor blends linearly in σ: ``M(s) = I + s (diag(f) - I)``, positive definite for
    every ``s`` in [0, 1] because every ``f_k > 0``.

    Examples
    --------
    >>> Scaling(60.0, 80.0, 0.6).stage_factor(0.5, d=2)[0][0]
    array([[0.8, 0. ],
           [0. , 0.8]])
    """

    factor: float | ArrayLike

    name: ClassVar[str] = "scaling"

    def __post_init__(self) -> None:
        super().__post_init__()
        raw = self.factor
        f = as_finite_array(raw, f"{self._label()}: factor", error=ManeuverError, key="factor")
        if f.ndim == 0:
            val: float | NDArray[Float] = float(f)
        elif f.ndim == 1 and f.shape[0] in (2, 3):
            val = _frozen_array(f)
        else:
            raise self._fail(
                "factor", f"must be a number or have 2 or 3 components, got shape {f.shape}"
            )
        if np.any(f <= 0.0):
            raise self._fail("factor", f"must be > 0 (a scaling keeps A invertible), got {raw}")
        object.__setattr__(self, "factor", val)

    @property
    def dim(self) -> int | None:
        return None if isinstance(self.factor, float) else int(np.shape(self.factor)[0])

    def bearing_change(self) -> str | None:
        f = np.ravel(np.asarray(self.factor, dtype=float))
        if np.all(f == f[0]):
            return None
        return f"it scales the axes by different factors {f.tolist()}"

    def diag(self, d: int | None = None) -> NDArray[Float]:
        """The per-axis factors ``f``, shape ``(d,)``."""
        d = self._check_d(d)
        return np.broadcast_to(np.asarray(self.factor, dtype=float), (d,)).copy()

    def factor_terms(self, d: int | None = None) -> Terms:
        d = self._check_d(d)
        return FACTOR_LINEAR, 1.0, np.diag(self.diag(d)) - np.eye(d), np.zeros((d, d))


@dataclass(frozen=True, eq=False)
class Shear(Stage):
    """Blend linearly from ``I`` to the ``d x d`` target ``matrix`` S: ``M(s) = I + s(S - I)``.

    Any linear map is allowed (a shear is the typical use), provided ``M(s)`` stays
    invertible for every ``s`` in [0, 1]. ``I + s(S - I)`` is singular exactly when
    ``1 + s(λ - 1) = 0`` for an eigenvalue λ of S, which for ``s`` in [0, 1] happens iff S has
    a real eigenvalue ``λ <= 0`` (at ``s = 1/(1 - λ)``); ``det S > 0`` alone is not enough
    (``S = -I`` in 2-D). Both are checked, and ``det M(s)`` on a grid as well.

    Examples
    --------
    >>> Shear(90.0, 110.0, [[1.0, 0.5], [0.0, 1.0]]).stage_factor(0.5)[0][0]
    array([[1.  , 0.25],
           [0.  , 1.  ]])
    """

    matrix: ArrayLike

    name: ClassVar[str] = "shear"

    def __post_init__(self) -> None:
        super().__post_init__()
        S = as_finite_array(
            self.matrix, f"{self._label()}: matrix", error=ManeuverError, key="matrix"
        )
        if S.ndim != 2 or S.shape[0] != S.shape[1] or S.shape[0] not in (2, 3):
            raise self._fail("matrix", f"must be 2x2 or 3x3, got shape {S.shape}")
        d = S.shape[0]
        det = float(np.linalg.det(S))
        scale = max(1.0, float(np.abs(S).max())) ** d
        if not det > 1e-12 * scale:
            raise self._fail("matrix", f"must have det > 0, got det = {det:.6g}")
        lam = np.linalg.eigvals(S)
        real = np.abs(lam.imag) <= 1e-12 * (1.0 + np.abs(lam))
        bad = real & (lam.real <= 0.0)
        if bad.any():
            lk = float(lam.real[bad].min())
            raise self._fail(
                "matrix",
                f"has the real eigenvalue {lk:.6g} <= 0, so I + σ(S - I) is singular at "
                f"σ = {1.0 / (1.0 - lk):.6g}",
            )
        grid = np.linspace(0.0, 1.0, 201)
        dets = np.linalg.det(np.eye(d) + grid[:, None, None] * (S - np.eye(d)))
        k = int(np.argmin(dets))
        if not dets[k] > 1e-12 * scale:
            raise self._fail(
                "matrix",
                f"I + σ(S - I) is (nearly) singular at σ = {grid[k]:.3g} (det = {dets[k]:.3g})",
            )
        object.__setattr__(self, "matrix", _frozen_array(S))

    @property
    def dim(self) -> int:
        return int(np.shape(self.matrix)[0])

    def bearing_change(self) -> str | None:
        S = np.asarray(self.matrix, dtype=float)
        if np.array_equal(S, S[0, 0] * np.eye(S.shape[0])):  # c·I, c > 0 (checked above)
            return None
        return f"its matrix {S.tolist()} is not a multiple of the identity"

    def factor_terms(self, d: int | None = None) -> Terms:
        d = self._check_d(d)
        S = np.asarray(self.matrix, dtype=float)
        return FACTOR_LINEAR, 1.0, S - np.eye(d), np.zeros((d, d))


@dataclass(frozen=True, eq=False)
class Translation(Stage):
    """Move the formation by ``offset`` (shape ``(d,)``, metres): adds ``σ(t) · offset`` to b.

    Its stage factor is the identity; :meth:`path` gives ``(s·offset, offset, 0)``.

    Examples
    --------
    >>> Translation(120.0, 140.0, (0.0, 40.0)).path([0.0, 0.5])[0]
    array([[ 0.,  0.],
           [ 0., 20.]])
    """

    offset: ArrayLike

    name: ClassVar[str] = "translation"

    def __post_init__(self) -> None:
        super().__post_init__()
        o = as_finite_array(
            self.offset, f"{self._label()}: offset", error=ManeuverError, key="offset"
        )
        if o.shape not in ((2,), (3,)):
            raise self._fail("offset", f"must have 2 or 3 components, got shape {o.shape}")
        object.__setattr__(self, "offset", _frozen_array(o))

    @property
    def dim(self) -> int:
        return int(np.shape(self.offset)[0])

    def factor_terms(self, d: int | None = None) -> Terms:
        d = self._check_d(d)
        return TRANSLATION, 0.0, np.zeros((d, d)), np.zeros((d, d))

    def path(self, s: ArrayLike) -> tuple[NDArray[Float], NDArray[Float], NDArray[Float]]:
        """Offset path ``s · offset`` and its derivatives in ``s``, each ``(T, d)``."""
        s = _as_s(s)
        o = np.asarray(self.offset, dtype=float)
        val = s[:, None] * o
        return val, np.broadcast_to(o, val.shape).copy(), np.zeros_like(val)
