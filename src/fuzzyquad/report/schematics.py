"""The paper's Figs 1 and 4 drawn from this package: the robot with its coordinates and
angle conventions, and the block diagram of the controller as the compiled loop runs it.

:func:`plot_robot_schematic` (Fig 1) places every link, joint and foot where the model's
forward kinematics (:func:`fuzzyquad.model.points`) puts it at a pose, and draws each
angle th1..th9 as an arc from its zero reference to its link, sweeping the pose's own
value in the angle's positive sense. :func:`plot_block_diagram` (Fig 4) draws the signal
flow of one control sample, each block naming the functions that implement it
(:data:`BLOCK_CODE`), each edge the signals it carries.

Every drawn element that carries a number or a name has a ``gid`` starting with ``fq:``;
:func:`drawing_data` reads them back from a figure (data coordinates and strings, no
pixels), :func:`save_schematics` writes them into the PNG as a text chunk, so that a test
can compare a committed figure with a fresh drawing without comparing image bytes (which
differ between matplotlib releases).
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from .._files import write_atomic
from ..model.kinematics import points
from ..model.layout import ANGLE_SIGN, BODY_Q, LEG_LINKS, LEGS, N_LEGS
from .figures import LEG_COLORS, _plt

__all__ = [
    "ANGLE_CONVENTIONS",
    "BLOCKS",
    "BLOCK_CODE",
    "Block",
    "Edge",
    "AngleConvention",
    "schematic_pose",
    "plot_robot_schematic",
    "block_diagram",
    "plot_block_diagram",
    "drawing_data",
    "read_drawing_data",
    "save_drawing",
    "save_schematics",
]

#: The PNG text chunk that holds :func:`drawing_data`.
DRAWING_KEY = "fuzzyquad:drawing"
#: Bumped when the digest's layout changes (a committed figure then needs regenerating).
DRAWING_FORMAT = 1

LEG_NAMES = {"A": "rear left", "B": "rear right", "C": "front left", "D": "front right"}


# ----------------------------------------------------------------------------- Fig 1
class AngleConvention(NamedTuple):
    """Where and how one of the paper's angles th1..th9 is measured.

    The angle is the signed rotation, in the sense ``sense`` (+1 counter-clockwise, -1
    clockwise), from the zero reference ``reference`` (a unit vector) at the joint
    ``vertex`` to the link, which runs from ``vertex`` to ``end``. Points are named as in
    :func:`fuzzyquad.model.points`: ``("knee", 1)`` is leg B's knee.
    """

    angle: int  # 1..9
    link: int  # 1..9, the link the angle belongs to (the paper numbers them alike)
    leg: str  # "A".."D", or "body"
    part: str  # "thigh", "shank" or "body"
    vertex: tuple
    end: tuple
    reference: tuple[float, float]
    sense: float


def _conventions() -> tuple[AngleConvention, ...]:
    """From the model's layout: legs B, C, D are written from the hip down, each link's
    angle measured at its upper joint from straight down (counter-clockwise); leg A is
    written from the foot up (knee = foot + l1 (sin th1, cos th1)), each link's angle
    measured at its lower joint from straight up, clockwise; the body's from +x at the
    rear hip, counter-clockwise."""
    out = []
    for m, leg in enumerate(LEGS):
        thigh, shank, front = LEG_LINKS[leg]
        hip: tuple = ("front_hip",) if front else ("rear_hip",)
        knee: tuple = ("knee", m)
        foot: tuple = ("foot", m)
        sense = float(ANGLE_SIGN[thigh])
        for link, part, upper, lower in ((thigh, "thigh", hip, knee), (shank, "shank", knee, foot)):
            if sense < 0:  # the paper's foot-up chain: vertex at the lower joint, zero up
                vertex, end, ref = lower, upper, (0.0, 1.0)
            else:
                vertex, end, ref = upper, lower, (0.0, -1.0)
            out.append(AngleConvention(link + 1, link + 1, leg, part, vertex, end, ref, sense))
    out.append(
        AngleConvention(9, 9, "body", "body", ("rear_hip",), ("front_hip",), (1.0, 0.0), 1.0)
    )
    return tuple(sorted(out))


#: The nine angles' conventions, th1..th9 in order.
ANGLE_CONVENTIONS = _conventions()


def _point(p: dict, name: tuple) -> np.ndarray:
    return np.asarray(p[name[0]] if len(name) == 1 else p[name[0]][name[1]], dtype=float)


def schematic_pose(config="paper", pitch: float = 0.1) -> np.ndarray:
    """The pose Fig 1 shows: the gait's start, its feet where the gait puts them, with
    the body pitched by ``pitch`` so that th9 is not zero.

    Parameters
    ----------
    config : Config or str
        A configuration or a preset name.
    pitch : float
        The body angle th9, rad (counter-clockwise: front up). The gait itself keeps the
        body level; 0 gives the gait's exact starting pose.

    Returns
    -------
    q : ndarray (11,)
        All four feet on the ground (y = 0), each at the gait's offset from its hip.
    """
    from ..config import load_config
    from ..control import GaitPlan
    from ..model import standing_pose

    cfg = load_config(config) if isinstance(config, str) else config
    q0, _ = GaitPlan(cfg.robot, cfg.gait).initial_state()
    p = points(cfg.robot, q0)
    hips = [p["front_hip"] if LEG_LINKS[leg][2] else p["rear_hip"] for leg in LEGS]
    offsets = [p["foot"][m, 0] - hips[m][0] for m in range(N_LEGS)]
    return standing_pose(
        cfg.robot,
        float(q0[1]),
        rear_hip_x=float(q0[0]),
        pitch=float(pitch),
        foot_offsets=offsets,
        knee=cfg.gait.knee,
    )


def _num(x: float, spec: str = ".3f") -> str:
    """A number as the figures print it, with a true minus sign."""
    return format(x, spec).replace("-", "\N{MINUS SIGN}")


def _signed_deg(rad: float) -> str:
    return _num(math.degrees(rad), "+.1f") + "\N{DEGREE SIGN}"


# Per angle: the arc's radius (m) and where its label goes, as an offset from the arc's
# vertex (m) and an alignment: chosen for the paper's proportions so that no label
# covers a link or another label (the two thighs that share the front hip nest).
_ARC_STYLE = {
    1: (0.16, (-0.03, 0.15), "right"),
    2: (0.14, (-0.10, 0.04), "right"),
    3: (0.15, (-0.04, -0.13), "right"),
    4: (0.14, (0.05, -0.13), "left"),
    5: (0.14, (-0.06, -0.17), "right"),
    6: (0.11, (-0.04, -0.09), "right"),
    7: (0.20, (-0.04, -0.21), "right"),
    8: (0.14, (0.05, -0.13), "left"),
    9: (0.34, (0.36, 0.02), "left"),
}


def plot_robot_schematic(config="paper", q=None, fig=None):
    """Fig 1: the robot at a pose with its coordinates, angle conventions and feet.

    Parameters
    ----------
    config : Config or str
        A configuration or a preset name (the robot, and the gait for the default pose).
    q : array_like (11,), optional
        The pose; default :func:`schematic_pose` of ``config``.
    fig : Figure, optional
        Draw into this figure (default a new one).

    Returns
    -------
    Figure
        Links (``fq:link-<i>``), joints (``fq:joint-...``), feet and their labels
        (``fq:foot-<leg>``, ``fq:label-foot-<leg>``), the arcs of th1..th9 with their
        references and labels (``fq:arc-th<i>``, ``fq:ref-th<i>``, ``fq:label-th<i>``)
        and the rear hip's coordinates (``fq:dim-x_h``, ``fq:dim-y_h``).
    """
    from ..config import load_config
    from ..model.kinematics import as_state

    plt = _plt()
    cfg = load_config(config) if isinstance(config, str) else config
    robot = cfg.robot
    q = schematic_pose(cfg) if q is None else as_state(q, "q")
    p = points(robot, q)
    lengths = robot.links.length
    fig = fig or plt.figure(figsize=(14, 8.2))
    ax = fig.add_axes((0.02, 0.03, 0.64, 0.9))
    ax.set_aspect("equal")
    ax.axis("off")
    feet, knees = p["foot"], p["knee"]
    rear, front = p["rear_hip"], p["front_hip"]
    # ground and the world frame
    x_lo = min(feet[:, 0].min(), rear[0]) - 0.45
    x_hi = max(feet[:, 0].max(), front[0]) + 0.3
    ax.plot([x_lo, x_hi], [0, 0], color="k", lw=1.2)
    ax.fill_between([x_lo, x_hi], -0.035, 0, facecolor="none", edgecolor="0.5", hatch="///", lw=0)
    for d, name in (((0.18, 0), "x"), ((0, 0.18), "y")):
        ax.annotate(
            "",
            xy=d,
            xytext=(0, 0),
            arrowprops=dict(arrowstyle="-|>", color="k", lw=1.2, shrinkA=0, shrinkB=0),
        )
        ax.text(d[0] + 0.02 * (d[0] > 0), d[1] + 0.02 * (d[1] > 0), name, fontsize=11)
    ax.text(0.01, -0.08, "O", fontsize=10)
    # links: the body, then each leg's thigh and shank (left legs solid, right ones dashed:
    # in the sagittal plane each pair of legs shares its hip)
    ax.plot(
        [rear[0], front[0]],
        [rear[1], front[1]],
        color="tab:purple",
        lw=6,
        solid_capstyle="round",
        gid="fq:link-9",
        zorder=2,
    )
    for m, leg in enumerate(LEGS):
        thigh, shank, is_front = LEG_LINKS[leg]
        hip = front if is_front else rear
        style = "-" if leg in "AC" else (0, (4, 2))
        for link, a, b in ((thigh, hip, knees[m]), (shank, knees[m], feet[m])):
            ax.plot(
                [a[0], b[0]],
                [a[1], b[1]],
                color=LEG_COLORS[leg],
                lw=3.5,
                ls=style,
                gid=f"fq:link-{link + 1}",
                zorder=3,
            )
    # link numbers beside each link, 0.6 of the way from the arc's vertex (clear of the
    # arc), on the side away from the leg that shares its hip
    for c in ANGLE_CONVENTIONS:
        a, b = _point(p, c.vertex), _point(p, c.end)
        u = (b - a) / np.linalg.norm(b - a)
        along = 0.72 if c.leg == "body" else 0.6
        left = np.array([-u[1], u[0]])  # to the left of the direction vertex -> end
        if c.leg == "body":
            normal = left
        else:  # world left (-x) for A and C, right (+x) for B and D
            normal = left if (left[0] < 0) == (c.leg in "AC") else -left
        ax.annotate(
            str(c.link),
            xy=a + along * (b - a),
            xytext=tuple(13 * normal),
            textcoords="offset points",
            ha="center",
            va="center",
            fontsize=8,
            bbox=dict(boxstyle="circle,pad=0.15", fc="white", ec="0.4", lw=0.6),
            gid=f"fq:label-link-{c.link}",
            zorder=6,
        )
    # joints: the motors at the hips and knees
    for name, xy in (("rear_hip", rear), ("front_hip", front)):
        ax.plot(*xy, "o", ms=11, mfc="white", mec="k", mew=1.5, gid=f"fq:joint-{name}", zorder=5)
    for m, leg in enumerate(LEGS):
        ax.plot(
            *knees[m],
            "o",
            ms=8,
            mfc="white",
            mec=LEG_COLORS[leg],
            mew=1.5,
            gid=f"fq:joint-knee-{leg}",
            zorder=5,
        )
    # feet A-D at the model's foot positions
    for m, leg in enumerate(LEGS):
        ax.plot(*feet[m], "v", ms=9, color=LEG_COLORS[leg], gid=f"fq:foot-{leg}", zorder=5)
        ax.annotate(
            leg,
            xy=feet[m],
            xytext=(-9 if leg in "AC" else 9, -17),
            textcoords="offset points",
            ha="center",
            va="center",
            fontsize=13,
            fontweight="bold",
            color=LEG_COLORS[leg],
            gid=f"fq:label-foot-{leg}",
        )
    # the angles: reference (dashed), arc from it to the link, arrow at the link
    for c in ANGLE_CONVENTIONS:
        theta = float(q[1 + c.angle])
        vertex = _point(p, c.vertex)
        radius, offset, ha = _ARC_STYLE[c.angle]
        color = "tab:purple" if c.leg == "body" else LEG_COLORS[c.leg]
        ref = np.asarray(c.reference)
        ax.plot(
            [vertex[0], vertex[0] + (radius + 0.05) * ref[0]],
            [vertex[1], vertex[1] + (radius + 0.05) * ref[1]],
            color="0.35",
            lw=0.9,
            ls=(0, (3, 2)),
            gid=f"fq:ref-th{c.angle}",
            zorder=4,
        )
        phi0 = math.atan2(ref[1], ref[0])
        phi = phi0 + c.sense * theta * np.linspace(0.0, 1.0, max(8, int(abs(theta) * 60)))
        xs, ys = vertex[0] + radius * np.cos(phi), vertex[1] + radius * np.sin(phi)
        ax.plot(xs, ys, color=color, lw=1.3, gid=f"fq:arc-th{c.angle}", zorder=4)
        ax.annotate(
            "",
            xy=(xs[-1], ys[-1]),
            xytext=(xs[-2], ys[-2]),
            arrowprops=dict(arrowstyle="-|>", color=color, lw=1.0, shrinkA=0, shrinkB=0),
            zorder=4,
        )
        at = vertex + np.asarray(offset)
        ax.text(
            *at,
            f"$\\theta_{c.angle}$ = {_signed_deg(theta)}",
            fontsize=10,
            ha=ha,
            va="center",
            color=color,
            gid=f"fq:label-th{c.angle}",
            bbox=dict(boxstyle="round,pad=0.1", fc="white", ec="none", alpha=0.85),
            zorder=7,
        )
    # the rear hip's coordinates (x_h, y_h) and the body's length to the front hip
    x_dim = x_lo + 0.12
    ax.annotate(
        "",
        xy=(x_dim, rear[1]),
        xytext=(x_dim, 0.0),
        arrowprops=dict(arrowstyle="<|-|>", color="0.2", lw=0.9, shrinkA=0, shrinkB=0),
    )
    ax.plot([x_dim, x_dim], [0.0, rear[1]], alpha=0.0, gid="fq:dim-y_h")
    ax.text(
        x_dim - 0.03,
        0.5 * rear[1],
        f"$y_h$ = {_num(rear[1])} m",
        rotation=90,
        ha="right",
        va="center",
    )
    ax.plot([x_dim - 0.03, rear[0]], [rear[1], rear[1]], color="0.5", lw=0.6, ls=":")
    y_dim = rear[1] + 0.2
    ax.annotate(
        "",
        xy=(rear[0], y_dim),
        xytext=(0.0, y_dim),
        arrowprops=dict(arrowstyle="<|-|>", color="0.2", lw=0.9, shrinkA=0, shrinkB=0),
    )
    ax.plot([0.0, rear[0]], [y_dim, y_dim], alpha=0.0, gid="fq:dim-x_h")
    ax.plot([0.0, 0.0], [0.0, y_dim + 0.03], color="0.5", lw=0.6, ls=":")
    ax.plot([rear[0], rear[0]], [rear[1], y_dim + 0.03], color="0.5", lw=0.6, ls=":")
    ax.text(
        0.5 * rear[0],
        y_dim + 0.03,
        f"$x_h$ = {_num(rear[0])} m",
        ha="center",
        va="bottom",
        fontsize=10,
    )
    ax.annotate(
        f"rear hip $(x_h, y_h)$\n= ({_num(rear[0])}, {_num(rear[1])}) m\nlegs A, B",
        xy=rear,
        xytext=(-95, 28),
        textcoords="offset points",
        ha="center",
        fontsize=9,
        arrowprops=dict(arrowstyle="-", color="0.4", lw=0.6),
        gid="fq:label-rear_hip",
    )
    ax.annotate(
        "front hip = rear hip\n"
        f"+ $l_9$ (cos $\\theta_9$, sin $\\theta_9$), $l_9$ = {lengths[8]:g} m\n"
        f"= ({_num(front[0])}, {_num(front[1])}) m; legs C, D",
        xy=front,
        xytext=(25, 42),
        textcoords="offset points",
        ha="left",
        fontsize=9,
        arrowprops=dict(arrowstyle="-", color="0.4", lw=0.6),
        gid="fq:label-front_hip",
    )
    ax.set_xlim(x_lo - 0.05, x_hi + 0.25)
    ax.set_ylim(-0.18, max(rear[1], front[1]) + 0.38)
    ax.set_title(
        f"The robot at the gait's starting stance ({robot.name} preset), "
        f"body pitched by {math.degrees(float(q[BODY_Q])):.1f}\N{DEGREE SIGN}",
        fontsize=11,
    )
    _conventions_panel(fig, robot)
    return fig


def _conventions_panel(fig, robot) -> None:
    """The text beside the drawing: coordinates, the angle conventions, the legs."""
    L = robot.links.length
    legs = []
    for leg in LEGS:
        thigh, shank, front = LEG_LINKS[leg]
        legs.append(
            f"{leg}  {LEG_NAMES[leg]}: thigh {thigh + 1} ({L[thigh]:g} m), "
            f"shank {shank + 1} ({L[shank]:g} m), {'front' if front else 'rear'} hip"
        )
    text = [
        ("Generalized coordinates (11)", True),
        ("q = (x_h, y_h, \u03b81 ... \u03b89): the rear hip's", False),
        ("position and nine absolute link angles", False),
        ("(each measured against the world, not", False),
        ("against its parent link).", False),
        ("", False),
        ("Zero and positive sense", True),
        ("Legs B, C, D: at the link's upper joint,", False),
        ("from straight down, counter-clockwise +.", False),
        ("Leg A (the paper writes it from the foot up):", False),
        ("at the link's lower joint, from straight up,", False),
        ("clockwise +.", False),
        ("Body \u03b89: at the rear hip, from +x,", False),
        ("counter-clockwise + (front up).", False),
        ("All angles 0: four straight vertical legs", False),
        ("and a level body.", False),
        ("", False),
        ("Legs (feet A-D on the ground, triangles)", True),
        *((s, False) for s in legs),
        ("", False),
        ("Motors (circles): a hip and a knee per leg, 8,", True),
        ("on relative angles r = S q (child minus parent,", False),
        ("counter-clockwise), e.g. knee B = \u03b84 \u2212 \u03b83,", False),
        ("hip A = \u2212\u03b82 \u2212 \u03b89.", False),
        ("", False),
        ("Arcs: from the dashed zero reference to the", False),
        ("link, the pose's value of each angle.", False),
    ]
    y = 0.9
    for line, bold in text:
        fig.text(0.67, y, line, fontsize=9.5, fontweight="bold" if bold else "normal", va="top")
        y -= 0.028


# ----------------------------------------------------------------------------- Fig 4
class Block(NamedTuple):
    """One block of the diagram: what it computes and where (``code``: names relative
    to the package, ``"control.fuzzy.fuzzy_gains_k"``, each importable)."""

    name: str
    title: str
    lines: tuple[str, ...]
    code: tuple[str, ...]
    center: tuple[float, float]
    size: tuple[float, float]
    kind: str  # "controller", "plant", "sensing" or "source"


class Edge(NamedTuple):
    """A signal from one block to another: ``path`` runs from a point on the source's
    boundary through ``path[1:-1]`` to a point on the target's."""

    source: str
    target: str
    signal: str
    path: tuple[tuple[float, float], ...]
    event: bool = False  # True: passed at touchdowns only, not every sample


