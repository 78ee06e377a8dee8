"""MuJoCo as the second plant (fuzzyquad.sim.mujoco_engine): the nominal walk beside the
native engine, and each MuJoCo-side failure status provoked."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import require_module

import fuzzyquad as fq

require_module("mujoco")  # part of the test extra: installed by .ci/run

CFG = fq.load_config("paper")


@pytest.fixture(scope="module", params=["fuzzy", "backstepping"])
def walks(request):
    return (
        fq.simulate(CFG, request.param, 20.0, engine="mujoco"),
        fq.simulate(CFG, request.param, 20.0),
    )


def _weight_balance(r, start=1000):
    """The mean recorded normal force from sample ``start`` on over what Newton's law asks of
    it, m (g + the CoM's mean vertical acceleration), minus 1: the CoM's rates taken from
    its recorded path, so the ratio depends on the run's physics, not on how far the
    body happens to rise or fall in the window on one MuJoCo release."""
    com_y = r.center_of_mass()[:, 1]
    rate = np.gradient(com_y, r.t)
    acceleration = (rate[-1] - rate[start]) / (r.t[-1] - r.t[start])
    robot = CFG.robot
    return (
        r.forces[start:, :, 1].sum(axis=1).mean()
        / (robot.total_mass * (robot.gravity + acceleration))
        - 1.0
    )


def test_nominal_walk_agrees_with_the_native_engine(walks):
    """20 s, status ok on both engines, the same 23 touchdowns in the order ACBD; on MuJoCo's
    soft contacts the worst tracking error is 0.89 mrad against 0.035 native (bound 1.5 mrad)
    and the CoM path stays within 12.7 mm of the native one (bound 20 mm); the ground
    carries the robot's weight and its CoM's acceleration (mean normal force 529.9 N, 54 kg
    x g = 529.7 N; Newton's law with the CoM's own acceleration closes to 3.2e-6, bound
    1e-4: a mean over 19 000 samples of forces sampled once a millisecond)."""
    mj, native = walks
    assert mj.status == native.status == "ok" and mj.t[-1] == pytest.approx(20.0)
    assert mj.meta["engine"] == "mujoco"
    lands = "".join(e["leg"] for e in mj.events_of("touchdown"))
    assert lands == "".join(e["leg"] for e in native.events_of("touchdown"))
    assert np.nanmax(np.abs(mj.tracking_error)) < 1.5e-3
    assert np.abs(mj.center_of_mass()[:, 0] - native.center_of_mass()[:, 0]).max() < 0.02
    assert abs(_weight_balance(mj)) < 1e-4


@pytest.mark.parametrize(
    "name, config, kwargs, status",
    [
        (
            "a 400 N m push lifts a stance foot",
            CFG,
            dict(perturbations=(fq.TorquePulse(3.0, 0.15, 400.0),)),
            "foot_lifted",
        ),
        (
            "friction 0.05: a foot slides",
            CFG,
            dict(plant=CFG.robot.with_overrides({"contact.friction": 0.05})),
            "slipped",
        ),
        (
            "1 V motors, every other criterion relaxed: the robot falls",
            CFG.with_overrides(
                {
                    "simulation.tracking_bound": 100.0,
                    "simulation.violation_window": 1.0,
                    "simulation.violation_time": 0.999,
                }
            ),
            dict(plant=CFG.robot.with_overrides({"motor.saturate": True, "motor.V_t": 1.0})),
            "fell",
        ),
        (
            "8% noise, the strict controller rule",
            CFG.with_overrides({"simulation.strict_controller": True}),
            dict(perturbations=(fq.SensorNoise(0.08),)),
            "control_failed",
        ),
    ],
)
def test_failure_statuses(name, config, kwargs, status):
    r = fq.simulate(config, "fuzzy", 5.0, engine="mujoco", **kwargs)
    assert r.status == status, name
    assert r.events[-1]["kind"] == "failure" and r.events[-1]["value"] == status


def test_a_link_on_the_floor_is_a_fall_on_mujoco():
    """On MuJoCo any body but a foot touching the ground is ``fell`` (the links' collision
    hulls of the MJCF). 1 V motors with the fall height at 1 mm and every other criterion
    relaxed: the legs fold until a shank lies on the floor, 0.485 s (measured), while both
    hips are still 0.28 m and more up and every knee 4 cm or more: no height rule could
    have called it, and the native engine, which has no hulls, calls it 9 ms later (0.494 s),
    when a knee reaches the ground. (Its slip bound is relaxed too: on the unilateral native
    ground foot A slides past 5 mm at 0.466 s as the legs fold.)"""
    cfg = CFG.with_overrides(
        {
            "simulation.tracking_bound": 100.0,
            "simulation.violation_window": 1.0,
            "simulation.violation_time": 0.999,
            "simulation.fall_height": 0.001,
            "simulation.slip_distance": 1.0,
        }
    )
    weak = CFG.robot.with_overrides({"motor.saturate": True, "motor.V_t": 1.0})
    r = fq.simulate(cfg, "fuzzy", 5.0, engine="mujoco", plant=weak)
    assert r.status == "fell" and r.t[-1] == pytest.approx(0.485, abs=0.01)
    p = fq.model.points(CFG.robot, r.q[-1])
    assert p["rear_hip"][1] > 0.2 and p["front_hip"][1] > 0.2 and p["knee"][:, 1].min() > 0.02
    native = fq.simulate(cfg, "fuzzy", 5.0, plant=weak)
    assert native.status == "fell" and native.t[-1] > r.t[-1]


@pytest.mark.parametrize("controller", ["fuzzy", "backstepping"])
def test_the_paper_noise_walks_on_mujoco_with_the_tracking_relaxed(controller):
    """8% noise (seed 0) on MuJoCo: the QP has no exact solution in most samples (3.66 s
    and 3.62 s of 5 s, measured), the relaxed QP keeps the feet on the ground, and the robot
    walks on (``ok``; worst tracking error 2.5 mrad and 2.4 mrad; CoM at 5 s 0.8297 m,
    3.6 mm short of the noiseless walk's 0.8334 m)."""
    r = fq.simulate(CFG, controller, 5.0, [fq.SensorNoise(0.08)], engine="mujoco", seed=0)
    s = r.summary()
    assert r.status == "ok" and r.t[-1] == 5.0
    assert 3.0 < s["qp_infeasible_s"] < 4.2  # more than 60% of the samples
    assert s["relaxation_failed_s"] == 0.0
    assert s["max_tracking_error_rad"] < 5e-3
    nominal = fq.simulate(CFG, controller, 5.0, engine="mujoco").summary()
    assert abs(s["com_x_end_m"] - nominal["com_x_end_m"]) < 6e-3


def test_two_mass_changes_at_one_sample():
    """Two changes at one sample (body +20%, link 2 +10%) both reach MuJoCo's model: over
    0.4-1 s the ground carries (54 + 2 + 0.7) / 54 = 1.0500 times the nominal walk's load
    (measured 1.0499; 551.7 N against 525.5 N, the walk's own dynamics shaving both alike)."""
    heavy = fq.simulate(
        CFG, "fuzzy", 1.0, [fq.MassChange(0.1, 1.2, 9), fq.MassChange(0.1, 1.1, 2)], engine="mujoco"
    )
    nominal = fq.simulate(CFG, "fuzzy", 1.0, engine="mujoco")
    assert heavy.ok and nominal.ok

    def load(r):
        late = r.t > 0.4
        return np.where(r.stance[late], r.forces[late, :, 1], 0.0).sum(axis=1).mean()

    assert load(heavy) / load(nominal) == pytest.approx(56.7 / 54.0, rel=1e-3)


@pytest.mark.boundscheck
def test_no_spurious_lift_at_the_start():
    """The feet start exactly at floor level; the soft contacts engage within the first step,
    which is not a lifted foot."""
    r = fq.simulate(CFG, "fuzzy", 0.2, engine="mujoco")
    assert r.ok and len(r.events) == 0  # the first lift-off is at 0.25 s
    assert np.all(
        r.forces[1:, :, 1] > 0.0
    )  # every foot carries from the second sample on (measured)


def test_bad_engine():
    with pytest.raises(fq.InputError, match="engine"):
        fq.simulate(CFG, "fuzzy", 0.1, engine="bullet")


def test_two_mujoco_steps_per_sample():
    """With 0.5 ms MuJoCo steps (two per control sample: the forces are those of the first,
    the touchdown check uses the contacts of the last), the first two touchdowns land at
    0.848 and 1.695 s (measured; bound 1.5 samples), one and two samples before the 1 ms
    walk's 0.849 and 1.697 s (native 0.8498, 1.6998 s), and the ground carries the weight
    and the CoM's acceleration (531.8 N measured, 0.39% above 54 kg x g = 529.7 N, the CoM
    rising over the window; Newton's law with its own acceleration closes to 8.6e-5, bound
    1e-3: a mean over 1000 samples of the forces of every other MuJoCo step)."""
    from fuzzyquad.sim.mujoco_engine import MujocoOptions

    r = fq.simulate(CFG, "fuzzy", 2.0, engine="mujoco", mujoco_options=MujocoOptions(timestep=5e-4))
    assert r.ok
    lands = r.events_of("touchdown")
    assert [e["leg"] for e in lands] == ["A", "C"]
    assert [e["time"] for e in lands] == pytest.approx([0.848, 1.695], abs=1.5e-3)
    assert abs(_weight_balance(r)) < 1e-3
    with pytest.raises(fq.InputError, match="timestep"):
        fq.simulate(CFG, "fuzzy", 0.1, engine="mujoco", mujoco_options=MujocoOptions(timestep=3e-4))


def test_a_force_at_the_rear_hip_is_the_generalized_force_of_x_h():
    """The native engine applies a horizontal force F at the rear hip as the generalized
    force (F, 0, ..., 0) on q (the hip is q's origin); the MuJoCo plant applies it with
    ``mj_applyFT`` at the body's origin, through MuJoCo's own Jacobian. Mapped back to q
    (f_q = T^T f_export) the two agree at random configurations: measured 0 (exact),
    asserted to 1e-12 N."""
    import mujoco

    from fuzzyquad.model.export import export_coordinates, to_mjcf

    model = mujoco.MjModel.from_xml_string(to_mjcf(CFG.robot))
    data = mujoco.MjData(model)
    body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "body")
    T = export_coordinates()
    rng = np.random.default_rng(11)
    for _ in range(5):
        data.qpos[:] = T @ np.concatenate([rng.normal(size=2), rng.uniform(-0.6, 0.6, 9)])
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)  # mj_jac's motion axes
        qfrc = np.zeros(model.nv)
        force = rng.normal(scale=100.0)
        mujoco.mj_applyFT(
            model, data, np.array([force, 0.0, 0.0]), np.zeros(3), data.xpos[body], body, qfrc
        )
        expected = np.zeros(T.shape[0])
        expected[0] = force
        np.testing.assert_allclose(T.T @ qfrc, expected, atol=1e-12)


