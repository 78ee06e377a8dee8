"""The sensing stage: sensors, noise, latency and the estimator between plant and controller.

Every control sample the compiled loop calls :func:`sense_k`, which turns the plant's
true link angles and rates into what the controller reads:

1. **Sensors.** Joint encoders measure the eight relative joint angles ``r = S q``
   (:func:`fuzzyquad.model.layout.selection_matrix`) on the motor side, quantized to
   ``2 pi / counts`` and divided by the gear ratio; the IMU measures the body's pitch
   (and pitch rate) with a bias; the nine absolute link angles follow from those nine
   numbers. Joint rates are measured (``rates = "sensor"``) or the backward difference
   of the measured angles (``"difference"``; the body's rate is the IMU's).
2. **Noise**, drawn up front from the run's seed (:func:`measurement_noise`): the run's
   :class:`~fuzzyquad.sim.SensorNoise` as ``sensing.noise_reading`` reads it, and the
   IMU's own white noise.
3. **Latency**: a ring buffer holds the last ``MAX_DELAY_SAMPLES + 1`` measurements; the
   estimator reads the one ``delay_samples`` old.
4. **Estimator**: ``none`` (the measurement), ``lowpass`` (a Butterworth filter from
   :func:`scipy.signal.butter` run per channel as a cascade of direct-form-II-transposed
   sections, the form of :func:`scipy.signal.sosfilt`), ``kalman`` (per joint, the eight
   joints and the body's pitch, state angle, rate and acceleration on a
   constant-acceleration model driven by white jerk;
   its steady-state gain from :func:`scipy.linalg.solve_discrete_are`, the measurement
   noise from the sensor settings and the run's noise; the estimate is predicted across
   the known latency) or ``truth`` (the plant's state: a reference).

The stage's memory (previous angles, ring buffer, filter states) lives in the loop's
:class:`~fuzzyquad.sim.loop.RunState`; a fresh state (a run's start, a stride map's
section) starts the stage from its first measurement: filters at their steady state
for it, the ring buffer full of it, the Kalman state at its angle and rate with zero
acceleration.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .._jit import njit
from .._records import as_record
from ..config import ESTIMATORS, MAX_DELAY_SAMPLES, MAX_FILTER_ORDER, Config
from ..model.layout import BODY_LINK, FIRST_ANGLE_Q, N_LINKS, N_MOTORS, selection_matrix
from .scenario import SensorNoise

__all__ = [
    "SensorArrays",
    "sensor_arrays",
    "measurement_noise",
    "butterworth",
    "kalman_model",
    "kalman_gain",
    "angle_map",
    "sense_k",
    "N_CHANNELS",
    "MAX_SECTIONS",
    "RING",
]

#: Channels of a measurement: the nine angles, then the nine rates.
N_CHANNELS = 2 * N_LINKS
#: Columns of the noise array: the channels, then the IMU's pitch and pitch rate.
NOISE_COLUMNS = N_CHANNELS + 2
#: Second-order sections of the longest low-pass filter.
MAX_SECTIONS = (MAX_FILTER_ORDER + 1) // 2
#: Rows of the latency ring buffer.
RING = MAX_DELAY_SAMPLES + 1
#: ``SensorArrays.estimator`` codes, in :data:`fuzzyquad.config.ESTIMATORS` order.
EST_NONE, EST_LOWPASS, EST_KALMAN, EST_TRUTH = range(4)
#: A measurement-noise variance floor of the Kalman design, rad^2 (exact sensors would
#: make the measurement noise zero, where the Riccati equation has no stabilizing
#: solution to speak of); 1e-12 rad^2 is a micro-radian, below any encoder.
VARIANCE_FLOOR = 1e-12


class SensorArrays(NamedTuple):
    """The sensing stage's constants for the kernel (a record)."""

    dt: float
    estimator: int  # EST_*
    passthrough: bool  # ideal sensors: the measurement is the link state plus the noise
    encoder: bool  # quantize the joint angles
    difference: bool  # joint rates by backward difference
    step: np.ndarray  # (8,) joint-side encoder resolution, rad
    to_joints: np.ndarray  # (9, 9): link angles -> (8 joint angles, body pitch)
    to_links: np.ndarray  # (9, 9): its inverse
    bias: np.ndarray  # (2,) the IMU's pitch and pitch-rate bias
    delay: int
    n_sections: int
    sos: np.ndarray  # (MAX_SECTIONS, 6) b0 b1 b2 a0 a1 a2, a0 = 1
    zi: np.ndarray  # (MAX_SECTIONS, 2) the filter's steady state for a unit input
    transition: np.ndarray  # (3, 3) the Kalman model's F
    ahead: np.ndarray  # (3, 3) F ** delay: the estimate predicted across the latency
    gain: np.ndarray  # (9, 3, 2) steady-state Kalman gain per joint (angle, rate columns)
    measures_rate: np.ndarray  # (9,) int, 1: the joint's rate is a Kalman measurement


