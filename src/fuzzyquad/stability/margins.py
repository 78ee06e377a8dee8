"""Robustness margins (Sect. 6): how much body mass, push and sensor noise a gait survives.

**The criterion** (:func:`survives`): a 20 s run of the perturbed closed loop ends with no
failure status (the verdict rules of :mod:`fuzzyquad.sim.status`), and, for a persistent
change (the body mass), the perturbed gait's stride map has a fixed point whose spectral
radius is below 1. The perturbations, as in the paper's scenarios:

* ``mass``: the body (link 9) mass and inertia multiplied by ``1 + value`` from t = 3 s,
  in the plant only (the controller keeps the nominal model);
* ``push``: a torque of ``value`` N m on the body for 0.15 s from t = 3 s;
* ``noise``: white sensor noise at the level ``value`` (:mod:`fuzzyquad.sim.scenario`),
  from the run's seed.

**The search** (:func:`margins`): for each quantity, the search bound is tried first
(``bound_reached`` when it survives); otherwise bisection between the largest value
known to survive (0 to start) and the smallest known to fail, until they are within the
tolerance. Bisection assumes one boundary: a quantity that fails, survives and fails
again as it grows reports one of its boundaries. The three searches run side by side on
threads of this process, and the mass search's stride maps on threads of their own: the
compiled loop releases the GIL and every run has its own arrays, so the results are
those of the searches one after another, bit for bit, and no process has to start and
load the kernels.
"""

from __future__ import annotations

import math
import sys
import threading
from concurrent.futures import ThreadPoolExecutor, wait
from dataclasses import asdict, dataclass

from .._cores import check_workers
from ..config import Config
from ..errors import AnalysisError, InputError
from ..sim import MassChange, SensorNoise, TorquePulse, simulate
from ..sim.driver import resolve_config
from .poincare import analyze
from .stride import StrideMap

__all__ = [
    "KINDS",
    "TOLERANCES",
    "BOUNDS",
    "perturbations_of",
    "survives",
    "Margin",
    "Margins",
    "margin",
    "margins",
    "PhasePoint",
    "PhaseMargin",
    "push_margin_by_phase",
    "SeedPoint",
    "SeedMargin",
    "noise_margin_by_seed",
    "wilson_interval",
]

KINDS = ("mass", "push", "noise")
#: Default bisection tolerances (the issue's): fraction of body mass, N m, noise level.
TOLERANCES = {"mass": 0.01, "push": 5.0, "noise": 0.005}
#: Default search bounds: +1000% body mass (11x), 1000 N m, 50% noise.
BOUNDS = {"mass": 10.0, "push": 1000.0, "noise": 0.5}
UNITS = {"mass": "fractional increase", "push": "N m", "noise": "level"}
PERTURBATION_TIME = 3.0
PUSH_DURATION = 0.15


def _kind(kind, name: str = "kind") -> str:
    if kind not in KINDS:
        raise InputError(f"{name}: expected one of {', '.join(KINDS)}, got {kind!r}")
    return kind


def _value(name, value, *, positive=False) -> float:
    if isinstance(value, bool):
        raise InputError(f"{name}: expected a number, got {value!r}")
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected a number, got {value!r}") from None
    if not math.isfinite(x) or x < 0 or (positive and x == 0):
        raise InputError(
            f"{name}: expected a finite number {'> 0' if positive else '>= 0'}, got {value!r}"
        )
    return x


def perturbations_of(kind: str, value: float) -> tuple:
    """The perturbations of ``kind`` at ``value`` (see the module docstring)."""
    kind, value = _kind(kind), _value("value", value)
    if kind == "mass":
        return (MassChange(PERTURBATION_TIME, 1.0 + value),)
    if kind == "push":
        return (TorquePulse(PERTURBATION_TIME, PUSH_DURATION, value),) if value > 0 else ()
    return (SensorNoise(value),)


