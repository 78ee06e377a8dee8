"""The hybrid closed loop: the nominal walk, both controllers, touchdowns, failures, determinism."""

from __future__ import annotations

import json

import numpy as np
import pytest

import fuzzyquad as fq
from fuzzyquad.config import load_config
from fuzzyquad.sim import simulate
from fuzzyquad.sim.result import load_result
from fuzzyquad.sim.scenario import MassChange, SensorNoise, TorquePulse


@pytest.fixture(scope="module")
def cfg():
    """The paper's robot on the bilateral ground (``strict_contacts``): the figures below
    were measured on it and its window rules are what the failure tests provoke; the
    unilateral ground, the default, is tested in tests/test_contacts.py."""
    return load_config("paper", overrides={"simulation.strict_contacts": True})


@pytest.fixture(scope="module")
def fuzzy_walk(cfg):
    return simulate(cfg, "fuzzy", 20.0, scenario="nominal")


@pytest.fixture(scope="module")
def fixed_walk(cfg):
    return simulate(cfg, "backstepping", 20.0, scenario="nominal")


def stance_drift(result):
    """Largest movement of a foot during any of its stance intervals, m."""
    worst = 0.0
    for m in range(4):
        s = result.stance[:, m].astype(int)
        edges = np.flatnonzero(np.diff(np.concatenate([[0], s, [0]])))
        for a, b in zip(edges[::2], edges[1::2]):
            seg = result.feet[a:b, m]
            worst = max(worst, np.abs(seg - seg[0]).max())
    return worst


def check_walk(r, cfg):
    """The nominal walk, against figures measured on it (each bound states its margin)."""
    assert r.status == "ok"
    assert r.t[-1] == pytest.approx(20.0)
    # the CoM advances S_L = 0.3 m every gait cycle (measured 0.2999983-0.2999984 m;
    # bound 2e-5 m, about 10x the deviation)
    com_x = r.center_of_mass()[:, 0]
    T = cfg.gait.cycle_time
    marks = np.searchsorted(r.t, np.arange(0.0, 20.0, T))
    steps = np.diff(com_x[marks])
    np.testing.assert_allclose(steps, cfg.gait.step_length, atol=2e-5)
    # each foot takes its step in the paper's order: A, C, B, D, ...
    td = "".join(e["leg"] for e in r.events_of("touchdown"))
    assert len(td) == 23 and td == ("ACBD" * 10)[: len(td)]
    # tracking: worst RMS 6.47e-6 rad, worst absolute 3.46e-5 rad (bounds 3x)
    rms = np.sqrt(np.mean(r.tracking_error**2, axis=0))
    assert rms.max() < 2e-5, rms
    assert np.abs(r.tracking_error).max() < 1e-4
    # stance feet stay put (measured 1.0e-14 m; bound 10x)
    assert stance_drift(r) < 1e-13
    # the recorded forces: every normal force at least the QP's F_min (5 N; the smallest is
    # 20.72 N) and the friction ratio at most the QP's bound 0.9 mu = 0.72 (reached)
    fn = np.where(r.stance, r.forces[:, :, 1], np.inf)
    assert fn.min() == pytest.approx(20.72, abs=0.05)
    ratio = np.where(
        r.stance, np.abs(r.forces[:, :, 0]) / np.where(r.stance, r.forces[:, :, 1], 1.0), 0.0
    )
    assert ratio.max() <= cfg.control.friction_margin * cfg.robot.contact.friction + 1e-9
    assert r.events_of("friction_exceeded") == []
    # the ground pulls in exactly one place: on the landing foot, for the rest of the sample
    # in which it lands (the zero-order hold keeps the swing voltages until the next
    # sample), -24 to -43 N; one sample is within the verdict's 5 ms per 50 ms
    pulls, lands = r.events_of("pulling_force"), r.events_of("touchdown")
    assert len(pulls) == len(lands)
    for pull, land in zip(pulls, lands):
        assert pull["leg"] == land["leg"]
        assert pull["time"] == pytest.approx(np.floor(land["time"] / 1e-3 + 1e-9) * 1e-3, abs=1e-12)
        assert -50.0 < pull["value"] < -20.0
    # pulling impulses at the impacts are recorded with their size: at most 0.0124 N s,
    # a tenth of the 0.132 N s that fails a run (weight share 132 N times 1 ms)
    impulses = [e["value"] for e in r.events_of("pulling_impulse")]
    assert len(impulses) == 3 * len(lands) and max(impulses) < 0
    assert min(impulses) == pytest.approx(-0.0124, abs=5e-4)