#: The functions each block names, by block (the loop of one control sample).
BLOCK_CODE = {
    "planner": ("control.gait.desired_k", "model.ik.leg_motion_k"),
    "errors": ("control.backstepping.desired_acceleration_k",),
    "fuzzy": ("control.fuzzy.fuzzy_gains_k",),
    "backstepping": ("control.backstepping.desired_acceleration_k",),
    "inverse_dynamics": (
        "control.backstepping.fit_accelerations_k",
        "control.backstepping.minimum_norm_voltages_k",
    ),
    "qp": ("control.backstepping.internal_forces_k", "control.qp.min_norm_qp_k"),
    "hold": ("sim.loop.run_segment_k",),
    "motors": ("model.dynamics.applied_force_k",),
    "plant": (
        "model.dynamics.reduced_dynamics_k",
        "sim.loop.rkn4_step_k",
        "sim.loop.touchdown_k",
        "model.dynamics.impact_k",
    ),
    "sensing": ("sim.sensing.sense_k", "sim.sensing.measurement_noise"),
    "odometry": ("control.backstepping.reconstruct_base_k",),
    "perturbations": ("sim.scenario.TorquePulse", "sim.scenario.MassChange"),
}

# the layout, in inches of the drawing (one unit is one inch at the default size)
_TOP, _BOTTOM, _ROW_H = 5.6, 1.45, 1.9


