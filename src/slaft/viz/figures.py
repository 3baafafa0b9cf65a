"""Matplotlib figures of a SLAFT result, after Section 4 (Simulation) of the paper.

Every function takes a result Dataset of :func:`slaft.sim.simulate` (or one read back from
NetCDF) and returns a :class:`matplotlib.figure.Figure` built without pyplot (no global state,
no display; PNG output goes through the Agg canvas).  One colour per maneuver stage is shared by
all figures: the trajectory segments of a stage and the shading of its window on time axes have
the same hue (cruise is grey and not shaded).  Agents are labelled 1-based, as in the paper.

Figures
-------
:func:`plot_topology`      interaction graph of the nominal configuration r (Fig. 2-D/3-D Topology)
:func:`plot_trajectories`  trajectories coloured by stage with aircraft icons (Fig. Traje)
:func:`plot_eigenvalues`   eigenvalues of L_Bff(t) over time (Fig. 2D_Eigenvalue)
:func:`plot_errors`        ‖δ_i‖ and ‖p̃_i‖ of the followers, log scale (Fig. TrackLocalization)
:func:`plot_inputs`        control inputs of every agent over time
:func:`save_figures`       all of the above as PNG files
"""

from __future__ import annotations

import math
import pathlib
from collections.abc import Sequence
from typing import Any, Literal

import matplotlib as mpl
import numpy as np
import xarray as xr
from matplotlib.axes import Axes
from matplotlib.collections import LineCollection, PolyCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from numpy.typing import NDArray

from ..errors import SlaftError
from ._common import (
    FOLLOWER_COLOR,
    FOLLOWER_EDGE,
    GRAPH_COLOR,
    LEADER_COLOR,
    LEADER_EDGE,
    NEG_STRESS_COLOR,
    POS_STRESS_COLOR,
    STYLE,
    WEDGE,
    ZERO_STRESS_COLOR,
    Run,
    agent_colors,
    as_run,
    finish_time_axis,
    icon_handles,
    nice_factor,
    shade_stages,
    stage_color,
    stage_handles,
    stop_note,
    topology_of,
)

__all__ = [
    "ERROR_FLOOR",
    "plot_eigenvalues",
    "plot_errors",
    "plot_inputs",
    "plot_topology",
    "plot_trajectories",
    "save_figures",
]

#: Errors below this value are drawn at it on log axes (exact zeros have no logarithm).
ERROR_FLOOR = 1e-16

#: Trajectory lines are decimated to at most this many segments per agent.
_MAX_SEGMENTS = 4000
_GRAPH_DASHES = (0, (5.0, 1.6, 1.2, 1.6))  # dash-dot, tight enough for short edges


# =============================================================================================
# helpers
# =============================================================================================


def _new_figure(figsize: tuple[float, float]) -> Figure:
    return Figure(figsize=figsize, layout="constrained")


def _root_figure(ax: Axes) -> Figure:
    try:
        return ax.get_figure(root=True)  # type: ignore[call-arg,return-value]
    except TypeError:  # matplotlib < 3.10
        return ax.figure  # type: ignore[return-value]


def _is_3d(ax: Axes) -> bool:
    return getattr(ax, "name", "") == "3d"


