"""One entry point for a run, :func:`simulate`, and the named scenarios, :func:`run_scenario`.

The Python side only validates the inputs, draws the noise from the seed, splits the run
into segments at the samples where a perturbation changes the plant or the external
torque, calls the compiled loop (:mod:`fuzzyquad.sim.loop`) on each, and turns its
buffers into an immutable :class:`~fuzzyquad.sim.result.SimulationResult`, every
derived quantity computed with the plant in force at each sample.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import math
from typing import NamedTuple, cast

import numpy as np

from .._records import as_record
from ..config import Config, load_config
from ..control.backstepping import Backstepping, Controller, FuzzyBackstepping, ctrl_work
from ..control.gait import GaitPlan
from ..errors import FuzzyquadError, InputError, SimulationFailed
from ..model.dynamics import dyn_work
from ..model.layout import N_LEGS, same_model
from ..params import Robot
from .derived import (
    derived_quantities,
    external_moments,
    external_vector,
    plant_segments,
    sample_index,
)
from .loop import (
    EVENT_CAPACITY,
    Limits,
    Output,
    empty_output,
    events_buffer,
    project_k,
    run_segment_k,
    run_state,
    sim_work,
)
from .result import SimulationResult
from .scenario import PULSES, ForcePulse, MassChange, SensorNoise, TorquePulse
from .scenario import scenario as lookup
from .sensing import measurement_noise, sensor_arrays
from .status import EV_FAILURE, EVENT_NAMES, ST_OK, STATUS_NAMES

__all__ = ["simulate", "run_scenario"]

_PERTURBATIONS = (MassChange, TorquePulse, ForcePulse, SensorNoise)
_KNOWN = "MassChange, TorquePulse, ForcePulse or SensorNoise"


@functools.lru_cache(maxsize=16)
def _gait_plan(robot, gait):
    """The checked gait plan of a robot and gait (both hash by value)."""
    return GaitPlan(robot, gait)


def resolve_config(config) -> Config:
    """A :class:`~fuzzyquad.config.Config` from itself, a preset name or a TOML path."""
    return config if isinstance(config, Config) else load_config(config)


def resolve_controller(controller, config) -> Controller:
    """A controller from itself or its name (``"fuzzy"``, ``"backstepping"``) on ``config``."""
    if isinstance(controller, Controller):
        return controller
    if controller in ("fuzzy", "fuzzy-backstepping"):
        return FuzzyBackstepping(config.robot, config)
    if controller in ("backstepping", "fixed"):
        return Backstepping(config.robot, config)
    raise InputError(
        f"controller: expected 'fuzzy', 'backstepping' or a Controller, got {controller!r}"
    )


def limits_record(cfg: Config, plant: Robot, plan: GaitPlan):
    """The loop's :class:`~fuzzyquad.sim.loop.Limits` (a read-only record) for a run."""
    sim = cfg.simulation
    return as_record(
        Limits(
            dt=cfg.control.sample_time,
            substeps=sim.substeps,
            tracking_bound=sim.tracking_bound,
            fall_height=sim.fall_height,
            max_rate=sim.max_rate,
            mu=plant.contact.friction,
            arm_height=plan.arrays.arm_height,
            apex_time=cast(float, cfg.gait.apex_time),  # set by Gait when None
            n_window=cfg.window_samples,
            n_allowed=cfg.allowed_samples,
            impulse_time=sim.impulse_time,
            strict_controller=sim.strict_controller,
            strict_contacts=sim.strict_contacts,
            slip_distance=sim.slip_distance,
            contact_feedback=sim.contact_feedback,
            pitch_bound=sim.pitch_bound,
            planner_estimate=cfg.sensing.planner == "estimate",
        ),
        readonly=True,
    )


def start_records(cfg: Config, plant: Robot, plan: GaitPlan, max_events: int = EVENT_CAPACITY):
    """The records a run starts from: ``(limits, state, stance, events, dyn_ws, ctrl_ws, sim_ws)``.

    The state is the plan's start with all four feet down (not yet projected onto the
    contacts). :mod:`fuzzyquad.sim.compilation` builds its warm-up calls from these too,
    which gives them a run's argument types.
    """
    limits = limits_record(cfg, plant, plan)
    q0, footholds = plan.initial_state()
    state = run_state(q0, footholds, plan.initial_plan_state(q0, footholds), limits.n_window)
    return (
        limits,
        state,
        np.ones(N_LEGS, dtype=np.bool_),
        events_buffer(max_events),
        dyn_work(),
        ctrl_work(),
        sim_work(),
    )


