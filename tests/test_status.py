"""The verdict rules (fuzzyquad.sim.status): each rule provoked, and the 1% check over every scenario."""

from __future__ import annotations

import numpy as np
import pytest

import fuzzyquad as fq
from fuzzyquad.sim.status import (
    FLAG_CONE,
    FLAG_PULL,
    MERGE_COUNT,
    MERGE_MIN,
    run_event_k,
    window_push_k,
)


@pytest.fixture(scope="module")
def cfg():
    """The bilateral ground (``strict_contacts``), whose window and impulse rules these tests
    provoke; the unilateral ground's are in tests/test_contacts.py."""
    return fq.load_config("paper", overrides={"simulation.strict_contacts": True})


def violating_samples(r):
    """Recorded samples in which a stance foot's force, at the sample's start (the first
    stage of its first step, as recorded), pulls or leaves the cone."""
    mu = r.params["contact"]["friction"]
    fn, ft = r.forces[:, :, 1], np.abs(r.forces[:, :, 0])
    bad = r.stance & ((fn < 0) | (ft > mu * fn))
    return int(bad.any(axis=1).sum())


def stage_violations(r):
    """The verdict's own data: the ``pulling_force`` and ``friction_exceeded`` events, which
    the loop makes from the extrema of the contact forces over every stage of every step of
    a sample (``sim_ws.sample_fn_min``, ``sample_ratio_max``; ``_contact_verdict_k``), one
    event per run of consecutive violating samples of a foot."""
    return [e for e in r.events if e["kind"] in ("pulling_force", "friction_exceeded")]


# ---------------------------------------------------------------- the window itself
def test_window_counts_samples_that_are_not_consecutive():
    """Every other sample violating: the old consecutive-only timers never fired; the window
    sees 6 violating samples among the first 11 and exceeds 5 allowed there."""
    n_window, allowed = 50, 5
    flags = np.zeros((1, n_window), dtype=np.int8)
    counts = np.zeros((1, 3), dtype=np.int64)
    first_failure = None
    for k in range(200):
        flag = FLAG_PULL if k % 2 == 0 else 0
        if window_push_k(flags, counts, 0, k, flag) > allowed and first_failure is None:
            first_failure = k
    assert first_failure == 10
    # a pull and a cone violation add up (they no longer reset each other)
    flags[:] = 0
    counts[:] = 0
    for k in range(6):
        n = window_push_k(flags, counts, 0, k, FLAG_PULL if k % 2 else FLAG_CONE)
    assert n == 6 and counts[0, 0] == 3 and counts[0, 1] == 3


def test_window_forgets_after_its_length():
    """Five violations, then 50 clean samples: the window is empty again; a sixth violation
    within the window would have failed."""
    flags = np.zeros((1, 50), dtype=np.int8)
    counts = np.zeros((1, 3), dtype=np.int64)
    for k in range(5):
        window_push_k(flags, counts, 0, k, FLAG_PULL)
    assert counts[0, 2] == 5
    for k in range(5, 55):
        window_push_k(flags, counts, 0, k, 0)
    assert counts[0].tolist() == [0, 0, 0]


def test_run_events_merge_a_run_of_samples():
    from fuzzyquad.sim.loop import events_buffer

    events = events_buffer(10)
    open_event = np.zeros(2, dtype=np.int64)
    for t, active, value in (
        (0.0, True, -1.0),
        (0.001, True, -3.0),
        (0.002, True, -2.0),
        (0.003, False, 0.0),
        (0.004, True, -0.5),
    ):
        run_event_k(events, open_event, 0, active, t, 2, 1, value, MERGE_MIN)
        run_event_k(events, open_event, 1, active, t, 5, -1, value, MERGE_COUNT)
    n = events.counters[0]
    got = sorted(zip(events.kind[:n].tolist(), events.t[:n].tolist(), events.val[:n].tolist()))
    assert got == [(2, 0.0, -3.0), (2, 0.004, -0.5), (5, 0.0, 3.0), (5, 0.004, 1.0)]


# ---------------------------------------------------------------- each rule, in a run
def test_intermittent_violations_accumulate(cfg):
    """1% sensor noise: isolated one-sample QP failures (29 of 6001 samples, never two in a
    row) and six one-stage force violations; the 6 s walk is ok. With
    ``strict_controller`` and only 2 ms allowed per 50 ms, the same run (same seed) ends as
    control_failed, on failures that are separate runs of samples, which
    consecutive-only timers could not see; without ``strict_controller`` it stays ok."""
    noise = (fq.SensorNoise(0.01),)
    r = fq.simulate(cfg, "fuzzy", 6.0, noise, seed=0)
    assert r.ok and r.t.size == 6001
    # measured (seed 0, deterministic): no sample violates at its start; over every stage,
    # 6 runs of violating samples on some foot, at 6 distinct samples
    assert violating_samples(r) == 0
    stages = stage_violations(r)
    assert len(stages) == 6 and len({e["time"] for e in stages}) == 6
    infeasible = r.events_of("qp_infeasible")
    assert len(infeasible) == 29 and all(e["value"] == 1 for e in infeasible)
    tight = {"simulation.violation_time": 0.002}
    assert fq.simulate(cfg.with_overrides(tight), "fuzzy", 6.0, noise, seed=0).ok
    strict = fq.simulate(
        cfg.with_overrides({**tight, "simulation.strict_controller": True}),
        "fuzzy",
        6.0,
        noise,
        seed=0,
    )
    assert strict.status == "control_failed" and strict.t[-1] == pytest.approx(3.053, abs=1e-12)
    end = strict.t[-1]
    recent = [e for e in strict.events_of("qp_infeasible") if e["time"] > end - 0.05]
    assert len(recent) == 3 and all(e["value"] == 1 for e in recent)