def _unit(v: NDArray[np.float64]) -> NDArray[np.float64]:
    """Row-wise unit vectors; zero / non-finite rows become NaN."""
    nrm = np.linalg.norm(v, axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        u = v / nrm
    u[~np.isfinite(u).all(axis=-1) | (nrm[..., 0] <= 0)] = np.nan
    return u


def _finite_range(a: NDArray[np.float64]) -> tuple[float, float]:
    a = a[np.isfinite(a)]
    if a.size == 0:
        return -1.0, 1.0
    lo, hi = float(a.min()), float(a.max())
    if hi - lo <= 1e-9 * max(1.0, abs(lo), abs(hi)):
        lo, hi = lo - 1.0, hi + 1.0
    return lo, hi


def _decimation(T: int) -> NDArray[np.int64]:
    step = max(1, math.ceil((T - 1) / _MAX_SEGMENTS))
    idx = np.arange(0, T, step)
    if idx[-1] != T - 1:
        idx = np.r_[idx, T - 1]
    return idx


def _snapshot_indices(
    run: Run, P: NDArray[np.float64], times: Sequence[float] | None, max_snapshots: int
) -> NDArray[np.int64]:
    """Record indices of the instants at which icons and the graph are drawn."""
    t = run.t
    ok = np.isfinite(P).all(axis=(1, 2))
    if not ok.any():
        return np.zeros(0, dtype=np.int64)
    tt = t[ok]
    if times is None:
        want = [tt[0], *(0.5 * (a + b) for k, a, b in run.stage_runs() if k != 0), tt[-1]]
    else:
        want = [float(x) for x in np.atleast_1d(np.asarray(times, dtype=float))]
    want = [w for w in want if tt[0] - 1e-9 <= w <= tt[-1] + 1e-9]
    cand = np.flatnonzero(ok)
    idx = cand[np.clip(np.searchsorted(tt, want), 0, tt.size - 1)] if want else cand[:0]
    for j, w in enumerate(want):  # nearest, not the next one
        k = np.searchsorted(tt, w)
        if 0 < k < tt.size and abs(tt[k - 1] - w) <= abs(tt[k] - w):
            idx[j] = cand[k - 1]
    idx = np.unique(idx)
    if times is None and idx.size > 2:  # drop instants closer than 2 % of the duration
        gap = 0.02 * (tt[-1] - tt[0])
        keep = [idx[0]]
        for k in idx[1:]:
            if t[k] - t[keep[-1]] >= gap:
                keep.append(k)
        if t[idx[-1]] - t[keep[-1]] < gap:
            keep[-1] = idx[-1]
        idx = np.asarray(keep, dtype=np.int64)
    if max_snapshots >= 1 and idx.size > max_snapshots:
        idx = idx[np.unique(np.round(np.linspace(0, idx.size - 1, max_snapshots)).astype(int))]
    return idx


def _headings(P: NDArray[np.float64], V: NDArray[np.float64], k: int) -> NDArray[np.float64]:
    """Unit flight directions of all agents at record ``k`` (velocity, else displacement)."""
    h = _unit(V[k].copy())
    bad = ~np.isfinite(h).all(axis=-1)
    if bad.any():
        k1, k0 = min(k + 1, P.shape[0] - 1), max(k - 1, 0)
        h[bad] = _unit(P[k1] - P[k0])[bad]
        bad = ~np.isfinite(h).all(axis=-1)
        h[bad] = np.eye(P.shape[-1])[0]
    return h


def _median_nn(X: NDArray[np.float64]) -> float:
    """Median nearest-neighbour distance of a point set (inf for < 2 points)."""
    if X.shape[0] < 2:
        return math.inf
    if X.shape[0] > 400:  # large swarms: a sample is enough
        X = X[np.linspace(0, X.shape[0] - 1, 400).astype(int)]
    D = np.linalg.norm(X[:, None] - X[None], axis=-1)
    D[np.diag_indices_from(D)] = np.inf
    return float(np.median(D.min(axis=1)))


def _stage_polylines(
    run: Run, X: NDArray[np.float64]
) -> tuple[list[NDArray[np.float64]], list[tuple[float, float, float]]]:
    """One agent's path (T, d) cut into polylines of constant stage (each sharing its last
    point with the next one) and their stage colours; non-finite records break the line;
    long records are decimated."""
    T = X.shape[0]
    di = _decimation(T)
    Xd, st = X[di], run.stage[di]
    ok = np.isfinite(Xd).all(axis=1)
    # a new piece starts where the stage changes or after a gap
    brk = np.flatnonzero((np.diff(st) != 0) | ~ok[1:] | ~ok[:-1]) + 1
    starts = np.r_[0, brk]
    stops = np.r_[brk, Xd.shape[0]]
    segs: list[NDArray[np.float64]] = []
    cols: list[tuple[float, float, float]] = []
    for a, b in zip(starts, stops, strict=True):
        if not ok[a]:
            continue
        end = b + 1 if b < Xd.shape[0] and ok[b] else b  # join to the next piece
        piece = Xd[a:end]
        if piece.shape[0] >= 2:
            segs.append(piece)
            cols.append(stage_color(int(st[a])))
    return segs, cols


# =============================================================================================
# topology
# =============================================================================================


def _edge_paths(
    r: NDArray[np.float64], e: NDArray[np.int64], view: NDArray[np.float64] | None = None
) -> list[NDArray[np.float64]]:
    """Polyline of every edge: straight, or a gentle arc where the straight segment would
    run through another agent (e.g. a cube's body diagonals through its centre).  In 3-D the
    arc bows across the viewing direction ``view`` so that it shows on screen."""
    n, d = r.shape
    span = float(np.max(r.max(axis=0) - r.min(axis=0))) or 1.0
    centre = r.mean(axis=0)
    ts = np.linspace(0.0, 1.0, 25)[:, None]
    out: list[NDArray[np.float64]] = []
    for i, j in e:
        a, b = r[i], r[j]
        v = b - a
        L2 = float(v @ v)
        others = np.delete(np.arange(n), [i, j])
        if L2 == 0.0 or others.size == 0:
            out.append(np.stack([a, b]))
            continue
        s = (r[others] - a) @ v / L2
        dist = np.linalg.norm(r[others] - (a + s[:, None] * v), axis=1)
        if not ((s > 0.02) & (s < 0.98) & (dist < 0.05 * span)).any():
            out.append(np.stack([a, b]))
            continue
        mid = 0.5 * (a + b)
        off = mid - centre
        off = off - (off @ v) / L2 * v
        if view is not None and d == 3:
            off = np.cross(v, view)
        if np.linalg.norm(off) < 1e-6 * span:
            if d == 2:
                off = np.array([-v[1], v[0]])
            else:
                off = np.cross(v, [0.0, 0.0, 1.0])
                if np.linalg.norm(off) < 1e-9 * span:
                    off = np.cross(v, [1.0, 0.0, 0.0])
        off = off / np.linalg.norm(off) * 0.13 * math.sqrt(L2)
        ctrl = mid + 2.0 * off  # quadratic Bézier through mid + off
        out.append((1 - ts) ** 2 * a + 2 * ts * (1 - ts) * ctrl + ts**2 * b)
    return out


def plot_topology(
    source: Any,
    ax: Axes | None = None,
    *,
    run: int = 0,
    label_stresses: bool = False,
    title: str | None = None,
) -> Figure:
    """Interaction topology of the nominal configuration (Figs. 2D_Topology / 3D_Topology).

    Leaders are red discs, followers dark cyan ones, labelled with the 1-based agent number.
    Edges show the sign of their stress: solid blue ϖ_ij > 0, dashed red ϖ_ij < 0, dotted grey
    ϖ_ij = 0 (bearing-only sensing edges).  Edges without a bearing measurement are drawn
    faded.

    Parameters
    ----------
    source : xarray.Dataset, Formation or mapping
        A result Dataset (attributes ``nominal``, ``edges``, ``leaders``, ``stresses``,
        ``sensing``), a :class:`slaft.formation.Formation` or any object / mapping with
        ``nominal``, ``edges``, ``leaders`` and optionally ``stresses`` and ``sensing``.
    ax : matplotlib.axes.Axes, optional
        Axes to draw into (a 3-D axes for a 3-D formation); default a new figure.
    run : int
        Run of a batched Dataset (only the attributes are used, which are shared).
    label_stresses : bool
        Write the stress value at the middle of every stressed edge.
    title : str, optional
        Axes title; default ``"Interaction topology (nominal configuration r)"``.

    Returns
    -------
    matplotlib.figure.Figure
        The figure holding ``ax``.

    Raises
    ------
    slaft.errors.SlaftError
        If ``source`` has no usable topology or ``ax`` is 2-D for a 3-D formation.
    """
    if isinstance(source, xr.Dataset) and "run" in source.dims:
        source = source.isel(run=run)
    topo = topology_of(source)
    d, n = topo.d, topo.n
    with mpl.rc_context(STYLE):
        if ax is None:
            fig = _new_figure((5.6, 5.4) if d == 2 else (6.4, 6.2))
            if d == 3:
                ax = fig.add_subplot(projection="3d", computed_zorder=False)
                ax.view_init(elev=18, azim=-62)  # type: ignore[attr-defined]
            else:
                ax = fig.add_subplot()
        else:
            fig = _root_figure(ax)
            if d == 3 and not _is_3d(ax):
                raise SlaftError("a 3-D formation needs a 3-D axes (projection='3d')", key="ax")
            if d == 2 and _is_3d(ax):
                raise SlaftError("a 2-D formation needs a 2-D axes", key="ax")
        r = topo.nominal
        e = topo.edges
        w = topo.stresses
        if w is None:
            sign = np.full(e.shape[0], 2)  # stress unknown
        else:
            tol = 1e-9 * max(1.0, float(np.abs(w).max(initial=0.0)))
            sign = np.where(w > tol, 1, np.where(w < -tol, -1, 0))
        styles = {
            1: ("stress > 0", POS_STRESS_COLOR, "-", 2.0),
            -1: ("stress < 0", NEG_STRESS_COLOR, (0, (5, 2.5)), 2.0),
            0: ("zero stress (bearing only)", ZERO_STRESS_COLOR, (0, (1.2, 1.8)), 2.0),
            2: ("edge (no stress designed)", "0.3", "-", 1.6),
        }
        view = None
        if d == 3:
            el, az = np.deg2rad([ax.elev, ax.azim])  # type: ignore[attr-defined]
            view = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
        paths = _edge_paths(r, e, view)
        handles: list[Any] = []
        for sg in (1, -1, 0, 2):
            for sensed in (True, False):
                sel = (sign == sg) & (topo.sensing == sensed)
                if not sel.any():
                    continue
                label, color, ls, lw = styles[sg]
                alpha = 1.0 if sensed else 0.45
                if not sensed:
                    label += ", no bearing"
                segs = [paths[k] for k in np.flatnonzero(sel)]
                if d == 3:
                    from mpl_toolkits.mplot3d.art3d import Line3DCollection

                    coll = Line3DCollection(segs, colors=color, linestyles=ls, linewidths=lw,
                                            alpha=alpha, zorder=1)  # fmt: skip
                    ax.add_collection3d(coll)
                else:
                    coll = LineCollection(segs, colors=color, linestyles=ls, linewidths=lw,
                                          alpha=alpha, zorder=1, capstyle="round")  # fmt: skip
                    ax.add_collection(coll)
                coll.set_gid(f"edges:{sg}:{int(sensed)}")
                handles.append(Line2D([], [], color=color, ls=ls, lw=lw, alpha=alpha, label=label))
        if label_stresses and w is not None:
            for k in np.flatnonzero(sign != 0):
                mid = 0.5 * (r[e[k, 0]] + r[e[k, 1]])
                ax.text(*mid, f"{w[k]:.3g}", fontsize=7.5, color="0.15", ha="center",
                        va="center", zorder=4,
                        bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none",
                              "alpha": 0.8})  # fmt: skip
        lead = topo.is_leader
        size = float(np.clip(9000.0 / max(n, 1), 40.0, 420.0))
        fc = np.where(lead[:, None], np.array(mpl.colors.to_rgb(LEADER_COLOR)),
                      np.array(mpl.colors.to_rgb(FOLLOWER_COLOR)))  # fmt: skip
        ec = [LEADER_EDGE if x else FOLLOWER_EDGE for x in lead]
        if d == 3:
            ax.scatter(r[:, 0], r[:, 1], r[:, 2], s=size, c=fc, edgecolors=ec, linewidths=1.0,
                       depthshade=False, zorder=3)  # fmt: skip
        else:
            ax.scatter(r[:, 0], r[:, 1], s=size, c=fc, edgecolors=ec, linewidths=1.0, zorder=3)
        if n <= 60:
            fs = 10 if n <= 12 else 8 if n <= 30 else 6.5
            for i in range(n):
                ax.text(*r[i], str(i + 1), color="white", fontsize=fs, fontweight="bold",
                        ha="center", va="center", zorder=5)  # fmt: skip
        handles = [
            Line2D([], [], ls="none", marker="o", ms=10, mfc=LEADER_COLOR, mec=LEADER_EDGE,
                   label="leader"),
            Line2D([], [], ls="none", marker="o", ms=10, mfc=FOLLOWER_COLOR, mec=FOLLOWER_EDGE,
                   label="follower"),
            *handles,
        ]  # fmt: skip
        lo, hi = r.min(axis=0), r.max(axis=0)
        span = float(np.max(hi - lo)) or 1.0
        pad = 0.12 * span
        if d == 3:
            for k, setter in enumerate((ax.set_xlim, ax.set_ylim, ax.set_zlim)):  # type: ignore[attr-defined]
                setter(lo[k] - pad, hi[k] + pad)
            ax.set_box_aspect(tuple(np.maximum(hi - lo + 2 * pad, 0.25 * span)))  # type: ignore[arg-type]
            ax.set_xlabel("x")
            ax.set_ylabel("y")
            ax.set_zlabel("z")  # type: ignore[attr-defined]
            ax.tick_params(labelsize=8)
        else:
            ax.set_xlim(lo[0] - pad, hi[0] + pad)
            ax.set_ylim(lo[1] - pad, hi[1] + pad)
            ax.set_aspect("equal")
            ax.set_axis_off()
        ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.02 if d == 2
                  else 0.02), ncol=2, frameon=False, handlelength=2.6)  # fmt: skip
        ax.set_title(title if title is not None else "Interaction topology (nominal r)")
    return fig