def test_nominal_fuzzy_walk(fuzzy_walk, cfg):
    check_walk(fuzzy_walk, cfg)


def test_nominal_fixed_gain_walk(fixed_walk, fuzzy_walk, cfg):
    """The paper: 'almost the same performance' without perturbations (final CoM x of the
    two runs measured 8e-10 m apart; bound 1e-8 m)."""
    check_walk(fixed_walk, cfg)
    a, b = fuzzy_walk.center_of_mass()[-1, 0], fixed_walk.center_of_mass()[-1, 0]
    assert abs(a - b) < 1e-8
    np.testing.assert_allclose(
        fixed_walk.k1, np.broadcast_to(fixed_walk.k1[0], fixed_walk.k1.shape)
    )


def test_fuzzy_gains_adapt(fuzzy_walk):
    k1, k2 = fuzzy_walk.k1, fuzzy_walk.k2
    # the gains move with the tracking error (Fig 6), within [y_small, y_big] x Table 4
    assert np.ptp(k1[:, 7]) > 0 and np.ptp(k2[:, 7]) > 0
    for k, kmax in ((k1, fq.config.TABLE4_K1), (k2, fq.config.TABLE4_K2)):
        assert np.all(k <= 1.0 * np.array(kmax) + 1e-9)
        assert np.all(k >= 0.5 * np.array(kmax) - 1e-9)


def test_touchdowns_close_to_plan(fuzzy_walk, cfg):
    lo = [e["time"] for e in fuzzy_walk.events_of("liftoff")]
    td = [e["time"] for e in fuzzy_walk.events_of("touchdown")]
    late = np.array(td) - np.array(lo[: len(td)]) - cfg.gait.swing_time
    # measured: every foot lands 0.17-0.21 ms before T_s (bound 0.3 ms)
    assert np.all((late < 0) & (late > -3e-4)), late


def test_summary_reports_motor_figures(fuzzy_walk):
    s = fuzzy_walk.summary()
    json.dumps(s)  # serializable
    for key in ("peak_voltage_V", "rms_voltage_V", "peak_current_A", "rms_current_A"):
        assert set(s[key]) == set(fq.model.MOTOR_NAMES)
        assert all(np.isfinite(v) and v > 0 for v in s[key].values())
    # the recorded currents are eq (11) with Table 1's constants, i = (v - K_E N r_dot) / R_a
    # (K_E 0.28 V s, N 10, R_a 5.3 ohm), computed here from the record itself; measured 4.4e-16
    # (|i| up to 19 A), bound a few ulp
    r = fuzzy_walk
    for k in (0, 1234, r.t.size - 1):
        rdot = fq.model.selection_matrix() @ r.qd[k]
        np.testing.assert_allclose(
            r.currents[k], (r.voltages[k] - 0.28 * 10.0 * rdot) / 5.3, rtol=0, atol=1e-14
        )


def test_min_norm_internal_forces_fail_on_a_real_floor(cfg):
    """The minimum-norm voltages (the paper-literal option) leave the friction cone at the
    first four-foot support of the second swing: the run ends as slipped (measured at
    1.418 s, foot B); the QP (default) walks the whole 20 s (the nominal tests)."""
    r = simulate(cfg.with_overrides({"control.internal_forces": "min_norm"}), "fuzzy", 6.0)
    assert r.status == "slipped"
    assert r.events[-1]["leg"] == "B" and r.t[-1] == pytest.approx(1.418, abs=0.01)
    assert r.events_of("friction_exceeded")


