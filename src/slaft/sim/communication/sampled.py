"""Communication ``sampled``: every agent sends (p̂_j or a leader's p_j, ṗ_j, t_k) at
t_k = k/rate_hz; each directed link loses a message with probability ``dropout``; messages
arrive ``latency_s`` later; the receiver holds the last one it got, optionally extrapolated
by the sender's velocity (docs/sensing.md).

Message slots are the directed links of the union of the sensing and the stress edges;
before a link's first message has arrived its slot holds the receiver's own estimate and
velocity, so that every term of that neighbour vanishes (absent).
"""

from __future__ import annotations

from typing import Any, Literal, NamedTuple

import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from ..._jit import inline, kernel
from ...sensing.config import CommunicationConfig, instants
from ...sensing.kernels import (
    MessageState,
    message_params,
    message_step,
    message_values,
    message_velocities,
)
from ..randomness import purpose_index

KIND = "sampled"
RECIPROCAL = False
STEP_START = True
PURPOSES: tuple[str, ...] = ("messages",)


M_BUF, M_BUF_OK, M_HELD, M_PRESENT, M_NPHAT, M_NVEL = range(6)


class Config(CommunicationConfig):
    """``[communication]``: sampled messages (docs/sensing.md); without ``rate_hz`` every
    step."""

    kind: Literal["sampled"] = Field(default="sampled", description='"sampled".')


class SampledCommParams(NamedTuple):
    """Kernel parameters (the fields of :class:`MessageParams` and :class:`SampleTiming`,
    flat: numba's parallel loop takes no nested tuples) and the message slots."""

    p_drop: float
    extrapolate: bool
    period_steps: int
    latency_steps: int
    depth: int
    recv: NDArray[np.int64]
    send: NDArray[np.int64]
    recv_follower: NDArray[np.bool_]


def _links(sens: NDArray, strs: NDArray) -> tuple[dict[tuple[int, int], int], NDArray, NDArray]:
    """Slots of the directed links (receiver, sender) of the sensing and stress edges."""
    slot: dict[tuple[int, int], int] = {}
    for i, j in np.concatenate([np.asarray(sens).reshape(-1, 2), np.asarray(strs).reshape(-1, 2)]):
        for key in ((int(i), int(j)), (int(j), int(i))):
            slot.setdefault(key, len(slot))
    keys = np.array(list(slot), dtype=np.int64).reshape(-1, 2)
    return slot, np.ascontiguousarray(keys[:, 0]), np.ascontiguousarray(keys[:, 1])


def _stress_edges(formation: Any) -> NDArray:
    return formation.edges[formation.require_stresses() != 0]


def rows(formation: Any, sens: NDArray, strs: NDArray) -> tuple[NDArray, NDArray]:
    """The slot of each directed sensing edge (2k: i←j, 2k+1: j←i) and stress edge."""
    slot, _, _ = _links(sens, strs)

    def directed(e: NDArray) -> NDArray[np.int64]:
        e = np.asarray(e).reshape(-1, 2)
        out = [slot[(int(i), int(j))] for a, b in e for i, j in ((a, b), (b, a))]
        return np.array(out, dtype=np.int64)

    return directed(sens), directed(strs)


Params = SampledCommParams


def params(config: Config, formation: Any, sim: Any) -> SampledCommParams:
    """The kernels' parameters."""
    _, recv, send = _links(formation.sensing_edges, _stress_edges(formation))
    return SampledCommParams(*message_params(config), *config.timing(sim.dt), recv, send,
                             np.ascontiguousarray(~formation.is_leader[recv]))  # fmt: skip


def memory(config: Config, formation: Any, sim: Any) -> tuple[tuple[int, ...], ...]:
    """Pending messages and flags, held messages and flags, the values the laws read."""
    _, recv, _ = _links(formation.sensing_edges, _stress_edges(formation))
    L, D = recv.size, config.timing(sim.dt).depth
    return ((D, L, 7), (D, L), (L, 7), (L,), (L, 3), (L, 3))


def draws(
    config: Config, formation: Any, sim: Any, streams: Any, step0: int, nsteps: int
) -> tuple[np.ndarray, ...]:
    """Loss draws of the chunk's sending instants, runs first."""
    par = params(config, formation, sim)
    last = step0 + nsteps - 1 if step0 + nsteps < sim.n_steps else sim.n_steps
    _, K = instants(step0, last, par.period_steps)
    q = purpose_index("messages")
    width = par.recv.size if par.p_drop > 0 else 0
    return (np.stack([g[q].random((K, width)) for g in streams]),)


@kernel
def step_start(t, step, s, blk, bus, G, par, mem, draws):
    """Send at t_k = k T_c, deliver what has arrived (lost: keep the last one)."""
    st = MessageState(mem[M_BUF][blk], mem[M_BUF_OK][blk], mem[M_HELD][blk],
                      mem[M_PRESENT][blk])  # fmt: skip
    k0 = -(-(step - s) // par.period_steps)
    if message_step(step, t, bus.PHAT, bus.VEL, par.send, par, par, k0, draws[0][blk], st):
        # the held velocities change only here: written once, not in every evaluation
        message_velocities(st.held, st.present, mem[M_NVEL][blk], par.recv_follower)


@inline
def neighbours(t, blk, bus, par, mem):
    """Per slot: the held message (extrapolated to t if asked; its velocity was written by
    :func:`step_start` when it arrived); before the first arrival the receiver's own values
    (the neighbour's terms vanish).  Slots received by a leader are
    left as they are: no law reads them (leaders' rows are ignored on output)."""
    held = mem[M_HELD][blk]
    pres = mem[M_PRESENT][blk]
    nphat = mem[M_NPHAT][blk]
    nvel = mem[M_NVEL][blk]
    L, _, B = held.shape
    for e in range(L):
        if not par.recv_follower[e]:
            continue
        i = par.recv[e]
        for b in range(B):
            if pres[e, b] == 0.0:
                for c in range(3):
                    nvel[e, c, b] = bus.VEL[i, c, b]
                    nphat[e, c, b] = bus.PHAT[i, c, b]
    message_values(t, held, pres, par.extrapolate, nphat, par.recv_follower)
    return nphat, nvel