# =============================================================================================
# trajectories
# =============================================================================================


def _icon_polys_2d(
    X: NDArray[np.float64], H: NDArray[np.float64], size: float, yscale: float
) -> NDArray[np.float64]:
    """Wedge polygons (n, 4, 2) at X pointing along H, undistorted on an axes whose y is
    drawn ``yscale`` times larger than x."""
    u = X * np.array([1.0, yscale])
    h = _unit(H * np.array([1.0, yscale]))
    perp = np.stack([-h[:, 1], h[:, 0]], axis=-1)
    poly = u[:, None] + size * (
        WEDGE[None, :, :1] * h[:, None] + WEDGE[None, :, 1:] * perp[:, None]
    )
    return poly / np.array([1.0, yscale])


def _icon_faces_3d(
    X: NDArray[np.float64], H: NDArray[np.float64], size: float, scale: NDArray[np.float64]
) -> list[NDArray[np.float64]]:
    """Per agent: a wedge (wing plane, horizontal) and a small vertical fin, built in the
    visual coordinates ``X * scale`` of a non-equal-aspect 3-D box."""
    u = X * scale
    h = _unit(H * scale)
    up = np.array([0.0, 0.0, 1.0])
    wv = _unit(np.cross(up, h))
    bad = ~np.isfinite(wv).all(axis=-1)
    wv[bad] = np.array([0.0, 1.0, 0.0])
    nv = np.cross(h, wv)
    fin = np.array([[-0.38, 0.0, 0.0], [0.02, 0.0, 0.0], [-0.38, 0.0, 0.34]])
    faces: list[NDArray[np.float64]] = []
    for i in range(X.shape[0]):
        wing = u[i] + size * (WEDGE[:, :1] * h[i] + WEDGE[:, 1:] * wv[i])
        tail = u[i] + size * (fin[:, :1] * h[i] + fin[:, 2:] * nv[i])
        faces += [wing / scale, tail / scale]
    return faces


