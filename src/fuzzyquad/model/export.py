"""Export the robot as MJCF (MuJoCo) and URDF (Pinocchio, Drake, ROS tools).

Both files describe the same tree with the same masses, lengths, CoMs and inertias as
:mod:`fuzzyquad.model.layout`. The sagittal plane is MuJoCo's/URDF's x-z plane (z up);
every hinge turns about ``-y`` so that positive angles are counter-clockwise in the
paper's x-y view. The exported joint coordinates are *relative* angles::

    q_export = T q,   T = [x_h, y_h, th9, S q]     (see :func:`export_coordinates`)

so ``M = T^T M_export T`` and ``h = T^T h_export``. The MJCF also carries the motors:
joint ``armature = N^2 J_m``, joint ``damping = N^2 (B_m + K_T K_E / R_a)`` and one
``<motor>`` per joint with ``gear = N K_T / R_a``, so that ``ctrl`` is the voltage; with
``saturate`` the control range is ``+-V_t``. Feet are small spheres that collide with
a floor plane; nothing else collides.
"""

from __future__ import annotations

from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from .._files import write_atomic
from .layout import BODY_LINK, BODY_Q, LEG_LINKS, LEGS, MOTOR_NAMES, N_Q, selection_matrix

__all__ = ["to_mjcf", "to_urdf", "export_coordinates", "write_model"]

FOOT_RADIUS = 0.02
_ROD_RADIUS = 0.03
#: Radius (m) of the links' collision hulls in the MJCF: thin segments along each link that
#: collide with the floor only, so that a body other than a foot touching the ground is
#: seen (MuJoCo's verdict ``fell``); the visual capsules do not collide.
HULL_RADIUS = 0.005
#: How far above its foot (m) a shank's hull ends: the foot sphere is the only part of a
#: leg that meets the ground while it walks.
HULL_CLEARANCE = 0.05


def _hull(link: int, fromto: str, pad: str) -> str:
    return (
        f'{pad}<geom name="hull_link{link + 1}" type="capsule" fromto="{fromto}" '
        f'size="{HULL_RADIUS}" contype="1" conaffinity="0" group="3" rgba="0 0 0 0"/>'
    )


def export_coordinates() -> np.ndarray:
    """The constant map ``T`` (11 x 11) from ``q`` to the exported joint coordinates.

    Order: ``x_h``, ``y_h`` (the slide joints), ``th9`` (body pitch), then the eight motor
    joints in :data:`~fuzzyquad.model.layout.MOTOR_NAMES` order, which is also the joint
    order of both files (depth first: body, A, B, C, D).
    """
    T = np.zeros((N_Q, N_Q))
    T[0, 0] = T[1, 1] = T[2, BODY_Q] = 1.0
    T[3:] = selection_matrix()
    return T


def _f(x: float) -> str:
    return repr(float(x))


def _rod_inertia(i_plane: float, along: str) -> tuple[float, float, float]:
    # Only I_yy (about the hinge axis) matters in the plane; the others are chosen to
    # satisfy the triangle inequalities with a thin-rod shape.
    small = max(i_plane * 1e-3, 1e-9)
    if along == "x":
        return small, i_plane, i_plane
    return i_plane, i_plane, small


def _legs(robot):
    """Per leg: (name, hip at front?, thigh index, shank index)."""
    for leg in LEGS:
        thigh, shank, front = LEG_LINKS[leg]
        yield leg, front, thigh, shank