def _rate_text(config) -> str:
    """The controller's sample rate as the diagram prints it (``1 kHz``, ``500 Hz``)."""
    from ..config import load_config

    cfg = load_config(config) if isinstance(config, str) else config
    rate = 1.0 / cfg.control.sample_time
    return f"{rate / 1000:g} kHz" if rate >= 1000 else f"{rate:g} Hz"


def block_diagram(config="paper") -> tuple[tuple[Block, ...], tuple[Edge, ...]]:
    """The blocks and edges of Fig 4 for a configuration.

    The structure is the loop's; the settings that change what a block does (the sample
    time, the voltage limits, the internal-force rule, the cross term) are read from
    ``config``.

    Returns
    -------
    blocks : tuple of Block
    edges : tuple of Edge
    """
    from ..config import load_config

    cfg = load_config(config) if isinstance(config, str) else config
    c, motors = cfg.control, cfg.robot.motors
    qp_lines = (
        (
            "min $|v|$ subject to $F_n \\geq$" + f" {c.min_normal_force:g} N",
            f"and $|F_t| \\leq$ {c.friction_margin:g} $\\mu F_n$ per stance foot",
            *(("and $|v_i| \\leq V_t$" + f" = {motors.V_t:g} V",) if c.voltage_aware else ()),
        )
        if c.internal_forces == "qp"
        else ("minimum-norm voltages", "(internal_forces = min_norm)")
    )
    rate_text = _rate_text(cfg)
    saturation = (
        f"clamped to $\\pm V_t$ = {motors.V_t:g} V"
        if motors.saturate
        else "no clamp (saturate = false)"
    )
    astar = "$a^* = \\dot\\alpha - k_2 z_2$" + (" $- z_1$" if c.cross_term else "") + " (eq 40)"
    spec = [
        (
            "planner",
            "Gait planner (eqs 16-28)",
            (
                "hip cubic, foot cubic + quintic,",
                "two-link IK of each leg:",
                "$\\theta_d, \\dot\\theta_d, \\ddot\\theta_d$ analytic",
            ),
            (1.55, _TOP),
            (2.6, _ROW_H),
            "controller",
        ),
        (
            "errors",
            "Tracking errors",
            ("$z_1 = \\theta_m - \\theta_d$", "$\\dot z_1 = \\dot\\theta_m - \\dot\\theta_d$"),
            (5.15, _TOP),
            (2.0, _ROW_H),
            "controller",
        ),
        (
            "fuzzy",
            "Fuzzy bank: 18 Mamdani systems (eq 42)",
            (
                "$k_{1i}, k_{2i}$ from $(z_{1i}, \\dot z_{1i})$, Tables 2-4, i = 1..9",
                "(fixed gains in Backstepping)",
            ),
            (6.95, 7.95),
            (4.8, 1.3),
            "controller",
        ),
        (
            "backstepping",
            "Backstepping law",
            (
                "$\\alpha = -k_1 z_1 + \\dot\\theta_d$",
                "$z_2 = \\dot\\theta_m - \\alpha$",
                astar,
            ),
            (8.75, _TOP),
            (2.6, _ROW_H),
            "controller",
        ),
        (
            "inverse_dynamics",
            "Constraint-consistent inv. dyn.",
            (
                "$\\ddot q = \\ddot q_p + N u$ keeps stance feet still,",
                "$u$: least-squares fit to $a^*$;",
                "$N^T(\\tilde M \\ddot q + h + D\\dot q) = N^T B v$",
            ),
            (12.85, _TOP),
            (3.0, _ROW_H),
            "controller",
        ),
        (
            "qp",
            "Internal-force QP",
            ("$v = v_p + Z w$, $w$ by", *qp_lines),
            (16.95, _TOP),
            (2.9, _ROW_H),
            "controller",
        ),
        (
            "hold",
            "Zero-order hold",
            (f"{rate_text}, $v$ held over a sample",),
            (16.95, 3.55),
            (2.4, 0.85),
            "controller",
        ),
        (
            "motors",
            "DC motors (8, gear N)",
            (
                "$\\tau = \\frac{N K_T}{R_a} v - N^2 (B_m + \\frac{K_T K_E}{R_a}) \\dot r$",
                "armature $N^2 J_m$",
                saturation,
            ),
            (16.7, _BOTTOM),
            (3.4, _ROW_H),
            "plant",
        ),
        (
            "plant",
            "Plant: 9 links, point feet",
            (
                "$\\tilde M \\ddot q + h = S^T \\tau + J_c^T \\lambda + Q_{ext}$",
                "stance feet held (RKN4, 1 step/sample);",
                "touchdown: plastic impact (eq 9)",
            ),
            (12.05, _BOTTOM),
            (3.6, _ROW_H),
            "plant",
        ),
        (
            "sensing",
            "Sensing",
            (
                "$\\theta_m = \\theta + n_\\theta$, $\\dot\\theta_m = \\dot\\theta + n_{\\dot\\theta}$",
                "seeded white noise (SensorNoise);",
                "stance and footholds exact",
            ),
            (7.95, _BOTTOM),
            (3.0, _ROW_H),
            "sensing",
        ),
        (
            "odometry",
            "Leg odometry",
            (
                "rear hip $(\\hat x_h, \\hat y_h)$ and its rate",
                "from $\\theta_m, \\dot\\theta_m$ through the",
                "first stance foot's foothold",
            ),
            (4.05, _BOTTOM),
            (3.2, _ROW_H),
            "sensing",
        ),
        (
            "perturbations",
            "Perturbations",
            ("torque pulse on the body,", "body mass change"),
            (14.35, 3.55),
            (2.5, 1.1),
            "source",
        ),
    ]
    blocks = tuple(
        Block(name, title, lines, BLOCK_CODE[name], center, size, kind)
        for name, title, lines, center, size, kind in spec
    )
    by = {b.name: b for b in blocks}

    def side(name, where, at=None):
        """A point on a block's boundary: ``where`` one of left/right/top/bottom, ``at``
        the other coordinate (default the side's middle)."""
        b = by[name]
        (cx, cy), (w, h) = b.center, b.size
        if where in ("left", "right"):
            return (cx + (w / 2 if where == "right" else -w / 2), cy if at is None else at)
        return (cx if at is None else at, cy + (h / 2 if where == "top" else -h / 2))

    def edge(src, s_where, dst, d_where, signal, via=(), s_at=None, d_at=None, event=False):
        return Edge(
            src,
            dst,
            signal,
            (side(src, s_where, s_at), *via, side(dst, d_where, d_at)),
            event,
        )

    odo_up, stance_x = 5.35, 12.35
    edges = (
        edge(
            "planner",
            "right",
            "errors",
            "left",
            "$\\theta_d, \\dot\\theta_d, \\ddot\\theta_d$ (9)",
        ),
        edge("errors", "top", "fuzzy", "bottom", "$z_1, \\dot z_1$", s_at=5.15, d_at=5.15),
        edge("fuzzy", "bottom", "backstepping", "top", "$k_1, k_2$ (9 each)", s_at=8.75, d_at=8.75),
        edge("errors", "right", "backstepping", "left", "$z_1, \\dot z_1, \\ddot\\theta_d$"),
        edge("backstepping", "right", "inverse_dynamics", "left", "$a^*$ (9)"),
        edge("inverse_dynamics", "right", "qp", "left", "$v_p$, $Z$"),
        edge("qp", "bottom", "hold", "top", "$v_k$ (8)"),
        edge("hold", "bottom", "motors", "top", "$v(t)$", s_at=16.95, d_at=16.95),
        edge("motors", "left", "plant", "right", "$\\tau$ (8)"),
        edge(
            "perturbations",
            "bottom",
            "plant",
            "top",
            "$\\tau_{ext}$, $m_9$",
            s_at=13.55,
            d_at=13.55,
        ),
        edge("plant", "left", "sensing", "right", "$q, \\dot q$ (11)"),
        edge("sensing", "left", "odometry", "right", "$\\theta_m, \\dot\\theta_m$"),
        edge(
            "odometry",
            "top",
            "errors",
            "bottom",
            "$\\theta_m, \\dot\\theta_m$ (9)",
            s_at=4.6,
            d_at=4.6,
        ),
        edge(
            "odometry",
            "top",
            "inverse_dynamics",
            "bottom",
            "$\\hat q, \\dot{\\hat q}$ (11), stance",
            via=((odo_up, 3.2), (stance_x, 3.2)),
            s_at=odo_up,
            d_at=stance_x,
        ),
        edge(
            "plant",
            "bottom",
            "planner",
            "bottom",
            "at each touchdown: the foothold and the hip state $(x_h, \\dot x_h)$ (exact)",
            via=((10.75, 0.05), (0.75, 0.05)),
            s_at=10.75,
            d_at=0.75,
            event=True,
        ),
    )
    return blocks, edges