def _draw_traj_2d(
    ax: Axes,
    run: Run,
    P: NDArray[np.float64],
    V: NDArray[np.float64],
    snaps: NDArray[np.int64],
    size: float,
    yscale: float,
    edges: NDArray[np.int64],
    *,
    label_snaps: NDArray[np.int64],
    label_dy: float,
    xlim: tuple[float, float],
) -> None:
    n = P.shape[1]
    for i in range(n):
        segs, cols = _stage_polylines(run, P[:, i])
        lc = LineCollection(segs, colors=cols, linewidths=1.7, zorder=2, capstyle="butt",
                            joinstyle="round")  # fmt: skip
        lc.set_gid(f"trajectory:{i}")
        ax.add_collection(lc)
    lead = run.is_leader
    for k in snaps:
        X = P[k]
        if edges.size:
            g = LineCollection(np.stack([X[edges[:, 0]], X[edges[:, 1]]], axis=1),
                               colors=GRAPH_COLOR, linewidths=0.9, linestyles=_GRAPH_DASHES,
                               zorder=3, alpha=0.9)  # fmt: skip
            g.set_gid(f"graph:{k}")
            ax.add_collection(g)
        polys = _icon_polys_2d(X, _headings(P, V, k), size, yscale)
        fc = [LEADER_COLOR if x else FOLLOWER_COLOR for x in lead]
        ec = [LEADER_EDGE if x else FOLLOWER_EDGE for x in lead]
        pc = PolyCollection(list(polys), closed=True, zorder=4, linewidths=0.7, facecolors=fc,
                            edgecolors=ec)  # fmt: skip
        pc.set_gid(f"icons:{k}")
        ax.add_collection(pc)
    for k in label_snaps:
        X = P[k]
        xc = float(np.mean(X[:, 0]))
        near = 0.035 * (xlim[1] - xlim[0])  # keep the label inside the axes
        ha = "left" if xc - xlim[0] < near else "right" if xlim[1] - xc < near else "center"
        xt = {"left": float(X[:, 0].min()), "right": float(X[:, 0].max()), "center": xc}[ha]
        ax.text(xt, float(np.max(X[:, 1])) + label_dy,
                f"t = {run.t[k]:.4g} s", ha=ha, va="bottom", fontsize=8.5,
                color="0.15", clip_on=True, zorder=5,
                bbox={"boxstyle": "round,pad=0.12", "fc": "white", "ec": "none",
                      "alpha": 0.75})  # fmt: skip


def _draw_traj_3d(
    ax: Axes,
    run: Run,
    P: NDArray[np.float64],
    V: NDArray[np.float64],
    snaps: NDArray[np.int64],
    size: float,
    scale: NDArray[np.float64],
    edges: NDArray[np.int64],
) -> None:
    from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection

    n = P.shape[1]
    for i in range(n):
        segs, cols = _stage_polylines(run, P[:, i])
        lc = Line3DCollection(segs, colors=cols, linewidths=1.5, zorder=2)
        lc.set_gid(f"trajectory:{i}")
        ax.add_collection3d(lc)  # type: ignore[attr-defined]
    lead = run.is_leader
    for k in snaps:
        X = P[k]
        if edges.size:
            g = Line3DCollection(np.stack([X[edges[:, 0]], X[edges[:, 1]]], axis=1),
                                 colors=GRAPH_COLOR, linewidths=0.8, linestyles=_GRAPH_DASHES,
                                 zorder=3, alpha=0.85)  # fmt: skip
            g.set_gid(f"graph:{k}")
            ax.add_collection3d(g)  # type: ignore[attr-defined]
        faces = _icon_faces_3d(X, _headings(P, V, k), size, scale)
        fc = [LEADER_COLOR if lead[i] else FOLLOWER_COLOR for i in range(n) for _ in (0, 1)]
        ec = [LEADER_EDGE if lead[i] else FOLLOWER_EDGE for i in range(n) for _ in (0, 1)]
        pc = Poly3DCollection(faces, facecolors=fc, edgecolors=ec, linewidths=0.5, zorder=4)
        pc.set_gid(f"icons:{k}")
        ax.add_collection3d(pc)  # type: ignore[attr-defined]


def _traj_legend(fig: Figure, run: Run) -> None:
    handles = [
        *stage_handles(run, shaded=False, include_cruise=True),
        *icon_handles(),
        Line2D([], [], color=GRAPH_COLOR, lw=1.0, ls=_GRAPH_DASHES, label="graph at snapshot"),
    ]
    ncol = len(handles) if len(handles) <= 9 else math.ceil(len(handles) / 2)
    fig.legend(handles=handles, loc="outside upper center", ncol=ncol, frameon=False,
               handlelength=2.0, columnspacing=1.2, handletextpad=0.5)  # fmt: skip


