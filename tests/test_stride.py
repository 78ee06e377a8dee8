"""The gait's stride map (fuzzyquad.stability.stride) and its Poincare analysis."""

from __future__ import annotations

import numpy as np
import pytest

import fuzzyquad as fq
from fuzzyquad.stability import StrideMap, analyze


def placement_eigenvalues(order="ACBD"):
    """The eigenvalues that the foot-placement rule alone predicts, in closed form.

    With ``gait.foot_placement = "pattern"`` a swing foot lands where the pattern puts it
    relative to the mean of the four footholds, so its deviation from the pattern becomes
    the mean deviation of the four. One cycle is the product of the four replacements;
    its eigenvalue 1 is a common translation (removed by the section), the other three
    are what the spacing of the feet does from cycle to cycle."""
    M = np.eye(4)
    for leg in order:
        R = np.eye(4)
        R["ABCD".index(leg)] = 0.25
        M = R @ M
    eig = np.linalg.eigvals(M)
    return np.sort_complex(eig[np.abs(eig - 1.0) > 1e-9])


@pytest.fixture(scope="module", params=["fuzzy", "backstepping"])
def analysis(request):
    P = StrideMap("paper", request.param)
    return P, analyze(P, P.initial_guess(), step=1e-6)


def test_coordinates_round_trip():
    P = StrideMap("paper", "fuzzy")
    x = P.initial_guess(cycles=0)
    q, qd, footholds = P.state(x)
    np.testing.assert_allclose(P.coordinates_of(q, qd, footholds), x, rtol=0, atol=1e-15)
    # the state is admissible: every foot on its foothold and at rest
    np.testing.assert_allclose(fq.model.foot_positions(P.nominal, q), footholds, rtol=0, atol=1e-14)
    np.testing.assert_allclose(fq.model.foot_velocities(P.nominal, q, qd), 0.0, rtol=0, atol=1e-14)


def test_fixed_point_and_jacobians(analysis):
    """Both controllers (measured the same to 1e-7): a fixed point with residual 1.8e-15 and
    2.6e-14 (bound: the analysis's Newton tolerance, 1e-10), the two Jacobians 4e-8 and 5e-8
    apart (bound 1e-6), the spectral radius flat to 3e-8 and 7e-8 over four decades of step
    (bound 1e-6: the step-1e-8 end is where round-off starts), the cycle 3.3998 s
    (4 x (0.6 + 0.25) s, each foot landing 0.2 ms early)."""
    P, an = analysis
    assert an.dimension == P.dimension == 9
    assert an.residual < 1e-10
    assert an.jacobian_max_rel_diff < 1e-6
    radii = [r for _, r in an.fd_step_sweep]
    assert max(radii) - min(radii) < 1e-6
    assert an.fd_step_sweep[-1][0] / an.fd_step_sweep[0][0] >= 1e3
    P(an.fixed_point)
    assert P.last_cycle_time == pytest.approx(3.3998, abs=1e-4)
    # the body moved S_L = 0.3 m and its pose repeats: hip 1.05 m high, body level to 2e-6 rad
    assert an.fixed_point[1] == pytest.approx(1.05, abs=1e-5)
    assert abs(an.fixed_point[2]) < 1e-5
    np.testing.assert_allclose(
        an.fixed_point[3:6], [0.15, 1.075, 1.225], atol=1e-4
    )  # the foot pattern


def test_eigenvalues_are_the_foot_placement_rule(analysis):
    """The three largest eigenvalues equal the closed-form ones of the foot-placement rule
    (0.1533 +- 0.0740 i, 0.1347) to 1e-5 (measured 2.9e-6: a foot lands a little off its
    planned point, early, and is re-anchored where it lands; the literal rule shows the
    same 3e-6 as the offset of its neutral eigenvalues from 1) and the other six are below
    1e-6, 1e5 below the foot-placement ones (measured at most 1.2e-8: the finite
    differences' round-off, the map's ~1e-14 over the step 1e-6, which differs between
    CPUs and compiler releases; the bound leaves it a factor 100): the backstepping gains
    (k1 up to 300 1/s) make the body forget a perturbation within one 3.4 s cycle, so all
    the memory of the gait is in the footholds."""
    _, an = analysis
    np.testing.assert_allclose(
        np.sort_complex(an.eigenvalues[:3]), placement_eigenvalues(), rtol=0, atol=1e-5
    )
    assert np.all(np.abs(an.eigenvalues[3:]) < 1e-6)
    assert an.stable and an.spectral_radius == pytest.approx(0.17028, abs=1e-5)


def test_perturbation_follows_the_linearization(analysis):
    """A perturbation of 1e-4 of the fixed point, iterated three cycles, follows A^k delta
    to 5e-13 (measured; bound 1e-10, the quadratic term at this size is ~1e-8 x 1e-4)."""
    P, an = analysis
    rng = np.random.default_rng(0)
    delta = rng.normal(size=9)
    delta *= 1e-4 / np.abs(delta).max()
    x = an.fixed_point + delta
    for k in range(1, 4):
        x = P(x)
        predicted = np.linalg.matrix_power(an.jacobian, k) @ delta
        assert np.abs(x - an.fixed_point - predicted).max() < 1e-10
        assert np.abs(predicted).max() > 1e-7  # the check is not trivially small


