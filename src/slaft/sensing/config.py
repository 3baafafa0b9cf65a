"""Settings of sampled sensing (``[sensing]``) and communication (``[communication]``).

One definition per setting: the default, the range check and the description of every key
live here (pydantic models, composed into the scenario schema); the checks that need the
step ``sim.dt`` (periods and latencies that must be multiples of it) are made by
:meth:`SensingConfig.timing` / :meth:`CommunicationConfig.timing`, which name the key too.
The semantics are those of docs/sensing.md.

Examples
--------
>>> s = SensingConfig(rate_hz=10.0, noise_deg=1.0, latency_s=0.1)
>>> s.timing(0.005)
SampleTiming(period_steps=20, latency_steps=20, depth=2)
>>> from pydantic import ValidationError
>>> try:
...     SensingConfig(noise_deg=1.0)
... except ValidationError as exc:
...     print(exc.errors()[0]["loc"], exc.errors()[0]["msg"][:44])
('noise_deg',) sensing.noise_deg = 1 needs sensing.rate_hz
"""

from __future__ import annotations

from typing import Literal, NamedTuple

from pydantic import BaseModel, Field, model_validator

from .._config import ConfigModel, keyed_error
from ..errors import SimulationError

__all__ = ["CommunicationConfig", "SampleTiming", "SensingConfig", "instants", "steps_of"]


class SampleTiming(NamedTuple):
    """Sampling in steps of ``sim.dt``: samples every ``period_steps`` steps, available
    ``latency_steps`` steps later; ``depth`` samples are pending at most (ring buffer)."""

    period_steps: int
    latency_steps: int
    depth: int


def steps_of(value: float, dt: float, key: str, what: str) -> int:
    """``value`` / ``dt`` as an integer, or a :class:`SimulationError` naming ``key``.

    >>> steps_of(0.1, 0.005, "sensing.latency_s", "latency")
    20
    >>> steps_of(0.0123, 0.005, "sensing.latency_s", "latency")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    slaft.errors.SimulationError: sensing.latency_s: latency 0.0123 s is not a multiple of ...
    """
    k = round(value / dt)
    if abs(k * dt - value) > 1e-9 * max(1.0, abs(value)):
        raise SimulationError(
            f"{key}: {what} {value:g} s is not a multiple of sim.dt = {dt:g} s", key=key
        )
    return int(k)