def to_mjcf(
    robot,
    *,
    pose=None,
    foot_radius: float = FOOT_RADIUS,
    timestep: float = 0.0005,
    integrator: str = "implicitfast",
    cone: str | None = None,
    impratio: float | None = None,
    solref=None,
    solimp=None,
) -> str:
    """MJCF text of the robot (MuJoCo 2.3+).

    Parameters
    ----------
    pose : array_like (11,), optional
        A configuration ``q`` stored as the keyframe ``"pose"`` (e.g. a standing pose).
        The keyframe puts the feet's *sphere centres* where the model's feet are: lift it
        by ``foot_radius`` (the model's ``y_h`` + radius) to stand on the floor.
    foot_radius : float
        Radius of the foot spheres, m (their centres are the model's foot points).
    timestep, integrator, cone, impratio : MuJoCo ``<option>`` settings.
    solref, solimp : sequences for the feet's contacts (MuJoCo's defaults when None).
    """
    L = robot.links
    mo = robot.motors
    arm = mo.armature
    damp = mo.damping
    gain = mo.gain
    contact_attrs = ""
    if solref is not None:
        contact_attrs += f' solref="{" ".join(_f(x) for x in solref)}"'
    if solimp is not None:
        contact_attrs += f' solimp="{" ".join(_f(x) for x in solimp)}"'
    rgba = {
        "body": "0.3 0.3 0.8 1",
        "A": "0.8 0.3 0.3 1",
        "B": "0.3 0.7 0.3 1",
        "C": "0.8 0.5 0.2 1",
        "D": "0.2 0.6 0.7 1",
    }
    out = [
        f"<mujoco model={quoteattr('fuzzyquad-' + robot.name)}>",
        '  <compiler angle="radian" inertiafromgeom="false"/>',
        f'  <option gravity="0 0 {_f(-robot.gravity)}" timestep="{_f(timestep)}" integrator="{integrator}"'
        + (f' cone="{cone}"' if cone else "")
        + (f' impratio="{_f(impratio)}"' if impratio else "")
        + "/>",
        "  <default>",
        '    <geom contype="0" conaffinity="0" condim="3"/>',
        '    <joint limited="false"/>',
        "  </default>",
        "  <worldbody>",
        f'    <geom name="floor" type="plane" size="50 2 0.1" contype="1" conaffinity="1" '
        f'friction="{_f(robot.contact.friction)} 0.005 0.0001" rgba="0.8 0.8 0.8 1"/>',
        '    <body name="body" pos="0 0 0">',
        '      <joint name="x_h" type="slide" axis="1 0 0"/>',
        '      <joint name="y_h" type="slide" axis="0 0 1"/>',
        '      <joint name="th9" type="hinge" axis="0 -1 0"/>',
    ]
    ixx, iyy, izz = _rod_inertia(L.inertia[BODY_LINK], "x")
    out += [
        f'      <inertial pos="{_f(L.com[BODY_LINK] * L.length[BODY_LINK])} 0 0" mass="{_f(L.mass[BODY_LINK])}" '
        f'diaginertia="{_f(ixx)} {_f(iyy)} {_f(izz)}"/>',
        f'      <geom name="link9" type="capsule" fromto="0 0 0 {_f(L.length[BODY_LINK])} 0 0" '
        f'size="{_ROD_RADIUS}" rgba="{rgba["body"]}"/>',
        _hull(BODY_LINK, f"0 0 0 {_f(L.length[BODY_LINK])} 0 0", "      "),
    ]
    for m, (leg, front, thigh, shank) in enumerate(_legs(robot)):
        hip_x = L.length[BODY_LINK] if front else 0.0
        ind = "      "
        lt, ls = L.length[thigh], L.length[shank]
        for level, (link, jname, pos, ln) in enumerate(
            (
                (thigh, MOTOR_NAMES[2 * m], f"{_f(hip_x)} 0 0", lt),
                (shank, MOTOR_NAMES[2 * m + 1], f"0 0 {_f(-lt)}", ls),
            )
        ):
            pad = ind + "  " * level
            part = "thigh" if level == 0 else "shank"
            j = 2 * m + level
            ixx, iyy, izz = _rod_inertia(L.inertia[link], "z")
            out += [
                f'{pad}<body name="{part}_{leg}" pos="{pos}">',
                f'{pad}  <joint name="{jname}" type="hinge" axis="0 -1 0" '
                f'armature="{_f(arm[j])}" damping="{_f(damp[j])}"/>',
                f'{pad}  <inertial pos="0 0 {_f(-L.com[link] * ln)}" mass="{_f(L.mass[link])}" '
                f'diaginertia="{_f(ixx)} {_f(iyy)} {_f(izz)}"/>',
                f'{pad}  <geom name="link{link + 1}" type="capsule" fromto="0 0 0 0 0 {_f(-ln)}" '
                f'size="{_ROD_RADIUS * 0.8}" rgba="{rgba[leg]}"/>',
                # a shank's hull stops short of its foot, which alone meets the ground in a walk
                _hull(
                    link, f"0 0 0 0 0 {_f(-(ln - HULL_CLEARANCE) if level else -ln)}", pad + "  "
                ),
            ]
        pad = ind + "    "
        out += [
            f'{pad}<site name="foot_{leg}" pos="0 0 {_f(-ls)}" size="0.01"/>',
            f'{pad}<geom name="foot_{leg}" type="sphere" pos="0 0 {_f(-ls)}" size="{_f(foot_radius)}" '
            f'contype="1" conaffinity="0" friction="{_f(robot.contact.friction)} 0.005 0.0001"{contact_attrs} '
            f'rgba="{rgba[leg]}"/>',
            f"{ind}  </body>",
            f"{ind}</body>",
        ]
    out += ["    </body>", "  </worldbody>", "  <actuator>"]
    for j, name in enumerate(MOTOR_NAMES):
        lim = (
            f' ctrllimited="true" ctrlrange="{_f(-mo.V_t)} {_f(mo.V_t)}"'
            if mo.saturate
            else ' ctrllimited="false"'
        )
        out.append(f'    <motor name="{name}" joint="{name}" gear="{_f(gain[j])}"{lim}/>')
    out.append("  </actuator>")
    if pose is not None:
        qpos = export_coordinates() @ np.asarray(pose, dtype=float)
        out += [
            "  <keyframe>",
            f'    <key name="pose" qpos="{" ".join(_f(x) for x in qpos)}"/>',
            "  </keyframe>",
        ]
    out.append("</mujoco>")
    return "\n".join(out) + "\n"