def survives(
    config,
    controller,
    kind: str,
    value: float,
    *,
    duration: float = 20.0,
    seed: int = 0,
    workers: int = 1,
):
    """Whether the gait survives ``kind`` at ``value``: ``(bool, reason)``.

    Parameters
    ----------
    config : Config, preset name or TOML path
    controller : "fuzzy" or "backstepping"
    kind : "mass", "push" or "noise"
    value : float
        Fractional mass increase, torque in N m, or noise level.
    duration, seed : the run's length (s) and noise seed.
    workers : int
        Threads of the perturbed gait's stride maps (the mass check's Poincare analysis).

    Returns
    -------
    (bool, str)
        True when the run ends ``ok`` and, for a mass change, the perturbed gait's stride
        map has a fixed point with spectral radius below 1; the reason names the status
        and time of a failure, or the spectral radius.
    """
    cfg = resolve_config(config)
    kind, value = _kind(kind), _value("value", value)
    needed = {"mass": PERTURBATION_TIME, "push": PERTURBATION_TIME + PUSH_DURATION, "noise": 0.0}[
        kind
    ]
    if not _value("duration", duration, positive=True) > needed:
        raise InputError(
            f"duration: must exceed {needed:g} s, when the {kind} perturbation has acted; got {duration!r}"
        )
    if controller not in ("fuzzy", "backstepping"):
        raise InputError(f"controller: expected 'fuzzy' or 'backstepping', got {controller!r}")
    run = simulate(cfg, controller, duration, perturbations_of(kind, value), seed)
    if not run.ok:
        return False, f"{run.status} at t = {run.t[-1]:.3f} s"
    if kind != "mass":
        return True, f"ok for {duration:g} s"
    plant = MassChange(0.0, 1.0 + value).apply(cfg.robot)
    try:
        P = StrideMap(cfg, controller, plant=plant, workers=workers)
        an = analyze(P, P.initial_guess(), sweep=(1.0,), second_jacobian=False)
    except AnalysisError as exc:
        return False, f"no fixed point of the perturbed gait ({exc})"
    if not an.spectral_radius < 1.0:
        return (
            False,
            f"ok for {duration:g} s, but the perturbed gait's spectral radius is {an.spectral_radius:.4f}",
        )
    return True, f"ok for {duration:g} s; perturbed gait's spectral radius {an.spectral_radius:.4f}"


@dataclass(frozen=True)
class Margin:
    """The result of one margin search.

    ``survived`` the largest value found to survive (None if even 0 failed), ``failed``
    the smallest found to fail (None when nothing failed up to ``bound``:
    ``bound_reached``), ``tolerance`` the bracket's width, ``reason`` why ``failed``
    failed (or why the bound survived), ``evaluations`` the runs made.
    """

    kind: str
    survived: float | None
    failed: float | None
    tolerance: float
    reason: str
    bound_reached: bool
    bound: float
    evaluations: int
    unit: str

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class Margins:
    """The three margins of a controller on a configuration."""

    controller: str
    config: str
    mass: Margin
    push: Margin
    noise: Margin

    def to_dict(self) -> dict:
        return {
            "controller": self.controller,
            "config": self.config,
            **{k: getattr(self, k).to_dict() for k in KINDS},
        }


class _Stopped(Exception):
    """A search given up because another one (or the caller) failed."""


def _search(
    config, controller, kind, tolerance, bound, duration, seed, verbose, workers=1, stop=None
) -> Margin:
    evaluations = 0

    def trial(value):
        nonlocal evaluations
        if stop is not None and stop.is_set():
            raise _Stopped(kind)
        evaluations += 1
        ok, reason = survives(
            config, controller, kind, value, duration=duration, seed=seed, workers=workers
        )
        if verbose:  # one write: the searches run side by side
            sys.stderr.write(
                f"margin {controller} {kind} {value:.6g}: {'survives' if ok else 'fails'} ({reason})\n"
            )
            sys.stderr.flush()
        return ok, reason

    ok, reason = trial(bound)
    if ok:
        return Margin(kind, bound, None, tolerance, reason, True, bound, evaluations, UNITS[kind])
    ok0, reason0 = trial(0.0)
    if not ok0:
        return Margin(kind, None, 0.0, tolerance, reason0, False, bound, evaluations, UNITS[kind])
    lo, hi = 0.0, bound
    while hi - lo > tolerance:
        mid = 0.5 * (lo + hi)
        ok, why = trial(mid)
        if ok:
            lo = mid
        else:
            hi, reason = mid, why
    return Margin(kind, lo, hi, tolerance, reason, False, bound, evaluations, UNITS[kind])


