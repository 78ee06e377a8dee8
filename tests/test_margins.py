"""Robustness margins (fuzzyquad.stability.margins): the criterion, the bisection, bad input."""

from __future__ import annotations

import sys
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

import fuzzyquad as fq
from fuzzyquad.stability import StrideMap, analyze, margin, margins, survives
from fuzzyquad.stability.margins import PAPER_POINT, perturbations_of


def test_survives_names_its_reason():
    """+40% body mass: the run is ok and the perturbed gait's stride map has a fixed point
    with spectral radius 0.1702 (measured); a 300 N m push makes a foot slip or lift
    within 60 ms of its start (measured: slipped at 3.041-3.056 s for 280-375 N m; on the
    bilateral ground 3.016-3.027 s)."""
    ok, reason = survives("paper", "fuzzy", "mass", 0.40)
    assert ok and "spectral radius 0.170" in reason
    ok, reason = survives("paper", "fuzzy", "push", 300.0)
    assert not ok and ("slipped" in reason or "foot_lifted" in reason)
    assert float(reason.split("t = ")[1].split(" s")[0]) == pytest.approx(3.05, abs=0.02)


def test_bisection_brackets_the_boundary():
    """A coarse search (wide tolerances) brackets the boundaries a fine search finds
    (fuzzy, measured with the default tolerances: push 269.5 / 273.4 N m, noise
    0.0625 / 0.0664); the mass search stops at a bound that survives."""
    coarse = dict(tolerance={"push": 100.0, "noise": 0.05}, bounds={"mass": 1.0}, checks=0)
    m = margins("paper", "fuzzy", **coarse, **PAPER_POINT, workers=2)
    assert m.mass.bound_reached and m.mass.failed is None and m.mass.survived == 1.0
    for found, boundary in ((m.push, 270.0), (m.noise, 0.064)):
        assert not found.bound_reached
        assert found.failed - found.survived <= found.tolerance
        assert found.survived <= boundary <= found.failed
        assert found.reason
    d = m.to_dict()
    assert set(d) == {"controller", "config", "mass", "push", "noise"}
    assert set(d["push"]) >= {"survived", "failed", "tolerance", "reason", "bound_reached"}
    # on threads (workers=2: the searches side by side, the mass check's stride maps on two
    # threads) the same trials as one after another, so the same margins, bit for bit
    one = margins("paper", "fuzzy", **coarse, **PAPER_POINT, workers=1)
    assert one.to_dict() == d


def test_runs_side_by_side_on_threads_are_the_ones_made_in_turn():
    """What margins() runs on threads: three perturbed 4 s walks (noise 0.005, a 100 N m
    push, +30% body mass: all survive) beside a Poincare analysis of the +30% gait on two
    threads of its own give the arrays, statuses, fixed point and eigenvalues of the same
    calls one after another, bit for bit."""
    cfg = fq.load_config("paper")
    jobs = (("noise", 0.005), ("push", 100.0), ("mass", 0.3))

    def walk(kind, value):
        return fq.simulate(cfg, "fuzzy", 4.0, perturbations_of(kind, value), 0)

    def analysis():
        P = StrideMap(cfg, "fuzzy", plant=fq.MassChange(0.0, 1.3).apply(cfg.robot), workers=2)
        return analyze(P, P.initial_guess(), sweep=(1.0,), second_jacobian=False)

    in_turn = [walk(*j) for j in jobs] + [analysis()]
    with ThreadPoolExecutor(len(jobs) + 1) as pool:
        futures = [pool.submit(walk, *j) for j in jobs] + [pool.submit(analysis)]
        side_by_side = [f.result() for f in futures]
    for a, b in zip(in_turn[:3], side_by_side[:3]):
        assert a.status == b.status == "ok"
        for name in ("t", "q", "qd", "voltages", "forces", "accelerations", "zmp"):
            assert np.array_equal(getattr(a, name), getattr(b, name), equal_nan=True), name
        assert a.events == b.events
    a, b = in_turn[3], side_by_side[3]
    assert np.array_equal(a.fixed_point, b.fixed_point) and np.array_equal(
        a.eigenvalues, b.eigenvalues
    )
    assert a.evaluations == b.evaluations


