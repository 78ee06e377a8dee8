"""Robustness margins (Sect. 6): how much body mass, push and sensor noise a gait survives.

**The criterion** (:func:`survives`): a run of the perturbed closed loop ends with no
failure status (the physical verdicts of :mod:`fuzzyquad.sim.status`), and, for a
persistent change (the body mass), the perturbed gait's stride map has a fixed point
whose spectral radius is below 1. The perturbations, as in the paper's scenarios:

* ``mass``: the body (link 9) mass and inertia multiplied by ``1 + value`` from t = 3 s,
  in the plant only (the controller keeps the nominal model);
* ``push``: for the paper's 0.15 s, of one of two kinds: ``"torque"``, a pitch torque of
  ``value`` N m on the body (the paper's push), or ``"force"``, a horizontal force of
  ``value`` N at the rear hip (a shove); at an onset and with a sign;
* ``noise``: white sensor noise at the level ``value`` (:mod:`fuzzyquad.sim.scenario`),
  from a seed.

**The margin** (:func:`margin`): a threshold at each of several points, then the margin
over them. The points of a push are ``phases`` onsets spread uniformly over one gait
cycle after the walk has settled, each with every sign asked; with ``phases=None`` the
one onset of the paper's scenarios, t = 3 s. The points of the noise are ``seeds``
realizations of the noise. At each point the threshold is bracketed by bisection on
``[0, bound]`` (the bound tried first) to the tolerance; bisection assumes that
surviving is monotone in the level, so ``checks`` levels evenly spaced below the
bracket are run as well: a failure among them is reported (``monotone`` False) and the
point's threshold is the largest checked level below it. The margin of a push (and of
the mass) is the smallest threshold over its points: every point survives every level
tested up to it. The margin of the noise is the largest threshold that at least
``fraction`` of the seeds reach, with the Wilson interval of their share.

The points run on threads of this process: the compiled loop releases the GIL and every
run has its own arrays, so the margins are those of the points one after another, bit
for bit, and no process has to start and load the kernels.
"""

from __future__ import annotations

import math
import sys
import threading
from concurrent.futures import ThreadPoolExecutor, wait
from dataclasses import asdict, dataclass, field

import numpy as np

from .._cores import check_workers
from ..config import Config
from ..errors import AnalysisError, InputError
from ..sim import ForcePulse, MassChange, SensorNoise, TorquePulse, simulate
from ..sim.driver import resolve_config
from .poincare import analyze
from .stride import StrideMap

__all__ = [
    "QUANTITIES",
    "PUSH_KINDS",
    "TOLERANCES",
    "BOUNDS",
    "PAPER_POINT",
    "perturbations_of",
    "survives",
    "MarginPoint",
    "Margin",
    "Margins",
    "margin",
    "margins",
    "wilson_interval",
]

#: The quantities a margin is found for.
QUANTITIES = ("mass", "push", "noise")
#: The kinds of push: a pitch torque on the body, a horizontal force at the rear hip.
PUSH_KINDS = ("torque", "force")
#: Default bisection tolerances: fraction of body mass, N m (torque) or N (force), level.
TOLERANCES = {"mass": 0.01, "push": 5.0, "force": 5.0, "noise": 0.005}
#: Default search bounds: +1000% body mass (11x), 1000 N m, 2000 N (3.8 times the
#: paper robot's weight), 50% noise.
BOUNDS = {"mass": 10.0, "push": 1000.0, "force": 2000.0, "noise": 0.5}
UNITS = {"mass": "fractional increase", "push": "N m", "force": "N", "noise": "level"}
#: When the mass change and the paper's push act (s).
PERTURBATION_TIME = 3.0
#: The paper's push lasts 0.15 s.
PUSH_DURATION = 0.15
#: The :func:`margin` options of the paper's point, which its claims are about: the push
#: at t = 3 s in the scenarios' direction alone, the noise of one seed (``seed``).
PAPER_POINT: dict = {"phases": None, "signs": (1.0,), "seeds": None}


def _quantity(quantity, name: str = "quantity") -> str:
    if quantity not in QUANTITIES:
        raise InputError(f"{name}: expected one of {', '.join(QUANTITIES)}, got {quantity!r}")
    return quantity


