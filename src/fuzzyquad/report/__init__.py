"""Report: figures drawn from saved or fresh results (the top layer with the CLI)."""

from .figures import plot_result, save_walk_figures
from .stability import plot_eigenvalues, plot_phase_plane, plot_zmp_support

__all__ = [
    "plot_result",
    "save_walk_figures",
    "plot_eigenvalues",
    "plot_phase_plane",
    "plot_zmp_support",
]
