"""The sensing stage (fuzzyquad.sim.sensing): filter designs, readings, sensors, latency,
and the recorded estimate against an offline filtering of the recorded measurement."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import scipy.linalg
import scipy.signal

import fuzzyquad as fq
from fuzzyquad.control.gait import GaitPlan
from fuzzyquad.errors import ConfigError
from fuzzyquad.model.layout import BODY_LINK, N_LINKS, N_MOTORS
from fuzzyquad.sim.sensing import (
    angle_map,
    kalman_gain,
    kalman_model,
    measurement_noise,
    sensor_arrays,
)

DT = 1e-3


def _config(preset="paper", **sensing):
    cfg = fq.load_config(preset)
    return dataclasses.replace(cfg, sensing=dataclasses.replace(cfg.sensing, **sensing))


# ----------------------------------------------------------------------------- designs
@pytest.mark.parametrize("order", [1, 2, 3, 4])
@pytest.mark.parametrize("cutoff", [20.0, 50.0, 200.0])
def test_butterworth_sections_are_scipys_and_a_butterworth(order, cutoff):
    sensors = sensor_arrays(
        _config(estimator="lowpass", filter_order=order, cutoff_hz=cutoff), 10.0
    )
    sos = sensors.sos[: sensors.n_sections]
    reference = scipy.signal.butter(order, cutoff, fs=1 / DT, output="sos")
    np.testing.assert_allclose(sos, reference, rtol=0, atol=1e-12)
    # the design itself: unit gain at DC, 1/sqrt(2) at the cutoff (3 dB), the order's roll-off
    _, h = scipy.signal.sosfreqz(sos, worN=[0.0, cutoff, 2 * cutoff], fs=1 / DT)
    assert abs(abs(h[0]) - 1) < 1e-12
    assert abs(abs(h[1]) - 2**-0.5) < 1e-9
    # bilinear-transformed Butterworth at twice the cutoff: 1/sqrt(1 + (w2/w1)^(2n)) with
    # the prewarped frequencies tan(pi f dt)
    ratio = np.tan(np.pi * 2 * cutoff * DT) / np.tan(np.pi * cutoff * DT)
    assert abs(abs(h[2]) - (1 + ratio ** (2 * order)) ** -0.5) < 1e-9


def test_kalman_gain_is_the_dare_solutions_and_a_fixed_point():
    q, r_angle, r_rate = 1e6, 1e-5, 4e-3
    for rate in (None, r_rate):
        K, P = kalman_gain(DT, q, r_angle, rate)
        F, Q = kalman_model(DT, q)
        H = np.array([[1.0, 0.0, 0.0]] if rate is None else [[1.0, 0, 0], [0, 1.0, 0]])
        R = np.diag([r_angle] if rate is None else [r_angle, r_rate])
        P_ref = scipy.linalg.solve_discrete_are(F.T, H.T, Q, R)
        K_ref = P_ref @ H.T @ np.linalg.inv(H @ P_ref @ H.T + R)
        np.testing.assert_allclose(K, K_ref, rtol=1e-12, atol=0)
        # P is the Riccati recursion's fixed point: one more predict-update leaves it
        S = H @ P @ H.T + R
        P_next = F @ (P - P @ H.T @ np.linalg.solve(S, H @ P)) @ F.T + Q
        np.testing.assert_allclose(P_next, P, rtol=1e-8)
    # the record holds it, per joint, for the run's noise carried to the joints
    cfg = _config("rated", estimator="kalman", rates="difference", encoder_counts=16384)
    sensors = sensor_arrays(cfg, 10.0, (0.01, 0.1))
    step = 2 * np.pi / (16384 * 10.0)
    to_joints, _ = angle_map()
    hip_a = (to_joints[0] ** 2).sum() * 0.01**2 + step**2 / 12  # thigh A less the body
    K0, _ = kalman_gain(DT, cfg.sensing.jerk_psd, hip_a, None)
    np.testing.assert_allclose(sensors.gain[0, :, 0], K0[:, 0], rtol=1e-12)
    assert np.all(sensors.gain[0, :, 1] == 0) and sensors.measures_rate[0] == 0
    pitch = 0.01**2 + cfg.sensing.imu_angle_noise**2
    gyro = 0.1**2 + cfg.sensing.imu_rate_noise**2
    K8, _ = kalman_gain(DT, cfg.sensing.jerk_psd, pitch, gyro)
    np.testing.assert_allclose(sensors.gain[BODY_LINK], K8, rtol=1e-12)
    assert sensors.measures_rate[BODY_LINK] == 1  # the IMU's gyro


def test_kalman_filter_meets_its_covariance_on_its_model():
    """Monte Carlo: the steady-state filter on the constant-acceleration model with the
    design's noises has the a-posteriori angle variance (I - K H) P predicts (200 000
    samples: the sample variance's relative error is about 0.3 % (sqrt(2 / N)) for white
    errors, a few times that with the filter's correlation; 5 % margin)."""
    q, r = 1e6, 1e-6
    K, P = kalman_gain(DT, q, r, None)
    F, Q = kalman_model(DT, q)
    rng = np.random.default_rng(7)
    n = 200_000
    L = np.linalg.cholesky(Q)
    x = np.zeros(3)
    xh = np.zeros(3)
    err = np.empty(n)
    for k in range(n):
        x = F @ x + L @ rng.standard_normal(3)
        z = x[0] + np.sqrt(r) * rng.standard_normal()
        p = F @ xh
        xh = p + K[:, 0] * (z - p[0])
        err[k] = xh[0] - x[0]
    posterior = (np.eye(3) - np.outer(K[:, 0], [1.0, 0.0, 0.0])) @ P
    assert abs(np.var(err[1000:]) / posterior[0, 0] - 1) < 0.05


