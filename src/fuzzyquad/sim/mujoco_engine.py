"""MuJoCo as a second, independent plant: ``simulate(..., engine="mujoco")``.

The same controller, planner and verdict rules as the native engine, sampled at the same
rate, drive the exported MJCF (:func:`fuzzyquad.model.export.to_mjcf`) in MuJoCo, whose
contacts are unilateral and soft with friction cones: a foot the ground would have to
pull lifts off, and a foot beyond its cone slides. So the verdicts that the native
engine infers from its bilateral forces happen here physically:

* ``foot_lifted``: a stance foot without ground force in more than ``violation_time`` of
  any ``violation_window`` (the native window rule, on the measured contact);
* ``slipped``: a stance foot's contact point more than :data:`SLIP_DISTANCE` from its
  foothold;
* ``fell``, ``tracking_lost``, ``diverged``, ``unreachable``, ``control_failed``: as native.

**Contact parameters** (defaults of :class:`MujocoOptions`, chosen so the nominal walk
agrees with the native engine; docs/scenarios.md states by how much): feet of 2 mm
radius (larger spheres roll as the shanks turn and their centres creep away from the
footholds the planner keeps), an elliptic friction cone with ``impratio`` 100 (little
slip), ``solref`` (0.005, 1), the robot's own friction 0.8, ``condim`` 3, one 1 ms step
per control sample with the ``implicitfast`` integrator. The state is mapped by
``q_export = T q`` (:func:`~fuzzyquad.model.export.export_coordinates`), the heights
shifted by the foot radius (the model's feet are the spheres' lowest points). A
touchdown is the first contact of the swing foot once it has risen (the same arming rule
as native); its foothold is where it touched. The rotor inertia and the motor damping
are in the MJCF once (joint armature and damping) and in the controller's model once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..control.gait import PHASE_SWING, PS_KIND, PS_LEG, PS_T0
from ..errors import InputError
from ..model.export import export_coordinates, to_mjcf
from ..model.layout import LEG_LINKS, LEGS, N_Q
from .loop import control_sample_k, external_contact_verdict_k, external_touchdown_k
from .scenario import MassChange, TorquePulse
from .status import EV_FAILURE, ST_OK

__all__ = ["MujocoOptions", "run_mujoco", "SLIP_DISTANCE"]

#: A stance foot whose contact point is farther than this from its foothold has slipped, m.
SLIP_DISTANCE = 0.005


@dataclass(frozen=True)
class MujocoOptions:
    """MuJoCo's knobs for the second plant (see the module docstring)."""

    foot_radius: float = 0.002
    timestep: float = 1e-3
    integrator: str = "implicitfast"
    cone: str = "elliptic"
    impratio: float = 100.0
    solref: tuple = (0.005, 1.0)
    solimp: tuple | None = None

    def __post_init__(self):
        for name in ("foot_radius", "timestep", "impratio"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and v > 0):
                raise InputError(f"mujoco options: {name}: expected a positive number, got {v!r}")
        if self.cone not in ("elliptic", "pyramidal"):
            raise InputError(f"mujoco options: cone: expected 'elliptic' or 'pyramidal', got {self.cone!r}")


def require_mujoco():
    """The ``mujoco`` module, or an :class:`~fuzzyquad.errors.InputError` saying how to install it."""
    try:
        import mujoco
    except ImportError:
        raise InputError("engine='mujoco' needs the mujoco package: pip install \"fuzzyquad[mujoco]\"") from None
    return mujoco


def _link_bodies():
    """MJCF body name of each link 1..9."""
    names = {9: "body"}
    for leg in LEGS:
        thigh, shank, _ = LEG_LINKS[leg]
        names[thigh + 1] = f"thigh_{leg}"
        names[shank + 1] = f"shank_{leg}"
    return names