def test_pulling_impulse_at_touchdown_fails_the_run(cfg):
    """Feet landing at 1 m/s (gait.touchdown_speed): the first impact (foot A, 0.85 s)
    pulls on foot B with 0.168 N s, beyond its weight share (132 N) times 1 ms = 0.132 N s.
    At 0.5 m/s the largest is 0.123 N s and the walk goes on."""
    fast = fq.simulate(cfg.with_overrides({"gait.touchdown_speed": 1.0}), "fuzzy", 3.0)
    assert fast.status == "foot_lifted"
    assert fast.t[-1] == pytest.approx(0.85, abs=0.002)
    failing = fast.events[-1]
    assert failing["kind"] == "failure" and failing["value"] == "foot_lifted"
    at_impact = [
        e
        for e in fast.events_of("pulling_impulse")
        if e["time"] == pytest.approx(fast.t[-1], abs=1e-3)
    ]
    culprit = [e for e in at_impact if e["leg"] == failing["leg"]]
    assert culprit and culprit[0]["value"] < -54.0 * 9.81 / 4 * 1e-3
    slower = fq.simulate(cfg.with_overrides({"gait.touchdown_speed": 0.5}), "fuzzy", 3.0)
    assert slower.ok
    assert -0.132 < min(e["value"] for e in slower.events_of("pulling_impulse")) < -0.1


def test_sustained_qp_failure_is_control_failed_only_when_strict(cfg):
    """F_min = 200 N at each foot cannot hold with three feet under a 530 N robot: the QP
    has no solution from the first sample. With ``strict_controller`` the sixth such sample
    ends the run (today's rule before physical verdicts); by default every sample is a
    relaxation, counted, and the run goes on until the robot itself fails: the feet pressed
    with 200 N each slide (``slipped`` on A at 0.155 s, measured)."""
    over = {"control.min_normal_force": 200.0}
    strict = fq.simulate(
        cfg.with_overrides({**over, "simulation.strict_controller": True}), "fuzzy", 1.0
    )
    assert strict.status == "control_failed"
    assert strict.t[-1] == pytest.approx(0.005, abs=1e-12)
    assert strict.events_of("qp_infeasible")[0]["time"] == 0.0
    r = fq.simulate(cfg.with_overrides(over), "fuzzy", 1.0)
    s = r.summary()
    assert r.status == "slipped" and r.t[-1] == pytest.approx(0.155, abs=1e-12)
    assert s["qp_infeasible_s"] == pytest.approx(r.t[-1] + 1e-3, abs=1e-12)  # every sample
    assert s["tracking_relaxed_s"] == s["qp_infeasible_s"] and s["relaxation_failed_s"] == 0.0


def test_qp_infeasible_samples_walk_ok_by_default_and_fail_when_strict(cfg):
    """2% sensor noise (seed 0) makes the QP infeasible in 13% of the samples of a 3 s walk
    (0.391 s for fuzzy, 0.381 s for fixed gains, measured): by default the tracking is
    relaxed, the feet kept on the ground, and the robot walks ``ok``; with
    ``strict_controller = true`` the same run is ``control_failed`` at 39 ms, its sixth
    infeasible sample."""
    noise = [fq.SensorNoise(level=0.02)]
    strict_cfg = cfg.with_overrides({"simulation.strict_controller": True})
    for controller, relaxed_s in (("fuzzy", 0.391), ("backstepping", 0.381)):
        r = fq.simulate(cfg, controller, 3.0, noise, seed=0)
        s = r.summary()
        assert r.status == "ok" and r.t[-1] == 3.0
        assert s["qp_infeasible_s"] == pytest.approx(relaxed_s, abs=1e-9)
        assert s["tracking_relaxed_s"] == s["qp_infeasible_s"] and s["relaxation_failed_s"] == 0.0
        assert 30.0 < s["max_relaxation_rad_s2"] < 50.0  # measured 39.6, 39.2
        assert s["max_tracking_error_rad"] < 1e-3  # measured 4.8e-4, 4.7e-4
        strict = fq.simulate(strict_cfg, controller, 3.0, noise, seed=0)
        assert strict.status == "control_failed"
        assert strict.t[-1] == pytest.approx(0.039, abs=1e-12)
        assert strict.summary()["qp_infeasible_s"] == pytest.approx(0.006, abs=1e-12)


