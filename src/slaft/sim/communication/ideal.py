"""Communication ``ideal``: every follower knows its neighbours' current estimates and
velocities exactly (the paper's assumption)."""

from __future__ import annotations

from typing import Any, Literal, NamedTuple

import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from ..._config import ConfigModel
from ..._jit import inline

KIND = "ideal"
RECIPROCAL = True
STEP_START = False
PURPOSES: tuple[str, ...] = ()


class Config(ConfigModel):
    """Ideal communication (no keys besides ``kind``)."""

    kind: Literal["ideal"] = Field(default="ideal", description='"ideal": exact, instantaneous.')


class IdealCommParams(NamedTuple):
    """No parameters."""


Params = IdealCommParams


def params(config: Config, formation: Any, sim: Any) -> IdealCommParams:
    """No parameters."""
    return IdealCommParams()


def memory(config: Config, formation: Any, sim: Any) -> tuple[tuple[int, ...], ...]:
    """Nothing is held."""
    return ()


def draws(
    config: Config, formation: Any, sim: Any, streams: Any, step0: int, nsteps: int
) -> tuple[np.ndarray, ...]:
    """Nothing is drawn."""
    return ()


def rows(formation: Any, sens: NDArray, strs: NDArray) -> tuple[NDArray, NDArray]:
    """Rows of the true arrays: the neighbour's agent index (j for i->j, i for j->i)."""

    def directed(e: NDArray) -> NDArray[np.int64]:
        return np.ascontiguousarray(e[:, ::-1].reshape(-1), dtype=np.int64)

    return directed(sens), directed(strs)


@inline
def step_start(t, step, s, blk, bus, G, par, mem, draws):
    """Nothing to sample."""


@inline
def neighbours(t, blk, bus, par, mem):
    """The true estimates and velocities."""
    return bus.PHAT, bus.VEL
