"""The paper's remaining figures, drawn from this model's runs (Figs 2, 3, 5, 9, 18, 19 and a
margin chart). Each draws into given axes (or a new figure) and returns it."""

from __future__ import annotations

import numpy as np

from ..model.kinematics import points
from ..model.layout import N_LINKS
from .figures import LEG_COLORS, _label, _plt, draw_zmp_band
from .paper import PAPER_MARGINS

__all__ = [
    "draw_robot",
    "plot_robot_phases",
    "plot_foot_path",
    "plot_memberships",
    "plot_angular_velocities",
    "plot_noise",
    "plot_baseline",
    "plot_margins",
]

_LEG_LINKS = {
    "A": ("rear_hip", 0),
    "B": ("rear_hip", 1),
    "C": ("front_hip", 2),
    "D": ("front_hip", 3),
}


def _axes(ax, figsize):
    return ax if ax is not None else _plt().figure(figsize=figsize).subplots()


def draw_robot(robot, q, ax, *, color=None, stance=None, alpha=1.0, lw=2.0):
    """The robot as a stick figure at ``q`` (legs coloured A, B, C, D; stance feet filled)."""
    p = points(robot, q)
    ax.plot(
        [p["rear_hip"][0], p["front_hip"][0]],
        [p["rear_hip"][1], p["front_hip"][1]],
        color=color or "tab:purple",
        lw=lw + 1,
        alpha=alpha,
        solid_capstyle="round",
    )
    for leg, (hip, m) in _LEG_LINKS.items():
        xs = [p[hip][0], p["knee"][m, 0], p["foot"][m, 0]]
        ys = [p[hip][1], p["knee"][m, 1], p["foot"][m, 1]]
        ax.plot(xs, ys, color=color or LEG_COLORS[leg], lw=lw, alpha=alpha, marker="o", ms=3)
        if stance is not None and stance[m]:
            ax.plot(
                p["foot"][m, 0],
                p["foot"][m, 1],
                "s",
                color=color or LEG_COLORS[leg],
                ms=6,
                alpha=alpha,
            )
    return ax


def plot_robot_phases(robot, result, fig=None):
    """Fig 2: the robot in a support phase, a swing and just after an impact (from a run)."""
    plt = _plt()
    fig = fig or plt.figure(figsize=(12, 4))
    axes = fig.subplots(1, 3, sharey=True)
    touch = result.events_of("touchdown")
    lift = result.events_of("liftoff")
    t_support = 0.1
    t_swing = lift[1]["time"] + 0.3 if len(lift) > 1 else result.t[-1] / 2
    t_impact = touch[1]["time"] + 1e-3 if len(touch) > 1 else result.t[-1]
    for ax, t, title in zip(
        axes,
        (t_support, t_swing, t_impact),
        ("a: support phase", "b: swing phase", "c: just after an impact"),
    ):
        k = min(int(np.searchsorted(result.t, t)), result.t.size - 1)
        draw_robot(robot, result.q[k], ax, stance=result.stance[k])
        ax.axhline(0, color="k", lw=1)
        ax.set_aspect("equal")
        ax.set_title(f"{title} (t = {result.t[k]:.3f} s)", fontsize=10)
        ax.set_xlabel("x (m)")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("y (m)")
    fig.suptitle("The robot in the three phases (paper Fig. 2)")
    fig.tight_layout()
    return fig


def plot_foot_path(plan, ax=None):
    """Fig 3: the planned path of a swing foot (eqs 16-21), from its foothold."""
    ax = _axes(ax, (7, 3.5))
    tau = np.linspace(0.0, plan.gait.swing_time, 200)
    x, y = plan.swing_foot(0.0, tau)[:2]
    ax.plot(x, y, lw=1.5, label="planned foot tip")
    k = int(np.argmax(y))
    ax.plot(x[k], y[k], "o", label=f"apex H_m = {y[k]:.3f} m at T_m = {tau[k]:.2f} s")
    ax.set_xlabel("x from the foothold (m)")
    ax.set_ylabel("y (m)")
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(
        f"Desired path of the foot tip, S_L = {plan.gait.step_length} m (paper Fig. 3)", fontsize=10
    )
    return ax


