"""Figures of runs, after the paper's Figs 6-8 (matplotlib, no screen needed)."""

from __future__ import annotations

import functools
from pathlib import Path

from .._files import write_atomic

__all__ = [
    "plot_result",
    "plot_tracking",
    "plot_gains",
    "plot_com",
    "plot_feet",
    "plot_zmp",
    "save_walk_figures",
]

LEG_COLORS = {"A": "tab:red", "B": "tab:green", "C": "tab:orange", "D": "tab:blue"}


def _plt():
    import matplotlib

    if matplotlib.get_backend().lower() not in ("agg", "module://matplotlib_inline.backend_inline"):
        try:
            matplotlib.use("Agg")
        except Exception:
            pass
    import matplotlib.pyplot as plt

    return plt


def _label(result):
    return {"fuzzy": "fuzzy-backstepping", "backstepping": "backstepping"}.get(
        result.controller, result.controller
    )


def plot_tracking(results, angles=(3, 4, 5, 6), fig=None):
    """Fig 7: actual and desired angles (rad) for the given angles (1..9)."""
    plt = _plt()
    results = list(results)
    fig = fig or plt.figure(figsize=(10, 2.2 * len(angles)))
    axes = fig.subplots(len(angles), 1, sharex=True, squeeze=False)[:, 0]
    for ax, i in zip(axes, angles):
        r0 = results[0]
        ax.plot(r0.t, r0.theta_desired[:, i - 1], "k--", lw=1.2, label="desired")
        for r in results:
            ax.plot(r.t, r.q[:, 1 + i], lw=0.9, label=_label(r))
        ax.set_ylabel(f"theta{i} (rad)")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("time (s)")
    fig.suptitle("Tracking of the desired angles (paper Fig. 7)")
    fig.tight_layout()
    return fig


def plot_gains(results, angle=8, fig=None):
    """Fig 6: k1 and k2 of one angle (default 8: the right front leg's shank, k18 and k28)."""
    plt = _plt()
    fig = fig or plt.figure(figsize=(10, 5))
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    for r in results:
        ax1.plot(r.t, r.k1[:, angle - 1], lw=0.9, label=_label(r))
        ax2.plot(r.t, r.k2[:, angle - 1], lw=0.9, label=_label(r))
    ax1.set_ylabel(f"k1{angle}")
    ax2.set_ylabel(f"k2{angle}")
    ax2.set_xlabel("time (s)")
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3)
    ax1.legend(fontsize=8)
    fig.suptitle(f"Backstepping gains of theta{angle} (paper Fig. 6)")
    fig.tight_layout()
    return fig


def plot_com(results, fig=None):
    """Fig 8a: horizontal position of the CoM."""
    plt = _plt()
    fig = fig or plt.figure(figsize=(8, 4))
    ax = fig.subplots()
    for r in results:
        ax.plot(r.t, r.center_of_mass()[:, 0], lw=1.0, label=_label(r))
    ax.set_xlabel("time (s)")
    ax.set_ylabel("x_CoM (m)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.suptitle("Horizontal position of the CoM (paper Fig. 8a)")
    fig.tight_layout()
    return fig


def plot_feet(result, fig=None):
    """Fig 8b: x of the four feet."""
    plt = _plt()
    fig = fig or plt.figure(figsize=(8, 4))
    ax = fig.subplots()
    for m, leg in enumerate("ABCD"):
        ax.plot(result.t, result.feet[:, m, 0], color=LEG_COLORS[leg], lw=1.0, label=f"foot {leg}")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("x (m)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, ncol=4)
    fig.suptitle(f"Displacement of the feet along x, {_label(result)} (paper Fig. 8b)")
    fig.tight_layout()
    return fig


def draw_zmp_band(ax, result, keep=slice(None), label="ZMP"):
    """The support interval as a band and the ZMP (centre of pressure) over it."""
    t = result.t[keep]
    ax.fill_between(
        t,
        result.support[keep, 0],
        result.support[keep, 1],
        color="tab:red",
        alpha=0.15,
        label="support interval",
    )
    ax.plot(t, result.zmp[keep], lw=0.9, label=label)


def plot_zmp(result, fig=None):
    """ZMP (centre of pressure) and the support interval (paper Figs 13, 15, 18b, 19)."""
    plt = _plt()
    fig = fig or plt.figure(figsize=(8, 4))
    ax = fig.subplots()
    draw_zmp_band(ax, result)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("x (m)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.suptitle(f"ZMP and support region, {_label(result)}")
    fig.tight_layout()
    return fig


_VIEWS = {
    "tracking": lambda r, fig: plot_tracking([r], fig=fig),
    "gains": lambda r, fig: plot_gains([r], fig=fig),
    "com": lambda r, fig: plot_com([r], fig=fig),
    "feet": plot_feet,
    "zmp": plot_zmp,
}


def plot_result(result, what: str = "tracking", ax=None):
    """One view of a result: ``tracking``, ``gains``, ``com``, ``feet`` or ``zmp``."""
    if what not in _VIEWS:
        from ..errors import InputError

        raise InputError(f"what: expected one of {', '.join(_VIEWS)}, got {what!r}")
    fig = ax.figure if ax is not None else None
    return _VIEWS[what](result, fig)


def save_walk_figures(results, folder, prefix: str = "") -> list[Path]:
    """Write Figs 6, 7, 8a, 8b (and the ZMP) for a set of runs of the same scenario as PNG.

    File names start with ``prefix`` (e.g. the scenario and an underscore), so that
    the figures of several scenarios can share a folder.
    """
    plt = _plt()
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    results = list(results)
    out = []
    figs = [
        ("fig7_tracking.png", plot_tracking(results)),
        ("fig6_gains_k18_k28.png", plot_gains(results)),
        ("fig8a_com_x.png", plot_com(results)),
        ("fig8b_feet_x.png", plot_feet(results[0])),
    ]
    figs += [(f"zmp_{r.controller}.png", plot_zmp(r)) for r in results]
    for name, fig in figs:
        path = folder / f"{prefix}{name}"
        write_atomic(path, functools.partial(fig.savefig, format="png", dpi=110))
        plt.close(fig)
        out.append(path)
    return out