def check_margin_duration(duration) -> float:
    """``duration`` as a float; an :class:`~fuzzyquad.errors.InputError` unless the runs
    last beyond the push (the perturbations act from ``PERTURBATION_TIME``) and at most
    :data:`fuzzyquad.sim.driver.MAX_DURATION` (3600 s, as any run)."""
    from ..sim.driver import MAX_DURATION

    duration = _value("duration", duration, positive=True)
    if duration > MAX_DURATION:
        raise InputError(
            f"duration: at most {MAX_DURATION:g} s of simulated time per run, got {duration:g}"
        )
    if not duration > PERTURBATION_TIME + PUSH_DURATION:
        raise InputError(
            f"duration: must exceed {PERTURBATION_TIME + PUSH_DURATION:g} s (the perturbations act "
            f"from t = {PERTURBATION_TIME:g} s), got {duration!r}"
        )
    return duration


def margin(
    config="paper",
    controller="fuzzy",
    quantity="push",
    *,
    tolerance=None,
    bound=None,
    duration: float = 20.0,
    seed: int = 0,
    workers: int = 1,
    verbose: bool = False,
) -> Margin:
    """Bracket one margin of ``controller`` by bisection (the search of the module's
    docstring).

    Parameters
    ----------
    config : Config, preset name or TOML path
    controller : "fuzzy" or "backstepping"
    quantity : "mass", "push" or "noise"
    tolerance : float, optional
        The bracket's width; default :data:`TOLERANCES` of the quantity.
    bound : float, optional
        The search bound, tried first; default :data:`BOUNDS` of the quantity.
    duration, seed : each run's length and noise seed.
    workers : int
        Threads for the stride maps of a mass search (the margin does not depend on it).
    verbose : print each trial to stderr.

    Returns
    -------
    Margin
    """
    cfg = resolve_config(config)
    _controller(controller)
    kind = _kind(quantity, "quantity")
    tol = TOLERANCES[kind] if tolerance is None else _value("tolerance", tolerance, positive=True)
    bnd = BOUNDS[kind] if bound is None else _value("bound", bound, positive=True)
    duration = check_margin_duration(duration)
    return _search(cfg, controller, kind, tol, bnd, duration, seed, verbose, check_workers(workers))


def _controller(controller) -> None:
    if controller not in ("fuzzy", "backstepping"):
        raise InputError(f"controller: expected 'fuzzy' or 'backstepping', got {controller!r}")


def margins(
    config="paper",
    controller="fuzzy",
    *,
    tolerance=None,
    bounds=None,
    duration: float = 20.0,
    seed: int = 0,
    workers: int | None = None,
    verbose: bool = False,
) -> Margins:
    """Bracket the mass, push and noise margins of ``controller`` by bisection.

    Parameters
    ----------
    config : Config, preset name or TOML path
    controller : "fuzzy" or "backstepping"
    tolerance : dict, optional
        Bracket width per kind; defaults :data:`TOLERANCES` (0.01, 5 N m, 0.005).
    bounds : dict, optional
        Search bound per kind; defaults :data:`BOUNDS`.
    duration, seed : each run's length and noise seed.
    workers : int, optional
        With 2 or more, the three searches run side by side on three threads and the
        mass search's stride maps on ``workers`` threads of their own (default: the
        usable local cores); 1 runs the searches one after another on this thread. The
        margins do not depend on it.
    verbose : print each trial to stderr.
    """
    cfg = resolve_config(config)
    _controller(controller)
    tol = dict(TOLERANCES)
    for k, v in (tolerance or {}).items():
        tol[_kind(k)] = _value(f"tolerance[{k!r}]", v, positive=True)
    bnd = dict(BOUNDS)
    for k, v in (bounds or {}).items():
        bnd[_kind(k)] = _value(f"bounds[{k!r}]", v, positive=True)
    duration = check_margin_duration(duration)
    workers = check_workers(workers)
    # the mass search is the long one (a Poincare analysis for each mass that survives:
    # 5.9 s of the 7.0 s the three take one after another here), so its stride maps get
    # the cores while the two short searches run beside it
    args = [
        (cfg, controller, k, tol[k], bnd[k], duration, seed, verbose, workers if k == "mass" else 1)
        for k in KINDS
    ]
    if workers == 1:
        found = [_search(*a) for a in args]
    else:
        # on an error in any search, or Ctrl-C, the others stop before their next trial (a
        # thread cannot be killed: the pool's exit waits for the trials under way); the
        # error raised is the first search's own, not a stopped search's
        stop = threading.Event()

        def search(*a):
            try:
                return _search(*a, stop=stop)
            except BaseException:
                stop.set()
                raise

        with ThreadPoolExecutor(max_workers=len(KINDS)) as pool:
            futures = [pool.submit(search, *a) for a in args]
            try:
                wait(futures)
            except BaseException:
                stop.set()
                raise
        for f in futures:
            exc = f.exception()
            if exc is not None and not isinstance(exc, _Stopped):
                raise exc
        found = [f.result() for f in futures]
    label = cfg.robot.source if isinstance(config, Config) else str(config)
    return Margins(controller, label, *found)


