"""What a run will cost before it starts: steps, agent-steps, the size of its record.

:func:`estimate_cost` is arithmetic on the set-up (no allocation); :func:`check_cost` compares
it with :class:`Limits` and raises a one-line :class:`~slaft.errors.ResourceError` that states
the figure and how to proceed.  The ``slaft`` command checks every run against the limits of
the scenario's ``[limits]`` table (``docs/cli.md``, "Cost guards"); :func:`slaft.sim.simulate`
refuses only a record that cannot fit in this machine's memory at all.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

from .._validate import check_int, check_number
from ..errors import ResourceError
from ..models.plants import dims, get_plant

__all__ = [
    "DEFAULT_LIMITS",
    "Limits",
    "RunCost",
    "check_cost",
    "check_memory",
    "dense_design_bytes",
    "estimate_cost",
    "format_bytes",
    "physical_memory",
]

#: Size above which the L_Bff eigenvalues are not recorded (``slaft.sim.engine.MAX_EIG_SIZE``).
_MAX_EIG = 300


def format_bytes(n: float) -> str:
    """``1536`` -> ``'1.5 KiB'``."""
    v = float(n)
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if abs(v) < 1024 or unit == "PiB":
            return f"{v:.3g} {unit}" if unit != "B" else f"{int(v)} B"
        v /= 1024
    return f"{v:.3g} PiB"  # pragma: no cover


def physical_memory() -> int:
    """This machine's physical memory [bytes] (16 GiB if the OS does not say)."""
    try:
        return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):  # pragma: no cover - non-POSIX
        return 16 * 2**30


@dataclass(frozen=True)
class RunCost:
    """The size of a run, computed from its set-up before it starts.

    Attributes
    ----------
    steps : int
        RK4 steps (``t_end / dt``).
    agent_steps : float
        steps × agents × runs: the work of the time loop.
    records : int
        Recorded time samples.
    record_bytes : int
        Size of the result Dataset (all its variables, float64) [bytes].
    peak_bytes : int
        Estimated peak memory while building it (the raw record and the Dataset's
        temporaries: about three times ``record_bytes``) [bytes].
    """

    steps: int
    agent_steps: float
    records: int
    record_bytes: int
    peak_bytes: int

    def describe(self) -> str:
        """One line: ``"17000 steps, 1.02e+05 agent-steps, 1701 samples, 1.2 MiB"``."""
        return (
            f"{self.steps} steps, {self.agent_steps:.3g} agent-steps, {self.records} samples, "
            f"record {format_bytes(self.record_bytes)}"
        )


def estimate_cost(
    n: int, d: int, n_f: int, plant: str, t_end: float, dt: float, record_interval: float,
    batch: int = 1, *, record_eigenvalues: bool | None = True,
) -> RunCost:  # fmt: skip
    """The cost of simulating ``batch`` runs of ``n`` agents (``n_f`` followers) in ``d``-D.

    ``record_eigenvalues=None`` is the engine's default: recorded for a single run only.

    Mirrors :func:`slaft.sim.engine.record_times` and the variables of ``docs/results.md``.
    """
    steps = round(t_end / dt)
    every = max(1, round(record_interval / dt))
    records = steps // every + 2
    # the plant's state and recorded input columns
    P = get_plant(plant, d) if d in dims(plant) else None
    S, U = (len(P.STATE), len(P.INPUTS)) if P is not None else (7, 8)
    # per record and run: position, estimate, velocity (n·d each), target (shared), speed,
    # errors and the plant's inputs/angles (about 8 per agent), the raw state and inputs
    per = 3 * n * d + 8 * n + n_f * (S + U)
    if record_eigenvalues is None:
        record_eigenvalues = batch == 1
    if record_eigenvalues and d * n_f <= _MAX_EIG:
        per += d * n_f
    record = 8 * records * (per * batch + n * d)
    return RunCost(
        steps=steps,
        agent_steps=float(steps) * n * batch,
        records=records,
        record_bytes=int(record),
        peak_bytes=int(3 * record),
    )


def dense_design_bytes(n: int, d: int) -> int:
    """Memory of the dense stress SDP for ``n`` agents: a few (n·d)² and n² float matrices."""
    return int(8 * 6 * (n * max(d, 1)) ** 2)


@dataclass(frozen=True)
class Limits:
    """Limits a run is checked against before it starts (the ``[limits]`` table).

    Parameters
    ----------
    max_agent_steps : float
        Largest steps × agents × runs (10⁹: about 5-20 minutes of compiled loop here).
    max_record_bytes : float
        Largest result record [bytes] (2 GiB).
    max_design_agents : int
        Largest formation whose stresses are designed by the dense SDP (2000).
    """

    max_agent_steps: float = 1e9
    max_record_bytes: float = 2 * 2**30
    max_design_agents: int = 2000

    def __post_init__(self) -> None:
        for name in ("max_agent_steps", "max_record_bytes"):
            val = check_number(getattr(self, name), f"limits.{name}", gt=0, error=ResourceError)
            object.__setattr__(self, name, val)
        check_int(self.max_design_agents, "limits.max_design_agents", ge=1, error=ResourceError)


DEFAULT_LIMITS = Limits()


def check_cost(cost: RunCost, limits: Limits = DEFAULT_LIMITS) -> None:
    """Raise :class:`ResourceError` if ``cost`` exceeds ``limits`` (the message says how on)."""
    if cost.agent_steps > limits.max_agent_steps:
        raise ResourceError(
            f"the run needs {cost.steps:.3g} steps, {cost.agent_steps:.3g} agent-steps, above "
            f"limits.max_agent_steps = {limits.max_agent_steps:.3g}: shorten sim.t_end, "
            "enlarge sim.dt, raise limits.max_agent_steps or pass --force",
            key="sim.t_end",
        )
    if cost.record_bytes > limits.max_record_bytes:
        raise ResourceError(
            f"the run's record needs {format_bytes(cost.record_bytes)} ({cost.records} "
            f"samples), above limits.max_record_bytes = {format_bytes(limits.max_record_bytes)}: "
            "use a coarser sim.record_interval, a shorter sim.t_end, raise "
            "limits.max_record_bytes or pass --force",
            key="sim.record_interval",
        )


def check_memory(cost: RunCost) -> None:
    """Raise :class:`ResourceError` if the record cannot fit in this machine's memory."""
    mem = physical_memory()
    if cost.peak_bytes > mem:
        raise ResourceError(
            f"the record needs about {format_bytes(cost.peak_bytes)} of memory ({cost.records} "
            f"samples), more than this machine's {format_bytes(mem)}: use a coarser "
            "sim.record_interval or a shorter sim.t_end",
            key="sim.record_interval",
        )