def test_integration_converges(cfg):
    a = simulate(cfg, "fuzzy", 2.0)
    b = simulate(cfg.with_overrides({"simulation.substeps": 8}), "fuzzy", 2.0)
    assert a.ok and b.ok
    # measured 3.1e-11 (2.6e-11 with the classical RK4 before the Runge-Kutta-Nystrom
    # step); bound 3x
    assert np.abs(a.q - b.q).max() < 1e-10


def test_early_late_and_grazing_touchdowns(cfg):
    """Early (a plant shank 2 mm longer than the controller's model reaches the ground
    first), late (2 mm shorter: the foot keeps descending at v_td) and grazing (v_td = 0)
    touchdowns: all land, are re-anchored where they land, and the robot walks on."""
    lengths = list(cfg.robot.links.length)
    for delta, sign in ((+0.002, -1), (-0.002, +1)):
        L = lengths.copy()
        L[3] += delta  # shank of leg B
        plant = cfg.robot.with_overrides({"links.length": L})
        r = simulate(cfg, "fuzzy", 7.0, plant=plant)
        assert r.ok
        lo = {e["leg"]: [] for e in r.events_of("liftoff")}
        for e in r.events_of("liftoff"):
            lo[e["leg"]].append(e["time"])
        tdB = [e["time"] for e in r.events_of("touchdown") if e["leg"] == "B"]
        late = np.array(tdB) - np.array(lo["B"][: len(tdB)]) - cfg.gait.swing_time
        assert np.all(sign * late > 0.004), late  # early or late by more than 4 ms
        assert stance_drift(r) < 1e-8
    g = simulate(cfg.with_overrides({"gait.touchdown_speed": 0.0}), "fuzzy", 7.0)
    assert g.ok and len(g.events_of("touchdown")) >= 7
    # grazing: the feet arrive with (almost) no vertical speed, so they land softly and on time
    ref = simulate(cfg, "fuzzy", 7.0)
    soft = max(e["value"] for e in g.events_of("touchdown"))
    firm = min(e["value"] for e in ref.events_of("touchdown"))
    assert soft < firm
    lo = [e["time"] for e in g.events_of("liftoff")]
    td = [e["time"] for e in g.events_of("touchdown")]
    assert np.abs(np.array(td) - np.array(lo[: len(td)]) - cfg.gait.swing_time).max() < 5e-3
    # each landing foot is re-anchored where it landed: its position right after = the foothold
    for e in g.events_of("touchdown"):
        k = np.searchsorted(g.t, e["time"])
        m = "ABCD".index(e["leg"])
        assert abs(g.feet[k, m, 1]) < 1e-9


def test_determinism_and_seeds(cfg):
    noise = (SensorNoise(0.08),)
    a = simulate(cfg, "fuzzy", 1.5, noise, seed=3)
    b = simulate(cfg, "fuzzy", 1.5, noise, seed=3)
    c = simulate(cfg, "fuzzy", 1.5, noise, seed=4)
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.voltages, b.voltages)
    assert not np.array_equal(a.q, c.q)
    # the noise level's definition (fuzzyquad.scenario): 8% of the RMS of the planned
    # motion about its mean, over the nine angles and one cycle after the start-up
    from fuzzyquad.control.gait import GaitPlan

    T = cfg.gait.cycle_time
    nom = GaitPlan(cfg.robot, cfg.gait).nominal(2 * T, cfg.control.sample_time)
    tail = nom["t"] >= T
    rms_motion = np.sqrt(np.mean(np.var(nom["theta"][tail], axis=0)))
    assert a.meta["noise_sigma"]["theta_rad"] == pytest.approx(0.08 * rms_motion, rel=1e-12)
    assert 0.003 < a.meta["noise_sigma"]["theta_rad"] < 0.01