BLOCKS, EDGES = block_diagram("paper")

_KIND_STYLE = {
    "controller": dict(fc="#e8f0fb", ec="#2b5d9b"),
    "plant": dict(fc="#fdf0e2", ec="#b5651d"),
    "sensing": dict(fc="#eaf6ea", ec="#2e7d32"),
    "source": dict(fc="white", ec="0.4", ls="--"),
}


_TEXT_STYLE = {
    "title": dict(fontsize=9.5, fontweight="bold"),
    "line": dict(fontsize=8.5),
    "code": dict(fontsize=7.5, family="monospace", color="0.25"),
}
#: Characters of the code font per unit of box width (7.5 pt monospace at 0.82 in a unit),
#: with a margin.
_CODE_CHARS_PER_UNIT = 11.5


def _code_lines(code, width: float) -> list[str]:
    """The functions of a block grouped by module, ``"module: f, g"``, broken into lines
    that fit the box (``module:`` on a line of its own when the whole does not)."""
    budget = int(width * _CODE_CHARS_PER_UNIT)
    modules: dict[str, list[str]] = {}
    for name in code:
        module, _, function = name.rpartition(".")
        modules.setdefault(module, []).append(function)
    lines = []
    for module, functions in modules.items():
        whole = f"{module}: {', '.join(functions)}"
        if len(whole) <= budget:
            lines.append(whole)
            continue
        lines.append(f"{module}:")
        line = ""
        for f in functions:
            candidate = f"{line}, {f}" if line else f
            if line and len(candidate) > budget:
                lines.append(line + ",")
                line = f
            else:
                line = candidate
        lines.append(line)
    return lines


