"""Analysis: the paper's PE condition, Theorem 1 rate bound, Proposition 1, run summaries."""

from .summary import formation_from_result, summarize
from .theory import PEResult, measured_decay_rate, pe_alpha, proposition1, rate_bound

__all__ = [
    "PEResult",
    "formation_from_result",
    "measured_decay_rate",
    "pe_alpha",
    "proposition1",
    "rate_bound",
    "summarize",
]