def test_an_error_in_one_search_stops_the_others(monkeypatch):
    """When a search raises, margins() raises that error, and the other searches give up
    before their next trial instead of running on to the end of their bisections (a
    stand-in criterion: the noise search raises at once; the mass and push trials take
    50 ms each and would run 10-12 trials each)."""
    import threading
    import time

    mod = sys.modules["fuzzyquad.stability.margins"]
    trials, lock = {"mass": 0, "push": 0}, threading.Lock()

    def fake(config, controller, quantity, value, **kw):
        kind = quantity
        if kind == "noise":
            raise RuntimeError("the noise criterion broke")
        with lock:
            trials[kind] += 1
        time.sleep(0.05)
        return value < 0.3 * mod.BOUNDS[kind], "stand-in"

    class Walk:  # the unperturbed walk each search checks first, at once
        ok = True

    monkeypatch.setattr(mod, "survives", fake)
    monkeypatch.setattr(mod, "simulate", lambda *a, **k: Walk())
    with pytest.raises(RuntimeError, match="noise criterion broke"):
        margins("paper", "fuzzy", workers=2, **PAPER_POINT)
    assert 0 <= trials["mass"] <= 2 and 0 <= trials["push"] <= 2, trials


def test_one_margin_alone_brackets_its_boundary():
    """``margin`` searches one quantity: the fixed gains' push margin with a coarse
    tolerance (30 N m) brackets the boundary, survived at its lower end and failed at
    its upper end when rerun, and it equals the same search inside ``margins``."""
    m = margin("paper", "backstepping", "push", tolerance=30.0, checks=0, **PAPER_POINT)
    assert m.quantity == "push" and m.kind == "torque" and m.unit == "N m"
    assert not m.bound_reached and len(m.points) == 1 and m.points[0].onset == 3.0
    assert 0 < m.failed - m.survived <= 30.0
    assert survives("paper", "backstepping", "push", m.survived)[0]
    ok, reason = survives("paper", "backstepping", "push", m.failed)
    assert not ok and reason == m.reason
    assert m.survived <= 285.15625 and m.failed >= 289.0625  # the fine search's bracket
    with pytest.raises(fq.InputError, match="quantity"):
        margin("paper", "fuzzy", "wind")
    with pytest.raises(fq.InputError, match="bound"):
        margin("paper", "fuzzy", "push", bound=-1.0)


def test_bad_input_names_the_argument():
    with pytest.raises(fq.InputError, match="quantity"):
        survives("paper", "fuzzy", "wind", 1.0)
    with pytest.raises(fq.InputError, match="kind"):
        survives("paper", "fuzzy", "push", 1.0, kind="wind")
    with pytest.raises(fq.InputError, match="value"):
        survives("paper", "fuzzy", "mass", -0.1)
    with pytest.raises(fq.InputError, match="controller"):
        survives("paper", "pid", "mass", 0.1)
    with pytest.raises(fq.InputError, match="tolerance"):
        margins("paper", "fuzzy", tolerance={"push": -5.0})
    with pytest.raises(fq.InputError, match="tolerance"):
        margins("paper", "fuzzy", tolerance={"wind": 5.0})
    with pytest.raises(fq.InputError, match="kind"):
        margin("paper", "fuzzy", "push", kind="wind")
    with pytest.raises(fq.InputError, match="bounds"):
        margins("paper", "fuzzy", bounds={"mass": float("nan")})
    with pytest.raises(fq.InputError, match="workers"):
        margins("paper", "fuzzy", workers=0)
    # a run that ends before the perturbation acts would say nothing
    with pytest.raises(fq.InputError, match=r"duration: must exceed 3\.15"):
        survives("paper", "fuzzy", "push", 1000.0, duration=2.5)
    with pytest.raises(fq.InputError, match="duration"):
        margins("paper", "fuzzy", duration=3.0)


def test_report_verdicts_when_even_zero_fails():
    """A margin whose unperturbed run already fails (survived None) says nothing about
    where a perturbation breaks the gait: every claim that rests on it is not comparable
    (not "reproduced" because 0 lies below the paper's failing value), and the claim that
    follows from the construction stays "consistent, not a test"."""
    from fuzzyquad.report.html import verdicts

    bad = {
        k: {"survived": None, "failed": 0.0, "bound_reached": False, "reason": "fell at t = 1 s"}
        for k in ("mass", "push", "noise")
    }
    out = verdicts({"poincare": {}, "margins": {"paper/fuzzy": bad, "paper/backstepping": bad}})
    assert len(out) == 6
    assert out[0]["verdict"] == "consistent, not a test"
    assert [v["verdict"] for v in out[1:]] == ["not comparable"] * 5
    assert all("fell at t = 1 s" in v["why"] for v in out[1:])