def plot_block_diagram(config="paper", fig=None):
    """Fig 4: the controller as the loop realizes it, one control sample.

    Parameters
    ----------
    config : Config or str
        A configuration or a preset name (its settings appear in the blocks).
    fig : Figure, optional
        Draw into this figure (default a new one).

    Returns
    -------
    Figure
        Blocks as ``fq:block-<name>`` (their text rows ``fq:text-<name>-<k>``, the title
        first, the functions last, grouped by module) and edges as
        ``fq:edge-<source>-<target>`` (the polyline, its last point at the arrow's tip).
    """
    from matplotlib.patches import FancyBboxPatch

    plt = _plt()
    blocks, edges = block_diagram(config)
    width, height = 18.5, 9.0
    fig = fig or plt.figure(figsize=(width * 0.82, height * 0.82))
    ax = fig.add_axes((0, 0, 1, 1))
    ax.set_xlim(0, width)
    ax.set_ylim(-0.55, height)
    ax.set_aspect("equal")
    ax.axis("off")
    for b in blocks:
        (cx, cy), (w, h) = b.center, b.size
        ax.add_patch(
            FancyBboxPatch(
                (cx - w / 2, cy - h / 2),
                w,
                h,
                boxstyle="round,pad=0,rounding_size=0.12",
                lw=1.3,
                gid=f"fq:block-{b.name}",
                zorder=2,
                **_KIND_STYLE[b.kind],
            )
        )
        code = _code_lines(b.code, w)
        rows = [(b.title, "title"), *((t, "line") for t in b.lines), *((t, "code") for t in code)]
        step = min(0.24, (h - 0.2) / len(rows))
        y = cy + step * (len(rows) - 1) / 2
        for k, (text, kind) in enumerate(rows):
            ax.text(
                cx,
                y - k * step,
                text,
                ha="center",
                va="center",
                zorder=3,
                gid=f"fq:text-{b.name}-{k}",
                **_TEXT_STYLE[kind],
            )
    for e in edges:
        xs, ys = zip(*e.path)
        color = "0.35" if e.event else "k"
        style = (0, (5, 3)) if e.event else "-"
        ax.plot(
            xs, ys, color=color, lw=1.2, ls=style, gid=f"fq:edge-{e.source}-{e.target}", zorder=1
        )
        ax.annotate(
            "",
            xy=e.path[-1],
            xytext=e.path[-2],
            arrowprops=dict(
                arrowstyle="-|>", color=color, lw=1.2, shrinkA=0, shrinkB=0, mutation_scale=14
            ),
            zorder=4,
        )
        _edge_label(ax, e)
    ax.text(
        width - 0.1,
        -0.5,
        "blue: the controller (nominal model), orange: the plant (true parameters), green: "
        f"measurement; solid edges every sample ({_rate_text(config)}), dashed at touchdowns; "
        "names relative to "
        "the package fuzzyquad",
        ha="right",
        va="bottom",
        fontsize=8.5,
        color="0.3",
    )
    return fig