def plot_trajectories(
    ds: xr.Dataset,
    *,
    run: int = 0,
    snapshots: Sequence[float] | None = None,
    max_snapshots: int = 8,
    rows: int | Literal["auto"] = "auto",
    icon_size: float | None = None,
    views: Sequence[tuple[float, float]] = ((24.0, -35.0), (24.0, 145.0)),
) -> Figure:
    """Trajectories coloured by maneuver stage, with aircraft icons and the graph at a few
    instants (Figs. 2D_Traje / 3D_Trajectory).

    Each agent's path is a :class:`~matplotlib.collections.LineCollection` whose segments take
    the colour of the stage active at their start (cruise grey).  At each snapshot instant the
    agents are drawn as wedges pointing along their velocity (leaders red, followers dark cyan)
    joined by dash-dot lines along the graph edges.

    2-D: equal aspect.  The paper's study flies ~2.6 km along x with a formation ~70 m wide, so
    one equal-aspect strip would be a few pixels tall; by default (``rows="auto"``) a path
    longer than ~10 times its width is cut along x into consecutive stacked panels, all at
    the same scale.  3-D: a front and a back 3-D view and the x-y projection; when the path is
    much longer than wide, y and z are stretched by a round factor (stated in the panel
    titles) so that the formation's shape stays visible.  Icons are drawn undistorted.

    Parameters
    ----------
    ds : xarray.Dataset
        A result of :func:`slaft.sim.simulate`.
    run : int
        Run of a batched Dataset.
    snapshots : sequence of float, optional
        Times of the icon/graph snapshots (nearest records are used).  Default: the first
        record, the middle of every stage and the last record.
    max_snapshots : int
        At most this many snapshots are drawn (evenly thinned); 0 or less: no limit.
    rows : int or "auto"
        2-D only: number of consecutive panels the x range is cut into (1 = a single axes).
    icon_size : float, optional
        Icon length in m (in the 3-D and x-y panels: in units of x).  Default: scaled to the
        plot and to the spacing of the agents.
    views : sequence of (elev, azim)
        3-D only: ``view_init`` angles (deg) of the front and the back view.

    Returns
    -------
    matplotlib.figure.Figure
    """
    r = as_run(ds, run)
    P = np.asarray(r.ds["position"].values, dtype=float)
    if "velocity" in r.ds:
        V = np.asarray(r.ds["velocity"].values, dtype=float)
    elif r.t.size > 1:
        V = np.gradient(P, r.t, axis=0)
    else:
        V = np.zeros_like(P)
    snaps = _snapshot_indices(r, P, snapshots, max_snapshots)
    with mpl.rc_context(STYLE):
        if r.d == 2:
            fig = _trajectories_2d(r, P, V, snaps, rows, icon_size)
        else:
            fig = _trajectories_3d(r, P, V, snaps, icon_size, views)
    return fig


def _icon_length(
    P: NDArray[np.float64],
    snaps: NDArray[np.int64],
    scale: NDArray[np.float64],
    span: float,
    frac: float,
) -> float:
    nn = min((_median_nn(P[k] * scale) for k in snaps), default=math.inf)
    return float(min(frac * span, 0.6 * nn)) if nn > 0 and math.isfinite(nn) else frac * span


def _owner(xc: NDArray[np.float64], cuts: NDArray[np.float64]) -> NDArray[np.int64]:
    """Index of the x-window (between consecutive ``cuts``) holding each centre."""
    return np.clip(np.searchsorted(cuts, xc, side="right") - 1, 0, cuts.size - 2)


def _trajectories_2d(
    r: Run,
    P: NDArray[np.float64],
    V: NDArray[np.float64],
    snaps: NDArray[np.int64],
    rows: int | Literal["auto"],
    icon_size: float | None,
) -> Figure:
    X, Y = P[..., 0], P[..., 1]
    (x0, x1), (y0, y1) = _finite_range(X), _finite_range(Y)
    sx, sy = x1 - x0, y1 - y0
    if rows == "auto":
        ratio = sx / sy
        nrows = 1 if ratio <= 10.0 else min(6, math.ceil(ratio / 8.0))
    else:
        if isinstance(rows, bool) or not isinstance(rows, int | np.integer) or rows < 1:
            raise SlaftError(f"rows must be a positive integer or 'auto', got {rows!r}", key="rows")
        nrows = int(rows)
    xwin = sx / nrows
    ipm = min(11.0 / xwin, 8.0 / sy)  # inches per metre, roughly
    auto = _icon_length(P, snaps, np.ones(2), 0.15 / ipm, 1.0)  # ~0.15 in long
    size = icon_size if icon_size is not None else auto
    pad = max(0.03 * min(xwin, sy), 2.0 * size)
    overlap = 0.015 * xwin
    cuts = x0 + xwin * np.arange(nrows + 1)
    windows = [
        (cuts[j] - (pad if j == 0 else overlap), cuts[j + 1] + (pad if j == nrows - 1 else overlap))
        for j in range(nrows)
    ]
    wmax = max(b - a for a, b in windows)
    owner = (_owner(np.nanmean(P[snaps, :, 0], axis=1), cuts) if snaps.size
             else np.zeros(0, dtype=np.int64))  # fmt: skip
    fin = np.isfinite(X) & np.isfinite(Y)
    label_dy = 0.7 * size

    def layout(ax_w: float) -> tuple[list[tuple[float, float]], list[float]]:
        ppm = ax_w * 72.0 / wmax  # points per metre
        txt = 13.0 / ppm
        ylims, heights = [], []
        for j, (a, b) in enumerate(windows):
            m = fin & (X >= a) & (X <= b)
            lo, hi = (float(Y[m].min()), float(Y[m].max())) if m.any() else (y0, y1)
            for k in snaps[owner == j]:
                hi = max(hi, float(np.nanmax(P[k, :, 1])) + label_dy + txt - pad)
            hi, lo = hi + pad, lo - pad
            if hi - lo < 0.04 * (b - a):
                c = 0.5 * (hi + lo)
                lo, hi = c - 0.02 * (b - a), c + 0.02 * (b - a)
            ylims.append((lo, hi))
            heights.append(ax_w * (hi - lo) / (b - a))
        return ylims, heights

    ax_w = 11.0
    ylims, heights = layout(ax_w)
    total = sum(heights) + 0.5 * nrows
    if total > 9.0:
        ax_w *= max(0.35, (9.0 - 0.5 * nrows) / sum(heights))
        ylims, heights = layout(ax_w)
    fig = _new_figure((max(ax_w + 1.0, 6.0), sum(heights) + 0.55 * nrows + 0.9))
    gs = fig.add_gridspec(nrows, 1, height_ratios=heights)
    for j in range(nrows):
        ax = fig.add_subplot(gs[j, 0])
        _draw_traj_2d(ax, r, P, V, snaps, size, 1.0, r.edges, label_snaps=snaps[owner == j],
                      label_dy=label_dy, xlim=windows[j])  # fmt: skip
        ax.set_xlim(*windows[j])
        ax.set_ylim(*ylims[j])
        ax.set_aspect("equal")
        ax.set_ylabel("y (m)")
        ax.grid(True)
        ax.set_axisbelow(True)
        if j == nrows - 1:
            ax.set_xlabel("x (m)")
        if j == 0 and (nrows > 1 or stop_note(r)):
            note = f"path cut along x into {nrows} consecutive panels" if nrows > 1 else ""
            ax.set_title((note + stop_note(r)).lstrip(" —"), fontsize=9, color="0.3")
    _traj_legend(fig, r)
    return fig