def test_a_small_shove_acts_alike_on_both_engines():
    """A 0.15 s forward force of 150 N at the rear hip from t = 3 s, on both engines: both
    walk on (``ok``); the feet take most of it (the ground's horizontal force on the
    stance feet drops against the unpushed walk's, m a_Gx = sum F_x + F) and the hip is
    displaced by millimetres before the controller brings it back. Measured: the mean
    drop over the pulse -128.7 N native, -127.7 N MuJoCo; the largest hip displacement in
    the 0.35 s from the onset 7.21 mm native, 7.51 mm MuJoCo. Asserted: the drops within
    5% of each other and between -0.95 F and -0.7 F, the displacements within 10% of each
    other (the contact models differ: MuJoCo's soft contacts)."""
    shove = (fq.ForcePulse(3.0, 0.15, 150.0),)
    a, b = (int(round(t / CFG.control.sample_time)) for t in (3.0, 3.15))
    drop, moved = {}, {}
    for engine in ("native", "mujoco"):
        base = fq.simulate(CFG, "fuzzy", 4.0, engine=engine)
        pushed = fq.simulate(CFG, "fuzzy", 4.0, shove, engine=engine)
        assert base.ok and pushed.ok, (engine, pushed.status)

        def ground_fx(r):
            return np.where(r.stance[a:b], r.forces[a:b, :, 0], 0.0).sum(axis=1)

        drop[engine] = float((ground_fx(pushed) - ground_fx(base)).mean())
        moved[engine] = float(np.abs(pushed.q[a : b + 200, 0] - base.q[a : b + 200, 0]).max())
    assert -0.95 * 150.0 < drop["native"] < -0.7 * 150.0, drop
    assert drop["mujoco"] == pytest.approx(drop["native"], rel=0.05), drop
    assert moved["mujoco"] == pytest.approx(moved["native"], rel=0.10), moved
