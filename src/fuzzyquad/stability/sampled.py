"""The sampled joint loop: gains, sensors, latency and estimator at the control rate.

With the controller's model matched to the plant, the inverse dynamics turn every link
into a double integrator driven by the backstepping acceleration (eq 40,
docs/paper-map.md), ``e'' = -k1 k2 e_hat - (k1 + k2) e_hat'`` for the tracking error
``e`` as the controller estimates it, held over a sample. This module builds that loop
for one link as a linear discrete-time system, the exact zero-order-hold plant
``x+ = A x + B u`` followed, sample by sample, by what the sensing stage does
(:mod:`fuzzyquad.sim.sensing`): the backward difference of the measured angle (when
``sensing.rates = "difference"``), the latency's delay line, and the estimator (the
Butterworth sections, or the steady-state Kalman filter with its prediction across the
latency). The transition matrix is assembled column by column from that step, in the
kernel's order of operations. One approximation: the link is given its own joint's
filter and differences (its hip or knee; the body its IMU, whose pitch rate is measured,
not differenced), while the kernel's estimate of a leg link's absolute angle combines
its joint's with its parents' and the body's, loops of the same form.

Its eigenvalues are the loop's poles at the sample rate; the loop is stable when their
largest modulus (the spectral radius) is below one. The same radius says how fast the
loop forgets its start, the estimator's state included: a difference in that state at a
stride map's section is ``rho ** N`` of itself after the stride's ``N`` samples.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..config import ESTIMATORS, Config
from ..control.backstepping import Backstepping
from ..errors import InputError
from ..model.layout import BODY_LINK, LEG_LINKS, LEGS, N_LINKS
from ..sim.driver import resolve_config
from ..sim.sensing import butterworth, kalman_gain, kalman_model, measurement_variances

__all__ = ["JointLoop", "joint_loop", "stable_cutoffs"]


@dataclass(frozen=True)
class JointLoop:
    """The sampled loop of one link.

    Attributes
    ----------
    link : 0-based link index (8: the body)
    kp, kd : the loop's gains, ``k1 k2`` (s^-2) and ``k1 + k2`` (s^-1)
    estimator, cutoff_hz, filter_order, delay_samples, difference : its sensing
    dt : sample time, s
    poles : eigenvalues of the closed loop's transition matrix
    spectral_radius : the largest pole modulus
    stable : ``spectral_radius < 1``
    """

    link: int
    kp: float
    kd: float
    estimator: str
    cutoff_hz: float
    filter_order: int
    delay_samples: int
    difference: bool
    dt: float
    poles: np.ndarray
    spectral_radius: float

    @property
    def stable(self) -> bool:
        return bool(self.spectral_radius < 1.0)

    def samples_to_forget(self, factor: float = 1e-9) -> float:
        """Samples after which a difference in the loop's state (the estimator's
        included) has shrunk by ``factor`` (inf when the loop is not stable)."""
        if not self.stable:
            return math.inf
        return math.log(factor) / math.log(self.spectral_radius)


def _joint_of(link: int) -> int:
    """The joint coordinate whose child is ``link`` (its hip or knee), the pitch for the body."""
    for m, leg in enumerate(LEGS):
        thigh, shank, _ = LEG_LINKS[leg]
        if link == thigh:
            return 2 * m
        if link == shank:
            return 2 * m + 1
    return BODY_LINK


def _kalman_for(cfg: Config, link: int, sigma) -> tuple[np.ndarray, bool]:
    """The steady-state gain of the link's joint (:func:`_joint_of`) for noise ``sigma``
    and whether it measures the rate."""
    s = cfg.sensing
    angle_var, rate_var = measurement_variances(cfg, cfg.robot.motors.gear_ratio, sigma)
    j = _joint_of(link)
    rate = j == BODY_LINK or s.rates != "difference"
    K, _ = kalman_gain(
        cfg.control.sample_time, s.jerk_psd, angle_var[j], rate_var[j] if rate else None
    )
    full = np.zeros((3, 2))
    full[:, : K.shape[1]] = K
    return full, rate


def joint_loop(
    config="paper",
    link: int = 0,
    *,
    estimator: str | None = None,
    cutoff_hz: float | None = None,
    filter_order: int | None = None,
    delay_samples: int | None = None,
    k1: float | None = None,
    k2: float | None = None,
    sigma: tuple[float, float] = (0.0, 0.0),
) -> JointLoop:
    """The sampled loop of ``link`` under a configuration's sensing and fixed gains.

    Parameters
    ----------
    config : Config, preset name or TOML path
    link : 0-based link (0..8)
    estimator, cutoff_hz, filter_order, delay_samples : override ``config.sensing``
    k1, k2 : override the link's gains (default the fixed gains, which the fuzzy bank
        gives at zero error)
    sigma : the std of a run's noise on the angles and rates (as
        :func:`~fuzzyquad.sim.sensing.measurement_noise` returns it), which the Kalman
        filter's design includes, as in that run; default none (the noise-free design)

    Returns
    -------
    JointLoop
    """
    cfg = resolve_config(config)
    if isinstance(link, bool) or not isinstance(link, int) or not 0 <= link < N_LINKS:
        raise InputError(f"link: expected 0..{N_LINKS - 1}, got {link!r}")
    changes: dict[str, Any] = {
        name: value
        for name, value in (
            ("estimator", estimator),
            ("cutoff_hz", cutoff_hz),
            ("filter_order", filter_order),
            ("delay_samples", delay_samples),
        )
        if value is not None
    }
    if changes:
        from ..errors import ConfigError

        try:
            cfg = dataclasses.replace(cfg, sensing=dataclasses.replace(cfg.sensing, **changes))
        except ConfigError as exc:
            raise InputError(str(exc)) from None
    s = cfg.sensing
    fixed = _fixed_gains(cfg)
    g1 = fixed[link][0] if k1 is None else float(k1)
    g2 = fixed[link][1] if k2 is None else float(k2)
    kp, kd = g1 * g2, g1 + g2
    dt = cfg.control.sample_time
    M = _transition(cfg, link, kp, kd, (float(sigma[0]), float(sigma[1])))
    poles = np.linalg.eigvals(M)
    return JointLoop(
        link=link,
        kp=kp,
        kd=kd,
        estimator=s.estimator,
        cutoff_hz=s.cutoff_hz,
        filter_order=s.filter_order,
        delay_samples=s.delay_samples,
        difference=s.rates == "difference" and link != BODY_LINK,
        dt=dt,
        poles=poles,
        spectral_radius=float(np.abs(poles).max()),
    )


@functools.lru_cache(maxsize=64)
def _fixed_gains(cfg: Config) -> tuple[tuple[float, float], ...]:
    """``(k1, k2)`` of each link: the fixed gains (the fuzzy bank's at zero error)."""
    gains = Backstepping(cfg.robot, cfg)
    return tuple((float(a), float(b)) for a, b in zip(gains.k1, gains.k2))


@functools.lru_cache(maxsize=1024)
def _sections(order: int, cutoff_hz: float, dt: float) -> np.ndarray:
    sos = butterworth(order, cutoff_hz, dt)
    sos.setflags(write=False)
    return sos


def _transition(cfg: Config, link: int, kp: float, kd: float, sigma) -> np.ndarray:
    """The closed loop's transition matrix, column by column from one sample's step."""
    s = cfg.sensing
    dt = cfg.control.sample_time
    assert s.estimator in ESTIMATORS
    difference = s.rates == "difference" and link != BODY_LINK  # the body's rate: the gyro
    d = s.delay_samples
    sos = _sections(s.filter_order, s.cutoff_hz, dt) if s.estimator == "lowpass" else None
    n_sec = 0 if sos is None else sos.shape[0]
    sections = np.zeros((0, 6)) if sos is None else sos
    F, _ = kalman_model(dt, s.jerk_psd)
    K, rate_measured = _kalman_for(cfg, link, sigma) if s.estimator == "kalman" else (None, False)
    ahead = np.linalg.matrix_power(F, d)
    # state layout: plant (2), previous angle (1), delay line (2 d), filters (2 x n_sec x
    # 2), Kalman (3)
    # (the parts in use only: an unused one would add poles at zero)
    sizes = {
        "plant": 2,
        "prev": 1 if difference else 0,
        "ring": 2 * d,
        "filter": 4 * n_sec,
        "kalman": 3 if s.estimator == "kalman" else 0,
    }
    offsets, at = {}, 0
    for name, size in sizes.items():
        offsets[name] = slice(at, at + size)
        at += size
    n = at

    def step(z: np.ndarray) -> np.ndarray:
        out = np.zeros(n)
        e, e_dot = z[offsets["plant"]]
        angle = e
        if difference:
            rate = (angle - z[offsets["prev"]][0]) / dt
            out[offsets["prev"]] = angle
        else:
            rate = e_dot
        ring = z[offsets["ring"]].reshape(d, 2) if d else np.zeros((0, 2))
        if d:
            measured = ring[0].copy()  # the oldest
            new_ring = np.vstack([ring[1:], [[angle, rate]]])
            out[offsets["ring"]] = new_ring.ravel()
        else:
            measured = np.array([angle, rate])
        if s.estimator == "truth":
            est = np.array([e, e_dot])
        elif s.estimator == "lowpass":
            filt = z[offsets["filter"]].reshape(2, n_sec, 2).copy()
            est = np.empty(2)
            for c in range(2):
                v = measured[c]
                for sec in range(n_sec):
                    b = sections[sec]
                    zz = filt[c, sec]
                    y = b[0] * v + zz[0]
                    filt[c, sec] = (b[1] * v - b[4] * y + zz[1], b[2] * v - b[5] * y)
                    v = y
                est[c] = v
            out[offsets["filter"]] = filt.ravel()
        elif s.estimator == "kalman":
            x = z[offsets["kalman"]]
            p = F @ x
            nu = np.array([measured[0] - p[0], measured[1] - p[1] if rate_measured else 0.0])
            x_new = p + K @ nu
            out[offsets["kalman"]] = x_new
            est = (ahead @ x_new)[:2]
        else:
            est = measured
        u = -kp * est[0] - kd * est[1]
        out[offsets["plant"]] = (e + dt * e_dot + 0.5 * dt * dt * u, e_dot + dt * u)
        return out

    M = np.empty((n, n))
    for i in range(n):
        unit = np.zeros(n)
        unit[i] = 1.0
        M[:, i] = step(unit)
    return M


def stable_cutoffs(
    config="paper", cutoffs=None, *, link: int | None = None, **options
) -> tuple[np.ndarray, np.ndarray]:
    """The low-pass loop's spectral radius over ``cutoffs`` (Hz), the largest over the
    links (or of ``link``); returns ``(cutoffs, radius)``. ``options`` as for
    :func:`joint_loop` (``filter_order``, ``delay_samples``)."""
    cfg = resolve_config(config)
    nyquist = 0.5 / cfg.control.sample_time
    if cutoffs is None:
        cutoffs = np.geomspace(1.0, 0.95 * nyquist, 200)
    cutoffs = np.asarray(cutoffs, dtype=float)
    links = range(N_LINKS) if link is None else (link,)
    # the low-pass loop depends on the link through its gains and whether it is the body
    # (its rate is the gyro's) only: one link per distinct pair
    fixed = _fixed_gains(cfg)
    distinct = {(fixed[j], j == BODY_LINK): j for j in links}
    radius = np.array(
        [
            max(
                joint_loop(
                    cfg, j, estimator="lowpass", cutoff_hz=float(f), **options
                ).spectral_radius
                for j in distinct.values()
            )
            for f in cutoffs
        ]
    )
    return cutoffs, radius
