"""The sampled joint loop (fuzzyquad.stability.sampled): closed forms and the simulation."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import fuzzyquad as fq
from fuzzyquad.errors import InputError
from fuzzyquad.stability.sampled import joint_loop, stable_cutoffs


def test_ideal_sensing_poles_are_the_zoh_double_integrators():
    """With the true state: x+ = (A - B K) x, whose characteristic polynomial is
    z^2 - (2 - kd dt - kp dt^2 / 2) z + (1 - kd dt + kp dt^2 / 2) (closed form)."""
    for link in range(9):
        loop = joint_loop("paper", link, estimator="truth")
        dt, kp, kd = loop.dt, loop.kp, loop.kd
        roots = np.roots([1.0, -(2 - kd * dt - kp * dt * dt / 2), 1 - kd * dt + kp * dt * dt / 2])
        np.testing.assert_allclose(np.sort_complex(loop.poles), np.sort_complex(roots), atol=1e-12)
        # the slow pole near the continuous loop's exp(s dt), s^2 + kd s + kp = 0: s dt
        # = -0.025 on link 1, a second-order discrepancy of (s dt)^2 ~ 6e-4 at most
        slow = np.exp(np.roots([1.0, kd, kp]).real.max() * dt)
        assert abs(np.abs(loop.poles).max() / slow - 1) < 1e-3
    # eq (40)'s gains at zero error: kp = k1 k2 = 300 x 25, kd = k1 + k2 (link 1)
    first = joint_loop("paper", 0)
    assert (first.kp, first.kd) == (7500.0, 325.0)


def test_noise_free_measurement_leaves_the_poles_but_adds_the_delay():
    none = joint_loop("paper", 0, estimator="none")
    truth = joint_loop("paper", 0, estimator="truth")
    assert none.spectral_radius == pytest.approx(truth.spectral_radius, rel=1e-12)
    delayed = joint_loop("paper", 0, estimator="none", delay_samples=2)
    assert delayed.poles.size == truth.poles.size + 4  # two (angle, rate) pairs in the line
    assert delayed.spectral_radius > truth.spectral_radius


@pytest.mark.parametrize(
    "cutoff, delay, walks",
    [(20.0, 0, False), (80.0, 0, True), (50.0, 2, False), (150.0, 2, True)],
)
def test_the_sampled_loop_predicts_the_walk(cutoff, delay, walks):
    """The linear loop's verdict against the nonlinear simulation (paper, no noise, 5 s):
    a second-order Butterworth at 20 Hz (radius 1.031) or at 50 Hz behind 2 samples
    (1.035) ends in foot_lifted (measured at 0.25 s and 3.4 s), at 80 Hz (0.995) or
    150 Hz behind 2 samples (0.995) it walks."""
    cfg = fq.load_config("paper")
    cfg = dataclasses.replace(
        cfg,
        sensing=dataclasses.replace(
            cfg.sensing, estimator="lowpass", cutoff_hz=cutoff, delay_samples=delay
        ),
    )
    radius = max(joint_loop(cfg, j).spectral_radius for j in range(9))
    assert (radius < 1) == walks
    run = fq.simulate(cfg, "fuzzy", 5.0)
    assert run.ok == walks, run.status


def test_stable_cutoffs_and_the_kalman_loop():
    _, radius = stable_cutoffs("paper", [10.0, 30.0, 100.0, 300.0])
    assert list(radius < 1) == [False, False, True, True]
    kalman = joint_loop("rated", 0)
    assert kalman.estimator == "kalman" and kalman.delay_samples == 1 and kalman.difference
    assert kalman.stable
    # the body's slow pole (k2 = 5 s^-1 at zero error) sets how long the loop remembers
    body = joint_loop("rated", 8)
    assert body.samples_to_forget(1e-9) == pytest.approx(
        np.log(1e-9) / np.log(body.spectral_radius)
    )
    # the body's rate is the gyro's under differenced encoders too: the same loop
    measured = fq.load_config("rated", {"sensing.rates": "sensor"})
    assert not body.difference
    assert body.spectral_radius == joint_loop(measured, 8).spectral_radius
    # the run's noise narrows the Kalman filter's band: a slower, different loop
    noisy = joint_loop("rated", 0, sigma=(5e-3, 1e-2))
    assert noisy.spectral_radius != kalman.spectral_radius
    with pytest.raises(InputError, match="link"):
        joint_loop("paper", 9)
    with pytest.raises(InputError, match=r"sensing\.cutoff_hz"):
        joint_loop("paper", 0, estimator="lowpass", cutoff_hz=600.0)