def _bracket(trial, bound: float, tolerance: float, checks: int):
    """Bisection on ``[0, bound]`` of a ``trial(level) -> (ok, reason)`` that is assumed to
    survive at 0, then ``checks`` levels evenly spaced below the bracket, lowest first.
    Returns ``(survived, failed, reason, monotone, threshold)``: the bracket (``failed``
    None when the bound survives), why ``failed`` failed, False when a checked level
    failed, and the largest checked level below the first that failed (else
    ``survived``)."""
    ok, reason = trial(bound)
    if ok:
        return bound, None, reason, True, bound
    lo, hi = 0.0, bound
    while hi - lo > tolerance:
        mid = 0.5 * (lo + hi)
        ok, why = trial(mid)
        if ok:
            lo = mid
        else:
            hi, reason = mid, why
    for k in range(1, checks + 1):
        if not trial(lo * k / (checks + 1))[0]:
            return lo, hi, reason, False, lo * (k - 1) / (checks + 1)
    return lo, hi, reason, True, lo


@dataclass(frozen=True)
class PhasePoint:
    """One onset and sign of :func:`push_margin_by_phase`.

    ``phase`` is the onset's fraction of the gait cycle (0 at the cycle's start),
    ``onset`` its time (s), ``sign`` +1 for the scenarios' direction of the torque and -1
    for the other; ``survived`` / ``failed`` the bisection's bracket (``failed`` None when
    the bound survived), ``reason`` why ``failed`` failed; ``monotone`` False when a
    lower level checked below ``survived`` failed, in which case ``threshold`` is the
    largest checked level below the first that failed (else ``survived``).
    """

    phase: float
    onset: float
    sign: float
    survived: float
    failed: float | None
    reason: str
    monotone: bool
    threshold: float


@dataclass(frozen=True)
class PhaseMargin:
    """The push margin over onsets spread over a gait cycle and both signs.

    ``margin`` is the smallest ``threshold`` over ``points``: the largest torque that
    every point survives, with every level checked below it; ``worst`` the point that
    sets it; ``monotone`` False when any point failed a level below its bisection's
    bracket (the points say which).
    """

    controller: str
    config: str
    margin: float
    tolerance: float
    bound: float
    pulse: float
    after: float
    points: tuple[PhasePoint, ...]
    worst: PhasePoint
    monotone: bool
    evaluations: int
    unit: str = "N m"

    def to_dict(self) -> dict:
        return asdict(self)