def test_mass_increase(cfg, fuzzy_walk):
    """Body mass x1.4 from t = 3 s in the plant only (the controller keeps the nominal
    model): it walks on with a tracking error 40x the nominal one but bounded (measured
    1.40e-3 rad against 3.5e-5), and every derived quantity uses the plant in force."""
    heavy = MassChange(3.0, 1.4)
    r = simulate(cfg, "fuzzy", 20.0, (heavy,), scenario="mass-40")
    assert r.status == "ok"
    worst = np.abs(r.tracking_error).max()
    assert worst > 10 * np.abs(fuzzy_walk.tracking_error).max()
    assert worst == pytest.approx(1.40e-3, rel=0.05)
    s = r.summary()
    assert s["max_tracking_error_rad"] == pytest.approx(worst, rel=1e-12)
    # the CoM of the record is the plant's: nominal before 3 s, the heavy robot after
    plant = heavy.apply(cfg.robot)
    for k in (100, 2999, 3000, 3001, 12345, r.t.size - 1):
        robot = cfg.robot if r.t[k] < 3.0 - 1e-9 else plant
        np.testing.assert_allclose(
            r.center_of_mass()[k], fq.model.center_of_mass(robot, r.q[k]), atol=1e-9
        )
    assert s["com_x_end_m"] == pytest.approx(fq.model.center_of_mass(plant, r.q[-1])[0], abs=1e-9)
    # the ground carries the heavier robot: normal forces sum to (m + 4 kg) g on average
    # over a cycle (the body accelerates little), within 2%
    late = r.t > 10.0
    total = np.where(r.stance[late], r.forces[late, :, 1], 0).sum(axis=1).mean()
    assert total == pytest.approx((54.0 + 4.0) * 9.81, rel=0.02)
    # and the multibody ZMP (which weighs every link's acceleration by its mass) is the heavy
    # plant's after 3 s, not the nominal robot's (measured 0.8270 m against 0.8381 m)
    from fuzzyquad.model.zmp import zmp_multibody

    k = 5000
    args = (r.q[k], r.qd[k], r.accelerations[k])
    assert r.zmp_multibody[k] == pytest.approx(zmp_multibody(plant, *args), abs=1e-12)
    assert abs(zmp_multibody(cfg.robot, *args) - r.zmp_multibody[k]) > 5e-3


# ---------------------------------------------------------------- failures
# Each failure is provoked on its own: where another criterion would end the run first,
# the test switches that criterion off through the configuration (a bound of 100 rad,
# a slip time of 100 s).
NO_SLIP = {
    "simulation.violation_window": 1.0,
    "simulation.violation_time": 0.999,
    "simulation.impulse_time": 100.0,
}


def test_status_fell(cfg):
    weak = cfg.with_overrides({"simulation.tracking_bound": 100.0, **NO_SLIP})
    plant = cfg.robot.with_overrides({"motor.saturate": True, "motor.V_t": 1.0})
    r = simulate(weak, "fuzzy", 5.0, plant=plant)
    assert r.status == "fell"
    assert r.events[-1]["kind"] == "failure" and r.events[-1]["value"] == "fell"
    assert r.t.size > 10  # what was computed is kept


def test_status_slipped(cfg):
    plant = cfg.robot.with_overrides({"contact.friction": 0.05})
    r = simulate(cfg, "fuzzy", 5.0, plant=plant)
    assert r.status == "slipped"
    assert r.events_of("friction_exceeded")


def test_status_diverged(cfg):
    wild = cfg.with_overrides(
        {"control.k1": 1e5, "control.k2": 1e4, "simulation.tracking_bound": 100.0}
    )
    r = simulate(wild, "backstepping", 2.0)
    assert r.status == "diverged"


def test_status_tracking_lost(cfg):
    push = (TorquePulse(1.0, 0.3, -10000.0),)
    r = simulate(cfg.with_overrides(NO_SLIP), "fuzzy", 5.0, push)
    assert r.status == "tracking_lost"
    r = simulate(cfg.with_overrides({"simulation.tracking_bound": 1e-7}), "fuzzy", 2.0)
    assert r.status == "tracking_lost"


