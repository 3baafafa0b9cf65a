"""Analysis: the paper's PE condition, Theorem 1 rate bound, Proposition 1, a-priori checks of
a closed loop, run summaries."""

from .checks import ADVISORY_CHECKS, closed_loop_checks
from .summary import formation_from_result, summarize
from .theory import PEResult, measured_decay_rate, pe_alpha, proposition1, rate_bound

__all__ = [
    "ADVISORY_CHECKS",
    "PEResult",
    "closed_loop_checks",
    "formation_from_result",
    "measured_decay_rate",
    "pe_alpha",
    "proposition1",
    "rate_bound",
    "summarize",
]
