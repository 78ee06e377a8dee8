"""MuJoCo as a second, independent plant: ``simulate(..., engine="mujoco")``.

The same controller, planner and verdict rules as the native engine, sampled at the same
rate, drive the exported MJCF (:func:`fuzzyquad.model.export.to_mjcf`) in MuJoCo, whose
contacts are unilateral and soft with friction cones: a foot the ground would have to
pull lifts off, and a foot beyond its cone slides. So the verdicts that the native
engine infers from its bilateral forces happen here physically:

* ``foot_lifted``: a stance foot without ground force in more than ``violation_time`` of
  any ``violation_window`` (the native window rule, on the measured contact);
* ``slipped``: a stance foot's contact point more than ``simulation.slip_distance``
  (default 5 mm) from its foothold;
* ``fell``: any body but a foot touching the ground (the links' collision hulls of the
  MJCF on the floor), or as native (a hip or knee below the fall height);
* ``tracking_lost``, ``diverged``, ``unreachable``, and ``control_failed`` under the
  strict controller rule: as native.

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
from typing import TYPE_CHECKING

import numpy as np

from .._jit import njit
from ..control.gait import PHASE_SWING, PS_KIND, PS_LEG, PS_T0
from ..errors import InputError
from ..model.export import export_coordinates, to_mjcf
from ..model.layout import BODY_Q, LEG_LINKS, LEGS, N_LEGS, N_Q
from .loop import control_sample_k, external_contact_verdict_k, external_touchdown_k
from .scenario import PULSES, ForcePulse, MassChange, TorquePulse
from .status import EV_FAILURE, NO_LEG, ST_FELL, ST_OK, add_event_k

if TYPE_CHECKING:
    from .driver import Run, RunBuffers

__all__ = ["MujocoOptions", "run_mujoco"]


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
            raise InputError(
                f"mujoco options: cone: expected 'elliptic' or 'pyramidal', got {self.cone!r}"
            )


def require_mujoco():
    """The ``mujoco`` module, or an :class:`~fuzzyquad.errors.InputError` saying how to install it."""
    try:
        import mujoco
    except ImportError:
        raise InputError(
            "engine='mujoco' needs the mujoco package: pip install \"fuzzyquad[mujoco]\""
        ) from None
    return mujoco


# A record argument costs numba's dispatcher about 10 us per call for a record of some
# forty fields (it unboxes the record through a memoryview, whose format string it builds
# from the dtype each time); a one-element array of the same record costs a fraction of a
# microsecond. The engine calls compiled code twice a sample, so it passes each record as
# its array (``record.base``) to these kernels, which also do the sample's arithmetic
# that would otherwise be a dozen small numpy calls from Python.
@njit(error_model="numpy")
def _control_sample_k(
    plant,
    nominal,
    gait,
    ctrl,
    fuzzy,
    limits,
    noise,
    sensors,
    k,
    state,
    stance,
    out,
    events,
    dyn_ws,
    ctrl_ws,
    sim_ws,
):
    """:func:`~fuzzyquad.sim.loop.control_sample_k` with each record as its one-element array."""
    return control_sample_k(
        plant[0],
        nominal[0],
        gait[0],
        ctrl[0],
        fuzzy[0],
        limits[0],
        noise,
        sensors[0],
        k,
        state[0],
        stance,
        out,
        events[0],
        dyn_ws[0],
        ctrl_ws[0],
        sim_ws[0],
    )


@njit(error_model="numpy")
def _foot_forces_k(
    geom1,
    geom2,
    frame,
    wrench,
    floor,
    foot_of_geom,
    T_inv,
    qacc,
    fx,
    normal,
    tangential,
    out_forces,
    out_accelerations,
    row,
):
    """The ground's force on each foot (x and z, summed over its contacts) and the
    accelerations in the model's coordinates, recorded at ``row``.

    ``geom1``, ``geom2``, ``frame`` are MuJoCo's contacts (``frame``: the contact frame's
    axes as rows, world coordinates), ``wrench`` their ``mj_contactForce`` (the force on
    ``geom2`` from ``geom1``, in the contact frame); ``foot_of_geom`` the foot of each geom
    (-1 for none)."""
    for m in range(N_LEGS):
        fx[m] = 0.0
        normal[m] = 0.0
    for i in range(geom1.shape[0]):
        g1, g2 = geom1[i], geom2[i]
        if g1 != floor and g2 != floor:
            continue
        g = g2 if g1 == floor else g1
        if g < 0 or foot_of_geom[g] < 0:  # (-1: a contact without a geom, e.g. a flex's)
            continue
        m = foot_of_geom[g]
        sign = 1.0 if g1 == floor else -1.0  # the force on the foot
        fx[m] += sign * (
            frame[i, 0] * wrench[i, 0] + frame[i, 3] * wrench[i, 1] + frame[i, 6] * wrench[i, 2]
        )
        normal[m] += sign * (
            frame[i, 2] * wrench[i, 0] + frame[i, 5] * wrench[i, 1] + frame[i, 8] * wrench[i, 2]
        )
    for m in range(N_LEGS):
        tangential[m] = abs(fx[m])
        out_forces[row, m, 0] = fx[m]
        out_forces[row, m, 1] = normal[m]
    for i in range(N_Q):
        a = 0.0
        for j in range(N_Q):
            a += T_inv[i, j] * qacc[j]
        out_accelerations[row, i] = a


@njit(error_model="numpy")
def _after_sample_k(
    gait,
    limits,
    state,
    stance,
    events,
    k,
    T_inv,
    qpos,
    qvel,
    lift,
    sites,
    geom1,
    geom2,
    floor,
    foot_of_geom,
    foot_radius,
    normal,
    tangential,
    drift,
):
    """The sample's end: the state in the model's coordinates, the swing foot's
    touchdown (its first contact once it has risen: the native engine's arming rule),
    each stance foot's drift from its foothold, the contact verdict. A link's hull on the
    floor (any body but a foot touching the ground) is ``fell``. Returns the status (a
    failure is also an event)."""
    gait, limits, state, events = gait[0], limits[0], state[0], events[0]
    for i in range(geom1.shape[0]):
        other = geom2[i] if geom1[i] == floor else (geom1[i] if geom2[i] == floor else -1)
        if other >= 0 and foot_of_geom[other] < 0:
            add_event_k(events, k * limits.dt, EV_FAILURE, NO_LEG, float(ST_FELL))
            return ST_FELL
    for i in range(N_Q):
        q = 0.0
        qd = 0.0
        for j in range(N_Q):
            q += T_inv[i, j] * (qpos[j] - lift[j])
            qd += T_inv[i, j] * qvel[j]
        state.q[i] = q
        state.qd[i] = qd
    t_next = (k + 1) * limits.dt
    if state.plan[PS_KIND] == PHASE_SWING:
        leg = int(state.plan[PS_LEG])
        if state.armed == 0 and (
            sites[leg, 2] - foot_radius > limits.arm_height
            or t_next - state.plan[PS_T0] > limits.apex_time
        ):
            state.armed = 1
        if state.armed == 1:
            touching = False
            for i in range(geom1.shape[0]):
                for g in (geom1[i], geom2[i]):
                    touching = touching or (g >= 0 and foot_of_geom[g] == leg)
            if touching:
                external_touchdown_k(
                    gait, limits, state, stance, events, t_next, leg, sites[leg, 0], 0.0
                )
    for m in range(N_LEGS):
        drift[m] = abs(sites[m, 0] - state.footholds[m, 0]) if stance[m] else 0.0
    if (
        k == 0
    ):  # the feet start exactly at floor level: the soft contacts engage within the first step
        for m in range(N_LEGS):
            if not normal[m] > 0.0:
                normal[m] = 1.0
    t = k * limits.dt
    status, leg = external_contact_verdict_k(
        limits, state, events, k, t, stance, normal, tangential, drift, limits.slip_distance
    )
    if status != ST_OK:
        add_event_k(events, t, EV_FAILURE, leg, float(status))
    return status


def _contact_arrays(data):
    """The contacts' geoms and frames as contiguous arrays: MuJoCo's are strided views
    (contiguous only for one or no contact, which would compile the kernels once more)."""
    contacts = data.contact
    return (
        np.ascontiguousarray(contacts.geom1),
        np.ascontiguousarray(contacts.geom2),
        np.ascontiguousarray(contacts.frame),
    )


def _array_of(record) -> np.ndarray:
    """The one-element array a record is a view into (written through, as the record)."""
    base = record.base
    if not (isinstance(base, np.ndarray) and base.shape == (1,) and base.dtype == record.dtype):
        raise TypeError(
            f"expected a record of a one-element array, got one of {type(base).__name__}"
        )
    return base.view(np.ndarray)


def _link_bodies():
    """MJCF body name of each link 1..9."""
    names = {9: "body"}
    for leg in LEGS:
        thigh, shank, _ = LEG_LINKS[leg]
        names[thigh + 1] = f"thigh_{leg}"
        names[shank + 1] = f"shank_{leg}"
    return names


def run_mujoco(run: Run, buffers: RunBuffers, options: MujocoOptions | None, bar) -> int:
    """Run samples 0..n on MuJoCo; fills the buffers like the native loop.

    Parameters
    ----------
    run : Run
        The run's configuration, controller, models, plan, perturbations and samples.
    buffers : RunBuffers
        The records and arrays the kernels read and fill.
    options : MujocoOptions, optional
        MuJoCo's settings (default: :class:`MujocoOptions`).
    bar : tqdm progress bar, optional
        Told the simulated seconds every half second.

    Returns
    -------
    int
        The status code.
    """
    ctrl, nominal, plant, plan = run.ctrl, run.nominal, run.plant, run.plan
    perturbations, n, dt = run.perturbations, run.n, run.dt
    limits, state, stance, events = buffers.limits, buffers.state, buffers.stance, buffers.events
    dyn_ws, ctrl_ws, sim_ws = buffers.dyn_ws, buffers.ctrl_ws, buffers.sim_ws
    out, noise = buffers.out, buffers.noise
    sensors_a = buffers.sensors.base  # its one-element array (see above)
    mujoco = require_mujoco()
    opt = options or MujocoOptions()
    substeps = max(1, int(round(dt / opt.timestep)))
    if abs(substeps * opt.timestep - dt) > 1e-12:
        raise InputError(
            f"mujoco options: timestep: must divide the sample time {dt:g} s, got {opt.timestep:g}"
        )
    R = opt.foot_radius
    model = mujoco.MjModel.from_xml_string(
        to_mjcf(
            plant,
            foot_radius=R,
            timestep=opt.timestep,
            integrator=opt.integrator,
            cone=opt.cone,
            impratio=opt.impratio,
            solref=opt.solref,
            solimp=opt.solimp,
        )
    )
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
    foot_geoms = {
        mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"foot_{leg}"): m
        for m, leg in enumerate(LEGS)
    }
    bodies = {
        link: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
        for link, name in _link_bodies().items()
    }
    mass0, inertia0 = model.body_mass.copy(), model.body_inertia.copy()
    factor = {link: 1.0 for link in bodies}

    def k_of(time):
        return min(max(int(round(time / dt)), 0), n + 1)

    changes = sorted(
        ((k_of(p.time), p) for p in perturbations if isinstance(p, MassChange)), key=lambda c: c[0]
    )
    pushes = [
        (k_of(p.start), k_of(p.start + p.duration), p)
        for p in perturbations
        if isinstance(p, PULSES)
    ]
    body = bodies[9]
    shove = np.zeros(3)
    qext = np.zeros(N_Q)
    normal, tangential, drift, fx = (
        np.zeros(N_LEGS),
        np.zeros(N_LEGS),
        np.zeros(N_LEGS),
        np.zeros(N_LEGS),
    )
    foot_of_geom = np.full(model.ngeom, -1, dtype=np.int64)
    for g, m in foot_geoms.items():
        foot_of_geom[g] = m
    wrench = np.zeros((16, 6))
    records = [
        _array_of(r)
        for r in (
            plant.arrays,
            nominal.arrays,
            plan.arrays,
            ctrl.arrays,
            ctrl.fuzzy.arrays,
            limits,
            state,
            events,
            dyn_ws,
            ctrl_ws,
            sim_ws,
        )
    ]
    (
        plant_a,
        nominal_a,
        gait_a,
        ctrl_a,
        fuzzy_a,
        limits_a,
        state_a,
        events_a,
        dyn_a,
        ctrl_ws_a,
        sim_a,
    ) = records
    voltages = sim_ws.voltages  # a view (a record's field access is a slow Python call)
    step_bar = max(1, int(round(0.5 / dt)))
    status = ST_OK
    for k in range(n + 1):
        for k_change, p in changes:  # a mass change in the plant, from its sample on
            if k_change == k:
                b = bodies[p.link]
                factor[p.link] *= p.factor
                model.body_mass[b] = mass0[b] * factor[p.link]
                model.body_inertia[b] = inertia0[b] * factor[p.link]
        status, row = _control_sample_k(
            plant_a,
            nominal_a,
            gait_a,
            ctrl_a,
            fuzzy_a,
            limits_a,
            noise,
            sensors_a,
            k,
            state_a,
            stance,
            out,
            events_a,
            dyn_a,
            ctrl_ws_a,
            sim_a,
        )
        if status != ST_OK:
            break
        if pushes:
            acting = [p for a, b, p in pushes if a <= k < b]
            qext[BODY_Q] = sum(p.torque for p in acting if isinstance(p, TorquePulse))
            data.qfrc_applied[:] = force_map @ qext
            # a force at the rear hip through MuJoCo's own Jacobian of the body's origin
            # (the hip), not the native map: an independent check of J^T F
            shove[0] = sum(p.force for p in acting if isinstance(p, ForcePulse))
            if shove[0] != 0.0:
                # the hip and the Jacobian's motion axes (cdof) where the state is now
                mujoco.mj_kinematics(model, data)
                mujoco.mj_comPos(model, data)
                mujoco.mj_applyFT(
                    model, data, shove, np.zeros(3), data.xpos[body], body, data.qfrc_applied
                )
        data.ctrl[:] = voltages
        for s in range(substeps):
            mujoco.mj_step(model, data)
            if s == 0 or s == substeps - 1:  # (mj_step finds the contacts at the step's start)
                geom1, geom2, frame = _contact_arrays(data)
            if s == 0:  # forces and accelerations of the step's start: the sample's
                ncon = data.ncon
                if ncon > wrench.shape[0]:
                    wrench = np.zeros((2 * ncon, 6))
                for i in range(ncon):
                    mujoco.mj_contactForce(model, data, i, wrench[i])
                _foot_forces_k(
                    geom1,
                    geom2,
                    frame,
                    wrench,
                    floor,
                    foot_of_geom,
                    T_inv,
                    data.qacc,
                    fx,
                    normal,
                    tangential,
                    out.forces,
                    out.accelerations,
                    row,
                )
        mujoco.mj_kinematics(model, data)  # mj_step leaves the positions of the step's start
        status = _after_sample_k(
            gait_a,
            limits_a,
            state_a,
            stance,
            events_a,
            k,
            T_inv,
            data.qpos,
            data.qvel,
            lift,
            data.site_xpos,
            geom1,
            geom2,
            floor,
            foot_of_geom,
            R,
            normal,
            tangential,
            drift,
        )
        if status != ST_OK:
            break
        if bar is not None and k % step_bar == 0 and k:
            bar.update(round(step_bar * dt, 6))
    return status
