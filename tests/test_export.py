"""The model against MuJoCo, through the exported MJCF and URDF (an independent reference)."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import mujoco  # a test dependency: missing it is a failure, not a skip
import numpy as np
import pytest
from conftest import random_state

import fuzzyquad as fq
from fuzzyquad.model.export import export_coordinates, to_mjcf, to_urdf, write_model

M = fq.model
T = export_coordinates()


def mj_model(robot, armature=True):
    m = mujoco.MjModel.from_xml_string(to_mjcf(robot))
    m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    if not armature:
        m.dof_armature[:] = 0.0
    return m


def mj_eval(m, q, qd, ctrl=None):
    d = mujoco.MjData(m)
    d.qpos[:] = T @ q
    d.qvel[:] = T @ qd
    if ctrl is not None:
        d.ctrl[:] = ctrl
    mujoco.mj_forward(m, d)
    Mfull = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, Mfull)
    return d, T.T @ Mfull @ T, T.T @ d.qfrc_bias


def test_mass_matrix_and_bias_match_mujoco(robot, rng):
    m0, m1 = mj_model(robot, armature=False), mj_model(robot)
    for _ in range(20):
        q, qd = random_state(robot, rng, spread=1.0, speed=2.0)
        # measured 2.1e-14 (|M| up to 54), 2.3e-13 (|h| up to 920), 2.1e-14; bounds 9x-10x
        _, Mmj, hmj = mj_eval(m0, q, qd)
        np.testing.assert_allclose(M.mass_matrix(robot, q), Mmj, rtol=0, atol=2e-13)
        np.testing.assert_allclose(M.bias_forces(robot, q, qd), hmj, rtol=0, atol=2e-12)
        _, Mmj1, _ = mj_eval(m1, q, qd)
        np.testing.assert_allclose(M.mass_matrix(robot, q, armature=True), Mmj1, rtol=0, atol=2e-13)


@pytest.mark.parametrize("preset", ["paper", "paper-literal"])
def test_motor_model_and_free_dynamics_match_mujoco(rng, preset):
    """Joint armature, damping and motor gear of the MJCF reproduce the motor model."""
    robot = fq.load_robot(preset)
    m = mj_model(robot)
    for _ in range(5):
        q, qd = random_state(robot, rng, spread=1.0, speed=2.0)
        v = rng.uniform(-48, 48, size=8)
        d, _, _ = mj_eval(m, q, qd, ctrl=v)
        # measured 0 (|force| up to 96); bound a few ulp
        np.testing.assert_allclose(
            M.motor_generalized_force(robot, qd, v),
            T.T @ (d.qfrc_actuator + d.qfrc_passive),
            rtol=0,
            atol=1e-13,
        )
        qdd, _ = M.forward_dynamics(robot, q, qd, v, "")
        # measured 7.5e-13 (|qdd| up to 370); bound 7x
        np.testing.assert_allclose(T @ qdd, d.qacc, rtol=0, atol=5e-12)


def test_feet_match_mujoco_sites(robot, rng):
    m = mj_model(robot)
    for _ in range(5):
        q, _ = random_state(robot, rng, spread=1.0)
        d, _, _ = mj_eval(m, q, np.zeros(11))
        feet = np.array([d.site(f"foot_{leg}").xpos[[0, 2]] for leg in "ABCD"])
        # measured 4.4e-16 and 2.2e-16; bounds 7x, 9x
        np.testing.assert_allclose(feet, M.foot_positions(robot, q), rtol=0, atol=3e-15)
        np.testing.assert_allclose(
            d.subtree_com[1][[0, 2]], M.center_of_mass(robot, q), rtol=0, atol=2e-15
        )


def test_urdf_loads_in_mujoco_with_same_dynamics(robot, rng):
    spec = mujoco.MjSpec.from_string(to_urdf(robot))
    body = spec.body("body")
    body.add_joint(name="x_h", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[1, 0, 0])
    body.add_joint(name="y_h", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 0, 1])
    body.add_joint(name="th9", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, -1, 0])
    m = spec.compile()
    m.opt.gravity[:] = [0, 0, -robot.gravity]
    names = ["x_h", "y_h", "th9"] + list(M.MOTOR_NAMES)
    dof = [m.jnt_dofadr[m.joint(n).id] for n in names]  # map MuJoCo's order to ours
    P = np.zeros((11, 11))
    P[dof, np.arange(11)] = 1.0
    assert m.body_mass.sum() == pytest.approx(robot.total_mass, rel=1e-15)  # measured 0
    for _ in range(10):
        q, qd = random_state(robot, rng, spread=1.0, speed=2.0)
        d = mujoco.MjData(m)
        d.qpos[:] = P @ T @ q
        d.qvel[:] = P @ T @ qd
        mujoco.mj_forward(m, d)
        Mf = np.zeros((11, 11))
        mujoco.mj_fullM(m, d, Mf)
        TP = P @ T
        # measured 2.1e-14 (|M| up to 54) and 2.3e-13 (|h| up to 640); bounds 9x
        np.testing.assert_allclose(TP.T @ Mf @ TP, M.mass_matrix(robot, q), rtol=0, atol=2e-13)
        np.testing.assert_allclose(
            TP.T @ d.qfrc_bias, M.bias_forces(robot, q, qd), rtol=0, atol=2e-12
        )


def test_mjcf_feet_touch_the_floor_in_the_standing_keyframe(robot):
    """Only the four foot spheres collide, with the floor, when the robot stands."""
    from fuzzyquad.model.export import FOOT_RADIUS

    q = M.standing_pose(robot, 1.05)
    m = mujoco.MjModel.from_xml_string(to_mjcf(robot, pose=q))
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    d.qpos[1] += FOOT_RADIUS - 1e-3  # 1 mm penetration
    mujoco.mj_forward(m, d)
    touching = sorted(m.geom(int(c.geom[1])).name for c in d.contact[: d.ncon])
    assert touching == ["foot_A", "foot_B", "foot_C", "foot_D"]
    np.testing.assert_allclose(
        [c.dist for c in d.contact[: d.ncon]], -1e-3, rtol=0, atol=1e-15
    )  # measured 9.5e-17


def test_written_files(robot, tmp_path):
    xml = write_model(robot, tmp_path / "robot.xml")
    urdf = write_model(robot, tmp_path / "robot.urdf")
    masses = [float(e.get("value")) for e in ET.parse(urdf).getroot().iter("mass")]
    assert sorted(masses) == sorted(robot.links.mass)
    root = ET.parse(xml).getroot()
    assert len(root.findall(".//motor")) == 8
    with pytest.raises(fq.InputError, match="format"):
        write_model(robot, tmp_path / "robot.obj")
    assert not list(tmp_path.glob("*.tmp"))


def test_a_failed_write_leaves_no_temporary_file(robot, tmp_path, monkeypatch):
    """write_model through the atomic writer: when the rename fails (the destination is a
    folder) or Ctrl-C arrives while the data is flushed, the error propagates and the
    folder holds no ``.tmp`` (a writer without clean-up leaves one in both) and no model file."""
    import os

    (tmp_path / "robot.xml").mkdir()
    with pytest.raises(IsADirectoryError):
        write_model(robot, tmp_path / "robot.xml")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["robot.xml"]

    def interrupted(fd):
        raise KeyboardInterrupt

    monkeypatch.setattr(os, "fsync", interrupted)
    with pytest.raises(KeyboardInterrupt):
        write_model(robot, tmp_path / "robot.urdf")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["robot.xml"]