# ----------------------------------------------------------------------------- readings
def _plan(cfg):
    return GaitPlan(cfg.robot, cfg.gait)


def test_noise_readings_keep_their_channels():
    n = 400
    base = _config()
    plan = _plan(base)
    noise = {}
    for reading in ("all", "angles", "rates", "body", "band", "power"):
        cfg = _config(noise_reading=reading, noise_hz=50.0)
        noise[reading], sigma = measurement_noise(cfg, plan, [fq.SensorNoise(0.04)], n, 3)
        noise[reading + "-sigma"] = sigma
    s_all = noise["all-sigma"]
    z = np.random.default_rng(3).standard_normal((n + 1, 2 * N_LINKS))
    # today's reading, as the module docstring of fuzzyquad.sim.scenario defines it
    np.testing.assert_array_equal(noise["all"][:, :N_LINKS], s_all[0] * z[:, :N_LINKS])
    np.testing.assert_array_equal(noise["all"][:, N_LINKS:-2], s_all[1] * z[:, N_LINKS:])
    assert np.all(noise["angles"][:, N_LINKS:] == 0)
    np.testing.assert_array_equal(noise["angles"][:, :N_LINKS], noise["all"][:, :N_LINKS])
    assert np.all(noise["rates"][:, :N_LINKS] == 0)
    body = noise["body"]
    others = [i for i in range(2 * N_LINKS) if i not in (BODY_LINK, N_LINKS + BODY_LINK)]
    assert np.all(body[:, others] == 0) and np.all(body[:, BODY_LINK] != 0)
    # band-limited: each draw held for 1 / 50 Hz = 20 samples
    band = noise["band"]
    band = band[:, : 2 * N_LINKS]
    assert np.all(band[:20] == band[0]) and np.all(band[20] != band[19])
    assert len(np.unique(band[:, 0])) == n // 20 + 1
    assert np.all(noise["all"][:, 2 * N_LINKS :] == 0)  # no IMU noise in the paper's preset
    # power: the std is sqrt(level) times the RMS, not level times it
    np.testing.assert_allclose(
        np.array(noise["power-sigma"]), np.array(s_all) / 0.04 * 0.2, rtol=1e-12
    )


def test_power_reading_adds_the_powers_of_several_noises():
    """Two independent noises of power ratios 0.04 each: power 0.08, std sqrt(0.08) RMS."""
    cfg = _config(noise_reading="power")
    plan = _plan(cfg)
    _, two = measurement_noise(cfg, plan, [fq.SensorNoise(0.04), fq.SensorNoise(0.04)], 10, 0)
    _, one = measurement_noise(cfg, plan, [fq.SensorNoise(0.08)], 10, 0)
    np.testing.assert_allclose(two, one, rtol=1e-15)
    _, amplitude = measurement_noise(_config(), plan, [fq.SensorNoise(0.08)], 10, 0)
    np.testing.assert_allclose(np.array(one) / np.array(amplitude), 0.08**-0.5, rtol=1e-12)