def _edge_label(ax, e: Edge) -> None:
    """The signal's name beside the edge's longest segment."""
    segments = list(zip(e.path[:-1], e.path[1:]))
    a, b = max(segments, key=lambda s: math.dist(*s))
    mid = ((a[0] + b[0]) / 2, (a[1] + b[1]) / 2)
    if abs(a[1] - b[1]) < 1e-12:  # horizontal: above
        xy, ha, va = (mid[0], mid[1] + 0.09), "center", "bottom"
    else:  # vertical: to the right
        xy, ha, va = (mid[0] + 0.1, mid[1]), "left", "center"
    ax.text(
        *xy,
        e.signal,
        ha=ha,
        va=va,
        fontsize=9,
        gid=f"fq:signal-{e.source}-{e.target}",
        bbox=dict(boxstyle="round,pad=0.08", fc="white", ec="none", alpha=0.9),
        zorder=5,
    )


# ----------------------------------------------------------------------------- read back, save
def drawing_data(fig) -> dict:
    """What a figure of this module draws, read back from its artists: for every artist
    whose ``gid`` starts with ``fq:``, a line's vertices (``"x"``, ``"y"``), a text's
    string and anchor (``"text"``, ``"xy"``, data coordinates) or a box's corner and
    size (``"box"``). Coordinates are data coordinates: the same on every matplotlib
    release and screen.

    Returns
    -------
    dict
        ``{gid: {...}}``, sorted by gid.
    """
    from matplotlib.lines import Line2D
    from matplotlib.patches import FancyBboxPatch
    from matplotlib.text import Annotation, Text

    out: dict[str, dict] = {}
    for ax in fig.axes:
        for artist in ax.get_children():
            gid = artist.get_gid()
            if not (isinstance(gid, str) and gid.startswith("fq:")):
                continue
            if isinstance(artist, Line2D):
                x, y = artist.get_data()
                out[gid] = {
                    "x": [float(v) for v in np.atleast_1d(x)],
                    "y": [float(v) for v in np.atleast_1d(y)],
                }
            elif isinstance(artist, Annotation):
                out[gid] = {"text": artist.get_text(), "xy": [float(v) for v in artist.xy]}
            elif isinstance(artist, Text):
                out[gid] = {
                    "text": artist.get_text(),
                    "xy": [float(v) for v in artist.get_position()],
                }
            elif isinstance(artist, FancyBboxPatch):
                out[gid] = {
                    "box": [
                        float(artist.get_x()),
                        float(artist.get_y()),
                        float(artist.get_width()),
                        float(artist.get_height()),
                    ]
                }
    return dict(sorted(out.items()))


