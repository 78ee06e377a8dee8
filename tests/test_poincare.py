"""The generic Poincare tools (fuzzyquad.stability.poincare) on a published peer benchmark
and on maps with known linearizations, and their input checks."""

from __future__ import annotations

import numpy as np
import pytest

import fuzzyquad as fq
from fuzzyquad.errors import InputError
from fuzzyquad.stability import analyze, return_map

SLOPE = 0.009


def walker_flow(t, x):
    """Garcia, Chatterjee, Ruina & Coleman (1998), J. Biomech. Eng. 120:281, eqs (2)-(3):
    the simplest walking model (point feet, point mass at the hip, infinitesimal feet
    masses), stance angle theta, swing angle phi, on a slope gamma."""
    th, thd, ph, phd = x
    thdd = np.sin(th - SLOPE)
    return [thd, thdd, phd, thdd + thd**2 * np.sin(ph) - np.cos(th - SLOPE) * np.sin(ph)]


def walker_guard(t, x):
    """Heelstrike: phi - 2 theta crosses zero upwards (it crosses downwards at mid-stance,
    where the swing foot scuffs and the model ignores it)."""
    return x[2] - 2.0 * x[0]


def walker_reset(x):
    """The heelstrike transition, eq (4) of the paper: legs swap, angular momentum conserved."""
    th, thd, _, _ = x
    c = np.cos(2.0 * th)
    return np.array([-th, c * thd, -2.0 * th, c * (1.0 - c) * thd])


@pytest.fixture(scope="module")
def walker():
    P = return_map(walker_flow, walker_guard, walker_reset, direction=1, min_time=0.5)
    x0 = np.array([0.2, -0.2, 0.4, -0.2 * np.cos(0.4) * (1 - np.cos(0.4))])
    return P, analyze(P, x0, step=1e-6)


def test_simplest_walker_reproduces_the_published_fixed_point(walker):
    """Garcia et al. (1998), slope 0.009: period-one gait at (theta, thetadot) =
    (0.2003109, -0.1998325), measured here to within 5e-8 of both digits; eigenvalues
    -0.1901 +- 0.5576 i (|lambda| = 0.589) and two zeros: the heelstrike's image is the
    2-D set phi = 2 theta, phidot = cos(2 theta)(1 - cos(2 theta)) thetadot, so two
    directions of the 4-D state vanish after one step."""
    _, an = walker
    assert an.dimension == 4
    np.testing.assert_allclose(an.fixed_point[:2], [0.2003109, -0.1998325], atol=1e-6)
    assert an.residual < 1e-10
    big = an.eigenvalues[:2]
    np.testing.assert_allclose(
        np.sort_complex(big), [-0.19010 - 0.55760j, -0.19010 + 0.55760j], atol=1e-4
    )
    assert np.all(np.abs(an.eigenvalues[2:]) < 1e-8)
    assert an.stable and an.spectral_radius == pytest.approx(0.58911, abs=1e-4)
    # the two Jacobians agree (measured 2.9e-7) and the radius is flat over four decades
    assert an.jacobian_max_rel_diff < 3e-6
    radii = [r for _, r in an.fd_step_sweep]
    assert len(radii) == 5 and max(radii) - min(radii) < 1e-4
    assert an.fd_step_sweep[0][0] == pytest.approx(1e-8) and an.fd_step_sweep[-1][
        0
    ] == pytest.approx(1e-4)


def quadratic_map():
    """``(P, A, x*)``: P(x) = x* + A (x - x*) + a quadratic term, A and x* random (seed 5)."""
    rng = np.random.default_rng(5)
    A = rng.normal(size=(5, 5)) * 0.3
    xs = rng.normal(size=5)

    def P(x):
        d = x - xs
        return xs + A @ d + 0.1 * d * d

    return P, A, xs