def test_report_verdicts_score_each_claim_on_what_it_says():
    """Threshold claims (fuzzy survives +40% and fails at +42%; 200 and 210 N m) are
    reproduced only if our bracket lies between the two values; comparative claims (fixed
    gains fail at +10% and 50 N m where fuzzy survives +40% and 200 N m; at 8% noise fuzzy
    walks where fixed gains fail) only if both sides hold."""
    from fuzzyquad.report.html import verdicts

    def margin(survived, failed, bound=False):
        return {"survived": survived, "failed": failed, "bound_reached": bound, "reason": "fell"}

    def scored(fuzzy, fixed):
        out = verdicts(
            {"poincare": {}, "margins": {"paper/fuzzy": fuzzy, "paper/backstepping": fixed}}
        )
        return {v["claim"]: v["verdict"] for v in out}

    fuzzy = {
        "mass": margin(0.405, 0.415),  # between +40% and +42%
        "push": margin(150.0, 160.0),  # below 200: neither survives 200 nor lies between
        "noise": margin(0.2, None, bound=True),
    }
    fixed = {
        "mass": margin(0.05, 0.07),
        "push": margin(40.0, 45.0),
        "noise": margin(0.2, None, bound=True),
    }
    assert (
        scored(fuzzy, fixed)
        == {
            "Without perturbations the two controllers perform almost the same.": "consistent, not a test",
            "Fuzzy survives 40% and fails at 42% (mass): the threshold lies between.": "reproduced",
            "Fixed gains fail at 10% where fuzzy survives 40% (mass).": "reproduced",
            "Fuzzy survives 200 N m and fails at 210 N m (push): the threshold lies between.": "not reproduced",
            "Fixed gains fail at 50 N m where fuzzy survives 200 N m (push).": "not reproduced",  # 150 < 200
            "At 8% noise fuzzy walks where fixed gains fail (noise).": "not reproduced",  # fixed survive
        }
    )
    # a threshold above the paper's pair is not between it, though "survives 40%" holds
    fuzzy["mass"] = margin(0.50, 0.52)
    fixed["noise"] = margin(0.06, 0.07)
    out = scored(fuzzy, fixed)
    assert (
        out["Fuzzy survives 40% and fails at 42% (mass): the threshold lies between."]
        == "not reproduced"
    )
    assert out["Fixed gains fail at 10% where fuzzy survives 40% (mass)."] == "reproduced"
    assert out["At 8% noise fuzzy walks where fixed gains fail (noise)."] == "reproduced"


def test_push_margins_over_the_gait_cycle_and_both_signs():
    """Two onsets (the third gait cycle's start, 6.8 s, and its middle, 8.5 s), both signs,
    fuzzy gains on `paper`: the thresholds differ by phase and sign, 94-125 N m against the
    scenarios' sign's 211-289 N m, so one onset and one sign overstate the margin.
    Asserted exactly (measured): bisection on [0, 1000] tries binary fractions and the runs
    are deterministic. The worst point's bracket is rerun: it walks at its lower end and
    slips at its upper end."""
    m = fq.stability.margin("paper", "fuzzy", "push", phases=2, workers=2)
    got = {(p.phase, p.sign): (p.survived, p.failed) for p in m.points}
    assert got == {
        (0.0, 1.0): (210.9375, 214.84375),
        (0.5, 1.0): (289.0625, 292.96875),
        (0.0, -1.0): (93.75, 97.65625),
        (0.5, -1.0): (125.0, 128.90625),
    }
    assert m.monotone and all(p.threshold == p.survived for p in m.points)
    assert m.margin == 93.75 and (m.worst.phase, m.worst.sign, m.worst.onset) == (0.0, -1.0, 6.8)
    end = m.worst.onset + m.settings["after_s"]
    pulse = fq.TorquePulse(m.worst.onset, 0.15, -m.worst.survived)
    assert fq.simulate("paper", "fuzzy", end, [pulse]).ok
    pulse = fq.TorquePulse(m.worst.onset, 0.15, -m.worst.failed)
    failed = fq.simulate("paper", "fuzzy", end, [pulse])
    assert (
        f"{failed.status} at t = {failed.t[-1]:.3f} s" == m.worst.reason == "slipped at t = 6.950 s"
    )
    assert m.to_dict()["worst"]["sign"] == -1.0


