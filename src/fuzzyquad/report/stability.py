"""Figures of the stability analysis: eigenvalues (Figs 12, 14, 16), phase planes (Fig 11),
ZMP with the support interval (Figs 13, 15). Each draws into a given matplotlib axes."""

from __future__ import annotations

import numpy as np

from .figures import _label, _plt, draw_zmp_band
from .paper import PAPER_EIGENVALUES

__all__ = ["plot_eigenvalues", "plot_phase_plane", "plot_zmp_support", "plot_push_by_phase"]


def _axes(ax, figsize=(6, 5)):
    if ax is not None:
        return ax
    return _plt().figure(figsize=figsize).subplots()


def plot_eigenvalues(
    eigenvalues, ax=None, *, paper: bool = True, label: str = "this model", title=None
):
    """Eigenvalues of the stride map's Jacobian in the complex plane with the unit circle
    (paper Figs 12, 14, 16); with ``paper`` the paper's nominal list beside them."""
    ax = _axes(ax)
    s = np.linspace(0, 2 * np.pi, 361)
    ax.plot(np.cos(s), np.sin(s), "k-", lw=0.8, label="unit circle")
    eig = np.asarray(eigenvalues, dtype=complex)
    if paper:
        ax.plot(
            PAPER_EIGENVALUES.real,
            PAPER_EIGENVALUES.imag,
            "s",
            mfc="none",
            color="tab:gray",
            ms=7,
            label="paper (Sect. 6, nominal)",
        )
    ax.plot(eig.real, eig.imag, "x", color="tab:blue", ms=8, mew=1.5, label=label)
    ax.set_aspect("equal")
    ax.set_xlim(-1.15, 1.15)
    ax.set_ylim(-1.15, 1.15)
    ax.axhline(0, color="k", lw=0.3)
    ax.axvline(0, color="k", lw=0.3)
    ax.set_xlabel("Re(lambda)")
    ax.set_ylabel("Im(lambda)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower left")
    ax.set_title(title or "Eigenvalues of the stride map (paper Fig. 12)", fontsize=10)
    return ax


def plot_phase_plane(result, angle: int, ax=None, *, transient: float | None = None):
    """Phase plane (theta_i, theta_i dot) of one angle (paper Fig. 11): the transient,
    up to ``transient`` s (default: the first gait cycle), dashed."""
    ax = _axes(ax)
    t = result.t
    th = result.q[:, 1 + angle]
    thd = result.qd[:, 1 + angle]
    if transient is None:
        g = result.params.get("gait", {})
        transient = 4 * (g.get("swing_time", 0.6) + g.get("support_time", 0.25))
    early = t <= transient
    ax.plot(
        th[early],
        thd[early],
        "--",
        color="tab:gray",
        lw=0.8,
        label=f"transient (t <= {transient:.2f} s)",
    )
    ax.plot(th[~early], thd[~early], "-", color="tab:blue", lw=0.8, label="periodic")
    ax.set_xlabel(f"theta{angle} (rad)")
    ax.set_ylabel(f"d theta{angle}/dt (rad/s)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(f"Phase plane of theta{angle}, {_label(result)} (paper Fig. 11)", fontsize=10)
    return ax


def plot_zmp_support(result, ax=None, *, window=None, title=None):
    """ZMP (centre of pressure and multibody formula) with the support interval (paper
    Figs 13, 15); ``window`` = (t0, t1) restricts the time shown."""
    ax = _axes(ax, figsize=(8, 4))
    t = result.t
    keep = np.ones(t.size, bool) if window is None else (t >= window[0]) & (t <= window[1])
    draw_zmp_band(ax, result, keep, label="ZMP (centre of pressure)")
    ax.plot(t[keep], result.zmp_multibody[keep], "--", lw=0.7, label="ZMP (multibody formula)")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("x (m)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(
        title or f"ZMP and support region, {_label(result)} {result.scenario} (paper Figs. 13, 15)",
        fontsize=10,
    )
    return ax


def plot_push_by_phase(margins: dict, fig=None, *, paper_levels=(200.0, 210.0)):
    """Push thresholds against the onset's gait phase: both controllers, both signs, a
    panel per robot and kind of push.

    ``margins``: ``{(preset, controller, kind): Margin.to_dict()}`` of push margins over
    phases (:func:`fuzzyquad.stability.margin`); each point's ``threshold`` is drawn
    against its ``phase``, the scenarios' sign solid, the opposite dotted, and a point
    that failed below its bisection's bracket ringed. ``paper_levels`` (the paper's
    surviving and failing torques) are drawn on the torque panels.
    """
    plt = _plt()
    presets = list(dict.fromkeys(k[0] for k in margins))
    kinds = list(dict.fromkeys(k[2] for k in margins))
    fig = fig or plt.figure(figsize=(6 * len(presets), 3.8 * len(kinds)))
    axes = np.atleast_2d(fig.subplots(len(kinds), len(presets), squeeze=False))
    styles = {"fuzzy": dict(color="C0", marker="o"), "backstepping": dict(color="C3", marker="s")}
    for row, kind in enumerate(kinds):
        for col, preset in enumerate(presets):
            ax = axes[row, col]
            for (p, ctrl, k), m in margins.items():
                if (p, k) != (preset, kind):
                    continue
                for sign, line in ((1.0, "-"), (-1.0, ":")):
                    pts = sorted(
                        (pt["phase"], pt["threshold"], pt["monotone"])
                        for pt in m["points"]
                        if pt["sign"] == sign
                    )
                    if not pts:
                        continue
                    ax.plot(
                        [x for x, _, _ in pts],
                        [y for _, y, _ in pts],
                        line,
                        ms=4,
                        label=f"{ctrl}, {'the scenarios' if sign > 0 else 'the opposite'} sign",
                        **styles.get(ctrl, {}),
                    )
                    odd = [(x, y) for x, y, mono in pts if not mono]
                    if odd:
                        ax.plot(*zip(*odd), "o", mfc="none", mec="k", ms=9)
            if kind == "torque":
                for level, ls in zip(paper_levels, ("--", "-.")):
                    ax.axhline(level, color="0.5", lw=0.8, ls=ls)
            ax.set_title(f"{preset}: {kind} push threshold by onset phase", fontsize=10)
            ax.set_xlabel("onset, fraction of the gait cycle after the settling cycles")
            ax.set_ylabel(
                "largest surviving " + ("torque (N m)" if kind == "torque" else "force (N)")
            )
            ax.grid(alpha=0.3)
    axes[0, -1].legend(fontsize=7)
    fig.tight_layout()
    return fig