def to_urdf(robot) -> str:
    """URDF text of the robot.

    The root link is ``body`` with its frame at the rear hip, as URDF leaves the floating
    base to the consumer: add a planar joint (Pinocchio ``JointModelPlanar``, Drake
    ``PlanarJoint``, or MuJoCo slides along x and z and a hinge about -y) to move it in
    the x-z plane. Motors are not part of
    URDF's vocabulary: the joints carry ``<dynamics damping>`` and the rotor inertia is
    recorded in a comment.
    """
    L = robot.links
    mo = robot.motors

    def inertial(link: int, along: str, origin: str) -> str:
        ixx, iyy, izz = _rod_inertia(L.inertia[link], along)
        return (
            f'    <inertial><origin xyz="{origin}" rpy="0 0 0"/><mass value="{_f(L.mass[link])}"/>'
            f'<inertia ixx="{_f(ixx)}" ixy="0" ixz="0" iyy="{_f(iyy)}" iyz="0" izz="{_f(izz)}"/></inertial>'
        )

    def geometry(fromto_len: float, along: str) -> str:
        rpy = "0 1.5707963267948966 0" if along == "x" else "0 0 0"
        xyz = f"{_f(fromto_len / 2)} 0 0" if along == "x" else f"0 0 {_f(-fromto_len / 2)}"
        return (
            f'    <visual><origin xyz="{xyz}" rpy="{rpy}"/><geometry><cylinder radius="{_ROD_RADIUS}" '
            f'length="{_f(fromto_len)}"/></geometry></visual>'
        )

    out = [
        '<?xml version="1.0"?>',
        f"<robot name={quoteattr('fuzzyquad-' + robot.name)}>",
        f"  <!-- rotor inertia reflected to each motor joint (N^2 J_m, kg m^2): "
        f"{', '.join(f'{n}={_f(a)}' for n, a in zip(MOTOR_NAMES, mo.armature))} -->",
        '  <link name="body">',
        inertial(BODY_LINK, "x", f"{_f(L.com[BODY_LINK] * L.length[BODY_LINK])} 0 0"),
        geometry(L.length[BODY_LINK], "x"),
        "  </link>",
    ]
    for m, (leg, front, thigh, shank) in enumerate(_legs(robot)):
        hip_x = L.length[BODY_LINK] if front else 0.0
        lt, ls = L.length[thigh], L.length[shank]
        for level, (link, parent, xyz, ln) in enumerate(
            ((thigh, "body", f"{_f(hip_x)} 0 0", lt), (shank, f"thigh_{leg}", f"0 0 {_f(-lt)}", ls))
        ):
            part = "thigh" if level == 0 else "shank"
            j = 2 * m + level
            out += [
                f'  <link name="{part}_{leg}">',
                inertial(link, "z", f"0 0 {_f(-L.com[link] * ln)}"),
                geometry(ln, "z"),
                "  </link>",
                f'  <joint name="{MOTOR_NAMES[j]}" type="continuous"><parent link="{parent}"/>'
                f'<child link="{part}_{leg}"/><origin xyz="{xyz}" rpy="0 0 0"/><axis xyz="0 -1 0"/>'
                f'<dynamics damping="{_f(mo.damping[j])}"/></joint>',
            ]
        out += [
            f'  <link name="foot_{leg}"/>',
            f'  <joint name="foot_{leg}_fixed" type="fixed"><parent link="shank_{leg}"/>'
            f'<child link="foot_{leg}"/><origin xyz="0 0 {_f(-ls)}" rpy="0 0 0"/></joint>',
        ]
    out.append("</robot>")
    return "\n".join(out) + "\n"


def write_model(robot, path, *, fmt: str | None = None, pose=None) -> Path:
    """Write the MJCF or URDF of ``robot`` to ``path`` atomically; the format follows the suffix."""
    path = Path(path)
    fmt = fmt or path.suffix.lstrip(".").lower()
    if fmt in ("xml", "mjcf"):
        text = to_mjcf(robot, pose=pose)
    elif fmt == "urdf":
        text = to_urdf(robot)
    else:
        from ..errors import InputError

        raise InputError(f"format: expected 'mjcf' (.xml) or 'urdf', got {fmt!r} for {path}")
    return write_atomic(path, text)