def _with_arrays(robot, **fields):
    """A copy of ``robot`` whose packed kernel arrays have some fields changed: the only way
    to reach states that valid parameters exclude (checked numerics, not physics)."""
    copy = robot.with_overrides({})
    arrays = np.rec.array(np.array([robot.arrays], dtype=robot.arrays.dtype))[0]
    for name, value in fields.items():
        arrays[name] = value
    copy.__dict__["arrays"] = arrays  # the cached property's slot
    return copy


def test_singular_control_is_control_failed_only_when_strict(cfg):
    """A controller whose model has no motor gain cannot map accelerations to voltages:
    every sample is singular (zero volts). With ``strict_controller`` the sixth ends the
    run; by default the unpowered robot sags until its tracking error passes the bound
    (``tracking_lost`` at 0.283 s, measured)."""
    nominal = _with_arrays(cfg.robot, gain=np.zeros(8))
    strict_cfg = cfg.with_overrides({"simulation.strict_controller": True})
    ctrl = fq.FuzzyBackstepping(nominal, strict_cfg)
    r = fq.simulate(strict_cfg, ctrl, 1.0, plant=cfg.robot)
    assert r.status == "control_failed"
    assert r.t[-1] == pytest.approx(0.005, abs=1e-12)
    assert r.events_of("control_singular")[0]["value"] == 6
    assert np.all(r.voltages == 0.0)
    r = fq.simulate(cfg, fq.FuzzyBackstepping(nominal, cfg), 1.0, plant=cfg.robot)
    assert r.status == "tracking_lost" and r.t[-1] == pytest.approx(0.283, abs=1e-12)
    # every sample but the last, whose motion verdict comes before its control events
    assert r.summary()["control_singular_s"] == pytest.approx(0.283, abs=1e-12)
    assert np.all(r.voltages == 0.0)


def test_inertia_not_positive_definite_is_diverged(cfg):
    """A plant whose body inertia is negative has no positive definite inertia matrix: the
    first integration step ends the run as diverged."""
    plant = _with_arrays(cfg.robot, inertia=np.r_[cfg.robot.arrays.inertia[:8], -1e3])
    r = fq.simulate(cfg, "fuzzy", 1.0, plant=plant)
    assert r.status == "diverged"
    assert r.t[-1] == 0.0


#: Samples of each ok scenario's 20 s run (of 20001) whose contact forces violate at some
#: stage, with both controllers (measured): one per touchdown, fewer with a heavier body.
STAGE_VIOLATIONS = {
    "nominal": 23,
    "mass-40": 15,
    "mass-42": 12,
    "push-200": 23,
    "push-210": 23,
    "baseline-mass-10": 18,
    "baseline-push-50": 23,
}


def test_every_ok_scenario_holds_on_a_real_floor(cfg):
    """Over every shipped scenario and both controllers, the forces of the runs called ok, as
    the verdict reads them: at every integration stage.

    The runs use the strictest window, one violating sample allowed per 50 ms (the default
    allows five): a run ok under it is ok under the default (the verdict does not act on
    the motion, the same run only ends later), and every run of violating samples it counts
    is then one sample long, so the events give the violating samples exactly. Measured:
    no recorded force (a sample's start) violates; over every stage, each violation is the
    landing foot pulled at its touchdown sample, 24.4 to 43.97 N for one sample, never a
    slip; their number is STAGE_VIOLATIONS (at most 23 of 20001 samples, 0.115%, far inside
    the 1% the verdict is meant to allow). Bound on the pulls: 44 N (the deepest, 43.97 N
    with mass-42)."""
    strict = cfg.with_overrides({"simulation.violation_time": cfg.control.sample_time})
    assert strict.allowed_samples == 1
    statuses = {}
    for name in fq.SCENARIOS:
        sc = fq.sim.scenario.scenario(name)
        for controller in ("fuzzy", "backstepping"):
            r = fq.simulate(strict, controller, 20.0, sc.perturbations, 0, scenario=name)
            statuses[name, controller] = r.status
            if not r.ok:
                continue
            assert violating_samples(r) == 0, (name, controller)
            touchdowns = [(e["leg"], e["time"]) for e in r.events_of("touchdown")]
            stages = stage_violations(r)
            assert {e["kind"] for e in stages} == {"pulling_force"}, (name, controller)
            for e in stages:  # the foot touches down within the violating sample
                assert any(
                    leg == e["leg"] and e["time"] - 1e-9 <= t <= e["time"] + 0.001 + 1e-9
                    for leg, t in touchdowns
                ), (name, controller, e)
                assert -44.0 < e["value"] < -24.0, (name, controller, e)
            samples = {e["time"] for e in stages}
            assert len(samples) == STAGE_VIOLATIONS[name] and r.t.size == 20001, (name, controller)
    # the rest fail, and at least the unperturbed walk is ok with both
    assert {n for (n, _), s in statuses.items() if s == "ok"} == set(STAGE_VIOLATIONS)
    assert statuses["nominal", "fuzzy"] == statuses["nominal", "backstepping"] == "ok"
