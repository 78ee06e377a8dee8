"""The touchdown root finder (``sim.loop.locate_touchdown_k``) on a falling robot.

With no foot down, no voltage and its joints at rest, the robot is one rigid body in
uniform gravity: it translates, every point accelerating at -g, and its joint rates stay
zero (the motors' damping acts on joint rates only). A foot's height is then the
quadratic ``y(t) = y0 - v0 t - g t^2 / 2``, which the fourth-order Runge-Kutta-Nystrom
step of any length reproduces to round-off (its error terms vanish when the
acceleration is constant). So the touchdown time is known in closed form, and the
finder, which keeps the root bracketed in ``[lo, hi]`` and stops when the bracket is
narrower than ``TOUCHDOWN_TOLERANCE``, must return ``hi`` within that tolerance after
it (and not before it by more than the height's round-off over the foot's speed).
"""

import math

import numpy as np
import pytest

import fuzzyquad as fq
from fuzzyquad.control.gait import PS_SIZE
from fuzzyquad.model.dynamics import dyn_work
from fuzzyquad.model.layout import FIRST_ANGLE_Q, N_LEGS, N_MOTORS, N_Q
from fuzzyquad.sim.loop import (
    BISECTION_ITERATES,
    SECANT_ITERATES,
    TOUCHDOWN_TOLERANCE,
    locate_touchdown_k,
    run_state,
    sim_work,
)

ROBOT = fq.load_robot("paper")
G = ROBOT.gravity
STEP = 1e-3  # s, a step of the nominal walk
#: Round-off of a touchdown time: a height's (1e-16 m at 1 m) over the slowest foot here.
ROUND_OFF = 1e-14


def _limits():
    """The loop's limits of the paper preset (the finder reads none of them for heights)."""
    cfg = fq.load_config("paper")
    return fq.sim.driver.limits_record(
        cfg, cfg.robot, fq.sim.driver._gait_plan(cfg.robot, cfg.gait)
    )


def _falling(height: float, speed: float):
    """A robot standing straight ``height`` above the ground, falling at ``speed``."""
    q0 = fq.model.standing_pose(ROBOT)
    q0[1] += height
    qd0 = np.zeros(N_Q)
    qd0[1] = -speed
    state = run_state(q0, np.zeros((N_LEGS, 2)), np.zeros(PS_SIZE), 1, qd0=qd0)
    return q0, state


def _locate(height: float, speed: float, leg: int = 0):
    """The finder's touchdown time, its step count and the work record."""
    q0, state = _falling(height, speed)
    sim_ws = sim_work()
    y_end = height - speed * STEP - 0.5 * G * STEP**2
    hi = locate_touchdown_k(
        ROBOT.arrays,
        _limits(),
        state,
        np.zeros(N_LEGS, dtype=np.bool_),
        np.zeros(N_MOTORS),
        np.zeros(N_Q),
        STEP,
        np.int64(leg),
        y_end,
        dyn_work(),
        sim_ws,
    )
    return hi * STEP, int(sim_ws.touchdown_steps), sim_ws, q0


def _height_for(t_touchdown: float, speed: float) -> float:
    return speed * t_touchdown + 0.5 * G * t_touchdown**2


def _root(height: float, speed: float) -> float:
    return (-speed + math.sqrt(speed**2 + 2 * G * height)) / G


@pytest.mark.parametrize("fraction", [0.37, 0.5, 0.999999, 1e-6])
@pytest.mark.parametrize("speed", [0.5, 0.05])
def test_a_falling_foot_lands_when_the_quadratic_says(fraction, speed):
    """Mid-step, at the very end and at the very start of the step, fast and slow feet:
    the bracket's upper end is the root, within the tolerance, on the ground side."""
    height = _height_for(fraction * STEP, speed)
    t, steps, sim_ws, q0 = _locate(height, speed)
    exact = _root(height, speed)
    assert exact - ROUND_OFF <= t <= exact + TOUCHDOWN_TOLERANCE + ROUND_OFF, (t, exact)
    # the premise: a rigid translation (the joints' angles as they were)
    np.testing.assert_allclose(sim_ws.q_new[FIRST_ANGLE_Q:], q0[FIRST_ANGLE_Q:], atol=1e-12)
    # false position on a smooth crossing: far fewer steps than bisection's 34 (the
    # Illinois modification keeps both ends moving)
    assert steps <= 12, steps


@pytest.mark.parametrize("leg", range(N_LEGS))
def test_every_foot_of_a_level_robot_lands_together(leg):
    """Standing straight and level, all four feet are at the same height: each leg's
    touchdown is the same time."""
    height = _height_for(0.42 * STEP, 0.3)
    t, _, _, _ = _locate(height, 0.3, leg)
    assert abs(t - _root(height, 0.3)) <= TOUCHDOWN_TOLERANCE + ROUND_OFF


def test_a_foot_already_on_the_ground_bisects_to_the_start():
    """No height above the ground at the step's start: nothing to interpolate, so the
    finder halves the bracket, every iterate below the ground, until it is narrower than
    the tolerance: ``ceil(log2(STEP / TOUCHDOWN_TOLERANCE))`` steps, ending that close to
    the start."""
    t, steps, _, _ = _locate(0.0, 0.5)
    assert 0.0 < t < TOUCHDOWN_TOLERANCE
    assert steps == math.ceil(math.log2(STEP / TOUCHDOWN_TOLERANCE))
    assert steps <= SECANT_ITERATES + BISECTION_ITERATES