def run_mujoco(cfg, ctrl, nominal, plant, plan, limits, perturbations, noise, n, state, stance, out, events,
               dyn_ws, ctrl_ws, sim_ws, options: MujocoOptions | None, bar, dt) -> int:
    """Run samples 0..n on MuJoCo; fills ``out``, ``events``, ``state`` like the native loop.

    Returns the status code.
    """
    mujoco = require_mujoco()
    opt = options or MujocoOptions()
    substeps = max(1, int(round(dt / opt.timestep)))
    if abs(substeps * opt.timestep - dt) > 1e-12:
        raise InputError(f"mujoco options: timestep: must divide the sample time {dt:g} s, got {opt.timestep:g}")
    R = opt.foot_radius
    model = mujoco.MjModel.from_xml_string(to_mjcf(plant, foot_radius=R, timestep=opt.timestep,
                                                   integrator=opt.integrator, cone=opt.cone,
                                                   impratio=opt.impratio, solref=opt.solref, solimp=opt.solimp))
    data = mujoco.MjData(model)
    T = export_coordinates()
    T_inv = np.linalg.inv(T)
    force_map = T_inv.T  # generalized forces: f_export = T^-T f_q
    lift = np.zeros(N_Q)
    lift[1] = R
    data.qpos[:] = T @ state.q + lift
    data.qvel[:] = T @ state.qd
    mujoco.mj_forward(model, data)
    floor = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "floor")
    foot_geoms = {mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"foot_{leg}"): m for m, leg in enumerate(LEGS)}
    bodies = {link: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name) for link, name in _link_bodies().items()}
    mass0, inertia0 = model.body_mass.copy(), model.body_inertia.copy()
    factor = {link: 1.0 for link in bodies}

    def k_of(time):
        return min(max(int(round(time / dt)), 0), n + 1)

    changes = sorted(((k_of(p.time), p) for p in perturbations if isinstance(p, MassChange)), key=lambda c: c[0])
    pushes = [(k_of(p.start), k_of(p.start + p.duration), p.torque) for p in perturbations
              if isinstance(p, TorquePulse)]
    qext = np.zeros(N_Q)
    c6 = np.zeros(6)
    normal, tangential, drift = np.zeros(4), np.zeros(4), np.zeros(4)
    contact_x = np.zeros(4)
    args = (plant.arrays, nominal.arrays, plan.arrays, ctrl.arrays, ctrl.fuzzy.arrays, limits, noise)
    step_bar = max(1, int(round(0.5 / dt)))
    status = ST_OK
    for k in range(n + 1):
        for k_change, p in changes:  # a mass change in the plant, from its sample on
            if k_change == k:
                b = bodies[p.link]
                factor[p.link] *= p.factor
                model.body_mass[b] = mass0[b] * factor[p.link]
                model.body_inertia[b] = inertia0[b] * factor[p.link]
        status, row = control_sample_k(*args, k, state, stance, out, events, dyn_ws, ctrl_ws, sim_ws)
        if status != ST_OK:
            break
        qext[10] = sum(tq for a, b, tq in pushes if a <= k < b)
        data.qfrc_applied[:] = force_map @ qext
        data.ctrl[:] = sim_ws.voltages
        for s in range(substeps):
            mujoco.mj_step(model, data)
            if s == 0:  # forces and accelerations of the step's start: the sample's
                normal[:] = 0.0
                tangential[:] = 0.0
                fx = np.zeros(4)
                for i in range(data.ncon):
                    con = data.contact[i]
                    g = con.geom1 if con.geom2 == floor else con.geom2
                    if g not in foot_geoms or floor not in (con.geom1, con.geom2):
                        continue
                    m = foot_geoms[g]
                    mujoco.mj_contactForce(model, data, i, c6)
                    world = con.frame.reshape(3, 3).T @ c6[:3]  # on geom2 from geom1, world axes
                    if con.geom1 == floor:  # the force on the foot
                        f_foot = world
                    else:
                        f_foot = -world
                    fx[m] += f_foot[0]
                    normal[m] += f_foot[2]
                    contact_x[m] = con.pos[0]
                tangential[:] = np.abs(fx)
                out.forces[row, :, 0] = fx
                out.forces[row, :, 1] = normal
                out.accelerations[row] = T_inv @ data.qacc
        mujoco.mj_kinematics(model, data)  # mj_step leaves the positions of the step's start
        q = T_inv @ (data.qpos - lift)
        state.q[:] = q
        state.qd[:] = T_inv @ data.qvel
        t_next = (k + 1) * dt
        # touchdown of the swing foot: its first contact once it has risen (native's arming)
        if state.plan[PS_KIND] == PHASE_SWING:
            leg = int(state.plan[PS_LEG])
            foot_z = data.site_xpos[leg][2] - R
            if state.armed == 0 and (foot_z > plan.arrays.arm_height
                                     or t_next - state.plan[PS_T0] > cfg.gait.apex_time):
                state.armed = 1
            touching = any((con.geom1 in foot_geoms and foot_geoms[con.geom1] == leg)
                           or (con.geom2 in foot_geoms and foot_geoms[con.geom2] == leg)
                           for con in (data.contact[i] for i in range(data.ncon)))
            if state.armed == 1 and touching:
                x = data.site_xpos[leg][0]
                external_touchdown_k(plan.arrays, state, stance, events, t_next, leg, x, 0.0)
        for m in range(4):
            drift[m] = abs(data.site_xpos[m][0] - state.footholds[m, 0]) if stance[m] else 0.0
        if k == 0:  # the feet start exactly at floor level: the soft contacts engage within the first step
            normal[:] = np.where(normal > 0.0, normal, 1.0)
        status, leg = external_contact_verdict_k(limits, state, events, k, k * dt, stance, normal, tangential,
                                                 drift, SLIP_DISTANCE)
        if status != ST_OK:
            from .status import add_event_k

            add_event_k(events, k * dt, EV_FAILURE, leg, float(status))
            break
        if bar is not None and k % step_bar == 0 and k:
            bar.update(round(step_bar * dt, 6))
    return status