def test_status_unreachable(cfg):
    """A tall gait (hip at 1.16 m: the legs near full stretch) walks unperturbed, but after a
    backward push the re-planned hip path takes a foot out of reach. (With the default
    foot placement by the pattern the same push is absorbed: the landing points follow
    the feet, not the last foothold; the literal rule shows the failure.)"""
    tall = cfg.with_overrides(
        {"gait.hip_height": 1.16, "gait.foot_placement": "previous", **NO_SLIP}
    )
    assert simulate(tall, "fuzzy", 5.0).ok
    r = simulate(tall, "fuzzy", 5.0, (TorquePulse(1.0, 0.3, -1000.0),))
    assert r.status == "unreachable"


def test_status_foot_lifted(cfg):
    """A hard push makes a stance foot pull on the ground for more than 5 ms of 50 ms."""
    r = simulate(cfg, "fuzzy", 5.0, (TorquePulse(1.0, 0.3, 1000.0),))
    assert r.status == "foot_lifted"
    pulls = r.events_of("pulling_force")
    assert pulls and pulls[-1]["value"] < 0


def test_raise_on_failure(cfg):
    with pytest.raises(fq.SimulationFailed) as info:
        simulate(
            cfg.with_overrides({"simulation.tracking_bound": 1e-7}),
            "fuzzy",
            1.0,
            raise_on_failure=True,
        )
    assert info.value.result.status == "tracking_lost"


def test_bad_arguments(cfg):
    with pytest.raises(fq.InputError, match="controller"):
        simulate(cfg, "pid", 1.0)
    with pytest.raises(fq.InputError, match="duration"):
        simulate(cfg, "fuzzy", -1.0)
    with pytest.raises(fq.InputError, match="perturbations"):
        simulate(cfg, "fuzzy", 1.0, ("push",))
    # one perturbation where a list is expected, or no sequence at all: named, not a TypeError
    with pytest.raises(
        fq.InputError, match=r"the single SensorNoise\(level=0.1\): pass \[SensorNoise"
    ):
        simulate(cfg, "fuzzy", 1.0, fq.SensorNoise(0.1))
    with pytest.raises(fq.InputError, match=r"perturbations: expected a list .* got 5"):
        simulate(cfg, "fuzzy", 1.0, 5)
    with pytest.raises(fq.InputError, match=r"MassChange\.factor"):
        MassChange(1.0, -2.0)
    with pytest.raises(fq.InputError, match="scenario"):
        fq.run_scenario("mass-99")


def test_duration_is_bounded_before_anything_runs(cfg, monkeypatch):
    """An hour of simulated time at most, and 3.6e6 control samples (every sample is
    recorded, about 700 bytes each): refused before the loop runs, the edge accepted by the
    check."""
    import fuzzyquad.sim.driver as driver

    monkeypatch.setattr(
        driver, "_run_native", lambda *a, **k: pytest.fail("ran before checking the duration")
    )
    for duration in (3600.5, 1e9):
        with pytest.raises(fq.InputError, match=r"duration: at most 3600 s of simulated time"):
            simulate(cfg, "fuzzy", duration)
    fine = cfg.with_overrides({"control.sample_time": 1e-4})  # ten samples per ms
    with pytest.raises(
        fq.InputError, match=r"duration: 1000 s at control.sample_time = 0.0001 s is 1e\+07 samples"
    ):
        simulate(fine, "fuzzy", 1000.0)
    assert driver.check_duration_and_seed(3600.0, 0, 1e-3) == 3600.0  # the edges: 3.6e6 samples
    assert driver.check_duration_and_seed(360.0, 0, 1e-4) == 360.0
    with pytest.raises(fq.InputError, match="duration: at most 3600 s"):
        fq.stability.margins("paper", duration=1e9)