def _trajectories_3d(
    r: Run,
    P: NDArray[np.float64],
    V: NDArray[np.float64],
    snaps: NDArray[np.int64],
    icon_size: float | None,
    views: Sequence[tuple[float, float]],
) -> Figure:
    from matplotlib.ticker import MaxNLocator

    rng = [_finite_range(P[..., k]) for k in range(3)]
    span = np.array([b - a for a, b in rng])
    # y and z stretched alike (the y-z cross-section of the formation keeps its shape)
    ex = nice_factor(span[0] / (2.4 * max(span[1], span[2])))
    scale3 = np.array([1.0, ex, ex])
    vis = span * scale3
    # a fixed fraction of the box: stretched views bring agents close along x, so the
    # spacing-based cap of the 2-D case would make the icons vanish
    size = icon_size if icon_size is not None else 0.032 * float(vis.max())
    pad_vis = max(0.03 * vis.max(), 1.5 * size)
    lims = [(a - pad_vis / s, b + pad_vis / s) for (a, b), s in zip(rng, scale3, strict=True)]
    box = np.array([hi - lo for lo, hi in lims]) * scale3

    fig = _new_figure((12.0, 9.0))
    gs = fig.add_gridspec(2, 2, height_ratios=[1.3, 1.0])
    titles = ["(a) front view", "(b) back view"]
    note = "" if ex == 1 else f" (y, z stretched ×{ex:g})"
    for j, (elev, azim) in enumerate(list(views)[:2]):
        ax = fig.add_subplot(gs[0, j], projection="3d", computed_zorder=False)
        _draw_traj_3d(ax, r, P, V, snaps, size, scale3, r.edges)
        ax.set_xlim(*lims[0])
        ax.set_ylim(*lims[1])
        ax.set_zlim(*lims[2])  # type: ignore[attr-defined]
        ax.set_box_aspect(tuple(box), zoom=1.22)  # type: ignore[arg-type,call-arg]
        ax.set_proj_type("ortho")  # type: ignore[attr-defined]
        ax.view_init(elev=elev, azim=azim)  # type: ignore[attr-defined]
        ax.xaxis.set_major_locator(MaxNLocator(6))
        ax.yaxis.set_major_locator(MaxNLocator(4))
        ax.zaxis.set_major_locator(MaxNLocator(4))  # type: ignore[attr-defined]
        ax.set_xlabel("x (m)", labelpad=6)
        ax.set_ylabel("y (m)", labelpad=4)
        ax.set_zlabel("z (m)", labelpad=4)  # type: ignore[attr-defined]
        ax.tick_params(labelsize=8, pad=1)
        ax.set_title(titles[j] + note, pad=0)
    # x-y projection
    ax = fig.add_subplot(gs[1, :])
    exy = nice_factor(span[0] / (4.0 * span[1]))
    ipu = min(11.0 / span[0], 3.0 / (exy * span[1]))  # inches per metre of x, roughly
    s2 = icon_size if icon_size is not None else 0.10 / ipu  # ~0.1 in long
    padx = max(0.015 * span[0], 2.0 * s2)
    pady = padx / exy
    ppm = 72.0 * ipu  # points per metre of x
    label_dy = 0.7 * s2 / exy
    top = max((float(np.nanmax(P[k, :, 1])) + label_dy + 13.0 / ppm / exy for k in snaps),
              default=rng[1][1])  # fmt: skip
    xlim = (rng[0][0] - padx, rng[0][1] + padx)
    _draw_traj_2d(ax, r, P[..., :2], V[..., :2], snaps, s2, exy, r.edges, label_snaps=snaps,
                  label_dy=label_dy, xlim=xlim)  # fmt: skip
    ax.set_xlim(*xlim)
    ax.set_ylim(rng[1][0] - pady, max(rng[1][1], top) + pady)
    ax.set_aspect(exy)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.grid(True)
    ax.set_axisbelow(True)
    ax.set_title(
        "(c) projection on the x-y plane"
        + ("" if exy == 1 else f" (y stretched ×{exy:g})")
        + stop_note(r)
    )
    _traj_legend(fig, r)
    return fig


# =============================================================================================
# time series
# =============================================================================================


def _stage_legend(fig: Figure, run: Run) -> None:
    h = stage_handles(run, shaded=True)
    if h:
        fig.legend(handles=h, loc="outside upper center", ncol=len(h), frameon=False,
                   title=None, handlelength=1.6)  # fmt: skip