def _push_kind(kind) -> str:
    if kind not in PUSH_KINDS:
        raise InputError(f"kind: expected one of {', '.join(PUSH_KINDS)}, got {kind!r}")
    return kind


def _key(quantity: str, kind: str) -> str:
    """The key of the tolerances, bounds and units: the quantity, or ``force``."""
    return "force" if quantity == "push" and kind == "force" else quantity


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


def _count(name, value, low: int, high: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise InputError(f"{name}: expected an integer {low}..{high}, got {value!r}")
    return value


def perturbations_of(
    quantity: str,
    value: float,
    *,
    kind: str = "torque",
    onset: float = PERTURBATION_TIME,
    sign: float = 1.0,
) -> tuple:
    """The perturbations of ``quantity`` at ``value`` (see the module docstring): a push
    of ``kind`` from ``onset`` (s) in the direction ``sign``."""
    quantity, value = _quantity(quantity), _value("value", value)
    if quantity == "mass":
        return (MassChange(PERTURBATION_TIME, 1.0 + value),)
    if quantity == "push":
        if value == 0:
            return ()
        if _push_kind(kind) == "torque":
            return (TorquePulse(onset, PUSH_DURATION, sign * value),)
        return (ForcePulse(onset, PUSH_DURATION, sign * value),)
    return (SensorNoise(value),)


def survives(
    config,
    controller,
    quantity: str,
    value: float,
    *,
    kind: str = "torque",
    onset: float = PERTURBATION_TIME,
    sign: float = 1.0,
    duration: float = 20.0,
    seed: int = 0,
    workers: int = 1,
):
    """Whether the gait survives ``quantity`` at ``value``: ``(bool, reason)``.

    Parameters
    ----------
    config : Config, preset name or TOML path
    controller : "fuzzy" or "backstepping"
    quantity : "mass", "push" or "noise"
    value : float
        Fractional mass increase, push (N m of torque or N of force), or noise level.
    kind, onset, sign : a push's kind ("torque" or "force"), start (s) and direction.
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
    quantity, value = _quantity(quantity), _value("value", value)
    _controller(controller)
    needed = {"mass": PERTURBATION_TIME, "push": onset + PUSH_DURATION, "noise": 0.0}[quantity]
    if not _value("duration", duration, positive=True) > needed:
        raise InputError(
            f"duration: must exceed {needed:g} s, when the {quantity} perturbation has acted; "
            f"got {duration!r}"
        )
    perturbations = perturbations_of(quantity, value, kind=kind, onset=onset, sign=sign)
    run = simulate(cfg, controller, duration, perturbations, seed)
    if not run.ok:
        return False, f"{run.status} at t = {run.t[-1]:.3f} s"
    if quantity != "mass":
        return True, f"ok for {duration:g} s"
    plant = MassChange(0.0, 1.0 + value).apply(cfg.robot)
    try:
        P = StrideMap(cfg, controller, plant=plant, workers=workers)
        an = analyze(P, P.initial_guess(), sweep=(1.0,), second_jacobian=False)
    except AnalysisError as exc:
        return False, f"no fixed point of the perturbed gait ({exc})"
    if not an.spectral_radius < 1.0:
        return _unstable_or_not_smooth(P, an, duration)
    return True, f"ok for {duration:g} s; perturbed gait's spectral radius {an.spectral_radius:.4f}"


#: The displacement (section coordinates) and strides of the iteration test of a stride
#: map that is not smooth at its fixed point, and the shrink it must show.
ITERATION_DISPLACEMENT = 1e-3
ITERATION_STRIDES = 6
ITERATION_SHRINK = 0.5
#: The relative difference of the two Jacobians beyond which the linearization is not
#: trusted.
JACOBIANS_DISAGREE = 0.1


def _unstable_or_not_smooth(P, an, duration):
    """The verdict on a fixed point whose central-difference Jacobian has a spectral radius
    of 1 or more. The linearization holds only where the map is smooth; a contact switch
    inside the cycle (a foot released or sliding for a moment, or not) makes the stride
    map jump by micrometres, which a finite difference reads as a large slope. So the
    second, independent Jacobian (a regression on larger perturbations) is computed: where
    the two agree to :data:`JACOBIANS_DISAGREE`, the spectral radius stands; where they do
    not, the map is iterated from the fixed point displaced by
    :data:`ITERATION_DISPLACEMENT` along the dominant eigenvector, and the orbit is stable
    if after :data:`ITERATION_STRIDES` strides it is within :data:`ITERATION_SHRINK` of the
    displacement (measured on `paper` fuzzy at +335% body mass: the Jacobians differ by
    106%, central differences give 5.89, and 1e-3 shrinks to 2.5e-8 in 6 strides)."""
    full = analyze(P, an.fixed_point, sweep=(1.0,), second_jacobian=True, newton=False)
    rho = an.spectral_radius
    if not full.jacobian_max_rel_diff > JACOBIANS_DISAGREE:
        return (
            False,
            f"ok for {duration:g} s, but the perturbed gait's spectral radius is {rho:.4f}",
        )
    values, vectors = np.linalg.eig(an.jacobian)
    direction = np.real(vectors[:, int(np.argmax(np.abs(values)))])
    direction /= np.linalg.norm(direction)
    x = an.fixed_point + ITERATION_DISPLACEMENT * direction
    try:
        for _ in range(ITERATION_STRIDES):
            x = P(x)
    except AnalysisError as exc:
        return False, f"ok for {duration:g} s, but a displaced stride failed ({exc})"
    distance = float(np.linalg.norm(x - an.fixed_point))
    where = (
        f"the stride map is not smooth at its fixed point (its Jacobians differ by "
        f"{full.jacobian_max_rel_diff:.0%}; central differences give a spectral radius of "
        f"{rho:.4f}), and a {ITERATION_DISPLACEMENT:g} displacement along the dominant "
        f"direction is {distance:.1e} away after {ITERATION_STRIDES} strides"
    )
    if distance < ITERATION_SHRINK * ITERATION_DISPLACEMENT:
        return True, f"ok for {duration:g} s; {where}"
    return False, f"ok for {duration:g} s, but {where}"


@dataclass(frozen=True)
class MarginPoint:
    """The threshold at one point of a :class:`Margin`.

    ``threshold`` is the largest level such that it and every level tested below it
    survive (the point's margin); ``failed`` the smallest level tested that failed (None
    when the bound survived), ``reason`` why it failed (or why the bound survived);
    ``survived`` the bisection's lower end, the largest level found to survive, which
    exceeds ``threshold`` only where a checked level below the bracket failed
    (``monotone`` False). A push's point has its ``phase`` (fraction of the gait cycle,
    None for the paper's onset), ``onset`` (s) and ``sign`` (+1: the scenarios'
    direction); a noise point its ``seed``.
    """

    threshold: float
    survived: float
    failed: float | None
    reason: str
    monotone: bool
    phase: float | None = None
    onset: float | None = None
    sign: float | None = None
    seed: int | None = None


@dataclass(frozen=True)
class Margin:
    """One margin of a controller: the thresholds at its points and the margin over them.

    ``margin`` is the margin (the module docstring; None when the unperturbed walk already
    fails), ``worst`` the point that sets it, ``failed`` and ``reason`` that point's
    smallest failing level and why (``failed`` None and ``bound_reached`` when every
    point survives the bound), ``monotone`` False when any point failed a level below its
    bisection's bracket (the points say which). For the noise, ``fraction`` of the seeds
    are asked to reach the margin; ``survivors`` reach it, and ``interval`` is the Wilson
    interval of their share at ``confidence``. ``settings`` hold the run settings:
    run length, pulse, onsets, signs, seeds, checks.
    """

    quantity: str
    kind: str | None
    controller: str
    config: str
    margin: float | None
    failed: float | None
    reason: str
    bound_reached: bool
    tolerance: float
    bound: float
    unit: str
    points: tuple[MarginPoint, ...]
    worst: MarginPoint | None
    monotone: bool
    evaluations: int
    fraction: float | None = None
    survivors: int | None = None
    interval: tuple[float, float] | None = None
    confidence: float | None = None
    settings: dict = field(default_factory=dict, compare=True, hash=False)

    @property
    def survived(self) -> float | None:
        """The margin (the largest level every point survives, with every level below it)."""
        return self.margin

    def to_dict(self) -> dict:
        out = asdict(self)
        out["survived"] = self.margin
        out["worst_phase"] = None if self.worst is None else self.worst.phase
        return out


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
            **{k: getattr(self, k).to_dict() for k in QUANTITIES},
        }


class _Stopped(Exception):
    """A search given up because another one (or the caller) failed."""


def _bracket(trial, bound: float, tolerance: float, checks: int):
    """Bisection on ``[0, bound]`` of a ``trial(level) -> (ok, reason)`` that is assumed to
    survive at 0, then ``checks`` levels evenly spaced below the bracket, lowest first.
    Returns ``(threshold, survived, failed, reason, monotone)`` as in
    :class:`MarginPoint`."""
    ok, reason = trial(bound)
    if ok:
        return bound, bound, None, reason, True
    lo, hi = 0.0, bound
    while hi - lo > tolerance:
        mid = 0.5 * (lo + hi)
        ok, why = trial(mid)
        if ok:
            lo = mid
        else:
            hi, reason = mid, why
    for k in range(1, checks + 1):
        level = lo * k / (checks + 1)
        ok, why = trial(level)
        if not ok:
            return lo * (k - 1) / (checks + 1), lo, level, why, False
    return lo, lo, hi, reason, True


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


def _controller(controller) -> None:
    if controller not in ("fuzzy", "backstepping"):
        raise InputError(f"controller: expected 'fuzzy' or 'backstepping', got {controller!r}")


def _signs(signs) -> tuple:
    try:
        signs = tuple(float(sg) for sg in signs)
    except (TypeError, ValueError):
        raise InputError(f"signs: expected +1 and/or -1, each once, got {signs!r}") from None
    if not signs or any(sg not in (1.0, -1.0) for sg in signs) or len(set(signs)) != len(signs):
        raise InputError(f"signs: expected +1 and/or -1, each once, got {signs!r}")
    return signs


def margin(
    config="paper",
    controller="fuzzy",
    quantity="push",
    *,
    kind: str = "torque",
    phases: int | None = 16,
    signs=(1.0, -1.0),
    seeds: int | None = 20,
    fraction: float = 0.9,
    confidence: float = 0.95,
    seed: int = 0,
    tolerance=None,
    bound=None,
    duration: float = 20.0,
    settle_cycles: int = 2,
    after: float = 6.0,
    checks: int = 4,
    workers: int | None = None,
    verbose: bool = False,
    stop: threading.Event | None = None,
) -> Margin:
    """One margin of ``controller``: thresholds at its points, the margin over them.

    Parameters
    ----------
    config : Config, preset name or TOML path
    controller : "fuzzy" or "backstepping"
    quantity : "mass", "push" or "noise"
    kind : "torque" or "force"
        A push's kind: a pitch torque on the body (N m) or a horizontal force at the rear
        hip (N).
    phases : int or None
        A push's onsets per gait cycle, ``(settle_cycles + j / phases) T`` for ``j = 0 ..
        phases - 1`` (``T`` the gait cycle), each run lasting until ``after`` seconds past
        its onset; None: the paper's onset alone, t = 3 s, runs of ``duration``.
    signs : sequence of +1.0 and -1.0
        A push's directions (+1: the scenarios' direction).
    seeds : int or None
        The noise's seeds ``0 .. seeds - 1``; None: ``seed`` alone.
    fraction : float
        Share of the seeds the noise margin must hold for, in (0, 1] (1: every seed).
    confidence : float
        Of the Wilson interval of the survivors' share, in (0, 1).
    seed : int
        The noise seed of every run but a noise margin's over ``seeds``.
    tolerance, bound : float, optional
        The bracket's width and the search bound, tried first; default :data:`TOLERANCES`
        and :data:`BOUNDS` of the quantity (of ``"force"`` for a force).
    duration : float
        Seconds of each run of the mass, the noise and the paper's onset.
    settle_cycles : int
        Gait cycles walked before the first of the ``phases`` onsets.
    after : float
        Seconds each run at the ``phases`` onsets lasts after its onset.
    checks : int
        Levels checked below each bracket for monotonicity (0: none).
    workers : int, optional
        Threads running the points (default: the usable cores); a mass margin's single
        point gives them to its stride maps. The margin does not depend on it.
    verbose : print each trial to stderr.
    stop : threading.Event, optional
        Set by another thread to stop the search before its next trial.

    Returns
    -------
    Margin
    """
    cfg = resolve_config(config)
    _controller(controller)
    quantity = _quantity(quantity)
    push_kind = _push_kind(kind) if quantity == "push" else None
    key = _key(quantity, push_kind or "")
    tol = TOLERANCES[key] if tolerance is None else _value("tolerance", tolerance, positive=True)
    bnd = BOUNDS[key] if bound is None else _value("bound", bound, positive=True)
    duration = check_margin_duration(duration)
    workers = check_workers(workers)
    checks = _count("checks", checks, 0, 1000)
    fraction = _value("fraction", fraction, positive=True)
    if fraction > 1.0:
        raise InputError(f"fraction: expected a share in (0, 1], got {fraction!r}")
    confidence = _value("confidence", confidence, positive=True)
    if confidence >= 1.0:
        raise InputError(f"confidence: expected a level in (0, 1), got {confidence!r}")
    settings: dict = {"checks": checks}
    if quantity == "push":
        signs = _signs(signs)
        if phases is None:
            grid: list[tuple[float | None, float, float, float]] = [
                (None, PERTURBATION_TIME, sg, duration) for sg in signs
            ]
            settings.update(onsets="paper", duration_s=duration)
        else:
            phases = _count("phases", phases, 1, 256)
            settle_cycles = _count("settle_cycles", settle_cycles, 0, 1000)
            after = _value("after", after, positive=True)
            if not after > PUSH_DURATION:
                raise InputError(
                    f"after: must exceed the pulse's {PUSH_DURATION:g} s, got {after!r}"
                )
            cycle = float(cfg.gait.cycle_time)
            onsets = [(j / phases, (settle_cycles + j / phases) * cycle) for j in range(phases)]
            grid = [(ph, on, sg, on + after) for sg in signs for ph, on in onsets]
            settings.update(phases=phases, settle_cycles=settle_cycles, after_s=after)
        settings.update(kind=push_kind, signs=list(signs), pulse_s=PUSH_DURATION)
        points_of: list[dict] = [dict(phase=ph, onset=on, sign=sg) for ph, on, sg, _ in grid]
        runs: list[dict] = [
            dict(kind=push_kind, onset=on, sign=sg, duration=length, seed=seed)
            for _, on, sg, length in grid
        ]
        unperturbed = max(length for *_, length in grid)
    elif quantity == "noise":
        chosen = [seed] if seeds is None else range(_count("seeds", seeds, 1, 10_000))
        points_of = [dict(seed=s) for s in chosen]
        runs = [dict(duration=duration, seed=s) for s in chosen]
        settings.update(seeds=None if seeds is None else seeds, duration_s=duration)
        unperturbed = duration
    else:
        points_of = [{}]
        runs = [dict(duration=duration, seed=seed)]
        settings.update(duration_s=duration)
        unperturbed = duration
    counts = [0] * len(runs)
    label = cfg.robot.source if isinstance(config, Config) else str(config)
    point_workers = 1 if quantity == "mass" else workers
    stop = stop if stop is not None else threading.Event()

    def threshold_at(i):
        def trial(level):
            if stop.is_set():
                raise _Stopped(quantity)
            counts[i] += 1
            ok, reason = survives(
                cfg,
                controller,
                quantity,
                level,
                workers=workers if quantity == "mass" else 1,
                **runs[i],
            )
            if verbose:  # one write: the points run side by side
                where = ", ".join(f"{k} {v:g}" for k, v in points_of[i].items() if v is not None)
                sys.stderr.write(
                    f"margin {controller} {quantity}{f' ({where})' if where else ''} {level:.6g}: "
                    f"{'survives' if ok else 'fails'} ({reason})\n"
                )
                sys.stderr.flush()
            return ok, reason

        try:
            return MarginPoint(*_bracket(trial, bnd, tol, checks), **points_of[i])
        except BaseException:
            stop.set()
            raise

    # level 0 is assumed to survive by the bisections: the unperturbed walk must
    base = simulate(cfg, controller, unperturbed, (), seed)
    if not base.ok:
        why = f"{base.status} at t = {base.t[-1]:.3f} s without perturbation"
        return Margin(
            quantity, push_kind, controller, label, None, 0.0, why, False, tol, bnd,
            UNITS[key], (), None, True, 1, settings=settings,
        )  # fmt: skip
    if point_workers == 1 or len(runs) == 1:
        points = tuple(threshold_at(i) for i in range(len(runs)))
    else:
        with ThreadPoolExecutor(max_workers=point_workers) as pool:
            futures = [pool.submit(threshold_at, i) for i in range(len(runs))]
            try:
                wait(futures)
            except BaseException:
                stop.set()
                raise
        # a point's own error first; else a stop asked by the caller (margins())
        errors = [e for e in (f.exception() for f in futures) if e is not None]
        for exc in sorted(errors, key=lambda e: isinstance(e, _Stopped)):
            raise exc
        points = tuple(f.result() for f in futures)
    noise: dict = {}
    if quantity == "noise":
        ranked = sorted(points, key=lambda pt: pt.threshold, reverse=True)
        worst = ranked[max(math.ceil(fraction * len(points) - 1e-9), 1) - 1]
        survivors = sum(1 for pt in points if pt.threshold >= worst.threshold)
        noise = dict(
            fraction=fraction,
            survivors=survivors,
            interval=wilson_interval(survivors, len(points), confidence),
            confidence=confidence,
        )
    else:
        worst = min(points, key=lambda pt: pt.threshold)
    return Margin(
        quantity,
        push_kind,
        controller,
        label,
        worst.threshold,
        worst.failed,
        worst.reason,
        all(pt.failed is None for pt in points),
        tol,
        bnd,
        UNITS[key],
        points,
        worst,
        all(pt.monotone for pt in points),
        sum(counts) + 1,
        settings=settings,
        **noise,
    )


def margins(
    config="paper",
    controller="fuzzy",
    *,
    tolerance=None,
    bounds=None,
    workers: int | None = None,
    verbose: bool = False,
    **options,
) -> Margins:
    """The mass, push and noise margins of ``controller``: :func:`margin` for each.

    Parameters
    ----------
    config : Config, preset name or TOML path
    controller : "fuzzy" or "backstepping"
    tolerance : dict, optional
        Bracket width per quantity; defaults :data:`TOLERANCES` (0.01, 5 N m, 0.005).
    bounds : dict, optional
        Search bound per quantity; defaults :data:`BOUNDS`.
    workers : int, optional
        Threads of each search (default: the usable local cores); with 2 or more the three
        searches also run side by side, each on its share. The margins do not depend on it.
    verbose : print each trial to stderr.
    **options
        Passed to every :func:`margin` (``kind``, ``phases``, ``signs``, ``seeds``,
        ``fraction``, ``duration``, ``seed``, ``checks``, ...).
    """
    cfg = resolve_config(config)
    _controller(controller)
    tol = {}
    for k, v in (tolerance or {}).items():
        tol[_quantity(k, "tolerance")] = _value(f"tolerance[{k!r}]", v, positive=True)
    bnd = {}
    for k, v in (bounds or {}).items():
        bnd[_quantity(k, "bounds")] = _value(f"bounds[{k!r}]", v, positive=True)
    workers = check_workers(workers)
    check_margin_duration(options.get("duration", 20.0))

    def search(quantity, threads, stop=None):
        return margin(
            cfg,
            controller,
            quantity,
            tolerance=tol.get(quantity),
            bound=bnd.get(quantity),
            workers=threads,
            verbose=verbose,
            stop=stop,
            **options,
        )

    if workers == 1:
        found = [search(q, 1) for q in QUANTITIES]
    else:
        # on an error in any search, or Ctrl-C, the others stop before their next trial (a
        # thread cannot be killed: the pool's exit waits for the trials under way); the
        # error raised is the first search's own, not a stopped search's
        stop = threading.Event()

        def guarded(quantity):
            try:
                return search(quantity, workers, stop)
            except BaseException:
                stop.set()
                raise

        with ThreadPoolExecutor(max_workers=len(QUANTITIES)) as pool:
            futures = [pool.submit(guarded, q) for q in QUANTITIES]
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
