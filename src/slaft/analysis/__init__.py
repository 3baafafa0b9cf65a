"""Analysis: the paper's PE condition, Theorem 1 rate bound, Proposition 1, run summaries."""

from .theory import PEResult, measured_decay_rate, pe_alpha, proposition1, rate_bound

__all__ = ["PEResult", "measured_decay_rate", "pe_alpha", "proposition1", "rate_bound"]