def test_snr_in_decibels():
    assert fq.SensorNoise.from_snr_db(20.0).level == pytest.approx(0.1, rel=1e-12)
    assert fq.SensorNoise(0.08).snr_db == pytest.approx(21.938, abs=1e-3)


@pytest.mark.parametrize(
    "field, value, words",
    [
        ("estimator", "ekf", "sensing.estimator"),
        ("noise_reading", "legs", "sensing.noise_reading"),
        ("delay_samples", 4, "sensing.delay_samples"),
        ("filter_order", 0, "sensing.filter_order"),
        ("encoder_counts", -1, "sensing.encoder_counts"),
        ("cutoff_hz", 500.0, "Nyquist"),
        ("noise_hz", 5.0, r"sensing\.noise_hz"),
        ("jerk_psd", float("nan"), "sensing.jerk_psd"),
        ("rates", "gyro", "sensing.rates"),
    ],
)
def test_bad_sensing_settings_are_named(field, value, words):
    # the cutoff is checked where the low-pass filter uses it, the noise rate where the
    # band-limited reading does
    context = {
        "cutoff_hz": {"sensing.estimator": "lowpass"},
        "noise_hz": {"sensing.noise_reading": "band"},
    }
    with pytest.raises(ConfigError, match=words):
        fq.load_config("paper", {**context.get(field, {}), f"sensing.{field}": value})
    if field in context:  # unused, it is not checked: a 100 ms sample time needs no cutoff
        fq.load_config("paper", {f"sensing.{field}": value})
        fq.load_config("paper", {"control.sample_time": 0.1, "simulation.violation_window": 0.5})


# ----------------------------------------------------------------------------- in the loop
def test_recorded_lowpass_estimate_is_an_offline_sosfilt_of_the_measurement():
    cfg = _config(estimator="lowpass", filter_order=2, cutoff_hz=80.0)
    r = fq.simulate(cfg, "fuzzy", 0.6, [fq.SensorNoise(0.02)], seed=2)
    assert r.t.size > 100
    sos = scipy.signal.butter(2, 80.0, fs=1 / DT, output="sos")
    zi = scipy.signal.sosfilt_zi(sos)
    rows = np.all(np.isfinite(r.measured), axis=1)
    m = r.measured[rows]
    for c in range(2 * N_LINKS):
        offline = scipy.signal.sosfilt(sos, m[:, c], zi=zi * m[0, c])[0]
        np.testing.assert_allclose(r.estimated[rows, c], offline, rtol=0, atol=1e-12)
    # first order: lfilter on (b, a) gives the same
    cfg1 = _config(estimator="lowpass", filter_order=1, cutoff_hz=80.0)
    r1 = fq.simulate(cfg1, "fuzzy", 0.3, [fq.SensorNoise(0.02)], seed=2)
    b, a = scipy.signal.butter(1, 80.0, fs=1 / DT)
    m1 = r1.measured
    for c in (0, 8, 9, 17):
        offline = scipy.signal.lfilter(b, a, m1[:, c], zi=scipy.signal.lfilter_zi(b, a) * m1[0, c])[
            0
        ]
        np.testing.assert_allclose(r1.estimated[:, c], offline, rtol=0, atol=1e-12)


def test_recorded_kalman_estimate_is_the_offline_filter_predicted_across_the_latency():
    cfg = _config(estimator="kalman", delay_samples=2, rates="difference", encoder_counts=16384)
    r = fq.simulate(cfg, "fuzzy", 0.5, [fq.SensorNoise(0.01)], seed=4)
    sensors = sensor_arrays(cfg, 10.0, tuple(r.meta["noise_sigma"].values()))
    F, ahead = sensors.transition, sensors.ahead
    to_joints, to_links = angle_map()
    angles = r.measured[:, :N_LINKS] @ to_joints.T  # in joint coordinates
    rates = r.measured[:, N_LINKS:] @ to_joints.T
    est = np.empty((r.t.size, 2, N_LINKS))
    for j in range(N_LINKS):
        K = sensors.gain[j]
        x = np.array([angles[0, j], rates[0, j], 0.0])
        est[0, :, j] = x[:2]
        for k in range(1, r.t.size):
            p = F @ x
            nu = np.array([angles[k, j] - p[0], rates[k, j] - p[1]])
            if not sensors.measures_rate[j]:
                nu[1] = 0.0
            x = p + K @ nu
            est[k, :, j] = (ahead @ x)[:2]
    np.testing.assert_allclose(r.estimated[:, :N_LINKS], est[:, 0] @ to_links.T, rtol=0, atol=1e-12)
    np.testing.assert_allclose(r.estimated[:, N_LINKS:], est[:, 1] @ to_links.T, rtol=0, atol=1e-9)