class Run(NamedTuple):
    """What a run is, as an engine needs it: set up once by :func:`simulate`."""

    cfg: Config
    ctrl: Controller
    nominal: Robot  # the controller's model
    plant: Robot  # the true robot at the start (mass changes apply from their sample on)
    plan: GaitPlan
    perturbations: tuple
    n: int  # control samples after the first: the run records samples 0..n

    @property
    def dt(self) -> float:
        """The control sample time, s."""
        return self.cfg.control.sample_time


class RunBuffers(NamedTuple):
    """The records and arrays a run's kernels read and fill, passed to an engine together.

    The records of :func:`start_records`, then ``out`` (:class:`~fuzzyquad.sim.loop.Output`,
    one row a sample), ``noise`` (the measurement noise of every sample, drawn up
    front) and ``sensors`` (:func:`~fuzzyquad.sim.sensing.sensor_arrays`).
    """

    limits: np.record
    state: np.record
    stance: np.ndarray
    events: np.record
    dyn_ws: np.record
    ctrl_ws: np.record
    sim_ws: np.record
    out: Output
    noise: np.ndarray
    sensors: np.record  # the sensing stage's constants (fuzzyquad.sim.sensing)


def _describe(p) -> dict:
    return {"type": type(p).__name__, **dataclasses.asdict(p)}


#: Longest run, s of simulated time. The record keeps every control sample, about 700 bytes
#: each before the derived arrays: at the default 1 ms an hour is 3.6e6 samples, 2.5 GB,
#: which is already far past any study here (the paper's walks last 20 s).
MAX_DURATION = 3600.0
#: Most control samples in a run (an hour at the default 1 ms): with a shorter
#: ``control.sample_time`` the same duration has more samples, and the record's memory and
#: the run's time follow the samples, not the seconds.
MAX_SAMPLES = 3_600_000


def check_duration_and_seed(duration, seed, sample_time: float | None = None) -> float:
    """``duration`` as a float; an :class:`~fuzzyquad.errors.InputError` unless it is a
    positive finite number of seconds up to :data:`MAX_DURATION` (with ``sample_time``, of
    at least one and at most :data:`MAX_SAMPLES` samples) and ``seed`` a non-negative integer."""
    try:
        duration = float(duration)
    except (TypeError, ValueError):
        raise InputError(f"duration: expected a number of seconds, got {duration!r}") from None
    if not (math.isfinite(duration) and duration > 0):
        raise InputError(f"duration: must be a positive number of seconds, got {duration!r}")
    if duration > MAX_DURATION:
        raise InputError(
            f"duration: at most {MAX_DURATION:g} s of simulated time (every sample is recorded), "
            f"got {duration:g}"
        )
    # compared as floats: with a subnormal sample_time the ratio is inf, which has no integer
    if sample_time is not None and duration / sample_time < 0.5:
        # a run of no control sample: its result is the start, reported as a run that went well
        raise InputError(
            f"duration: at least one control sample ({sample_time:g} s), got {duration:g}"
        )
    if sample_time is not None and duration / sample_time >= MAX_SAMPLES + 0.5:
        raise InputError(
            f"duration: {duration:g} s at control.sample_time = {sample_time:g} s is "
            f"{duration / sample_time:.3g} samples, at most {MAX_SAMPLES:.3g} allowed "
            f"(every sample is recorded)"
        )
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError(f"seed: expected a non-negative integer, got {seed!r}")
    return duration