def plot_eigenvalues(ds: xr.Dataset, *, run: int = 0) -> Figure:
    """Eigenvalues of the follower bearing Laplacian L_Bff(t) over time (Fig. 2D_Eigenvalue).

    Eigenvalues are in ascending order; each index has its own colour (viridis, low to high),
    listed in a legend (up to 10) or on a colour bar.  Stage windows are shaded.

    Parameters
    ----------
    ds : xarray.Dataset
        A result with the variable ``eig_LBff`` (absent for large swarms).
    run : int
        Run of a batched Dataset.

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    slaft.errors.SlaftError
        If the Dataset has no ``eig_LBff``.
    """
    r = as_run(ds, run)
    if "eig_LBff" not in r.ds:
        raise SlaftError("the dataset has no eig_LBff (not recorded for large swarms)")
    ev = np.asarray(r.ds["eig_LBff"].values, dtype=float).reshape(r.t.size, -1)
    q = ev.shape[1]
    with mpl.rc_context(STYLE):
        fig = _new_figure((8.6, 4.4))
        ax = fig.add_subplot()
        shade_stages(ax, r)
        cmap = mpl.colormaps["viridis"]
        cols = [cmap(x) for x in np.linspace(0.0, 0.9, q)] if q > 1 else [cmap(0.0)]
        lines = []
        for k in range(q):
            (ln,) = ax.plot(r.t, ev[:, k], color=cols[k], lw=1.6, zorder=2,
                            label=rf"$\lambda_{{{k + 1}}}$")  # fmt: skip
            lines.append(ln)
        ax.axhline(0.0, color="0.3", lw=0.8, zorder=1)
        finish_time_axis(ax, r)
        ax.set_xlabel("time t (s)")
        ax.set_ylabel(r"eigenvalues of $L_{Bff}(t)$")
        ax.set_title(r"Eigenvalues of $L_{Bff}(t)$, ascending" + stop_note(r))
        _stage_legend(fig, r)
        if q <= 10:
            fig.legend(handles=lines, loc="outside right upper", frameon=False,
                       title="ascending")  # fmt: skip
        else:
            sm = mpl.cm.ScalarMappable(norm=mpl.colors.Normalize(0.5, q + 0.5),
                                       cmap=mpl.colors.ListedColormap(cols))  # fmt: skip
            cb = fig.colorbar(sm, ax=ax, pad=0.01, aspect=30)
            cb.set_label("eigenvalue index k (ascending)")
            cb.set_ticks(sorted({1, *range(5, q + 1, 5), q}))
    return fig


_SUP = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")


def _pow10_label(v: float, _pos: int | None = None) -> str:
    """``10⁻⁸``-style tick label in plain text (no mathtext: much faster to lay out)."""
    if not v > 0:
        return ""
    e = round(math.log10(v))
    if abs(v / 10.0**e - 1.0) > 1e-6:
        return ""
    return "10" + str(e).translate(_SUP)


def _log_ticks(ax: Axes, vals: NDArray[np.float64]) -> None:
    """Plain-text powers of ten on a log y axis spanning two decades or more."""
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

    fin = vals[np.isfinite(vals) & (vals > 0)]
    if fin.size and math.log10(fin.max() / fin.min()) >= 2.0:
        ax.yaxis.set_major_locator(LogLocator(base=10.0, numticks=9))
        ax.yaxis.set_major_formatter(FuncFormatter(_pow10_label))
        ax.yaxis.set_minor_formatter(NullFormatter())


def _floor(a: NDArray[np.float64], floor: float) -> tuple[NDArray[np.float64], bool]:
    fin = np.isfinite(a)
    clipped = bool((a[fin] < floor).any())
    out = np.where(fin, np.maximum(a, floor), np.nan)
    return out, clipped


def plot_errors(ds: xr.Dataset, *, run: int = 0, floor: float = ERROR_FLOOR) -> Figure:
    """Localization error ‖δ_i‖ and tracking error ‖p̃_i‖ of the followers over time
    (Figs. 2D/3D_TrackLocalization_Error): two log-scale panels, stage windows shaded.

    Parameters
    ----------
    ds : xarray.Dataset
        A result of :func:`slaft.sim.simulate`.
    run : int
        Run of a batched Dataset.
    floor : float
        Values below it (exact zeros included) are drawn at it; the axis label says so when
        that happens.

    Returns
    -------
    matplotlib.figure.Figure
    """
    r = as_run(ds, run)
    if not floor > 0:
        raise SlaftError(f"floor must be > 0, got {floor!r}", key="floor")
    fol = r.followers
    colors = agent_colors(r.is_leader)
    with mpl.rc_context(STYLE):
        fig = _new_figure((12.0, 4.4))
        axes = fig.subplots(1, 2)
        spec = [
            ("loc_error", r"$\|\delta_i\| = \|\hat{p}_i - p_i\|$ (m)",
             r"(a) localization error $\|\delta_i\|$"),
            ("track_error", r"$\|\tilde{p}_i\| = \|p_i - p_i^*\|$ (m)",
             r"(b) formation tracking error $\|\tilde{p}_i\|$"),
        ]  # fmt: skip
        lines: list[Any] = []
        for ax, (var, ylabel, title) in zip(axes, spec, strict=True):
            shade_stages(ax, r)
            if var in r.ds and fol.size:
                vals, clipped = _floor(np.asarray(r.ds[var].values, dtype=float)[:, fol], floor)
            else:
                vals, clipped = np.full((r.t.size, fol.size), np.nan), False
            lines = []
            for j, i in enumerate(fol):
                (ln,) = ax.plot(r.t, vals[:, j], color=colors[i], lw=1.4, zorder=2,
                                label=f"UAV {i + 1}")  # fmt: skip
                lines.append(ln)
            ax.set_yscale("log")
            _log_ticks(ax, vals)
            if not np.isfinite(vals).any():
                ax.set_ylim(floor, 1.0)
                ax.text(
                    0.5,
                    0.5,
                    "no followers" if not fol.size else f"no {var}",
                    transform=ax.transAxes,
                    ha="center",
                    va="center",
                    color="0.4",
                )
            if clipped:
                ylabel += f"\n(values < {floor:.0e} drawn at {floor:.0e})"
            finish_time_axis(ax, r)
            ax.grid(True, which="major")
            ax.set_xlabel("time t (s)")
            ax.set_ylabel(ylabel)
            ax.set_title(title)
        _stage_legend(fig, r)
        if lines:
            fig.legend(handles=lines, loc="outside right upper", frameon=False,
                       title="follower")  # fmt: skip
        if stop_note(r):
            fig.suptitle(stop_note(r).lstrip(" —"), fontsize=9, color="0.3", y=0.0,
                         va="bottom")  # fmt: skip
    return fig