# ---------------------------------------------------------------- files
def test_save_load_and_csv(cfg, tmp_path):
    r = simulate(cfg, "fuzzy", 1.0, (TorquePulse(0.5, 0.1, 20.0),), seed=7, scenario="custom")
    with pytest.raises(ValueError):
        r.q[0, 0] = 1.0  # results are immutable
    _npz, _js = r.save(tmp_path / "run")
    back = load_result(tmp_path / "run")
    np.testing.assert_array_equal(back.q, r.q)
    np.testing.assert_array_equal(back.forces, r.forces)
    assert back.events == r.events and back.status == r.status and back.seed == 7
    assert back.params == json.loads(json.dumps(r.params))
    assert back.summary() == json.loads(json.dumps(r.summary()))
    csv = r.to_csv(tmp_path / "run.csv")
    data = np.loadtxt(csv, delimiter=",", skiprows=1)
    assert data.shape == (r.t.size, 1 + 11 + 11 + 9 + 8 + 9 + 9 + 8 + 4)
    np.testing.assert_allclose(data[:, 0], r.t)
    assert not list(tmp_path.glob("*.tmp"))
    with pytest.raises(fq.InputError, match="no saved result"):
        load_result(tmp_path / "missing")


# ---------------------------------------------------------------- robustness of the loop
def test_nan_state_ends_as_diverged_with_either_controller(cfg):
    """A plant state that leaves the envelope (here an absurd push) must end the run as
    'diverged' before the controller or the fuzzy bank see it."""
    for ctrl in ("fuzzy", "backstepping"):
        r = simulate(cfg, ctrl, 0.3, (TorquePulse(0.1, 0.05, 1e300),))
        assert r.status == "diverged"
        assert r.events[-1]["value"] == "diverged"


def test_two_noises_add_in_quadrature(cfg):
    one = simulate(cfg, "fuzzy", 0.05, (SensorNoise(0.1),))
    two = simulate(cfg, "fuzzy", 0.05, (SensorNoise(0.06), SensorNoise(0.08)))
    assert two.meta["noise_sigma"]["theta_rad"] == pytest.approx(
        one.meta["noise_sigma"]["theta_rad"], rel=1e-12
    )


def test_bad_plant_and_buffer(cfg):
    with pytest.raises(fq.InputError, match="plant"):
        simulate(cfg, "fuzzy", 0.1, plant="paper")
    with pytest.raises(fq.InputError, match="max_events"):
        simulate(cfg, "fuzzy", 0.1, max_events=-1)
    with pytest.raises(fq.ConfigError, match="robot"):
        fq.Config(robot="paper")
    with pytest.raises(fq.InputError, match=r"MassChange\.link"):
        MassChange(1.0, 1.2, link=True)


def test_max_events_keeps_the_first_events_and_counts_the_rest(cfg, fuzzy_walk):
    """The nominal 20 s walk has 139 events (liftoffs, touchdowns, small pulling impulses;
    measured); with max_events = 5 the first five are kept, the same ones, and the other
    134 are counted as dropped. The run itself is the same (the buffer's size does not
    enter the dynamics)."""
    assert len(fuzzy_walk.events) == 139 and fuzzy_walk.meta["events_dropped"] == 0
    short = simulate(cfg, "fuzzy", 20.0, scenario="nominal", max_events=5)
    assert short.events == fuzzy_walk.events[:5]
    assert short.meta["events_dropped"] == 134
    assert np.array_equal(short.q, fuzzy_walk.q) and short.status == fuzzy_walk.status == "ok"


def test_saved_names_keep_their_dots_and_a_normal_mode(cfg, tmp_path):
    import os
    import stat

    a = simulate(cfg, "fuzzy", 0.05, (MassChange(0.0, 1.40),), scenario="a")
    b = simulate(cfg, "fuzzy", 0.05, (MassChange(0.0, 1.42),), scenario="b")
    a.save(tmp_path / "mass-1.40_fuzzy")
    b.save(tmp_path / "mass-1.42_fuzzy.npz")
    assert load_result(tmp_path / "mass-1.40_fuzzy").scenario == "a"
    assert load_result(tmp_path / "mass-1.42_fuzzy").scenario == "b"
    umask = os.umask(0)
    os.umask(umask)
    mode = stat.S_IMODE(os.stat(tmp_path / "mass-1.40_fuzzy.json").st_mode)
    assert mode == 0o666 & ~umask