def plot_memberships(bank, angle=1, fig=None):
    """Fig 5 (missing in the paper): the input sets in use for one angle, and the outputs."""
    plt = _plt()
    fig = fig or plt.figure(figsize=(12, 3.5))
    axes = fig.subplots(1, 3)
    names = ("NB", "NM", "NS", "ZO", "PS", "PM", "PB")
    for ax, xmax, label in (
        (axes[0], bank.e_max[angle - 1], "e (rad)"),
        (axes[1], bank.edot_max[angle - 1], "e dot (rad/s)"),
    ):
        x = np.linspace(-1.3 * xmax, 1.3 * xmax, 400)
        mu = np.array([bank.memberships(v, xmax) for v in x])
        for j, name in enumerate(names):
            ax.plot(x, mu[:, j], lw=1.2, label=name)
        ax.set_xlabel(label)
        ax.set_ylabel("membership")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, ncol=4)
    for value, name in ((bank.y_small, "S"), (bank.y_big, "B")):
        axes[2].vlines(value, 0, 1, lw=3, label=f"{name} at {value:g}")
    axes[2].set_xlim(0, 1.05)
    axes[2].set_xlabel("output (times Table 4's maximum)")
    axes[2].legend(fontsize=8)
    axes[2].grid(alpha=0.3)
    fig.suptitle(f"Membership functions in use, theta{angle} (paper Fig. 5, not printed: ours)")
    fig.tight_layout()
    return fig


def plot_angular_velocities(result, fig=None):
    """Fig 9: the nine angular velocities."""
    plt = _plt()
    fig = fig or plt.figure(figsize=(10, 4))
    ax = fig.subplots()
    for i in range(N_LINKS):
        ax.plot(result.t, result.qd[:, 2 + i], lw=0.7, label=f"theta{i + 1}")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("rad/s")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=5)
    fig.suptitle(f"Angular velocities, {_label(result)} (paper Fig. 9)")
    fig.tight_layout()
    return fig


def plot_noise(result, fig=None):
    """Fig 18: theta1 tracking (a) and the ZMP with the support (b) under sensor noise."""
    plt = _plt()
    fig = fig or plt.figure(figsize=(10, 6))
    a, b = fig.subplots(2, 1, sharex=True)
    a.plot(result.t, result.theta_desired[:, 0], "k--", lw=1, label="desired")
    a.plot(result.t, result.q[:, 2], lw=0.8, label="theta1")
    a.set_ylabel("theta1 (rad)")
    a.legend(fontsize=8)
    a.grid(alpha=0.3)
    draw_zmp_band(b, result)
    b.set_xlabel("time (s)")
    b.set_ylabel("x (m)")
    b.legend(fontsize=8)
    b.grid(alpha=0.3)
    fig.suptitle(
        f"Sensor noise, {_label(result)}: status {result.status} at {result.t[-1]:.3f} s (paper Fig. 18)"
    )
    fig.tight_layout()
    return fig


def plot_baseline(results, fig=None):
    """Fig 19: the ZMP of fixed-gain backstepping under its three perturbations."""
    plt = _plt()
    results = list(results)
    fig = fig or plt.figure(figsize=(10, 2.6 * len(results)))
    axes = fig.subplots(len(results), 1, squeeze=False)[:, 0]
    for ax, r in zip(axes, results):
        draw_zmp_band(ax, r)
        ax.set_ylabel("x (m)")
        ax.set_title(f"{r.scenario}: {r.status} (ended {r.t[-1]:.2f} s)", fontsize=9)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[-1].set_xlabel("time (s)")
    fig.suptitle("Backstepping alone under perturbations (paper Fig. 19)")
    fig.tight_layout()
    return fig


def plot_margins(margins: dict, fig=None):
    """The margins of both controllers on each preset beside the paper's numbers.

    ``margins``: ``{(preset, controller): Margins.to_dict()}``.
    """
    plt = _plt()
    fig = fig or plt.figure(figsize=(12, 4))
    axes = fig.subplots(1, 3)
    keys = list(margins)
    for ax, kind in zip(axes, ("mass", "push", "noise")):
        labels, ours, colors = [], [], []
        for preset, ctrl in keys:
            m = margins[preset, ctrl][kind]
            labels.append(f"{ctrl}\n{preset}")
            ours.append(m["survived"] or 0.0)
            colors.append("tab:blue" if ctrl == "fuzzy" else "tab:orange")
        x = np.arange(len(labels))
        ax.bar(x, ours, color=colors, alpha=0.8, label="this model: survived")
        for i, (_preset, ctrl) in enumerate(keys):
            survived, failed = PAPER_MARGINS[ctrl][kind]
            for value, marker, text in (
                (survived, "^", "paper: survived"),
                (failed, "v", "paper: failed"),
            ):
                if value is not None:
                    ax.plot(i, value, marker, color="k", ms=8, label=text if i == 0 else None)
        ax.set_xticks(x)
        ax.set_xticklabels(labels, fontsize=7)
        ax.set_title(kind, fontsize=10)
        ax.set_yscale("log")
        ax.grid(alpha=0.3, axis="y")
    axes[0].legend(fontsize=7)
    fig.suptitle(
        "Margins: this model beside the paper (mass as a fraction, push in N m, noise level)"
    )
    fig.tight_layout()
    return fig
