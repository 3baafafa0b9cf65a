"""Estimator and control laws of the paper (compiled kernels) and their configuration."""

from .config import ControllerConfig

__all__ = ["ControllerConfig"]
