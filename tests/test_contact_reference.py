"""Contact dynamics and plastic impacts against Pinocchio, an independent reference.

The reference is Pinocchio (``constraintDynamics`` and ``impulseDynamics`` with rigid
point contacts) run on the URDF that :func:`fuzzyquad.model.export.to_urdf` writes. No
fuzzyquad code computes any part of it: Pinocchio does its own kinematics, inertia and
KKT factorization from the URDF's masses, lengths, CoMs and inertias. fuzzyquad computes
the same quantities from its closed-form Lagrangian (eqs 2-9) and a hand-written Schur
complement. The two share only data: the URDF text, the constant coordinate map ``T`` of
:func:`~fuzzyquad.model.export.export_coordinates` (``q_export = T q``), and the motor
constants, which are read from the robot's raw parameters (``N``, ``K_T``, ``R_a``,
``K_E``, ``B_m``, ``J_m``) here rather than through the package's derived quantities.

How the reference is set up, and why:

* Base. URDF leaves the floating base to its consumer. The exported sagittal plane is x-z
  (z up) with every hinge about ``-y``, while Pinocchio's ``JointModelPlanar`` moves in
  x-y, so the base is a composite joint (prismatic x, prismatic z, revolute about
  ``(0, -1, 0)``) whose coordinates are exactly ``(x_h, y_h, th9)``. Gravity is
  ``(0, 0, -g)``. The motor joints are URDF ``continuous`` joints, stored by Pinocchio as
  ``(cos r, sin r)``, with velocity ``r_dot``.
* Motors. URDF has no motors. The reflected rotor inertia ``N^2 J_m`` goes into
  Pinocchio's joint ``armature``; it acts on the relative joint angles, which are
  Pinocchio's joint coordinates, so it needs no mapping. The motor torque
  ``N K_T / R_a v - N^2 (B_m + K_T K_E / R_a) r_dot`` is passed as ``tau``. The URDF's
  ``<dynamics damping>`` is zeroed in the Pinocchio model so that the damping cannot count
  twice, should a Pinocchio version ever apply it.
* Contacts. Each stance foot is a ``CONTACT_3D`` point contact in ``LOCAL_WORLD_ALIGNED``
  at the URDF's ``foot_X`` frame, anchored to the world at the foothold. Its force
  (``contact_force``) is the ground force on the foot in world axes: x and z are our
  (x, y) force on that foot, and the out-of-plane y component must vanish. That y row of
  the contact Jacobian is identically zero in a planar model (checked below), so the
  Delassus matrix is singular and Pinocchio needs its regularization ``mu > 0``.
  ``impulseDynamics`` (Pinocchio 4.1) does a single regularized solve without proximal
  iterations, so its result carries a bias of about ``mu |impulse| / sigma_min(G)``, with
  ``sigma_min(G)`` down to 1.3e-3 for paper-literal's heavy rotors (measured there: 8e-9 N s
  at ``mu = 1e-14``, 8e-11 at ``1e-16``, round-off from ``1e-18`` on). Since the
  out-of-plane rows are exactly zero, ``mu = 1e-20`` only gives them a non-zero pivot and
  leaves the in-plane solve exact to round-off; the same setting is used for
  ``constraintDynamics`` (whose proximal iterations would remove the bias anyway).
* Baumgarte. fuzzyquad's ``J qdd + Jdot qd = -alpha J qd - beta (p - p*)`` is Pinocchio's
  corrector with ``Kd = alpha`` and ``Kp = beta`` and the contact anchored at ``p*``. The
  main tests use the exact constraint, ``(alpha, beta) = (0, 0)`` on both sides, with the
  footholds at the current foot positions and ``qd`` projected so that the stance feet are
  at rest (admissible states). A separate test drops both simplifications.
* Impact. fuzzyquad's impact inertia includes the rotors (``Mt = M + S^T N^2 J_m S``), so
  the reference keeps the armature there too (``r_coeff = 0``, plastic). A negative
  control checks that the comparison would see a missing armature.

Coordinates: Pinocchio's velocities are ``P T qd`` with ``P`` the permutation from the
export order (x_h, y_h, th9, hip_A, knee_A, ...) to Pinocchio's dof order, found by joint
name; accelerations map back by ``(P T)^-1``. Contact forces and impulses are world
vectors at the feet and need no map.

Tolerance: ``|ours - reference| <= 2e-13 * max(1, max |reference|)`` for each quantity
(accelerations, forces, velocities, impulses) of each case, i.e. 2e-13 relative to the
quantity's scale in SI units, and absolute below 1 (the suite passes at 3e-14). Relative to the scale, the measured
maxima are at most 2.2e-14 (the test docstrings give the absolute figures too): both
sides agree to round-off. An explicit-Jacobian KKT solve in Pinocchio
(``pin.forwardDynamics`` with ``getFrameJacobian`` and the feet's classical
accelerations) scatters as much from ``constraintDynamics`` as fuzzyquad does, so the
paper-literal preset's larger absolute force differences (1e-11 N at 4e3 N) are the
conditioning of its 51 kg m^2 rotors, not a modelling difference.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from conftest import random_state, require_module

import fuzzyquad as fq
from fuzzyquad.model.export import export_coordinates, to_urdf

# Pinocchio (PyPI package "pin") is a test dependency, in the "test" extra next to MuJoCo:
# missing, these tests fail under CI=true and skip elsewhere.
pin = require_module("pinocchio", "PyPI 'pin', in the test extra: pip install -e '.[test]'")

LEGS = "ABCD"
#: Every subset of the feet: the empty stance (free flight) and the 15 non-empty ones.
ALL_STANCES = tuple("".join(c) for k in range(5) for c in itertools.combinations(LEGS, k))
CONTACT_STANCES = tuple(s for s in ALL_STANCES if s)
PRESETS = ("paper", "paper-literal")
TOL = 2e-13  # about 10x the largest measured difference, 2.2e-14 of the scale
N_STATES = 4
#: Rotor-free reference must differ from ours by at least this much (negative control).
ARMATURE_EFFECT = 1e-6


def motor_torques(robot, relative_rates, voltages):
    """Joint torques of the eight geared DC motors, from the raw Table 1 constants.

    ``tau = N K_T / R_a v - N^2 (B_m + K_T K_E / R_a) r_dot``: armature current times the
    torque constant, through the gear, with the back-EMF and the rotor's viscous friction.
    """
    motors = robot.motors
    N = np.asarray(motors.gear_ratio)
    K_T, K_E = np.asarray(motors.K_T), np.asarray(motors.K_E)
    R_a, B_m = np.asarray(motors.R_a), np.asarray(motors.B_m)
    voltages = np.asarray(voltages, dtype=float)
    if motors.saturate:
        voltages = np.clip(voltages, -motors.V_t, motors.V_t)
    return N * K_T / R_a * voltages - N**2 * (B_m + K_T * K_E / R_a) * relative_rates


class PinocchioQuadruped:
    """The exported URDF in Pinocchio, with a planar base, rotors and point contacts.

    Parameters
    ----------
    robot : fuzzyquad.Robot
    armature : bool
        Give the motor joints the reflected rotor inertia ``N^2 J_m`` (default True, as
        fuzzyquad's dynamics and impact); False only for the negative control.
    """

    #: Proximal settings (absolute accuracy, mu, max iterations); see the module docstring.
    PROXIMAL = (1e-14, 1e-20, 20)

    def __init__(self, robot, *, armature: bool = True):
        self.robot = robot
        base = pin.JointModelComposite()
        base.addJoint(pin.JointModelPX())
        base.addJoint(pin.JointModelPZ())
        base.addJoint(pin.JointModelRevoluteUnaligned(0.0, -1.0, 0.0))
        model = pin.buildModelFromXML(to_urdf(robot), base)
        model.gravity.linear = np.array([0.0, 0.0, -robot.gravity])
        model.damping[:] = 0.0  # damping is part of the motor torque passed as tau
        model.friction[:] = 0.0
        assert model.nv == 11
        motors = robot.motors
        self.motor_v = []  # Pinocchio velocity index of each motor joint
        self.motor_q = []  # and its (cos, sin) configuration index
        for m, name in enumerate(fq.model.MOTOR_NAMES):
            joint = model.getJointId(name)
            assert joint < model.njoints, f"URDF has no joint {name}"
            self.motor_v.append(model.idx_vs[joint])
            self.motor_q.append(model.idx_qs[joint])
            if armature:
                model.armature[model.idx_vs[joint]] = motors.gear_ratio[m] ** 2 * motors.J_m[m]
        base_id = model.getJointId("root_joint")
        base_v, base_q = model.idx_vs[base_id], model.idx_qs[base_id]
        self.base_q = [base_q, base_q + 1, base_q + 2]
        # P maps the export order (x_h, y_h, th9, motors) onto Pinocchio's dof order.
        P = np.zeros((11, 11))
        for k, index in enumerate([base_v, base_v + 1, base_v + 2] + self.motor_v):
            P[index, k] = 1.0
        self.PT = P @ export_coordinates()
        self.PT_inv = np.linalg.inv(self.PT)
        self.model = model
        self.feet = {leg: model.getFrameId(f"foot_{leg}") for leg in LEGS}
        assert all(f < len(model.frames) for f in self.feet.values()), "URDF has no foot frames"

    # ------------------------------------------------------------------ coordinates
    def configuration(self, q):
        """Pinocchio configuration of ``q`` (ours): base slides and angle, (cos, sin) per motor."""
        q_export = export_coordinates() @ np.asarray(q, dtype=float)
        config = pin.neutral(self.model)
        config[self.base_q] = q_export[:3]
        for m, index in enumerate(self.motor_q):
            config[index] = np.cos(q_export[3 + m])
            config[index + 1] = np.sin(q_export[3 + m])
        return config

    def velocity(self, qd):
        """Pinocchio velocity (11,) of our ``qd``."""
        return self.PT @ np.asarray(qd, dtype=float)

    def kinematics(self, q):
        """Foot positions (4, 2) and foot Jacobians (4, 2, 11) in our coordinates (x, y = world z)."""
        data = self.model.createData()
        pin.computeJointJacobians(self.model, data, self.configuration(q))
        pin.updateFramePlacements(self.model, data)
        positions = np.empty((4, 2))
        jacobians = np.empty((4, 2, 11))
        for m, leg in enumerate(LEGS):
            J = pin.getFrameJacobian(self.model, data, self.feet[leg], pin.LOCAL_WORLD_ALIGNED)
            # the out-of-plane row must be exactly zero: it is what the tiny mu regularizes
            assert np.all(J[1] == 0.0) and np.all(J[3] == 0.0) and np.all(J[5] == 0.0)
            positions[m] = data.oMf[self.feet[leg]].translation[[0, 2]]
            jacobians[m] = J[[0, 2]] @ self.PT
        return positions, jacobians

    def admissible_velocity(self, q, qd, stance):
        """``qd`` projected onto the velocities that keep the stance feet at rest."""
        if not stance:
            return np.array(qd, dtype=float)
        _, jacobians = self.kinematics(q)
        J = np.vstack([jacobians[LEGS.index(leg)] for leg in stance])
        return qd - np.linalg.lstsq(J, J @ qd, rcond=None)[0]

    # ------------------------------------------------------------------ contacts
    def _contacts(self, q, stance, footholds, gains):
        """Rigid point contacts of the feet in ``stance``, anchored at the footholds."""
        if footholds is None:
            footholds, _ = self.kinematics(q)
        alpha, beta = gains
        models = pin.StdVec_RigidConstraintModel()
        datas = pin.StdVec_RigidConstraintData()
        for leg in stance:
            frame = self.model.frames[self.feet[leg]]
            x, y = footholds[LEGS.index(leg)]
            anchor = pin.SE3(np.eye(3), np.array([x, 0.0, y]))
            contact = pin.RigidConstraintModel(
                pin.ContactType.CONTACT_3D,
                self.model,
                frame.parentJoint,
                frame.placement,
                0,
                anchor,
                pin.LOCAL_WORLD_ALIGNED,
            )
            contact.m_baumgarte_parameters.Kp = beta
            contact.m_baumgarte_parameters.Kd = alpha
            models.append(contact)
            datas.append(contact.createData())
        data = self.model.createData()
        pin.initConstraintDynamics(self.model, data, models, datas)
        return data, models, datas

    @staticmethod
    def _per_foot(stance, datas):
        """World x, z of each contact's force or impulse as our (4, 2); the y parts (must be 0)."""
        out = np.zeros((4, 2))
        out_of_plane = [0.0]
        for leg, contact in zip(stance, datas):
            force = contact.contact_force.linear
            out[LEGS.index(leg)] = force[[0, 2]]
            out_of_plane.append(abs(force[1]))
        return out, max(out_of_plane)

    def forward_dynamics(self, q, qd, voltages, stance, *, footholds=None, gains=(0.0, 0.0)):
        """Accelerations (ours, 11) and ground forces (4, 2) by ``pin.constraintDynamics``."""
        v = self.velocity(qd)
        tau = np.zeros(11)
        tau[self.motor_v] = motor_torques(self.robot, v[self.motor_v], voltages)
        data, models, datas = self._contacts(q, stance, footholds, gains)
        settings = pin.ProximalSettings(*self.PROXIMAL)
        a = pin.constraintDynamics(
            self.model, data, self.configuration(q), v, tau, models, datas, settings
        )
        forces, out_of_plane = self._per_foot(stance, datas)
        assert out_of_plane == 0.0
        return self.PT_inv @ a, forces

    def impact(self, q, qd, stance):
        """Velocities after (ours, 11) and impulses (4, 2) by ``pin.impulseDynamics``, plastic."""
        data, models, datas = self._contacts(q, stance, None, (0.0, 0.0))
        settings = pin.ProximalSettings(*self.PROXIMAL)
        v_plus = pin.impulseDynamics(
            self.model, data, self.configuration(q), self.velocity(qd), models, datas, 0.0, settings
        )
        impulses, out_of_plane = self._per_foot(stance, datas)
        assert out_of_plane == 0.0
        return self.PT_inv @ v_plus, impulses


@pytest.fixture(scope="module", params=PRESETS)
def setup(request):
    """(robot, its Pinocchio reference) for each preset."""
    robot = fq.load_robot(request.param)
    return robot, PinocchioQuadruped(robot)


def regular_states(robot, reference, rng, n, *, speed=1.0):
    """``n`` bent-knee states (conftest's ``random_state``) where all four feet are regular.

    A state is kept only if the 8 x 11 Jacobian of all four feet has full rank with
    margin (every stance's Jacobian is a subset of its rows, so then every stance is
    regular): straight legs, where the contact forces are not unique, are skipped.
    """
    states = []
    while len(states) < n:
        q, qd = random_state(robot, rng, speed=speed)
        _, jacobians = reference.kinematics(q)
        s = np.linalg.svd(jacobians.reshape(8, 11), compute_uv=False)
        if s[-1] > 1e-3 * s[0]:
            states.append((q, qd))
    return states


def assert_matches(ours, reference, what):
    """``|ours - reference| <= TOL * max(1, max |reference|)``: 2e-13 of the quantity's scale."""
    scale = max(1.0, float(np.abs(reference).max()))
    np.testing.assert_allclose(
        ours,
        reference,
        rtol=0,
        atol=TOL * scale,
        err_msg=f"{what} (tolerance {TOL:g} x scale {scale:.3g})",
    )


def test_reference_model_matches_the_robot(setup):
    """Mass, feet and motor map of the reference agree with the package (sanity of the setup)."""
    robot, reference = setup
    assert np.isclose(sum(inertia.mass for inertia in reference.model.inertias), robot.total_mass)
    rng = np.random.default_rng(7)
    q, qd = random_state(robot, rng)
    positions, jacobians = reference.kinematics(q)
    np.testing.assert_allclose(positions, fq.model.foot_positions(robot, q), rtol=0, atol=1e-12)
    np.testing.assert_allclose(jacobians, fq.model.foot_jacobians(robot, q), rtol=0, atol=1e-12)
    # our generalized motor force is T^T (motor torques on the relative joints)
    voltages = rng.uniform(-48, 48, size=8)
    tau = np.zeros(11)
    tau[reference.motor_v] = motor_torques(
        robot, reference.velocity(qd)[reference.motor_v], voltages
    )
    np.testing.assert_allclose(
        reference.PT.T @ tau,
        fq.model.motor_generalized_force(robot, qd, voltages),
        rtol=0,
        atol=1e-12,
    )


def test_forward_dynamics_matches_pinocchio_constraint_dynamics(setup, rng):
    """Constrained accelerations and ground forces, every stance (16), nonzero voltages.

    Reference: ``pin.constraintDynamics`` with 3D point contacts, corrector gains zero, at
    admissible states (stance feet at rest, footholds where the feet are), voltages
    uniform in +-48 V. Measured maxima over 4 states x 16 stances, absolute (relative to
    the scale): paper |dqdd| 2.0e-13 (1.0e-14), qdd up to 160 rad/s^2, |dF| 2.8e-13 N
    (2.4e-15), forces up to 260 N; paper-literal |dqdd| 4.9e-14 (1.3e-14), qdd up to
    10 rad/s^2, |dF| 7.2e-12 N (1.1e-14), forces up to 640 N.
    """
    robot, reference = setup
    for i, (q, qd) in enumerate(regular_states(robot, reference, rng, N_STATES)):
        voltages = rng.uniform(-48, 48, size=8)
        footholds, _ = reference.kinematics(q)
        for stance in ALL_STANCES:
            qd_stance = reference.admissible_velocity(q, qd, stance)
            qdd, forces, status = fq.model.forward_dynamics(
                robot,
                q,
                qd_stance,
                voltages,
                stance,
                footholds=footholds,
                baumgarte=(0.0, 0.0),
                singular="raise",
                return_status=True,
            )
            assert status == fq.model.STATUS_OK
            qdd_ref, forces_ref = reference.forward_dynamics(q, qd_stance, voltages, stance)
            where = f"{robot.name}, state {i}, stance {stance or '(none)'!r}"
            assert_matches(qdd, qdd_ref, f"qdd, {where}")
            assert_matches(forces, forces_ref, f"forces, {where}")


def test_impact_matches_pinocchio_impulse_dynamics(setup, rng):
    """Plastic impact onto every non-empty stance (15), arbitrary pre-impact velocities.

    Reference: ``pin.impulseDynamics`` with ``r_coeff = 0`` and the same 3D point contacts,
    rotor armature included (as in fuzzyquad's impact inertia). Measured maxima over
    4 states x 15 stances, absolute (relative to the scale): paper |dqd+| 1.1e-14 (2.1e-15),
    qd+ up to 9 m/s or rad/s, |dimpulse| 3.9e-14 N s (1.9e-15), impulses up to 32 N s;
    paper-literal |dqd+| 2.5e-14 (2.2e-14), qd+ up to 7.6, |dimpulse| 2.8e-12 N s
    (1.4e-14), impulses up to 910 N s.
    """
    robot, reference = setup
    for i, (q, qd) in enumerate(regular_states(robot, reference, rng, N_STATES, speed=2.0)):
        _, jacobians = reference.kinematics(q)
        for stance in CONTACT_STANCES:
            qd_plus, impulses, status = fq.model.impact(
                robot, q, qd, stance, singular="raise", return_status=True
            )
            assert status == fq.model.STATUS_OK
            qd_plus_ref, impulses_ref = reference.impact(q, qd, stance)
            where = f"{robot.name}, state {i}, stance {stance!r}"
            assert_matches(qd_plus, qd_plus_ref, f"qd+, {where}")
            assert_matches(impulses, impulses_ref, f"impulses, {where}")
            # plastic: the stance feet end at rest (our result, the reference's kinematics)
            for leg in stance:
                np.testing.assert_allclose(jacobians[LEGS.index(leg)] @ qd_plus, 0.0, atol=1e-12)


def test_baumgarte_terms_match_pinocchio_corrector(setup, rng):
    """Away from the constraint manifold: moving feet, displaced footholds, gains on.

    fuzzyquad's ``(alpha, beta)`` is Pinocchio's ``(Kd, Kp)`` with the contact anchored at
    the foothold; ``qd`` is not projected, so this also checks that both use the foot's
    classical acceleration ``J qdd + Jdot qd``. Measured maxima over 2 states x 15 stances,
    absolute (relative to the scale): paper |dqdd| 1.7e-13 (1.9e-15), |dF| 4.0e-13 N
    (1.8e-15), forces up to 320 N; paper-literal |dqdd| 1.1e-13 (3.9e-15), |dF| 1.6e-11 N
    (1.1e-14), forces up to 4.1e3 N.
    """
    robot, reference = setup
    gains = (20.0, 100.0)  # alpha 1/s, beta 1/s^2
    for i, (q, qd) in enumerate(regular_states(robot, reference, rng, 2)):
        voltages = rng.uniform(-48, 48, size=8)
        footholds = reference.kinematics(q)[0] + rng.uniform(-0.05, 0.05, size=(4, 2))
        for stance in CONTACT_STANCES:
            qdd, forces = fq.model.forward_dynamics(
                robot,
                q,
                qd,
                voltages,
                stance,
                footholds=footholds,
                baumgarte=gains,
                singular="raise",
            )
            qdd_ref, forces_ref = reference.forward_dynamics(
                q, qd, voltages, stance, footholds=footholds, gains=gains
            )
            where = f"{robot.name}, state {i}, stance {stance!r}"
            assert_matches(qdd, qdd_ref, f"qdd, {where}")
            assert_matches(forces, forces_ref, f"forces, {where}")


@pytest.mark.parametrize("preset", PRESETS)
def test_reference_sees_the_rotor_inertia(preset, rng):
    """Negative control: a reference without rotor armature disagrees, so the checks above
    do test the armature in the constrained dynamics and in the impact inertia."""
    robot = fq.load_robot(preset)
    bare = PinocchioQuadruped(robot, armature=False)
    ((q, qd),) = regular_states(robot, bare, rng, 1, speed=2.0)
    voltages = rng.uniform(-48, 48, size=8)
    qd_stance = bare.admissible_velocity(q, qd, "BCD")
    qdd, _ = fq.model.forward_dynamics(robot, q, qd_stance, voltages, "BCD")
    assert (
        np.abs(qdd - bare.forward_dynamics(q, qd_stance, voltages, "BCD")[0]).max()
        > ARMATURE_EFFECT
    )
    qd_plus, _ = fq.model.impact(robot, q, qd, "ABCD")
    assert np.abs(qd_plus - bare.impact(q, qd, "ABCD")[0]).max() > ARMATURE_EFFECT
