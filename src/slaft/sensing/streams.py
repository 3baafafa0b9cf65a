"""Per-run random streams of sampled sensing and communication (docs/sensing.md, "Randomness").

Every run has a key (seed, index): a single run is (``sim.seed``, 0), run b of a batch is
(``sim.seed``, b).  Its randomness comes from ``numpy.random.SeedSequence(seed,
spawn_key=(index,))`` (the same as ``SeedSequence(seed).spawn(B)[index]``), spawned once more
into one child stream per *purpose*, in the fixed order of :data:`PURPOSES`.  Numbers are
drawn here, in Python, per chunk of steps, per run and per purpose, a fixed count per sample
instant, and handed to the compiled kernels: a run's numbers never depend on the chunk size,
the batch size, the block size or the number of threads.

Examples
--------
>>> s = RunStreams([7], [0])
>>> a = s.uniform("dropout", 4, (3,))       # 4 sample instants, 3 directed edges, 1 run
>>> a.shape
(4, 3, 1)
>>> s2 = RunStreams([7, 7], [1, 0])          # run 1 of this batch is the run (7, 0) above
>>> bool((s2.uniform("dropout", 4, (3,))[..., 1] == a[..., 0]).all())
True
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from ..errors import SimulationError

__all__ = ["PURPOSES", "RunStreams", "check_seed"]

#: Child stream of each purpose, in spawn order (documented in docs/sensing.md).
PURPOSES = (
    "bearing_noise",  # 0: ε ~ N(0, 1), scaled by σ
    "noise_direction",  # 1: U[0, 1): direction of u ⊥ g (3-D angle, 2-D sign)
    "outliers",  # 2: U[0, 1) twice: outlier or not, its sign
    "dropout",  # 3: U[0, 1): loss of a bearing sample (independent or Gilbert–Elliott)
    "velocity_noise",  # 4: N(0, 1) per axis, scaled by velocity_noise
    "messages",  # 5: U[0, 1): loss of a message
)


def check_seed(seed: object, key: str = "sim.seed") -> int:
    """``seed`` as an int, or a :class:`SimulationError` naming ``key``.

    >>> check_seed(3)
    3
    >>> check_seed(-1)
    Traceback (most recent call last):
    ...
    slaft.errors.SimulationError: sim.seed must be a non-negative integer, got -1
    """
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise SimulationError(f"{key} must be a non-negative integer, got {seed!r}")
    return int(seed)


class RunStreams:
    """One generator per (run, purpose); draws come back with runs on the last axis.

    Parameters
    ----------
    seeds, indices : sequence of int
        The key (seed, index) of each run of the batch, in run order.
    """

    def __init__(self, seeds: Sequence[int], indices: Sequence[int]) -> None:
        if len(seeds) != len(indices) or len(seeds) == 0:
            raise SimulationError("one seed and one index per run are needed")
        self.keys = [
            (check_seed(s), check_seed(i, "run index")) for s, i in zip(seeds, indices, strict=True)
        ]
        self._gen = [
            [
                np.random.default_rng(child)
                for child in np.random.SeedSequence(s, spawn_key=(i,)).spawn(len(PURPOSES))
            ]
            for s, i in self.keys
        ]

    @property
    def runs(self) -> int:
        """Number of runs B."""
        return len(self._gen)

    def _draw(self, purpose: str, kind: str, instants: int, shape: tuple[int, ...]) -> NDArray:
        p = PURPOSES.index(purpose)
        size = (int(instants), *shape)
        if kind == "normal":
            cols = [g[p].standard_normal(size) for g in self._gen]
        else:
            cols = [g[p].random(size) for g in self._gen]
        return np.stack(cols, axis=-1)

    def normal(self, purpose: str, instants: int, shape: tuple[int, ...]) -> NDArray:
        """Standard normal draws of shape (instants, *shape, B) from each run's stream."""
        return self._draw(purpose, "normal", instants, shape)

    def uniform(self, purpose: str, instants: int, shape: tuple[int, ...]) -> NDArray:
        """Uniform [0, 1) draws of shape (instants, *shape, B) from each run's stream."""
        return self._draw(purpose, "uniform", instants, shape)