def plot_inputs(ds: xr.Dataset, *, run: int = 0) -> Figure:
    """Control inputs and flight state of every agent over time, stage windows shaded.

    3-D: speed v, flight-path angle α (deg), bank angle ϱ (deg), thrust T and lift L.
    2-D: signed speed command v, turn rate ω (deg/s) and heading θ (deg).  Leaders are dashed,
    followers solid; every agent has its own colour (the same as in :func:`plot_errors`).

    Parameters
    ----------
    ds : xarray.Dataset
        A result of :func:`slaft.sim.simulate`.
    run : int
        Run of a batched Dataset.

    Returns
    -------
    matplotlib.figure.Figure
    """
    r = as_run(ds, run)
    deg = 180.0 / math.pi
    if r.d == 3:
        spec = [
            ("speed", 1.0, "speed v (m/s)", False),
            ("flight_path_angle", deg, "flight-path angle α (deg)", True),
            ("bank", deg, "bank angle ϱ (deg)", True),
            ("thrust", 1.0, "thrust T (N)", True),
            ("lift", 1.0, "lift L (N)", False),
        ]
    else:
        spec = [
            ("speed_command", 1.0, "speed command v (m/s)", True),
            ("turn_rate", deg, "turn rate ω (deg/s)", True),
            ("heading", deg, "heading θ (deg)", False),
        ]
    spec = [s for s in spec if s[0] in r.ds]
    if not spec:
        raise SlaftError("the dataset has none of the input variables " + (
            "speed, flight_path_angle, bank, thrust, lift" if r.d == 3
            else "speed_command, turn_rate, heading"))  # fmt: skip
    colors = agent_colors(r.is_leader)
    with mpl.rc_context(STYLE):
        ncell = len(spec) + 1
        ncol = 2
        nrow = math.ceil(ncell / ncol)
        fig = _new_figure((11.5, 2.55 * nrow + 0.7))
        axes = fig.subplots(nrow, ncol, sharex=True, squeeze=False).ravel()
        handles: list[Any] = []
        for ax, (var, fac, label, zero) in zip(axes, spec, strict=False):
            shade_stages(ax, r)
            vals = np.asarray(r.ds[var].values, dtype=float) * fac
            if var == "heading":
                vals = np.rad2deg(np.unwrap(np.deg2rad(vals), axis=0))
            handles = []
            for i in range(r.n):
                name = f"UAV {i + 1}" + (" (leader)" if r.is_leader[i] else "")
                ls = (0, (4, 2)) if r.is_leader[i] else "-"
                (ln,) = ax.plot(r.t, vals[:, i], color=colors[i], lw=1.2, ls=ls, zorder=2,
                                label=name)  # fmt: skip
                handles.append(ln)
            if zero:
                ax.axhline(0.0, color="0.3", lw=0.7, zorder=1)
            finish_time_axis(ax, r)
            ax.set_ylabel(label)
        for ax in axes[len(spec) :]:
            ax.set_axis_off()
        leg_ax = axes[len(spec)]
        leg_ax.legend(handles=handles, loc="center", ncol=2 if r.n > 5 else 1, frameon=False,
                      title="agent (leaders dashed)")  # fmt: skip
        for ax in axes[: len(spec)]:
            ax.tick_params(labelbottom=True)
        for j in range(len(spec)):
            if j + ncol >= len(spec):
                axes[j].set_xlabel("time t (s)")
        _stage_legend(fig, r)
        if stop_note(r):
            fig.suptitle(stop_note(r).lstrip(" —"), fontsize=9, color="0.3", y=0.0,
                         va="bottom")  # fmt: skip
    return fig


# =============================================================================================
# all figures
# =============================================================================================


def save_figures(
    ds: xr.Dataset,
    outdir: str | pathlib.Path,
    *,
    run: int = 0,
    dpi: int = 150,
) -> list[pathlib.Path]:
    """Write the figures of a result as PNG files.

    ``topology.png``, ``trajectories.png``, ``eigenvalues.png`` (only if the Dataset has
    ``eig_LBff``), ``errors.png`` and, in 3-D, ``inputs.png``.

    Parameters
    ----------
    ds : xarray.Dataset
        A result of :func:`slaft.sim.simulate`, possibly read back from NetCDF or cut short.
    outdir : str or pathlib.Path
        Directory (created if missing).
    run : int
        Run of a batched Dataset.
    dpi : int
        Resolution of the PNGs.

    Returns
    -------
    list of pathlib.Path
        The files written, in the order above.
    """
    r = as_run(ds, run)
    out = pathlib.Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    jobs: list[tuple[str, Any]] = [
        ("topology", lambda: plot_topology(r.ds)),
        ("trajectories", lambda: plot_trajectories(r.ds)),
    ]
    if "eig_LBff" in r.ds:
        jobs.append(("eigenvalues", lambda: plot_eigenvalues(r.ds)))
    jobs.append(("errors", lambda: plot_errors(r.ds)))
    if r.d == 3:
        jobs.append(("inputs", lambda: plot_inputs(r.ds)))
    paths: list[pathlib.Path] = []
    for name, make in jobs:
        fig = make()
        path = out / f"{name}.png"
        fig.savefig(path, dpi=dpi, format="png", facecolor="white")
        paths.append(path)
    return paths