# ---------------------------------------------------------------- regression
def test_the_loop_cut_into_chunks_is_the_same_run(cfg, monkeypatch):
    """The compiled loop runs CHUNK_STEPS integration steps per call so that Ctrl-C is
    handled within a fraction of a second; where the calls are cut changes nothing: a
    walk with a mass change, a push and noise (6 s) in one call, in the default chunks and
    in chunks of 7 samples, bit for bit."""
    from fuzzyquad.sim import driver

    perturbations = (MassChange(3.0, 1.3), TorquePulse(3.0, 0.15, 50.0), SensorNoise(0.002))
    runs = []
    for chunk in (10**9, driver.CHUNK_STEPS, 7):
        monkeypatch.setattr(driver, "CHUNK_STEPS", chunk)
        runs.append(simulate(cfg, "fuzzy", 6.0, perturbations, seed=3))
    for r in runs[1:]:
        for k in ("q", "qd", "voltages", "forces", "k1", "k2", "stance"):
            assert np.array_equal(getattr(r, k), getattr(runs[0], k)), k
        assert r.events == runs[0].events and r.status == runs[0].status


_LONG_RUN = """
import fuzzyquad as fq
cfg = fq.load_config("paper", {"simulation.substeps": 16})
fq.simulate(cfg, "fuzzy", 0.01)  # the kernels loaded before the clock starts
print("START", flush=True)
try:
    fq.simulate(cfg, "fuzzy", 60.0)
    print("FINISHED", flush=True)
except KeyboardInterrupt:
    print("STOPPED", flush=True)
"""


def test_a_long_run_stops_on_ctrl_c_within_a_second():
    """A single 60 s run at 16 steps a sample (several seconds of work, one compiled call
    before the loop was cut into chunks) gets SIGINT half a second in: it stops with
    KeyboardInterrupt within a second (a chunk is about 30 ms of work here)."""
    import signal
    import subprocess
    import sys
    import time

    proc = subprocess.Popen([sys.executable, "-c", _LONG_RUN], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "START"
        time.sleep(0.5)
        t0 = time.monotonic()
        proc.send_signal(signal.SIGINT)
        line = proc.stdout.readline().strip()
        waited = time.monotonic() - t0
    finally:
        proc.kill()
        proc.wait()
    assert line == "STOPPED" and waited < 1.0, (line, waited)


def test_a_shove_at_the_rear_hip_enters_the_momentum_balance():
    """During a horizontal force F at the rear hip (``ForcePulse``) the centre of mass
    obeys m a_Gx = sum F_x + F and m (a_Gy + g) = sum F_n, the ground's forces on the
    stance feet as recorded, the CoM's acceleration from the recorded state and
    accelerations by second differences of the kinematics (Richardson), not from the
    dynamics. Measured: 1.1e-7 N at most (the differences' round-off); asserted: 1e-5 N
    at every tenth sample of the pulse.
    Without F the balance is off by F (checked: the force really acts)."""
    from fuzzyquad.model.kinematics import center_of_mass

    force = 120.0
    r = simulate("paper", "fuzzy", 1.5, [fq.ForcePulse(1.0, 0.15, force)])
    assert r.ok
    robot = load_config("paper").robot
    mass = robot.total_mass
    for k in range(1000, 1150, 10):
        q, qd, qdd = r.q[k], r.qd[k], r.accelerations[k]

        def second_difference(e, q=q, qd=qd, qdd=qdd):
            com = [
                center_of_mass(robot, q + s * e * qd + 0.5 * (s * e) ** 2 * qdd) for s in (-1, 0, 1)
            ]
            return (com[2] - 2 * com[1] + com[0]) / e**2

        a = (4 * second_difference(5e-4) - second_difference(1e-3)) / 3
        ground = np.where(r.stance[k][:, None], r.forces[k], 0.0).sum(axis=0)
        assert mass * a[0] == pytest.approx(ground[0] + force, abs=1e-5)
        assert mass * (a[1] + robot.gravity) == pytest.approx(ground[1], abs=1e-5)
        assert abs(mass * a[0] - ground[0]) > 0.9 * force