def _check_arguments(duration, perturbations, seed, plant, max_events, sample_time):
    if plant is not None and not isinstance(plant, Robot):
        raise InputError(
            f"plant: expected a Robot (e.g. fq.load_robot(...)) or None, got {plant!r}"
        )
    if (
        isinstance(max_events, bool)
        or not isinstance(max_events, (int, np.integer))
        or max_events < 1
    ):
        raise InputError(f"max_events: expected a positive integer, got {max_events!r}")
    duration = check_duration_and_seed(duration, seed, sample_time)
    if isinstance(perturbations, _PERTURBATIONS):
        raise InputError(
            f"perturbations: expected a list of {_KNOWN}, got the single "
            f"{perturbations!r}: pass [{type(perturbations).__name__}(...)]"
        )
    try:
        perturbations = tuple(perturbations)
    except TypeError:
        raise InputError(
            f"perturbations: expected a list of {_KNOWN}, got {perturbations!r}"
        ) from None
    for p in perturbations:
        if not isinstance(p, _PERTURBATIONS):
            raise InputError(f"perturbations: expected {_KNOWN}, got {p!r}")
    check_perturbations_act(perturbations, duration)
    return duration, perturbations


def _check_mass_changes(plant, perturbations) -> None:
    """Each mass change applied to the plant before the run: one that makes it invalid (an
    infinite mass) is an :class:`~fuzzyquad.errors.InputError` naming the perturbation,
    not a failure part way through the run naming the preset."""
    for p in perturbations:
        if isinstance(p, MassChange):
            try:
                plant = p.apply(plant)
            except FuzzyquadError as exc:
                raise InputError(f"perturbations: {p!r} makes the plant invalid: {exc}") from None


def check_perturbations_act(perturbations, duration: float, where: str = "perturbations") -> None:
    """An :class:`~fuzzyquad.errors.InputError` when a :class:`MassChange`, a
    :class:`TorquePulse` or a :class:`ForcePulse` starts at or after the end of a run of ``duration`` seconds.

    Such a perturbation never acts: the run would be the unperturbed one, saved and
    summarized as if it had met the perturbation (a ``mass-40`` walk of 2 s that is the
    nominal walk). Sensor noise acts from the start, so it always acts. ``where`` starts
    the message (the CLI names its ``--duration`` and scenario).
    """
    for p in perturbations:
        start = p.time if isinstance(p, MassChange) else p.start if isinstance(p, PULSES) else None
        if start is not None and start >= duration:
            raise InputError(
                f"{where}: {p!r} starts at t = {start:g} s, at or after the end of the run "
                f"(duration {duration:g} s): it would never act; run longer or start it earlier"
            )


#: Integration steps the compiled loop takes per call (about 30 ms of work at one step a
#: sample on the machine of docs/performance.md): Python handles Ctrl-C between calls, so
#: a run of any length or step count stops within a fraction of a second. A call costs
#: well under a millisecond; the cut changes nothing (the loop's state lives in its
#: records, the same runs bit for bit: tests/test_simulation.py).
CHUNK_STEPS = 4000