def test_the_body_forgets_a_perturbation_within_a_cycle(analysis):
    """The six small eigenvalues on the map itself, not its finite differences: a 1e-3
    perturbation with no component along the three foot-placement modes (orthogonal to
    their left eigenvectors) comes back after one cycle as at most 1e-9, shrunk by 1e6
    (measured 2.6e-13 to 8.4e-12, the map's round-off, which differs between CPUs and
    compiler releases: the bound leaves it a factor 100), while one along the real foot-placement
    mode (eigenvalue 0.1347) comes back scaled by that eigenvalue (measured to 4.1e-8 and
    1.3e-7 of it; bound 1e-6)."""
    P, an = analysis
    lam, left = np.linalg.eig(an.jacobian.T)
    top = np.argsort(-np.abs(lam))[:3]
    modes = np.column_stack([left[:, top].real, left[:, top].imag])
    _, s, vt = np.linalg.svd(modes.T)
    body = vt[int(np.sum(s > 1e-10 * s[0])) :].T
    assert body.shape == (9, 6)
    rng = np.random.default_rng(1)
    for _ in range(2):
        delta = body @ rng.normal(size=6)
        delta *= 1e-3 / np.abs(delta).max()
        assert np.abs(P(an.fixed_point + delta) - an.fixed_point).max() < 1e-9
    lam_r, right = np.linalg.eig(an.jacobian)
    k = int(np.argmin(np.abs(lam_r - 0.1347)))
    assert abs(lam_r[k].imag) < 1e-12
    mode = right[:, k].real * 1e-4 / np.abs(right[:, k].real).max()
    back = P(an.fixed_point + mode) - an.fixed_point
    np.testing.assert_allclose(back, lam_r[k].real * mode, rtol=0, atol=1e-6 * 0.1347 * 1e-4)


def test_literal_foot_placement_leaves_the_spacing_neutral():
    """With the literal rule (each foot one S_L past its last foothold) the spacing of the
    feet is never corrected: three eigenvalues at 1 (measured 1.0000031: the landing point
    moves by 3e-6 of a spacing error each cycle), the six others below 1e-6 (measured
    1.2e-8, the finite differences' round-off: see the nominal map's test)."""
    P = StrideMap(fq.load_config("paper", overrides={"gait.foot_placement": "previous"}), "fuzzy")
    x = P.initial_guess(cycles=3)
    an = analyze(P, x, step=1e-6, newton=False, sweep=(1.0,))
    np.testing.assert_allclose(np.abs(an.eigenvalues[:3]), 1.0, rtol=0, atol=1e-5)
    assert np.all(np.abs(an.eigenvalues[3:]) < 1e-6)


def test_failures_and_bad_input():
    P = StrideMap("paper", "fuzzy")
    with pytest.raises(fq.InputError, match="x: expected 9"):
        P(np.zeros(3))
    with pytest.raises(fq.AnalysisError, match="out of the legs' reach"):
        P(np.r_[0.1, 1.3, np.zeros(7)])  # the hip 1.3 m up: no leg reaches the ground
    x = P.initial_guess(cycles=0)
    x[6] = 30.0  # a 30 m/s hip: the cycle fails, and says how
    with pytest.raises(fq.AnalysisError, match="the cycle ended as"):
        P(x)
    with pytest.raises(fq.InputError, match="controller"):
        StrideMap("paper", "pid")


def test_map_many_on_threads_equals_the_sequential_calls():
    """Cycles side by side on two threads (each with its own arrays) give the sequential
    results bit for bit, and the first failing point raises after the batch has run."""
    seq = StrideMap("paper", "fuzzy", workers=1)
    par = StrideMap("paper", "fuzzy", workers=2)
    x0 = seq.initial_guess()
    xs = [x0 + 1e-4 * k * np.eye(9)[k % 9] for k in range(5)]
    expected = [seq(x) for x in xs]
    got = par.map_many(xs)
    assert len(got) == 5 and par.evaluations == 5
    for a, b in zip(expected, got):
        assert np.array_equal(a, b)
    assert par.last_cycle_time == seq.last_cycle_time
    bad = x0.copy()
    bad[1] = 5.0  # the hip 5 m high: no leg reaches its foothold
    with pytest.raises(fq.errors.AnalysisError, match="reach"):
        par.map_many([x0, bad, x0])
    # the first failure in the order of the points wins, whatever the thread that met it
    nan = x0.copy()
    nan[0] = np.nan
    with pytest.raises(fq.errors.AnalysisError, match="reach"):
        par.map_many([bad, x0, nan, x0])
    with pytest.raises(fq.errors.InputError, match="finite"):
        par.map_many([nan, x0, bad, x0])


def test_analysis_on_threads_equals_the_sequential_one():
    """The whole analysis (Newton, both Jacobians, the step sweep) with its stride maps
    on two threads equals the one-thread analysis exactly."""
    a = analyze(
        StrideMap("paper", "fuzzy", workers=1),
        StrideMap("paper", "fuzzy").initial_guess(),
        sweep=(1.0, 10.0),
    )
    P = StrideMap("paper", "fuzzy", workers=2)
    b = analyze(P, P.initial_guess(), sweep=(1.0, 10.0))
    assert a.evaluations == b.evaluations
    for name in ("fixed_point", "jacobian", "jacobian_regression"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert a.fd_step_sweep == b.fd_step_sweep


def test_workers_is_checked():
    with pytest.raises(fq.errors.InputError, match="workers"):
        StrideMap("paper", "fuzzy", workers=0)