def push_margin_by_phase(
    config="paper",
    controller="fuzzy",
    *,
    phases: int = 16,
    signs=(1.0, -1.0),
    tolerance: float = TOLERANCES["push"],
    bound: float = BOUNDS["push"],
    settle_cycles: int = 2,
    after: float = 6.0,
    checks: int = 4,
    workers: int | None = None,
) -> PhaseMargin:
    """Push margins at ``phases`` onsets over one gait cycle, for each sign of the torque.

    The onsets are ``(settle_cycles + j / phases) T`` for ``j = 0 .. phases - 1`` (``T``
    the gait cycle: after the walk has settled), each a pitch torque pulse on the body of
    the paper's 0.15 s; a run lasts until ``after`` seconds past its onset and survives
    when it ends ``ok``. Each point's threshold is bracketed by bisection on ``[0,
    bound]`` to ``tolerance``; since bisection assumes that surviving is monotone in the
    level, ``checks`` levels evenly spaced below the bracket are run as well, and a
    failure among them is reported (``monotone``), not hidden.

    Parameters
    ----------
    config : Config, preset name or TOML path
    controller : "fuzzy" or "backstepping"
    phases : int
        Onsets per gait cycle (at least 1).
    signs : sequence of +1.0 and -1.0
        Directions of the torque (+1: the scenarios' direction).
    tolerance, bound : float
        The bracket's width and the search bound (N m).
    settle_cycles : int
        Gait cycles walked before the first onset.
    after : float
        Seconds each run lasts after its onset.
    checks : int
        Levels checked below each bracket for monotonicity (0: none).
    workers : int, optional
        Threads running the points (default: the usable cores); the result does not
        depend on it.

    Returns
    -------
    PhaseMargin
    """
    cfg = resolve_config(config)
    _controller(controller)
    if isinstance(phases, bool) or not isinstance(phases, int) or not 1 <= phases <= 256:
        raise InputError(f"phases: expected an integer 1..256, got {phases!r}")
    signs = tuple(signs)
    if not signs or any(sg not in (1.0, -1.0) for sg in signs) or len(set(signs)) != len(signs):
        raise InputError(f"signs: expected +1 and/or -1, each once, got {signs!r}")
    if isinstance(checks, bool) or not isinstance(checks, int) or checks < 0:
        raise InputError(f"checks: expected an integer >= 0, got {checks!r}")
    if isinstance(settle_cycles, bool) or not isinstance(settle_cycles, int) or settle_cycles < 0:
        raise InputError(f"settle_cycles: expected an integer >= 0, got {settle_cycles!r}")
    tolerance = _value("tolerance", tolerance, positive=True)
    bound = _value("bound", bound, positive=True)
    after = _value("after", after, positive=True)
    if not after > PUSH_DURATION:
        raise InputError(f"after: must exceed the pulse's {PUSH_DURATION:g} s, got {after!r}")
    workers = check_workers(workers)
    cycle = float(cfg.gait.cycle_time)
    grid = [
        (j / phases, (settle_cycles + j / phases) * cycle, sg)
        for sg in signs
        for j in range(phases)
    ]
    counts = [0] * len(grid)

    def point(i):
        phase, onset, sign = grid[i]

        def trial(level):
            counts[i] += 1
            pulse = [TorquePulse(onset, PUSH_DURATION, sign * level)] if level > 0 else []
            run = simulate(cfg, controller, onset + after, pulse)
            return run.ok, f"{run.status} at t = {run.t[-1]:.3f} s"

        return PhasePoint(phase, onset, sign, *_bracket(trial, bound, tolerance, checks))

    # level 0 is assumed to survive by the bisection: the unperturbed walk must
    if not simulate(cfg, controller, max(onset for _, onset, _ in grid) + after).ok:
        raise AnalysisError("the unperturbed walk does not last to the last onset's end")
    with ThreadPoolExecutor(max_workers=workers) as pool:
        points = tuple(pool.map(point, range(len(grid))))
    worst = min(points, key=lambda pt: pt.threshold)
    label = cfg.robot.source if isinstance(config, Config) else str(config)
    return PhaseMargin(
        controller,
        label,
        worst.threshold,
        tolerance,
        bound,
        PUSH_DURATION,
        after,
        points,
        worst,
        all(pt.monotone for pt in points),
        sum(counts) + 1,
    )


def wilson_interval(successes: int, trials: int, confidence: float = 0.95) -> tuple[float, float]:
    """The Wilson score interval of a binomial proportion (Wilson 1927), via scipy's
    :meth:`scipy.stats.binomtest` ``proportion_ci(method="wilson")``."""
    from scipy.stats import binomtest

    if trials < 1:
        raise InputError(f"trials: expected at least 1, got {trials!r}")
    ci = binomtest(int(successes), int(trials)).proportion_ci(
        confidence_level=confidence, method="wilson"
    )
    return float(ci.low), float(ci.high)


@dataclass(frozen=True)
class SeedPoint:
    """One noise seed of :func:`noise_margin_by_seed`: its bisection bracket (``failed``
    None when the bound survived), why ``failed`` failed, ``monotone`` and ``threshold``
    as in :class:`PhasePoint`."""

    seed: int
    survived: float
    failed: float | None
    reason: str
    monotone: bool
    threshold: float