def _segments(perturbations, dt, n, progress, substeps: int = 1):
    """Sample indices where the plant or the external load changes, and cuts every
    :data:`CHUNK_STEPS` integration steps (and at the progress marks)."""

    def k_of(time):
        return sample_index(time, dt, n)

    cuts = {0, n + 1}
    for p in perturbations:
        if isinstance(p, MassChange):
            cuts.add(k_of(p.time))
        elif isinstance(p, PULSES):
            cuts.update((k_of(p.start), k_of(p.start + p.duration)))
    cuts.update(range(0, n + 1, max(1, CHUNK_STEPS // substeps)))
    if progress:  # the bar moves every half second of simulated time
        cuts.update(range(0, n + 1, max(1, int(round(0.5 / dt)))))
    ordered = sorted(c for c in cuts if 0 <= c <= n + 1)
    segments = []
    for a, b in itertools.pairwise(ordered):
        changes = tuple(p for p in perturbations if isinstance(p, MassChange) and k_of(p.time) <= a)
        acting = [
            p
            for p in perturbations
            if isinstance(p, PULSES) and k_of(p.start) <= a < k_of(p.start + p.duration)
        ]
        segments.append((a, b, changes, external_vector(acting)))
    return segments


def _run_native(run: Run, buffers: RunBuffers, progress: bool, bar) -> int:
    """The native engine: the compiled loop, segment by segment; returns the status code.

    ``progress`` cuts the segments at the progress bar's marks; ``bar`` (or None) is told
    the simulated seconds of each segment.
    """
    status = ST_OK
    plants = {}
    dt, n, ctrl, sim_ws = run.dt, run.n, run.ctrl, buffers.sim_ws
    substeps = run.cfg.simulation.substeps
    for a, b, changes, external in _segments(run.perturbations, dt, n, progress, substeps):
        if changes not in plants:
            robot = run.plant
            for p in changes:
                robot = p.apply(robot)
            plants[changes] = robot
        sim_ws.share_model = int(same_model(plants[changes].arrays, run.nominal.arrays))
        status = run_segment_k(
            plants[changes].arrays,
            run.nominal.arrays,
            run.plan.arrays,
            ctrl.arrays,
            ctrl.fuzzy.arrays,
            buffers.limits,
            external,
            buffers.noise,
            buffers.sensors,
            a,
            b,
            buffers.state,
            buffers.stance,
            buffers.out,
            buffers.events,
            buffers.dyn_ws,
            buffers.ctrl_ws,
            sim_ws,
        )
        if bar is not None:
            bar.update(round(min(b, n) * dt - a * dt, 6))
        if status != ST_OK:
            break
    return status


def simulate(
    config="paper",
    controller="fuzzy",
    duration: float = 20.0,
    perturbations=(),
    seed: int = 0,
    *,
    plant=None,
    scenario: str = "custom",
    progress: bool = False,
    raise_on_failure: bool = False,
    max_events: int = 100000,
    engine: str = "native",
    mujoco_options=None,
) -> SimulationResult:
    """Run the hybrid closed loop and return a :class:`~fuzzyquad.sim.result.SimulationResult`.

    Parameters
    ----------
    config : Config, preset name or TOML path
        Robot (the controller's nominal model), gait, fuzzy bank, control, simulation.
    controller : "fuzzy", "backstepping" or a :class:`~fuzzyquad.control.Controller`
    duration : float
        Simulated time, s: at most :data:`MAX_DURATION` = 3600 s and :data:`MAX_SAMPLES` =
        3.6e6 control samples (an hour at 1 ms), since every sample is recorded.
    perturbations : sequence of MassChange, TorquePulse, ForcePulse, SensorNoise
        Applied to the plant or the measurements; times are rounded to the sample grid.
    seed : int
        Seeds the measurement noise; the same seed gives bit-identical results.
    plant : Robot, optional
        The true robot; default the nominal one (``config.robot``).
    scenario : str
        A name stored with the result.
    progress : bool
        Show a tqdm progress bar.
    raise_on_failure : bool
        Raise :class:`~fuzzyquad.errors.SimulationFailed` (carrying the result) instead of
        returning a result whose status is a failure.
    max_events : int
        Events kept in ``result.events`` (the first ones); those past it are counted
        (``result.meta["events_dropped"]``).
    engine : "native" or "mujoco"
        The plant: the native compiled engine (rigid contacts held as constraints, their
        forces checked) or MuJoCo on the exported MJCF (soft unilateral contacts with
        friction cones; :mod:`fuzzyquad.sim.mujoco_engine`, needs the ``mujoco`` extra).
    mujoco_options : MujocoOptions, optional
        Contact and integration settings of the MuJoCo plant.

    Returns
    -------
    SimulationResult
        Status ``"ok"`` or a failure (``fell``, ``slipped``, ``foot_lifted``,
        ``diverged``, ``tracking_lost``, ``unreachable``, ``control_failed``; the rules
        are in :mod:`fuzzyquad.sim.status`); everything up to the failure is kept.
    """
    cfg = resolve_config(config)
    ctrl = resolve_controller(controller, cfg)
    if engine not in ("native", "mujoco"):
        raise InputError(f"engine: expected 'native' or 'mujoco', got {engine!r}")
    if engine == "mujoco":  # before anything is compiled or run
        from .mujoco_engine import require_mujoco

        require_mujoco()
    duration, perturbations = _check_arguments(
        duration, perturbations, seed, plant, max_events, cfg.control.sample_time
    )
    nominal = ctrl.robot
    plant0 = nominal if plant is None else plant
    _check_mass_changes(plant0, perturbations)
    dt = cfg.control.sample_time
    n = int(round(duration / dt))
    plan = _gait_plan(nominal, cfg.gait)
    limits, state, stance, events, dyn_ws, ctrl_ws, sim_ws = start_records(
        cfg, plant0, plan, max_events
    )
    noise, sigma = measurement_noise(cfg, plan, perturbations, n, seed)
    sensors = sensor_arrays(cfg, plant0.motors.gear_ratio, sigma)
    project_k(plant0.arrays, state, stance, sim_ws)
    rows = n + 1
    out = empty_output(rows)

    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=round(duration, 6), unit="s", desc=f"{ctrl.name} {scenario}", leave=False)
    run = Run(cfg, ctrl, nominal, plant0, plan, perturbations, n)
    buffers = RunBuffers(
        limits, state, stance, events, dyn_ws, ctrl_ws, sim_ws, out, noise, sensors
    )
    if engine == "mujoco":
        from .mujoco_engine import run_mujoco

        status = run_mujoco(run, buffers, mujoco_options, bar)
    else:
        status = _run_native(run, buffers, progress, bar)
    if bar is not None:
        bar.close()

    m = int(events.counters[1])
    kept = min(int(events.counters[0]), max_events)
    # the buffer's fields read once (a record's field access is a slow numpy call)
    times, kinds, legs, values = (
        getattr(events, f)[:kept].tolist() for f in ("t", "kind", "leg", "val")
    )
    event_list = tuple(
        {
            "time": t,
            "kind": EVENT_NAMES[kind],
            "leg": "ABCD"[leg] if leg >= 0 else None,
            "value": STATUS_NAMES[int(value)] if kind == EV_FAILURE else value,
        }
        for t, kind, leg, value in zip(times, kinds, legs, values)
    )
    q, qd, v, forces, stance_rec = (
        out.q[:m],
        out.qd[:m],
        out.voltages[:m],
        out.forces[:m],
        out.stance[:m],
    )
    accelerations = out.accelerations[:m]
    derived = derived_quantities(
        plant_segments(plant0, perturbations, dt, n),
        q,
        qd,
        v,
        forces,
        stance_rec,
        accelerations,
        external_moments(perturbations, q[:, 1], dt, n),
    )
    com = derived.pop("com")
    result = SimulationResult(
        t=out.t[:m],
        q=q,
        qd=qd,
        theta_desired=out.theta_d[:m],
        theta_desired_dot=out.theta_d_dot[:m],
        voltages=v,
        k1=out.k1[:m],
        k2=out.k2[:m],
        forces=forces,
        stance=stance_rec,
        accelerations=accelerations,
        measured=out.measured[:m],
        estimated=out.estimated[:m],
        **derived,
        events=event_list,
        status=STATUS_NAMES[status],
        controller=ctrl.name,
        scenario=scenario,
        seed=int(seed),
        params=cfg.to_dict(),
        perturbations=tuple(_describe(p) for p in perturbations),
        meta={
            "com": com,
            "noise_sigma": {"theta_rad": sigma[0], "theta_dot_rad_s": sigma[1]},
            "events_dropped": int(events.counters[0]) - kept,
            "plant": plant0.to_dict(),
            "sample_time": dt,
            "requested_duration": duration,
            "engine": engine,
        },
    )
    if raise_on_failure and not result.ok:
        raise SimulationFailed(
            f"simulation ended with status {result.status!r} at t = {result.t[-1]:.4f} s", result
        )
    return result


def run_scenario(
    name: str, controller=None, duration: float = 20.0, seed: int = 0, *, config="paper", **kwargs
) -> SimulationResult:
    """Run one of the paper's named scenarios (:data:`fuzzyquad.sim.scenario.SCENARIOS`).

    Parameters
    ----------
    name : str
        The scenario, e.g. ``"nominal"``, ``"mass-40"``, ``"push-200"``, ``"noise-8"``.
    controller : {"fuzzy", "backstepping"} or Controller, optional
        Defaults to the one the paper ran the scenario with (fuzzy, or fixed-gain
        backstepping for the ``baseline-*`` scenarios).
    duration : float
        Simulated time, s.
    seed : int
        Seed of the measurement noise.
    config : Config, preset name or TOML path
    **kwargs
        Passed on to :func:`simulate` (``plant``, ``engine``, ``progress``, ...).

    Returns
    -------
    SimulationResult
        As :func:`simulate`; ``result.scenario`` is ``name``.
    """
    sc = lookup(name)
    return simulate(
        config,
        sc.controller if controller is None else controller,
        duration,
        sc.perturbations,
        seed,
        scenario=name,
        **kwargs,
    )