def test_a_level_that_fails_below_the_bracket_is_reported(monkeypatch):
    """Bisection assumes that surviving is monotone in the level; the levels checked below
    each bracket catch a pocket where it is not. A stand-in plant that fails pushes of
    60-75 N m and above 300 N m: bisection alone brackets 300, the eight checks (the
    bracket's lower end times k / 9) find the pocket at k = 2, and the margin is the
    checked level below it, k = 1."""
    import importlib

    margins_module = importlib.import_module("fuzzyquad.stability.margins")

    class Run:
        def __init__(self, ok, t):
            self.ok, self.status, self.t = ok, "ok" if ok else "slipped", np.array([t])

    def fake(cfg, controller, duration, perturbations=(), seed=0):
        level = abs(perturbations[0].torque) if perturbations else 0.0
        return Run(not (60.0 <= level <= 75.0 or level > 300.0), duration)

    monkeypatch.setattr(margins_module, "simulate", fake)
    m = fq.stability.margin("paper", "fuzzy", "push", phases=1, signs=(1.0,), checks=8)
    (p,) = m.points
    assert 295.0 <= p.survived <= 300.0  # the bisection's lower end
    assert not p.monotone and not m.monotone
    assert p.failed == p.survived * 2 / 9 and 60.0 <= p.failed <= 75.0  # the pocket, check 2
    assert p.reason == "slipped at t = 12.800 s"
    assert m.margin == p.threshold == p.survived * 1 / 9 and m.failed == p.failed
    with pytest.raises(fq.InputError, match="phases"):
        fq.stability.margin("paper", "fuzzy", "push", phases=0)
    with pytest.raises(fq.InputError, match="signs"):
        fq.stability.margin("paper", "fuzzy", "push", signs=(2.0,))


def test_noise_margin_over_seeds_is_the_fraction_of_them_and_its_wilson_interval(monkeypatch):
    """A stand-in plant whose seed s fails noise above 0.01 (s + 1): with ten seeds the
    thresholds are 0.01..0.10 to the tolerance; fraction 0.9 takes the ninth largest
    (seed 1's, about 0.02: nine seeds reach it), fraction 1 the smallest (seed 0's), and
    the survivors' share comes with the Wilson interval of 9 in 10 (0.596, 0.982) and of
    10 in 10 (0.722, 1.0) at 95%."""
    import importlib

    margins_module = importlib.import_module("fuzzyquad.stability.margins")

    class Run:
        def __init__(self, ok, t):
            self.ok, self.status, self.t = ok, "ok" if ok else "foot_lifted", np.array([t])

    def fake(cfg, controller, duration, perturbations=(), seed=0):
        level = perturbations[0].level if perturbations else 0.0
        return Run(level <= 0.01 * (seed + 1), duration)

    monkeypatch.setattr(margins_module, "simulate", fake)
    m = fq.stability.margin("paper", "fuzzy", "noise", seeds=10, tolerance=1e-3, checks=2)
    assert [p.seed for p in m.points] == list(range(10)) and m.monotone
    for p in m.points:
        assert p.survived <= 0.01 * (p.seed + 1) < p.failed <= p.survived + 1e-3
        assert p.reason == "foot_lifted at t = 20.000 s"
    assert m.margin == m.points[1].threshold and m.survivors == 9 and len(m.points) == 10
    assert m.interval == pytest.approx((0.5958, 0.9821), abs=1e-4)
    every = fq.stability.margin(
        "paper", "fuzzy", "noise", seeds=10, fraction=1.0, tolerance=1e-3, checks=0
    )
    assert every.margin == every.points[0].threshold and every.survivors == 10
    assert every.interval == pytest.approx((0.7225, 1.0), abs=1e-4)
    assert every.to_dict()["points"][3]["seed"] == 3
    for bad in ({"seeds": 0}, {"fraction": 1.5}, {"fraction": 0.0}, {"confidence": 1.0}):
        with pytest.raises(fq.InputError, match=next(iter(bad))):
            fq.stability.margin("paper", "fuzzy", "noise", **bad)