@dataclass(frozen=True)
class SeedMargin:
    """The noise margin over seeds: the largest level that at least ``fraction`` of the
    seeds survive, every level checked below each seed's threshold.

    ``margin`` is that level (a seed's ``threshold``), ``survivors`` how many seeds
    survive it and ``interval`` the Wilson interval of their share at ``confidence``;
    ``points`` hold every seed's threshold and the reason of its failure.
    """

    controller: str
    config: str
    margin: float
    fraction: float
    survivors: int
    seeds: int
    interval: tuple[float, float]
    confidence: float
    tolerance: float
    bound: float
    duration: float
    points: tuple[SeedPoint, ...]
    monotone: bool
    evaluations: int
    unit: str = "level"

    def to_dict(self) -> dict:
        return asdict(self)


def noise_margin_by_seed(
    config="paper",
    controller="fuzzy",
    *,
    seeds: int = 20,
    fraction: float = 0.9,
    confidence: float = 0.95,
    tolerance: float = TOLERANCES["noise"],
    bound: float = BOUNDS["noise"],
    duration: float = 20.0,
    checks: int = 4,
    workers: int | None = None,
) -> SeedMargin:
    """The noise margin over ``seeds`` realizations of the measurement noise.

    Each seed's threshold is bracketed by bisection on ``[0, bound]`` to ``tolerance``
    (a run of ``duration`` seconds survives when it ends ``ok``), with ``checks`` levels
    below the bracket run as well (a failure among them is reported, as in
    :func:`push_margin_by_phase`). The margin is the largest threshold that at least
    ``fraction`` of the seeds reach: every seed counted survives every level checked up
    to it. The share of the seeds that survive it comes with its Wilson interval.

    Parameters
    ----------
    config : Config, preset name or TOML path
    controller : "fuzzy" or "backstepping"
    seeds : int
        Seeds 0 .. seeds - 1 (at least 1).
    fraction : float
        Share of the seeds the margin must hold for, in (0, 1]; default 0.9 (1: every seed).
    confidence : float
        Of the Wilson interval, in (0, 1).
    tolerance, bound : float
        The bracket's width and the search bound (noise level).
    duration : float
        Seconds of each run.
    checks : int
        Levels checked below each bracket for monotonicity (0: none).
    workers : int, optional
        Threads running the seeds (default: the usable cores); the result does not depend
        on it.

    Returns
    -------
    SeedMargin
    """
    cfg = resolve_config(config)
    _controller(controller)
    if isinstance(seeds, bool) or not isinstance(seeds, int) or not 1 <= seeds <= 10_000:
        raise InputError(f"seeds: expected an integer 1..10000, got {seeds!r}")
    fraction = _value("fraction", fraction, positive=True)
    if fraction > 1.0:
        raise InputError(f"fraction: expected a share in (0, 1], got {fraction!r}")
    confidence = _value("confidence", confidence, positive=True)
    if confidence >= 1.0:
        raise InputError(f"confidence: expected a level in (0, 1), got {confidence!r}")
    if isinstance(checks, bool) or not isinstance(checks, int) or checks < 0:
        raise InputError(f"checks: expected an integer >= 0, got {checks!r}")
    tolerance = _value("tolerance", tolerance, positive=True)
    bound = _value("bound", bound, positive=True)
    duration = _value("duration", duration, positive=True)
    workers = check_workers(workers)
    counts = [0] * seeds

    def point(seed):
        def trial(level):
            counts[seed] += 1
            noise = [SensorNoise(level)] if level > 0 else []
            run = simulate(cfg, controller, duration, noise, seed)
            return run.ok, f"{run.status} at t = {run.t[-1]:.3f} s"

        return SeedPoint(seed, *_bracket(trial, bound, tolerance, checks))

    if not simulate(cfg, controller, duration).ok:
        raise AnalysisError(f"the unperturbed walk does not last {duration:g} s")
    with ThreadPoolExecutor(max_workers=workers) as pool:
        points = tuple(pool.map(point, range(seeds)))
    ranked = sorted((pt.threshold for pt in points), reverse=True)
    margin = ranked[max(math.ceil(fraction * seeds - 1e-9), 1) - 1]
    survivors = sum(1 for pt in points if pt.threshold >= margin)
    label = cfg.robot.source if isinstance(config, Config) else str(config)
    return SeedMargin(
        controller,
        label,
        margin,
        fraction,
        survivors,
        seeds,
        wilson_interval(survivors, seeds, confidence),
        confidence,
        tolerance,
        bound,
        duration,
        points,
        all(pt.monotone for pt in points),
        sum(counts) + 1,
    )