def instants(s_first: int, s_last: int, period_steps: int) -> tuple[int, int]:
    """Sample instants k with s_first ≤ k·period ≤ s_last: (first k, how many).

    >>> instants(0, 24, 10), instants(25, 29, 10), instants(25, 30, 10)
    ((0, 3), (3, 0), (3, 1))
    """
    k0 = -(-s_first // period_steps)
    return k0, max(0, s_last // period_steps - k0 + 1)


def _timing(table: str, rate_hz: float | None, latency_s: float, dt: float) -> SampleTiming:
    if rate_hz is None:  # every step (the validators allow no latency then)
        return SampleTiming(1, 0, 1)
    n_per = steps_of(1.0 / rate_hz, dt, f"{table}.rate_hz", "the sample period 1/rate_hz =")
    if n_per < 1:
        raise SimulationError(
            f"{table}.rate_hz: the sample period 1/rate_hz = {1 / rate_hz:g} s is shorter "
            f"than sim.dt = {dt:g} s",
            key=f"{table}.rate_hz",
        )
    n_lat = steps_of(latency_s, dt, f"{table}.latency_s", "latency")
    return SampleTiming(n_per, n_lat, n_lat // n_per + 1)


def _needs_rate(model: BaseModel, table: str, keys: tuple[str, ...], why: str) -> None:
    """A keyed validation error for the first key set away from its default without a rate."""
    for key in keys:
        val = getattr(model, key)
        if val != type(model).model_fields[key].default:
            shown = f'"{val}"' if isinstance(val, str) else f"{val:g}"
            msg = f"{table}.{key} = {shown} needs {table}.rate_hz ({why})"
            raise keyed_error(model, key, "needs_rate", msg)


class SensingConfig(ConfigModel):
    """``[sensing]``: sampled bearing sensing (absent: the paper's ideal sensing).

    Bearings of the true positions are sampled every 1/``rate_hz`` s, gated by range and field
    of view, perturbed by tangent-plane noise and outliers, dropped independently or in bursts
    (Gilbert–Elliott), delayed by ``latency_s`` and held (docs/sensing.md).
    """

    rate_hz: float | None = Field(
        default=None,
        gt=0,
        description="Bearing samples per second; the period 1/rate_hz must be a multiple of "
        "sim.dt. Required by every other key. Default: none (a sample at every step; without a "
        "[sensing] table sensing is ideal and continuous).",
    )
    noise_deg: float = Field(
        default=0.0,
        ge=0,
        description="Standard deviation σ of the tangent-plane Gaussian bearing noise [deg]. "
        "Default: 0.",
    )
    outlier_probability: float = Field(
        default=0.0,
        ge=0,
        lt=1,
        description="Probability that a sample's noise angle is replaced by ±outlier_deg [1]. "
        "Default: 0.",
    )
    outlier_deg: float = Field(
        default=0.0, ge=0, le=180, description="Angle of an outlier [deg]. Default: 0."
    )
    latency_s: float = Field(
        default=0.0,
        ge=0,
        description="Delay from a sample to its use by the estimator [s], a multiple of "
        "sim.dt. Default: 0.",
    )
    fov_deg: float = Field(
        default=360.0,
        gt=0,
        le=360,
        description="Full cone angle of the field of view around the heading [deg] in (0, "
        "360]; 360 sees all around. Default: 360.",
    )
    max_range: float | None = Field(
        default=None,
        gt=0,
        description="Neighbours farther than this are not measured [m]. Default: no limit.",
    )
    dropout: float = Field(
        default=0.0,
        ge=0,
        lt=1,
        description="Probability that a bearing sample is lost, in [0, 1). Default: 0.",
    )
    burst_length: float = Field(
        default=1.0,
        ge=1,
        description="Mean length of a loss burst in samples (≥ 1; 1 = independent losses, > 1 "
        "a Gilbert–Elliott chain per directed edge). Default: 1.",
    )
    velocity_noise: float = Field(
        default=0.0,
        ge=0,
        description="Standard deviation of the noise on the own velocity used by the "
        "estimator, per axis, drawn at the sensing rate and held [m/s]. Default: 0.",
    )

    @model_validator(mode="after")
    def _consistent(self) -> SensingConfig:
        if self.rate_hz is None:
            _needs_rate(
                self,
                "sensing",
                tuple(k for k in type(self).model_fields if k != "rate_hz"),
                "sampled sensing; white noise in continuous time is not a measurement model",
            )
        p, L = self.dropout, self.burst_length
        if L > 1 and p > 0 and p > L / (1 + L):
            raise keyed_error(
                self,
                "dropout",
                "burst",
                f"sensing.dropout = {p:g} cannot be reached with burst_length = {L:g}: the "
                f"Gilbert–Elliott chain needs dropout ≤ L/(1+L) = {L / (1 + L):.4g}",
            )
        return self

    def timing(self, dt: float) -> SampleTiming:
        """Period, latency and buffer depth in steps of ``dt`` (keyed errors otherwise);
        without ``rate_hz`` a sample at every step."""
        return _timing("sensing", self.rate_hz, self.latency_s, dt)


class CommunicationConfig(ConfigModel):
    """``[communication]``: sampled, delayed, lossy messages (absent: ideal communication).

    A follower uses of each neighbour j (its estimate p̂_j, a leader's position p_j, and the
    velocity ṗ_j) the latest message that has arrived (docs/sensing.md).
    """

    rate_hz: float | None = Field(
        default=None,
        gt=0,
        description="Messages per second from every agent; the period 1/rate_hz must be a "
        "multiple of sim.dt. Required by every other key. Default: none (a message at every "
        "step; without a [communication] table communication is ideal).",
    )
    latency_s: float = Field(
        default=0.0,
        ge=0,
        description="Delay from sending a message to its arrival [s], a multiple of sim.dt. "
        "Default: 0.",
    )
    dropout: float = Field(
        default=0.0,
        ge=0,
        lt=1,
        description="Probability that a message is lost on one link, in [0, 1). Default: 0.",
    )
    compensation: Literal["none", "extrapolate"] = Field(
        default="none",
        description='"none": use the last received value as it is; "extrapolate": propagate '
        "it by the sender's velocity over the message's age, p̂_j + (t - t_msg) ṗ_j. "
        'Default: "none".',
    )

    @model_validator(mode="after")
    def _consistent(self) -> CommunicationConfig:
        if self.rate_hz is None:
            _needs_rate(
                self, "communication", ("latency_s", "dropout", "compensation"), "sampled messages"
            )
        return self

    def timing(self, dt: float) -> SampleTiming:
        """Period, latency and buffer depth in steps of ``dt`` (keyed errors otherwise);
        without ``rate_hz`` a message at every step."""
        return _timing("communication", self.rate_hz, self.latency_s, dt)