def test_a_horizontal_force_at_the_rear_hip_has_its_own_margin():
    """``kind="force"``: a 0.15 s horizontal force at the rear hip, two onsets, both signs,
    fuzzy gains on `paper`. Measured (asserted exactly, binary fractions of the 2000 N
    bound): forwards 437.5 and 449.2 N, backwards 234.4 and 203.1 N, so the margin is
    203.125 N at mid-cycle against the walking direction (0.38 times the robot's weight);
    the worst point's bracket, rerun with the force, walks at its lower end and ends
    ``foot_lifted`` at its upper end."""
    m = margin("paper", "fuzzy", "push", kind="force", phases=2, workers=2)
    assert m.kind == "force" and m.unit == "N" and m.bound == 2000.0 and m.monotone
    got = {(p.phase, p.sign): p.threshold for p in m.points}
    assert got == {
        (0.0, 1.0): 437.5,
        (0.5, 1.0): 449.21875,
        (0.0, -1.0): 234.375,
        (0.5, -1.0): 203.125,
    }
    assert m.margin == 203.125 and (m.worst.phase, m.worst.sign) == (0.5, -1.0)
    end = m.worst.onset + m.settings["after_s"]
    assert fq.simulate("paper", "fuzzy", end, [fq.ForcePulse(m.worst.onset, 0.15, -203.125)]).ok
    failed = fq.simulate("paper", "fuzzy", end, [fq.ForcePulse(m.worst.onset, 0.15, -m.failed)])
    assert (
        f"{failed.status} at t = {failed.t[-1]:.3f} s" == m.reason == "foot_lifted at t = 8.534 s"
    )


def test_a_walk_that_fails_unperturbed_has_no_margin(monkeypatch):
    """When the unperturbed walk already fails, every bisection's assumption (level 0
    survives) is false: the margin is None with the walk's failure as its reason, and no
    point is searched (a result, not an exception)."""
    import importlib

    margins_module = importlib.import_module("fuzzyquad.stability.margins")

    class Fell:
        ok, status, t = False, "fell", np.array([1.5])

    monkeypatch.setattr(margins_module, "simulate", lambda *a, **k: Fell())
    m = margin("paper", "fuzzy", "push", phases=4)
    assert m.margin is None and m.failed == 0.0 and m.points == () and m.worst is None
    assert m.reason == "fell at t = 1.500 s without perturbation"
    assert m.to_dict()["survived"] is None


def test_a_stride_map_that_jumps_at_its_fixed_point_is_judged_by_its_orbit():
    """A spectral radius of 1 or more stands only where the two Jacobians agree. Two maps
    with the fixed point c: a smooth unstable one, P(x) = c + diag(1.5, 0.2)(x - c), keeps
    its verdict (radius 1.5); a contracting one with a 1e-5 jump at c (steep tanh), whose
    central differences read slope 10, is judged by its orbit: from 1e-3 along the
    dominant direction it is 1.25e-5 from c after 6 strides (the jump's own offset), within
    half the displacement, so it survives. On the model (docs/stability.md; not rerun
    here, 10 s): `paper`, fuzzy, +334.6% body mass, a level checked below the mass
    bracket: Jacobians 106% apart, central differences 5.89, the orbit 2.5e-8 away after
    6 strides."""
    from fuzzyquad.stability.margins import _unstable_or_not_smooth

    c = np.array([0.3, -0.1])

    def smooth(x):
        return c + np.array([1.5, 0.2]) * (np.asarray(x) - c)

    def jumping(x):
        x = np.asarray(x)
        return c + 0.2 * (x - c) + np.array([1e-5 * np.tanh((x[0] - c[0]) / 1e-8), 0.0])

    for P, survives_it in ((smooth, False), (jumping, True)):
        an = analyze(P, c, sweep=(1.0,), second_jacobian=False, newton=False)
        assert an.spectral_radius >= 1.0
        ok, reason = _unstable_or_not_smooth(P, an, 20.0)
        assert ok is survives_it, reason
    assert "spectral radius is 1.5000" in _unstable_or_not_smooth(smooth, analyze(
        smooth, c, sweep=(1.0,), second_jacobian=False, newton=False), 20.0)[1]  # fmt: skip