def test_analyze_on_a_map_with_known_linearization():
    """P(x) = x* + A (x - x*) + a quadratic term: the fixed point is x*, the Jacobian A
    (to the step's truncation error, the central difference cancels the quadratic term)."""
    P, A, xs = quadratic_map()
    an = analyze(P, xs + 0.01, step=1e-5)
    np.testing.assert_allclose(an.fixed_point, xs, atol=1e-12)
    np.testing.assert_allclose(an.jacobian, A, atol=1e-9)
    np.testing.assert_allclose(an.jacobian_regression, A, atol=1e-9)
    np.testing.assert_allclose(
        np.sort(np.abs(an.eigenvalues)), np.sort(np.abs(np.linalg.eigvals(A))), atol=1e-9
    )


def test_bad_inputs_name_the_argument():
    def P(x):
        return x * 0.5

    with pytest.raises(fq.InputError, match="P: expected a callable"):
        analyze("P", np.zeros(2))
    with pytest.raises(fq.InputError, match="x0"):
        analyze(P, np.array([np.nan, 1.0]))
    with pytest.raises(fq.InputError, match="x0"):
        analyze(P, np.zeros((2, 2)))
    with pytest.raises(fq.InputError, match="P: must return shape"):
        analyze(lambda x: np.zeros(3), np.zeros(2))
    with pytest.raises(fq.AnalysisError, match="non-finite"):
        analyze(lambda x: x * np.nan, np.ones(2))
    with pytest.raises(fq.AnalysisError, match="P: raised ZeroDivisionError"):
        analyze(lambda x: 1 / 0, np.ones(2))
    with pytest.raises(fq.InputError, match="step"):
        analyze(P, np.ones(2), step=-1e-6)
    with pytest.raises(fq.InputError, match="tol"):
        analyze(P, np.ones(2), tol=-1.0)
    with pytest.raises(fq.InputError, match="regression_samples"):
        analyze(P, np.ones(2), regression_samples=1)
    with pytest.raises(fq.AnalysisError, match="Newton did not reach"):
        analyze(lambda x: x + 1.0, np.ones(2), max_iter=3)  # no fixed point: bounded, no hang
    with pytest.raises(fq.InputError, match="direction"):
        return_map(walker_flow, walker_guard, walker_reset, direction=2)
    with pytest.raises(fq.InputError, match="guard"):
        return_map(walker_flow, None, walker_reset)
    never = return_map(walker_flow, lambda t, x: -1.0, walker_reset, max_time=1.0)
    with pytest.raises(fq.AnalysisError, match="not crossed"):
        never(np.array([0.2, -0.2, 0.4, 0.0]))


def test_a_map_with_map_many_gets_batches_and_the_same_analysis():
    """A map with ``map_many`` is handed each Jacobian's points as one batch (Newton's
    forward differences with P(x0): n + 1, central: 2n, regression: 2 x samples) and gives
    the analysis of the plain map; one that returns too few results is named."""
    P, _, xs = quadratic_map()

    class Batched:
        def __init__(self, short=False):
            self.batches, self.short = [], short

        def __call__(self, x):
            return P(x)

        def map_many(self, points):
            self.batches.append(len(points))
            out = [P(x) for x in points]
            return out[:-1] if self.short else out

    B = Batched()
    plain, batched = analyze(P, xs + 0.01, step=1e-5), analyze(B, xs + 0.01, step=1e-5)
    assert np.array_equal(plain.jacobian, batched.jacobian)
    assert np.array_equal(plain.jacobian_regression, batched.jacobian_regression)
    assert plain.evaluations == batched.evaluations
    assert B.batches[0] == 6  # Newton's first Jacobian: x0 and x0 + h e_i, i = 1..5
    assert 10 in B.batches and 20 in B.batches  # central (2 x 5) and regression (2 x 2 x 5)
    with pytest.raises(InputError, match="returned 5 results for 6 points"):
        analyze(Batched(short=True), xs + 0.01, step=1e-5)