def angle_map() -> tuple[np.ndarray, np.ndarray]:
    """``(to_joints, to_links)``: the link angles to the eight joint angles and the body's
    pitch (the rows of :func:`~fuzzyquad.model.layout.selection_matrix`, then ``th9``), and
    back."""
    S = selection_matrix()[:, FIRST_ANGLE_Q:]
    to_joints = np.zeros((N_LINKS, N_LINKS))
    to_joints[:N_MOTORS] = S
    to_joints[N_MOTORS, BODY_LINK] = 1.0
    return to_joints, np.linalg.inv(to_joints)


def butterworth(order: int, cutoff_hz: float, dt: float) -> np.ndarray:
    """The low-pass filter's second-order sections, ``scipy.signal.butter(order, cutoff,
    fs=1/dt, output="sos")`` (rows ``b0 b1 b2 1 a1 a2``)."""
    from scipy.signal import butter

    return np.asarray(butter(order, cutoff_hz, fs=1.0 / dt, output="sos"), dtype=float)


def kalman_model(dt: float, jerk_psd: float) -> tuple[np.ndarray, np.ndarray]:
    """``(F, Q)`` of the constant-acceleration model: state (angle, rate, acceleration),
    white jerk of spectral density ``jerk_psd`` integrated exactly over ``dt``."""
    F = np.array([[1.0, dt, dt * dt / 2], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
    Q = jerk_psd * np.array(
        [
            [dt**5 / 20, dt**4 / 8, dt**3 / 6],
            [dt**4 / 8, dt**3 / 3, dt**2 / 2],
            [dt**3 / 6, dt**2 / 2, dt],
        ]
    )
    return F, Q


def kalman_gain(
    dt: float, jerk_psd: float, angle_variance: float, rate_variance: float | None
) -> tuple[np.ndarray, np.ndarray]:
    """Steady-state gain ``K`` (3 x m) and a-priori covariance ``P`` of one link's filter.

    Measurements: the angle, and the rate when ``rate_variance`` is given. ``P`` solves
    the filter's discrete algebraic Riccati equation (:func:`scipy.linalg.solve_discrete_are`
    on the dual system ``(F^T, H^T)``), ``K = P H^T (H P H^T + R)^-1``: the update
    ``x = x_pred + K (z - H x_pred)``.
    """
    from scipy.linalg import solve_discrete_are

    F, Q = kalman_model(dt, jerk_psd)
    variances = [max(angle_variance, VARIANCE_FLOOR)]
    rows = [[1.0, 0.0, 0.0]]
    if rate_variance is not None:
        variances.append(max(rate_variance, VARIANCE_FLOOR))
        rows.append([0.0, 1.0, 0.0])
    H = np.array(rows)
    R = np.diag(variances)
    P = solve_discrete_are(F.T, H.T, Q, R)
    K = P @ H.T @ np.linalg.inv(H @ P @ H.T + R)
    return K, P


def _reading_sigmas(reading: str, sigma: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
    """Std of the run's noise on each angle and each rate under ``reading``."""
    angles = np.full(N_LINKS, sigma[0])
    rates = np.full(N_LINKS, sigma[1])
    if reading == "angles":
        rates[:] = 0.0
    elif reading == "rates":
        angles[:] = 0.0
    elif reading == "body":
        mask = np.arange(N_LINKS) != BODY_LINK
        angles[mask] = 0.0
        rates[mask] = 0.0
    return angles, rates


def measurement_variances(
    cfg: Config, gear_ratio, sigma: tuple[float, float] = (0.0, 0.0)
) -> tuple[np.ndarray, np.ndarray]:
    """Variances of the measured joint angles and rates (the eight joints, then the
    body's pitch): the run's noise (``sigma`` on the link angles and rates, under the
    reading) carried to the joints, the encoders' quantization (``step^2 / 12``) and the
    IMU's noise. The rates' are those of measured rates (a gyro, or ``rates = "sensor"``)."""
    s = cfg.sensing
    to_joints, _ = angle_map()
    gear = np.broadcast_to(np.asarray(gear_ratio, dtype=float), (N_MOTORS,))
    angles, rates = _reading_sigmas(s.noise_reading, sigma)
    angle_var = (to_joints**2) @ angles**2
    rate_var = (to_joints**2) @ rates**2
    if s.encoder_counts > 0:
        step = 2 * math.pi / (s.encoder_counts * gear)
        angle_var[:N_MOTORS] += step**2 / 12.0
    angle_var[BODY_LINK] += s.imu_angle_noise**2
    rate_var[BODY_LINK] += s.imu_rate_noise**2
    return angle_var, rate_var


def sensor_arrays(cfg: Config, gear_ratio, sigma: tuple[float, float] = (0.0, 0.0)) -> np.record:
    """The :class:`SensorArrays` record of a run.

    ``gear_ratio`` is the motors' (8,); ``sigma`` the std of the run's noise on the
    angles and the rates (:func:`measurement_noise`), which the Kalman filter's
    measurement noise includes along with the encoders' quantization and the IMU's noise.
    """
    s = cfg.sensing
    dt = cfg.control.sample_time
    to_joints, to_links = angle_map()
    gear = np.broadcast_to(np.asarray(gear_ratio, dtype=float), (N_MOTORS,))
    encoder = s.encoder_counts > 0
    step = 2 * math.pi / (s.encoder_counts * gear) if encoder else np.zeros(N_MOTORS)
    difference = s.rates == "difference"
    sos = np.zeros((MAX_SECTIONS, 6))
    zi = np.zeros((MAX_SECTIONS, 2))
    n_sections = 0
    if s.estimator == "lowpass":
        from scipy.signal import sosfilt_zi

        designed = butterworth(s.filter_order, s.cutoff_hz, dt)
        n_sections = designed.shape[0]
        sos[:n_sections] = designed
        zi[:n_sections] = sosfilt_zi(designed)
    F, _ = kalman_model(dt, s.jerk_psd)
    gain = np.zeros((N_LINKS, 3, 2))
    measures_rate = np.zeros(N_LINKS, dtype=np.int64)
    if s.estimator == "kalman":
        angle_var, rate_var = measurement_variances(cfg, gear, sigma)
        for j in range(N_LINKS):  # the eight joints, then the body's pitch
            rate_measured = j == BODY_LINK or not difference
            K, _ = kalman_gain(dt, s.jerk_psd, angle_var[j], rate_var[j] if rate_measured else None)
            gain[j, :, : K.shape[1]] = K
            measures_rate[j] = int(rate_measured)
    passthrough = not (
        encoder
        or difference
        or s.imu_angle_bias != 0.0
        or s.imu_rate_bias != 0.0
        or s.imu_angle_noise > 0.0
        or s.imu_rate_noise > 0.0
    )
    return as_record(
        SensorArrays(
            dt=dt,
            estimator=ESTIMATORS.index(s.estimator),
            passthrough=passthrough,
            encoder=encoder,
            difference=difference,
            step=np.array(step, dtype=float),
            to_joints=to_joints,
            to_links=to_links,
            bias=np.array([s.imu_angle_bias, s.imu_rate_bias]),
            delay=s.delay_samples,
            n_sections=n_sections,
            sos=sos,
            zi=zi,
            transition=F,
            ahead=np.linalg.matrix_power(F, s.delay_samples),
            gain=gain,
            measures_rate=measures_rate,
        ),
        readonly=True,
    )


def measurement_noise(cfg: Config, plan, perturbations, n: int, seed: int):
    """The noise of every sample, (n + 1, 20), drawn up front from ``seed``, and the std
    ``(angles, rates)`` of the run's :class:`~fuzzyquad.sim.SensorNoise` as it acts.

    A level ``p`` is a std of ``p`` times the planned motion's RMS
    (:mod:`fuzzyquad.sim.scenario`), independent noises adding in quadrature; under the
    ``power`` reading ``p`` is a power ratio, the levels add, and the std is ``sqrt(p)``
    times the RMS. The readings ``angles``, ``rates`` and ``body`` keep some
    columns; ``band`` holds each draw for ``1 / noise_hz``. Columns: the nine link angles'
    and the nine rates' noise, then the IMU's pitch and pitch-rate noise, drawn from a
    second stream of the seed (so they leave the run's noise unchanged).
    """
    s = cfg.sensing
    noise = np.zeros((n + 1, NOISE_COLUMNS))
    levels = [p.level for p in perturbations if isinstance(p, SensorNoise)]
    # independent noises add their powers: the power reading's levels are powers already
    level = sum(levels) if s.noise_reading == "power" else math.sqrt(sum(v * v for v in levels))
    sigma = (0.0, 0.0)
    if level > 0:
        dt = cfg.control.sample_time
        cycle = plan.nominal(cfg.gait.cycle_time * 2, dt)
        tail = cycle["t"] >= cfg.gait.cycle_time  # one cycle after the start-up
        scale = math.sqrt(level) if s.noise_reading == "power" else level
        sigma = (
            scale * float(np.sqrt(np.mean(np.var(cycle["theta"][tail], axis=0)))),
            scale * float(np.sqrt(np.mean(np.var(cycle["theta_dot"][tail], axis=0)))),
        )
        z = np.random.default_rng(seed).standard_normal((n + 1, N_CHANNELS))
        if s.noise_reading == "band":
            hold = np.floor(np.arange(n + 1) * dt * s.noise_hz + 1e-9).astype(np.int64)
            z = z[hold]
        angles, rates = _reading_sigmas(s.noise_reading, sigma)
        noise[:, :N_LINKS] = angles * z[:, :N_LINKS]
        noise[:, N_LINKS:N_CHANNELS] = rates * z[:, N_LINKS:]
    if s.imu_angle_noise > 0 or s.imu_rate_noise > 0:
        imu = np.random.default_rng([seed, 1]).standard_normal((n + 1, 2))
        noise[:, N_CHANNELS] = s.imu_angle_noise * imu[:, 0]
        noise[:, N_CHANNELS + 1] = s.imu_rate_noise * imu[:, 1]
    return noise, sigma


# ----------------------------------------------------------------------------- the kernel
@njit(error_model="numpy", inline="always")
def _mat_vec_k(A, x, out):
    for i in range(A.shape[0]):
        acc = 0.0
        for j in range(A.shape[1]):
            acc += A[i, j] * x[j]
        out[i] = acc


@njit(error_model="numpy", inline="always")
def _measure_k(sensors, noise, k, state, q, qd, y):
    """The sensors' reading of sample ``k`` into ``y`` (18, link angles then rates).

    In joint coordinates (the eight joints, then the body's pitch): the encoders
    quantize the joints, the IMU adds its bias and noise to the pitch and its rate; the
    run's noise, defined on the link angles, is carried there too. Joint rates are
    backward differences of the measured joints, or measured; the pitch rate is the IMU's.
    """
    theta = np.empty(N_LINKS)
    link_noise = np.empty(N_LINKS)
    joints = np.empty(N_LINKS)
    joint_noise = np.empty(N_LINKS)
    for i in range(N_LINKS):
        theta[i] = q[FIRST_ANGLE_Q + i]
        link_noise[i] = noise[k, i]
    _mat_vec_k(sensors.to_joints, theta, joints)
    _mat_vec_k(sensors.to_joints, link_noise, joint_noise)
    if sensors.encoder:
        for r in range(N_MOTORS):
            joints[r] = math.floor(joints[r] / sensors.step[r] + 0.5) * sensors.step[r]
    joints[BODY_LINK] += sensors.bias[0] + noise[k, N_CHANNELS]
    for r in range(N_LINKS):
        joints[r] += joint_noise[r]
    # rates: measured, in link coordinates, or the joints' differences and the gyro
    rates = np.empty(N_LINKS)
    if sensors.difference:
        if state.sense_count == 0:  # no previous sample: the first difference is the true rate
            for i in range(N_LINKS):
                theta[i] = qd[FIRST_ANGLE_Q + i]
            _mat_vec_k(sensors.to_joints, theta, rates)
            for r in range(N_LINKS):
                state.sense_prev[r] = joints[r] - sensors.dt * rates[r]
        for r in range(N_LINKS):
            rates[r] = (joints[r] - state.sense_prev[r]) / sensors.dt
        rates[BODY_LINK] = qd[FIRST_ANGLE_Q + BODY_LINK] + noise[k, N_LINKS + BODY_LINK]
    else:
        for i in range(N_LINKS):
            theta[i] = qd[FIRST_ANGLE_Q + i] + noise[k, N_LINKS + i]
        _mat_vec_k(sensors.to_joints, theta, rates)
    rates[BODY_LINK] += sensors.bias[1] + noise[k, N_CHANNELS + 1]
    for r in range(N_LINKS):
        state.sense_prev[r] = joints[r]
    _mat_vec_k(sensors.to_links, joints, theta)
    for i in range(N_LINKS):
        y[i] = theta[i]
    _mat_vec_k(sensors.to_links, rates, theta)
    for i in range(N_LINKS):
        y[N_LINKS + i] = theta[i]


@njit(error_model="numpy", inline="always")
def _start_estimator_k(sensors, state, y):
    """A fresh stage: filters at rest on ``y``, the ring buffer full of it."""
    for row in range(RING):
        for c in range(N_CHANNELS):
            state.sense_ring[row, c] = y[c]
    for c in range(N_CHANNELS):
        for s in range(sensors.n_sections):
            state.sense_filter[c, s, 0] = sensors.zi[s, 0] * y[c]
            state.sense_filter[c, s, 1] = sensors.zi[s, 1] * y[c]
    angles = np.empty(N_LINKS)
    rates = np.empty(N_LINKS)
    _mat_vec_k(sensors.to_joints, y[:N_LINKS], angles)
    _mat_vec_k(sensors.to_joints, y[N_LINKS:], rates)
    for j in range(N_LINKS):
        state.sense_kalman[j, 0] = angles[j]
        state.sense_kalman[j, 1] = rates[j]
        state.sense_kalman[j, 2] = 0.0


@njit(error_model="numpy", inline="always")
def _kalman_k(sensors, state, y, estimate):
    """Per joint: predict, update with the angle (and the rate where measured), predict
    across the latency; the estimate back in link coordinates."""
    F, A = sensors.transition, sensors.ahead
    angles = np.empty(N_LINKS)
    rates = np.empty(N_LINKS)
    _mat_vec_k(sensors.to_joints, y[:N_LINKS], angles)
    _mat_vec_k(sensors.to_joints, y[N_LINKS:], rates)
    for j in range(N_LINKS):
        x = state.sense_kalman[j]
        p0 = F[0, 0] * x[0] + F[0, 1] * x[1] + F[0, 2] * x[2]
        p1 = F[1, 1] * x[1] + F[1, 2] * x[2]
        p2 = x[2]
        nu0 = angles[j] - p0
        nu1 = rates[j] - p1 if sensors.measures_rate[j] == 1 else 0.0
        K = sensors.gain[j]
        x[0] = p0 + K[0, 0] * nu0 + K[0, 1] * nu1
        x[1] = p1 + K[1, 0] * nu0 + K[1, 1] * nu1
        x[2] = p2 + K[2, 0] * nu0 + K[2, 1] * nu1
        angles[j] = A[0, 0] * x[0] + A[0, 1] * x[1] + A[0, 2] * x[2]
        rates[j] = A[1, 1] * x[1] + A[1, 2] * x[2]
    _mat_vec_k(sensors.to_links, angles, estimate[:N_LINKS])
    _mat_vec_k(sensors.to_links, rates, estimate[N_LINKS:])


@njit(error_model="numpy", inline="always")
def sense_k(sensors, noise, k, state, measured, estimated):
    """One sample of the stage: ``measured`` (18) the delayed measurement the estimator
    reads, ``estimated`` (18) what the controller reads; both angles, then rates."""
    q, qd = state.q, state.qd
    if sensors.passthrough and sensors.delay == 0 and sensors.estimator == EST_NONE:
        # the paper's ideal sensors
        for i in range(N_LINKS):
            measured[i] = q[FIRST_ANGLE_Q + i] + noise[k, i]
            measured[N_LINKS + i] = qd[FIRST_ANGLE_Q + i] + noise[k, N_LINKS + i]
            estimated[i] = measured[i]
            estimated[N_LINKS + i] = measured[N_LINKS + i]
        return
    y = np.empty(N_CHANNELS)
    if sensors.passthrough:
        for i in range(N_LINKS):
            y[i] = q[FIRST_ANGLE_Q + i] + noise[k, i]
            y[N_LINKS + i] = qd[FIRST_ANGLE_Q + i] + noise[k, N_LINKS + i]
    else:
        _measure_k(sensors, noise, k, state, q, qd, y)
    first = state.sense_count == 0
    if first:
        _start_estimator_k(sensors, state, y)
    row = state.sense_count % RING
    for c in range(N_CHANNELS):
        state.sense_ring[row, c] = y[c]
    delayed = (state.sense_count - sensors.delay) % RING
    for c in range(N_CHANNELS):
        measured[c] = state.sense_ring[delayed, c]
    state.sense_count += 1
    if sensors.estimator == EST_TRUTH:
        for i in range(N_LINKS):
            estimated[i] = q[FIRST_ANGLE_Q + i]
            estimated[N_LINKS + i] = qd[FIRST_ANGLE_Q + i]
    elif sensors.estimator == EST_LOWPASS:
        for c in range(N_CHANNELS):
            v = measured[c]
            for s in range(sensors.n_sections):
                b = sensors.sos[s]
                z = state.sense_filter[c, s]
                out = b[0] * v + z[0]
                z[0] = b[1] * v - b[4] * out + z[1]
                z[1] = b[2] * v - b[5] * out
                v = out
            estimated[c] = v
    elif sensors.estimator == EST_KALMAN and not first:
        _kalman_k(sensors, state, measured, estimated)
    else:  # none, or the Kalman filter's first sample: its state is the measurement
        for c in range(N_CHANNELS):
            estimated[c] = measured[c]