def _truth_run(duration=0.4, **sensing):
    """The controller reads the true state, so the walk is the same whatever the sensors."""
    return fq.simulate(_config(estimator="truth", **sensing), "fuzzy", duration)


def test_latency_encoders_differences_and_imu_bias():
    plain = _truth_run()
    delayed = _truth_run(delay_samples=2)
    np.testing.assert_array_equal(plain.q, delayed.q)  # the truth estimator: same walk
    np.testing.assert_array_equal(delayed.measured[2:], plain.measured[:-2])
    np.testing.assert_array_equal(delayed.measured[:2], plain.measured[[0, 0]])

    counts = 16384
    coded = _truth_run(
        encoder_counts=counts, rates="difference", imu_angle_bias=0.01, imu_rate_bias=-0.02
    )
    np.testing.assert_array_equal(plain.q, coded.q)
    to_joints, _ = angle_map()
    step = 2 * np.pi / (counts * 10.0)
    joints = coded.measured[:, :N_LINKS] @ to_joints.T
    true_joints = coded.theta @ to_joints.T
    # quantized to the step (the round trip through the link angles costs round-off)
    frac = joints[:, :N_MOTORS] / step
    assert np.abs(frac - np.round(frac)).max() < 1e-6
    assert np.abs(joints[:, :N_MOTORS] - true_joints[:, :N_MOTORS]).max() <= step / 2 * (1 + 1e-6)
    # the IMU: the pitch off by its bias, the pitch rate by its own
    np.testing.assert_allclose(joints[:, BODY_LINK] - true_joints[:, BODY_LINK], 0.01, atol=1e-12)
    rate = coded.measured[:, N_LINKS:]
    true_rates = coded.qd[:, 2:] @ to_joints.T
    np.testing.assert_allclose(
        (rate @ to_joints.T)[:, BODY_LINK] - true_rates[:, BODY_LINK], -0.02, atol=1e-12
    )
    # joint rates: backward differences of the measured joints (the first: the true rate)
    joint_rates = rate @ to_joints.T
    diff = np.diff(joints, axis=0) / DT
    np.testing.assert_allclose(joint_rates[1:, :N_MOTORS], diff[:, :N_MOTORS], rtol=0, atol=1e-8)
    np.testing.assert_allclose(joint_rates[0, :N_MOTORS], true_rates[0, :N_MOTORS], atol=1e-9)


def test_estimation_error_summary():
    r = fq.simulate(_config(estimator="none"), "fuzzy", 0.3, [fq.SensorNoise(0.02)], seed=1)
    s = r.summary()
    sigma = r.meta["noise_sigma"]
    # the estimate is the measurement: its error is the noise (300 samples x 9: the RMS
    # of 2700 normal draws is within 5 % of sigma)
    assert s["estimation_rms_angle_rad"] == pytest.approx(sigma["theta_rad"], rel=0.05)
    assert s["estimation_rms_rate_rad_s"] == pytest.approx(sigma["theta_dot_rad_s"], rel=0.05)
    assert s["estimation_max_angle_rad"] > 2.5 * sigma["theta_rad"]
    exact = fq.simulate("paper", "fuzzy", 0.2).summary()
    assert exact["estimation_rms_angle_rad"] == 0.0 and exact["estimation_max_rate_rad_s"] == 0.0


def test_planner_reading_the_estimate():
    """Without noise the controller's hip estimate is the leg odometry of exact angles at
    the sample before a touchdown, carried to the touchdown at its speed: it misses the
    impact's jump of the hip's velocity, which the planner on the truth starts from. The
    two walks differ by that (measured 1.8e-4 m over 3 s of paper/fuzzy; bound 1 mm)."""
    truth = fq.simulate("paper", "fuzzy", 3.0)
    estimate = fq.simulate(_config(planner="estimate"), "fuzzy", 3.0)
    assert truth.ok and estimate.ok
    gap = np.abs(truth.q - estimate.q).max()
    assert 1e-6 < gap < 1e-3