def read_drawing_data(path) -> dict:
    """The :func:`drawing_data` stored in a PNG by :func:`save_schematics`.

    Returns
    -------
    dict
        ``{"format": int, "figure": str, "elements": {gid: ...}}``.

    Raises
    ------
    KeyError
        When the PNG holds none.
    """
    from PIL import Image

    with Image.open(path) as im:
        text = im.info.get(DRAWING_KEY)
    if text is None:
        raise KeyError(f"{path}: no {DRAWING_KEY} text chunk")
    return json.loads(text)


def save_drawing(fig, path, dpi: int = 100) -> Path:
    """Write a figure of this module as PNG (atomically) with its :func:`drawing_data`
    in a text chunk, named after the file (read it with :func:`read_drawing_data`).

    Returns
    -------
    Path
    """
    path = Path(path)
    doc = json.dumps(
        {"format": DRAWING_FORMAT, "figure": path.stem, "elements": drawing_data(fig)},
        sort_keys=True,
        separators=(",", ":"),
    )
    write_atomic(
        path, lambda fh: fig.savefig(fh, format="png", dpi=dpi, metadata={DRAWING_KEY: doc})
    )
    return path


def save_schematics(
    folder,
    config="paper",
    *,
    names=("fig1-robot.png", "fig4-block-diagram.png"),
    dpi: int = 100,
) -> list[Path]:
    """Write Fig 1 and Fig 4 as PNG into ``folder`` (atomically), each with its
    :func:`drawing_data` in a text chunk (read it with :func:`read_drawing_data`).

    Parameters
    ----------
    folder : str or path
    config : Config or str
    names : (str, str)
        File names of Fig 1 and Fig 4.
    dpi : int

    Returns
    -------
    list of Path
    """
    plt = _plt()
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    out = []
    draws: tuple[Callable[..., Any], ...] = (plot_robot_schematic, plot_block_diagram)
    for name, draw in zip(names, draws):
        fig = draw(config)
        try:
            out.append(save_drawing(fig, folder / name, dpi))
        finally:
            plt.close(fig)
    return out
