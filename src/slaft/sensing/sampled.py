"""Python side of sampled sensing and communication: set-up, state and per-chunk draws.

The compiled loop calls :func:`slaft.sensing.kernels.bearing_step` and
:func:`slaft.sensing.kernels.message_step` at every step start; before each chunk of steps
it asks :meth:`SampledBearings.draws` / :meth:`SampledMessages.draws` for the random numbers
of the sample instants inside the chunk (docs/sensing.md, "Randomness").

Examples
--------
>>> import numpy as np
>>> from slaft.sensing import RunStreams, SensingConfig
>>> dir_i, dir_j = directed_edges(np.array([[0, 1]]))
>>> dir_i.tolist(), dir_j.tolist()
([0, 1], [1, 0])
>>> sb = SampledBearings(SensingConfig(rate_hz=10.0, noise_deg=1.0), d=2, dt=0.01,
...                      dir_i=dir_i, dir_j=dir_j, is_leader=np.array([True, False]),
...                      streams=RunStreams([0], [0]))
>>> k0, dr = sb.draws(0, 24)      # steps 0..24 hold the instants k = 0, 1, 2
>>> k0, dr.noise.shape, dr.dropout.shape
(0, (3, 2, 1), (3, 0, 1))
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .config import CommunicationConfig, SensingConfig
from .kernels import (
    BearingDraws,
    BearingState,
    MessageState,
    bearing_params,
    message_params,
)
from .streams import RunStreams

__all__ = ["SampledBearings", "SampledMessages", "directed_edges", "instants"]


def directed_edges(edges: NDArray[np.int64]) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Undirected edges k = (i, j) → directed 2k = i→j, 2k+1 = j→i (first, second agent)."""
    e = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    dir_i = np.empty(2 * len(e), dtype=np.int64)
    dir_j = np.empty(2 * len(e), dtype=np.int64)
    dir_i[0::2], dir_j[0::2] = e[:, 0], e[:, 1]
    dir_i[1::2], dir_j[1::2] = e[:, 1], e[:, 0]
    return dir_i, dir_j


def instants(s_first: int, s_last: int, period_steps: int) -> tuple[int, int]:
    """Sample instants k with s_first ≤ k·period ≤ s_last: (first k, how many).

    >>> instants(0, 24, 10), instants(25, 29, 10), instants(25, 30, 10)
    ((0, 3), (3, 0), (3, 1))
    """
    k0 = -(-s_first // period_steps)
    return k0, max(0, s_last // period_steps - k0 + 1)


class SampledBearings:
    """The sampled bearing sensor of B runs: kernel parameters, timing, state, draws.

    Parameters
    ----------
    cfg : SensingConfig
        With ``rate_hz`` set.
    d : int
        Dimension (2 or 3).
    dt : float
        Step [s]; periods and latency must be multiples of it.
    dir_i, dir_j : ndarray of int, shape (m,)
        Directed sensing edges: ``dir_i`` measures the bearing to ``dir_j``.
    is_leader : ndarray of bool, shape (n,)
        Leaders measure nothing.
    streams : RunStreams
        The B runs' random streams.
    """

    def __init__(
        self,
        cfg: SensingConfig,
        *,
        d: int,
        dt: float,
        dir_i: NDArray[np.int64],
        dir_j: NDArray[np.int64],
        is_leader: NDArray[np.bool_],
        streams: RunStreams,
    ) -> None:
        self.cfg = cfg
        self.par = bearing_params(cfg, d)
        self.tim = cfg.timing(dt)
        self.dir_i = np.ascontiguousarray(dir_i, dtype=np.int64)
        self.dir_j = np.ascontiguousarray(dir_j, dtype=np.int64)
        self.measures = ~np.asarray(is_leader, dtype=np.bool_)[self.dir_i]
        self.followers = np.flatnonzero(~np.asarray(is_leader, dtype=np.bool_)).astype(np.int64)
        self.n = len(is_leader)
        self.streams = streams

    @property
    def m(self) -> int:
        """Number of directed edges."""
        return int(self.dir_i.size)

    def new_state(self) -> BearingState:
        """State before the first sample: every edge absent, no noise on the velocity."""
        B, m, D = self.streams.runs, self.m, self.tim.depth
        return BearingState(
            bad=np.zeros((m, B), dtype=np.bool_),
            buf_g=np.zeros((D, m, 3, B)),
            buf_ok=np.zeros((D, m, B), dtype=np.bool_),
            g=np.zeros((m, 3, B)),
            present=np.zeros((m, B), dtype=np.bool_),
            n_taken=np.zeros((m, B), dtype=np.int64),
            vel_noise=np.zeros((self.n, 3, B)),
        )

    def draws(self, s_first: int, s_last: int) -> tuple[int, BearingDraws]:
        """(k0, draws) of the sample instants at steps s_first..s_last (inclusive)."""
        k0, K = instants(s_first, s_last, self.tim.period_steps)
        p, st, m = self.par, self.streams, self.m
        nf = self.followers.size
        return k0, BearingDraws(
            noise=st.normal("bearing_noise", K, (m if p.sigma > 0 else 0,)),
            direction=st.uniform(
                "noise_direction", K, (m if p.sigma > 0 or p.p_outlier > 0 else 0,)
            ),
            outliers=st.uniform("outliers", K, (m if p.p_outlier > 0 else 0, 2)),
            dropout=st.uniform("dropout", K, (m if p.p_drop > 0 else 0,)),
            velocity=st.normal("velocity_noise", K, (nf if p.velocity_sigma > 0 else 0, p.d)),
        )

    def availability(self, state: BearingState, samples: int) -> NDArray[np.float64]:
        """Fraction of the ``samples`` instants at which each measured edge's sample was
        taken, shape (m_measured, B) (edges measured by followers, in directed order)."""
        return state.n_taken[self.measures] / max(samples, 1)


class SampledMessages:
    """Sampled communication of B runs on directed links (receiver ``recv``, sender ``send``).

    Parameters
    ----------
    cfg : CommunicationConfig
        With ``rate_hz`` set.
    dt : float
        Step [s].
    recv, send : ndarray of int, shape (m,)
        Directed links: ``recv`` uses what ``send`` sends.
    streams : RunStreams
        The B runs' random streams.
    """

    def __init__(
        self,
        cfg: CommunicationConfig,
        *,
        dt: float,
        recv: NDArray[np.int64],
        send: NDArray[np.int64],
        streams: RunStreams,
    ) -> None:
        self.cfg = cfg
        self.par = message_params(cfg)
        self.tim = cfg.timing(dt)
        self.recv = np.ascontiguousarray(recv, dtype=np.int64)
        self.send = np.ascontiguousarray(send, dtype=np.int64)
        self.streams = streams

    @property
    def m(self) -> int:
        """Number of directed links."""
        return int(self.send.size)

    def new_state(self) -> MessageState:
        """State before the first message: no link has a message."""
        B, m, D = self.streams.runs, self.m, self.tim.depth
        return MessageState(
            buf=np.zeros((D, m, 7, B)),
            buf_ok=np.zeros((D, m, B), dtype=np.bool_),
            held=np.zeros((m, 7, B)),
            present=np.zeros((m, B), dtype=np.bool_),
        )

    def draws(self, s_first: int, s_last: int) -> tuple[int, NDArray[np.float64]]:
        """(k0, loss draws (K, m | 0, B)) of the message instants at steps s_first..s_last."""
        k0, K = instants(s_first, s_last, self.tim.period_steps)
        return k0, self.streams.uniform("messages", K, (self.m if self.par.p_drop > 0 else 0,))
