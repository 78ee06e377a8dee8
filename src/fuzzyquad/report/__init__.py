"""Report: figures drawn from saved or fresh results (the top layer with the CLI)."""

from .figures import plot_result, save_walk_figures

__all__ = ["plot_result", "save_walk_figures"]
