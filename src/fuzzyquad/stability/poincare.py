"""Poincare return maps of hybrid systems and their analysis (Sect. 5, eqs 43-54).

Generic: :func:`return_map` builds the map of any hybrid system given as an ODE flow, a
guard and a reset; :func:`analyze` works on any callable map ``P: R^n -> R^n`` (the
gait's :class:`~fuzzyquad.stability.stride.StrideMap` is one). It finds the fixed point
by damped Newton on ``P(x) - x``, estimates the Jacobian ``A`` by central differences
(eq 54) and, independently, by a least-squares fit of ``P``'s response to random
perturbations, and reports the eigenvalues (eq 52: the fixed point is locally
exponentially stable if and only if every ``|lambda| < 1``) and how the spectral radius
depends on the finite-difference step.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, cast

import numpy as np

from ..errors import AnalysisError, InputError

__all__ = [
    "ReturnMap",
    "return_map",
    "PoincareAnalysis",
    "analyze",
    "central_jacobian",
    "regression_jacobian",
]


# ----------------------------------------------------------------------------- return maps
class ReturnMap:
    """The stride map of a hybrid system: flow from ``x`` until the guard, then the reset.

    Built by :func:`return_map`. ``P(x)`` returns the state just after the reset;
    :meth:`evaluate` also returns the time of flight.
    """

    def __init__(self, flow, guard, reset, direction, min_time, max_time, rtol, atol, method):
        self.flow, self.guard, self.reset = flow, guard, reset
        self.direction, self.min_time, self.max_time = direction, min_time, max_time
        self.rtol, self.atol, self.method = rtol, atol, method

    def evaluate(self, x) -> tuple[np.ndarray, float]:
        """``(P(x), time of flight)``; raises :class:`~fuzzyquad.errors.AnalysisError` when
        the guard is not reached within ``max_time``."""
        from scipy.integrate import solve_ivp

        x = _vector(x, "x")
        t0 = 0.0
        if self.min_time > 0:  # no crossing counts before min_time (e.g. the reset's own surface)
            sol = solve_ivp(
                self.flow,
                (0.0, self.min_time),
                x,
                method=self.method,
                rtol=self.rtol,
                atol=self.atol,
            )
            if sol.status != 0:
                raise AnalysisError(f"return map: the flow failed before min_time: {sol.message}")
            x, t0 = sol.y[:, -1], self.min_time

        def event(t, y):
            return self.guard(t, y)

        # solve_ivp reads these attributes of an event function
        cast(Any, event).terminal = True
        cast(Any, event).direction = self.direction
        sol = solve_ivp(
            self.flow,
            (t0, self.max_time),
            x,
            method=self.method,
            rtol=self.rtol,
            atol=self.atol,
            events=event,
            dense_output=False,
        )
        if sol.status == -1:
            raise AnalysisError(f"return map: the flow failed: {sol.message}")
        if not sol.t_events[0].size:
            raise AnalysisError(
                f"return map: the guard was not crossed within max_time = {self.max_time:g}"
            )
        t_hit = float(sol.t_events[0][0])
        x_hit = sol.y_events[0][0]
        return _vector(self.reset(x_hit), "reset(x)"), t_hit

    def __call__(self, x) -> np.ndarray:
        return self.evaluate(x)[0]


def return_map(
    flow: Callable,
    guard: Callable,
    reset: Callable,
    direction: int = 1,
    min_time: float = 0.0,
    *,
    max_time: float = 100.0,
    rtol: float = 1e-10,
    atol: float = 1e-10,
    method: str = "DOP853",
) -> ReturnMap:
    """The Poincare map of a hybrid system given as a flow, a guard and a reset.

    Parameters
    ----------
    flow : callable ``flow(t, x) -> dx/dt``
    guard : callable ``guard(t, x) -> float``
        The section is where it crosses zero in ``direction``.
    reset : callable ``reset(x) -> x``
        The jump at the section (an impact map, a relabelling of legs).
    direction : +1, -1 or 0
        +1: from negative to positive, -1: the reverse, 0: either.
    min_time : float
        Crossings before this time are ignored (the state just after a reset usually
        lies on the guard's surface).
    max_time, rtol, atol, method
        Passed to :func:`scipy.integrate.solve_ivp`; the crossing is located by its
        event root finding, to about the integrator's tolerance.

    Returns
    -------
    ReturnMap
        ``P(x)`` integrates from ``x`` (just after a reset) to the next crossing and
        returns ``reset(x_crossing)``.
    """
    for name, fn in (("flow", flow), ("guard", guard), ("reset", reset)):
        if not callable(fn):
            raise InputError(f"{name}: expected a callable, got {fn!r}")
    if direction not in (-1, 0, 1):
        raise InputError(f"direction: expected -1, 0 or +1, got {direction!r}")
    for name, value in (
        ("min_time", min_time),
        ("max_time", max_time),
        ("rtol", rtol),
        ("atol", atol),
    ):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
            raise InputError(f"{name}: expected a finite number >= 0, got {value!r}")
    if not max_time > min_time:
        raise InputError(f"max_time: must exceed min_time = {min_time:g}, got {max_time!r}")
    return ReturnMap(
        flow,
        guard,
        reset,
        direction,
        float(min_time),
        float(max_time),
        float(rtol),
        float(atol),
        method,
    )


# ----------------------------------------------------------------------------- analysis
@dataclass(frozen=True)
class PoincareAnalysis:
    """The fixed point of a map and its linearization (eqs 50-54).

    Attributes
    ----------
    fixed_point : (n,) x* with P(x*) = x*
    residual : max |P(x*) - x*|
    jacobian : (n, n) A by central differences (eq 54) at ``step``
    jacobian_regression : (n, n) A by a least-squares fit of P's response to random
        perturbations of size ``regression_step`` (the second, independent estimate), or
        None when it was not asked for
    jacobian_max_rel_diff : max |A_fd - A_reg| / max |A_fd|
    eigenvalues : (n,) complex, of ``jacobian``, by decreasing modulus
    spectral_radius : max |lambda|; the fixed point is stable iff it is below 1
    fd_step_sweep : ((step, spectral radius), ...) over the swept steps
    step, regression_step : the steps used
    newton_iterations, evaluations : cost figures
    """

    fixed_point: np.ndarray
    residual: float
    jacobian: np.ndarray
    jacobian_regression: np.ndarray | None
    jacobian_max_rel_diff: float
    eigenvalues: np.ndarray
    spectral_radius: float
    fd_step_sweep: tuple
    step: float
    regression_step: float
    newton_iterations: int
    evaluations: int
    meta: dict = field(default_factory=dict)

    @property
    def dimension(self) -> int:
        return int(self.fixed_point.size)

    @property
    def stable(self) -> bool:
        return self.spectral_radius < 1.0

    def to_dict(self) -> dict:
        """JSON-serializable figures (eigenvalues as ``[re, im]``)."""
        return {
            "dimension": self.dimension,
            "fixed_point": self.fixed_point.tolist(),
            "fixed_point_residual": self.residual,
            "eigenvalues": [[float(z.real), float(z.imag)] for z in self.eigenvalues],
            "spectral_radius": self.spectral_radius,
            "stable": self.stable,
            "jacobian_max_rel_diff": None
            if math.isnan(self.jacobian_max_rel_diff)
            else self.jacobian_max_rel_diff,
            "fd_step_sweep": [[float(h), float(r)] for h, r in self.fd_step_sweep],
            "step": self.step,
            "regression_step": self.regression_step,
            "newton_iterations": self.newton_iterations,
            "evaluations": self.evaluations,
            **self.meta,
        }


def _vector(x, name) -> np.ndarray:
    try:
        arr = np.array(x, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected a vector of numbers, got {x!r}") from None
    if arr.ndim != 1 or arr.size == 0:
        raise InputError(f"{name}: expected a non-empty 1-D vector, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name}: must be finite, got {arr}")
    return arr


class _Counted:
    """``P`` with its output checked (shape, finiteness) and its calls counted."""

    def __init__(self, P, n, callback=None):
        self.P, self.n, self.calls, self.callback = P, n, 0, callback

    def __call__(self, x):
        return self.map_many([x])[0]

    def map_many(self, xs):
        """``[P(x) for x in xs]``, through ``P.map_many`` when the map has one (it may run
        them side by side), each output checked."""
        xs = [np.array(x, dtype=float) for x in xs]
        for _ in xs:
            self.calls += 1
            if self.callback is not None:
                self.callback(self.calls)
        many = getattr(self.P, "map_many", None)
        try:
            ys = many(xs) if many is not None and len(xs) > 1 else [self.P(x) for x in xs]
        except (InputError, AnalysisError):
            raise
        except Exception as exc:
            raise AnalysisError(f"P: raised {type(exc).__name__}: {exc}") from exc
        ys = list(ys)
        if len(ys) != len(xs):
            raise InputError(f"P.map_many: returned {len(ys)} results for {len(xs)} points")
        out = []
        for x, y in zip(xs, ys):
            y = np.asarray(y, dtype=float)
            if y.shape != (self.n,):
                raise InputError(f"P: must return shape ({self.n},) like x0, returned {y.shape}")
            if not np.all(np.isfinite(y)):
                raise AnalysisError(f"P: returned a non-finite value at x = {x.tolist()}")
            out.append(y)
        return out


def _map_all(P, xs) -> list:
    """``[P(x) for x in xs]``, in one batch when ``P`` has ``map_many`` (a
    :class:`~fuzzyquad.stability.StrideMap` runs a batch on several threads)."""
    many = getattr(P, "map_many", None)
    return list(many(xs)) if many is not None else [P(x) for x in xs]


def central_jacobian(P, x, step) -> np.ndarray:
    """Eq (54): column i is ``(P(x + h e_i) - P(x - h e_i)) / 2h``; ``step`` a number or (n,)."""
    x = np.asarray(x, dtype=float)
    n = x.size
    h = np.broadcast_to(np.asarray(step, dtype=float), (n,))
    E = np.diag(h)  # row i: h_i e_i
    ys = _map_all(P, [p for i in range(n) for p in (x + E[i], x - E[i])])
    A = np.empty((n, n))
    for i in range(n):
        A[:, i] = (ys[2 * i] - ys[2 * i + 1]) / (2.0 * h[i])
    return A


def regression_jacobian(P, x, step, samples: int, seed: int = 0) -> np.ndarray:
    """A least-squares fit ``A`` of ``(P(x + d) - P(x - d)) / 2 = A d`` over random ``d``.

    ``samples`` symmetric pairs of perturbations, Gaussian with standard deviation
    ``step`` in every coordinate (a number or (n,)); the even part of P's response
    cancels, the fit is exact to third order in the step. A different estimate from
    (54): random directions, another step, all coordinates perturbed at once.
    """
    x = np.asarray(x, dtype=float)
    n = x.size
    if samples < n:
        raise InputError(f"samples: need at least the dimension {n} perturbations, got {samples}")
    h = np.broadcast_to(np.asarray(step, dtype=float), (n,))
    rng = np.random.default_rng(seed)
    D = rng.standard_normal((samples, n)) * h
    ys = _map_all(P, [p for d in D for p in (x + d, x - d)])
    Y = np.array([(ys[2 * k] - ys[2 * k + 1]) / 2.0 for k in range(samples)])
    At, *_ = np.linalg.lstsq(D, Y, rcond=None)
    return At.T


def _forward_jacobian(P, x, step, Px=None):
    """``(A, P(x))`` with column i of ``A`` ``(P(x + h e_i) - P(x)) / h``, the points in
    one batch (with ``x`` itself unless ``Px`` is given): Newton's Jacobian, which only
    has to point downhill, at ``n`` or ``n + 1`` evaluations instead of eq (54)'s ``2 n``."""
    n = x.size
    h = np.broadcast_to(np.asarray(step, dtype=float), (n,))
    E = np.diag(h)  # row i: h_i e_i
    ys = _map_all(P, ([] if Px is not None else [x]) + [x + E[i] for i in range(n)])
    if Px is None:
        Px, ys = ys[0], ys[1:]
    A = np.empty((n, n))
    for i in range(n):
        A[:, i] = (ys[i] - Px) / h[i]
    return A, Px


def _newton(P, x0, tol, max_iter, step):
    """Damped Newton on ``F(x) = P(x) - x``, reusing its Jacobian while it makes progress.

    The Jacobian (forward differences, :func:`_forward_jacobian`) costs ``n``
    evaluations, a step one to a few: a Jacobian is kept while each step at least halves
    ``max |F|`` and refreshed otherwise; a step is halved until ``max |F|`` decreases.
    The first Jacobian's points and ``P(x0)`` run as one batch, so an ``x0`` that already
    meets ``tol`` costs ``n`` evaluations more than it needs (none with ``max_iter = 0``).
    Returns ``(x, max |F|, iterations)``.
    """
    x = x0.copy()
    if max_iter == 0:
        A, Px = None, P(x)
    else:
        A, Px = _forward_jacobian(P, x, step)
    F = Px - x
    norm = float(np.max(np.abs(F)))
    fresh, iterations = True, 0
    while norm > tol and iterations < max_iter:
        if A is None:
            A, _ = _forward_jacobian(P, x, step, Px=Px)
            fresh = True
        dx = np.linalg.lstsq(A - np.eye(x.size), -F, rcond=None)[0]
        lam, accepted = 1.0, False
        for _ in range(12):
            x_new = x + lam * dx
            Px_new = P(x_new)
            F_new = Px_new - x_new
            norm_new = float(np.max(np.abs(F_new)))
            if norm_new < norm:
                accepted = True
                break
            lam *= 0.5
        iterations += 1
        if not accepted:
            if fresh:
                break  # no descent even with a fresh Jacobian
            A = None
            continue
        if norm_new > 0.5 * norm:
            A = None
        else:
            fresh = False
        x, Px, F, norm = x_new, Px_new, F_new, norm_new
    return x, norm, iterations


def analyze(
    P: Callable,
    x0,
    *,
    step=1e-6,
    regression_step=None,
    regression_samples=None,
    sweep=None,
    tol: float = 1e-10,
    max_iter: int = 30,
    seed: int = 0,
    newton: bool = True,
    second_jacobian: bool = True,
    callback: Callable | None = None,
) -> PoincareAnalysis:
    """Fixed point, Jacobians, eigenvalues and step sweep of a map ``P: R^n -> R^n``.

    Parameters
    ----------
    P : callable
        ``P(x) -> (n,)``; any map (a :class:`ReturnMap`, a stride map, a lambda). A map
        with a ``map_many(xs) -> list`` method gets the points of each Jacobian as one
        batch (a :class:`~fuzzyquad.stability.StrideMap` runs them on threads).
    x0 : (n,) array
        Initial guess of the fixed point.
    step : float or (n,)
        Central-difference step of eq (54) (absolute, per coordinate); also the
        forward-difference step of Newton's Jacobian.
    regression_step : float or (n,), optional
        Size of the random perturbations of the second Jacobian; default ``3 step``.
    regression_samples : int, optional
        Number of perturbation pairs; default ``2 n``.
    sweep : sequence of float, optional
        Steps (relative to ``step``) of the sweep; default four decades,
        ``step * 10**k`` for k = -2 .. 2.
    tol : float
        Newton stops when ``max |P(x) - x| <= tol``.
    newton : bool
        False: analyze at ``x0`` as given (no fixed-point search).
    second_jacobian : bool
        False: skip the regression Jacobian (``jacobian_regression`` is None and
        ``jacobian_max_rel_diff`` NaN), for a quick verdict.
    callback : callable, optional
        Called with the number of evaluations of ``P`` so far, before each (progress).

    Raises
    ------
    InputError
        A malformed argument, or a ``P`` that returns the wrong shape.
    AnalysisError
        ``P`` raised or returned a non-finite value, or Newton did not converge to ``tol``.
    """
    if not callable(P):
        raise InputError(f"P: expected a callable map, got {P!r}")
    x0 = _vector(x0, "x0")
    n = x0.size
    steps = np.broadcast_to(np.asarray(step, dtype=float), (n,)) if np.ndim(step) else None
    if not np.all(np.isfinite(np.asarray(step, dtype=float))) or np.any(
        np.asarray(step, dtype=float) <= 0
    ):
        raise InputError(f"step: expected positive finite step(s), got {step!r}")
    if np.ndim(step) and np.shape(step) != (n,):
        raise InputError(f"step: expected one number or {n} numbers, got shape {np.shape(step)}")
    if not (isinstance(tol, (int, float)) and tol > 0 and math.isfinite(tol)):
        raise InputError(f"tol: expected a positive number, got {tol!r}")
    if isinstance(max_iter, bool) or not isinstance(max_iter, int) or max_iter < 0:
        raise InputError(f"max_iter: expected an integer >= 0, got {max_iter!r}")
    regression_step = (
        3.0 * np.asarray(step, dtype=float) if regression_step is None else regression_step
    )
    rs = np.asarray(regression_step, dtype=float)
    if rs.shape not in ((), (n,)) or not np.all(np.isfinite(rs)) or np.any(rs <= 0):
        raise InputError(
            f"regression_step: expected one positive finite step or {n} of them, got {regression_step!r}"
        )
    samples = 2 * n if regression_samples is None else regression_samples
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < n:
        raise InputError(
            f"regression_samples: expected an integer >= the dimension {n}, got {samples!r}"
        )
    factors = (0.01, 0.1, 1.0, 10.0, 100.0) if sweep is None else tuple(sweep)
    if len(factors) < 1 or any(not (f > 0 and math.isfinite(f)) for f in factors):
        raise InputError(f"sweep: expected positive step factors, got {sweep!r}")
    Pc = _Counted(P, n, callback)
    del steps

    if newton:
        x, residual, iterations = _newton(Pc, x0, tol, max_iter, step)
        if residual > tol:
            raise AnalysisError(
                f"analyze: Newton did not reach the fixed point: residual {residual:.3g} > tol "
                f"{tol:g} after {iterations} iterations"
            )
    else:
        x, iterations = x0, 0
        residual = float(np.max(np.abs(Pc(x) - x)))
    A = central_jacobian(Pc, x, step)
    if second_jacobian:
        B = regression_jacobian(Pc, x, regression_step, samples, seed)
        diff = float(np.max(np.abs(A - B)) / max(np.max(np.abs(A)), 1e-300))
    else:
        B, diff = None, float("nan")
    eig = np.linalg.eigvals(A)
    eig = eig[np.argsort(-np.abs(eig), kind="stable")]
    rho = float(np.max(np.abs(eig)))
    sweep_out = []
    for f in factors:
        h = f * np.asarray(step, dtype=float)
        Ah = A if f == 1.0 else central_jacobian(Pc, x, h)
        sweep_out.append((float(np.max(h)), float(np.max(np.abs(np.linalg.eigvals(Ah))))))
    return PoincareAnalysis(
        fixed_point=x,
        residual=residual,
        jacobian=A,
        jacobian_regression=B,
        jacobian_max_rel_diff=diff,
        eigenvalues=eig,
        spectral_radius=rho,
        fd_step_sweep=tuple(sweep_out),
        step=float(np.max(step)),
        regression_step=float(np.max(regression_step)),
        newton_iterations=iterations,
        evaluations=Pc.calls,
    )
