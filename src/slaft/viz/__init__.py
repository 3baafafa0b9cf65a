"""Matplotlib figures of a SLAFT result Dataset, after Section 4 (Simulation) of the paper.

All functions build a :class:`matplotlib.figure.Figure` without pyplot (no global state, no
display) and accept a Dataset from :func:`slaft.sim.simulate` or one read back from NetCDF.
"""

from .figures import (
    ERROR_FLOOR,
    plot_eigenvalues,
    plot_errors,
    plot_inputs,
    plot_topology,
    plot_trajectories,
    save_figures,
)

__all__ = [
    "ERROR_FLOOR",
    "plot_eigenvalues",
    "plot_errors",
    "plot_inputs",
    "plot_topology",
    "plot_trajectories",
    "save_figures",
]
