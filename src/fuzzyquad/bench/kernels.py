"""The loop's compiled kernels timed one by one, and the floor of a MuJoCo-plant loop.

The wrappers below call the kernels over arrays of states, as the compiled loop does.
They are cached on disk like every kernel of the package (this subpackage is one of
:data:`fuzzyquad._code.KERNEL_LAYERS`, so an edit of a kernel they call starts a fresh
cache folder and they time the kernels as they are).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .._jit import njit
from ..control.backstepping import control_k, ctrl_work
from ..control.fuzzy import fuzzy_gains_k
from ..model.dynamics import (
    KNOWN_NOTHING,
    KNOWN_POSITION,
    dyn_work,
    forward_dynamics_k,
    impact_k,
    reduced_dynamics_k,
)
from ..model.layout import FIRST_ANGLE_Q, N_LEGS, N_LINKS, N_MOTORS, N_Q
from ..sim.sensing import sense_k
from .timing import interleaved, median, spread

__all__ = ["walk_states", "bench_kernels", "mujoco_steps", "bench_mujoco_floor"]

#: ``KNOWN_POSITION`` evaluations after each full one in the benchmark: the difference
#: it is measured by is then this many evaluations long, well above the timing noise.
KNOWN_POSITION_REPEATS = 8


@njit(error_model="numpy")
def _states_reduced(plant, q, qd, v, stance, external, qdd, forces, dyn_ws):
    """The reduced dynamics at each state (the loop's stages, contact forces computed)."""
    total = 0.0  # returned, so that no call can be left out as unused
    for k in range(q.shape[0]):
        reduced_dynamics_k(
            plant, q[k], qd[k], v[k], stance[k], external, qdd, forces, True, KNOWN_NOTHING, dyn_ws
        )
        total += qdd[0]
    return total


@njit(error_model="numpy")
def _states_reduced_then_rates(plant, q, qd, v, stance, external, qdd, forces, dyn_ws, repeats):
    """Each state: a full evaluation, then ``repeats`` at the same angles with
    ``KNOWN_POSITION`` (the step's third stage after its second)."""
    total = 0.0
    for k in range(q.shape[0]):
        reduced_dynamics_k(
            plant, q[k], qd[k], v[k], stance[k], external, qdd, forces, True, KNOWN_NOTHING, dyn_ws
        )
        for _ in range(repeats):
            reduced_dynamics_k(
                plant,
                q[k],
                qd[k],
                v[k],
                stance[k],
                external,
                qdd,
                forces,
                True,
                KNOWN_POSITION,
                dyn_ws,
            )
            total += qdd[0]
    return total


@njit(error_model="numpy")
def _states_kkt(plant, q, qd, v, stance, external, footholds, qdd, forces):
    """The full KKT system at each state (Baumgarte terms on)."""
    total = 0.0
    for k in range(q.shape[0]):
        forward_dynamics_k(
            plant, q[k], qd[k], v[k], stance[k], external, footholds[k], 20.0, 100.0, qdd, forces
        )
        total += qdd[0]
    return total


@njit(error_model="numpy")
def _states_impact(plant, q, qd, stance, qd_plus, impulses):
    """The plastic impact map at each state onto the feet of ``stance``."""
    total = 0.0
    for k in range(q.shape[0]):
        impact_k(plant, q[k], qd[k], stance, qd_plus, impulses)
        total += qd_plus[0]
    return total


@njit(error_model="numpy")
def _states_control(
    nominal,
    ctrl,
    fuzzy,
    q,
    qd,
    stance,
    theta_d,
    theta_d_dot,
    theta_d_ddot,
    voltages,
    k1,
    k2,
    planned_forces,
    ctrl_ws,
    model_ws,
):
    """The whole control step at each state."""
    total = 0.0
    for k in range(q.shape[0]):
        control_k(
            nominal,
            ctrl,
            fuzzy,
            q[k],
            qd[k],
            stance[k],
            theta_d[k],
            theta_d_dot[k],
            theta_d_ddot[k],
            voltages,
            k1,
            k2,
            planned_forces,
            False,
            ctrl_ws,
            model_ws,
        )
        total += voltages[0]
    return total


@njit(error_model="numpy")
def _states_fuzzy(fuzzy, e, edot, k1, k2):
    """The bank of fuzzy systems at each tracking error."""
    total = 0.0
    for k in range(e.shape[0]):
        fuzzy_gains_k(fuzzy, e[k], edot[k], k1, k2)
        total += k1[0]
    return total


@njit(error_model="numpy")
def _states_sensing(sensors, noise, state, q, qd, measured, estimated):
    """The sensing stage at each state, one sample after another (its memory carried)."""
    total = 0.0
    for k in range(q.shape[0]):
        for i in range(N_Q):  # the loop's state is the plant's: no copy there
            state.q[i] = q[k, i]
            state.qd[i] = qd[k, i]
        sense_k(sensors, noise, k, state, measured, estimated)
        total += estimated[0]
    return total


def _sensing_call(result, calls: int) -> Callable[[], object]:
    """The ``rated`` preset's sensing (encoders, differences, IMU, latency, the Kalman
    filter) over the walk's states, its memory restarted at each call."""
    from ..config import load_config
    from ..control.gait import PS_SIZE
    from ..sim.loop import run_state
    from ..sim.sensing import NOISE_COLUMNS, sensor_arrays

    cfg = load_config("rated")
    states = walk_states(result, calls)
    q, qd = states["q"], states["qd"]
    sensors = sensor_arrays(cfg, cfg.robot.motors.gear_ratio, (1e-3, 1e-2))
    noise = np.random.default_rng(0).standard_normal((calls, NOISE_COLUMNS)) * 1e-3
    measured, estimated = np.empty(2 * N_LINKS), np.empty(2 * N_LINKS)
    state = run_state(q[0], np.zeros((N_LEGS, 2)), np.zeros(PS_SIZE), 1)

    def call() -> float:
        state.sense_count = 0
        return _states_sensing(sensors, noise, state, q, qd, measured, estimated)

    return call


def walk_states(result, calls: int) -> dict[str, np.ndarray]:
    """``calls`` samples of a walk, evenly spread: the states the kernels see in a run.

    A walk of fewer samples is cycled through. The desired accelerations are the
    numerical derivative of the recorded desired rates.
    """
    n = result.t.size
    index = np.linspace(0, n - 1, min(calls, n)).round().astype(int)
    if index.size < calls:
        index = np.resize(index, calls)
    dt = result.meta["sample_time"]
    theta_d_ddot = (
        np.gradient(result.theta_desired_dot, dt, axis=0)
        if n > 1
        else np.zeros_like(result.theta_desired_dot)
    )
    angles = result.q[index, FIRST_ANGLE_Q:]
    rates = result.qd[index, FIRST_ANGLE_Q:]
    c = np.ascontiguousarray
    return {
        "q": c(result.q[index]),
        "qd": c(result.qd[index]),
        "v": c(result.voltages[index]),
        "stance": c(result.stance[index]),
        "th_d": c(result.theta_desired[index]),
        "thd_d": c(result.theta_desired_dot[index]),
        "thdd_d": c(theta_d_ddot[index]),
        "e": c(angles - result.theta_desired[index]),
        "edot": c(rates - result.theta_desired_dot[index]),
    }


class _ControlStep:
    """The controller step over a set of states, with its own outputs and scratch."""

    def __init__(self, controller, states: dict[str, np.ndarray]) -> None:
        self.controller = controller
        self.states = states
        self.voltages = np.empty(N_MOTORS)
        self.k1, self.k2 = np.empty(N_LINKS), np.empty(N_LINKS)
        self.planned_forces = np.empty((N_LEGS, 2))
        self.ctrl_ws, self.model_ws = ctrl_work(), dyn_work()

    def __call__(self) -> float:
        states = self.states
        return _states_control(
            self.controller.robot.arrays,
            self.controller.arrays,
            self.controller.fuzzy.arrays,
            states["q"],
            states["qd"],
            states["stance"],
            states["th_d"],
            states["thd_d"],
            states["thdd_d"],
            self.voltages,
            self.k1,
            self.k2,
            self.planned_forces,
            self.ctrl_ws,
            self.model_ws,
        )


def bench_kernels(result, robot, controller, calls: int, repeats: int) -> dict:
    """Microseconds per call of the loop's kernels over ``calls`` states of ``result``.

    Parameters
    ----------
    result : SimulationResult
        A walk whose states the kernels are timed at (:func:`walk_states`).
    robot : Robot
        The plant of the dynamics and the impact map.
    controller : Controller
        The controller of the control step and the fuzzy bank.
    calls, repeats : int
        States per run; interleaved runs of each kernel (medians).

    Returns
    -------
    dict
        ``dynamics_us``: the constrained forward dynamics the stages of the loop's step
        call (reduced coordinates, contact forces computed), with each state's own
        stance; ``dynamics_known_position_us``: the same after an evaluation at the same
        angles (``KNOWN_POSITION``, the step's third stage), timed as a full evaluation
        and :data:`KNOWN_POSITION_REPEATS` of these at each state (``dynamics_pair_us``
        in the spreads), less ``dynamics_us``, over that count; ``dynamics_kkt_us``: the
        same by the full KKT system; ``impact_us``: the plastic impact map onto four
        feet; ``controller_step_us``: the whole control step (fuzzy bank, backstepping,
        inverse dynamics, internal-force QP); ``fuzzy_us``: the bank of fuzzy systems;
        ``sensing_us``: the sensing stage of the ``rated`` preset (encoders, backward
        differences, IMU, a sample of latency, the Kalman filter per joint);
        ``kernel_spread_us``: each one's spread over the runs; ``four_feet_fraction``:
        the share of the states with every foot down.
    """
    from .. import model

    states = walk_states(result, calls)
    plant = robot.arrays
    footholds = np.ascontiguousarray(
        np.stack([model.foot_positions(robot, q) for q in states["q"]])
    )
    external = np.zeros(N_Q)
    qdd, forces = np.empty(N_Q), np.empty((N_LEGS, 2))
    qd_plus, impulses = np.empty(N_Q), np.empty((N_LEGS, 2))
    k1, k2 = np.empty(N_LINKS), np.empty(N_LINKS)
    dyn_ws = dyn_work()
    all_feet = np.ones(N_LEGS, dtype=np.bool_)
    q, qd, v, stance = states["q"], states["qd"], states["v"], states["stance"]
    functions: dict[str, Callable[[], object]] = {
        "dynamics_us": lambda: _states_reduced(
            plant, q, qd, v, stance, external, qdd, forces, dyn_ws
        ),
        "dynamics_pair_us": lambda: _states_reduced_then_rates(
            plant, q, qd, v, stance, external, qdd, forces, dyn_ws, KNOWN_POSITION_REPEATS
        ),
        "dynamics_kkt_us": lambda: _states_kkt(
            plant, q, qd, v, stance, external, footholds, qdd, forces
        ),
        "impact_us": lambda: _states_impact(plant, q, qd, all_feet, qd_plus, impulses),
        "controller_step_us": _ControlStep(controller, states),
        "fuzzy_us": lambda: _states_fuzzy(
            controller.fuzzy.arrays, states["e"], states["edot"], k1, k2
        ),
        "sensing_us": _sensing_call(result, calls),
    }
    for function in functions.values():
        function()  # compile the wrapper, load the kernels
    times = interleaved(functions, repeats)
    out: dict = {name: median(seconds) / calls * 1e6 for name, seconds in times.items()}
    out["kernel_spread_us"] = {
        name: {
            key: value / calls * 1e6 if key != "n" else value
            for key, value in spread(seconds).items()
        }
        for name, seconds in times.items()
    }
    out["dynamics_known_position_us"] = (
        out.pop("dynamics_pair_us") - out["dynamics_us"]
    ) / KNOWN_POSITION_REPEATS
    out["four_feet_fraction"] = float(np.mean(stance.all(axis=1)))
    return out


def mujoco_steps(result, robot, calls: int):
    """A callable that runs ``mj_step`` from ``calls`` states of the walk ``result``.

    The exported MJCF with the ``engine="mujoco"`` options (1 ms steps, elliptic cones);
    each state with its voltages written to ``ctrl`` and the state written back as a loop
    would, from Python as a user would call it. Called once before it is returned.
    """
    import mujoco

    from ..model.export import export_coordinates, to_mjcf
    from ..sim.mujoco_engine import MujocoOptions

    options = MujocoOptions()
    mj_model = mujoco.MjModel.from_xml_string(
        to_mjcf(
            robot,
            foot_radius=options.foot_radius,
            timestep=options.timestep,
            integrator=options.integrator,
            cone=options.cone,
            impratio=options.impratio,
            solref=options.solref,
        )
    )
    data = mujoco.MjData(mj_model)
    states = walk_states(result, calls)
    to_export = export_coordinates()
    lift = np.zeros(N_Q)
    lift[1] = options.foot_radius  # the model's feet are the spheres' lowest points
    qpos = np.ascontiguousarray(states["q"] @ to_export.T + lift)
    qvel = np.ascontiguousarray(states["qd"] @ to_export.T)
    voltages = states["v"]

    def steps():
        for k in range(calls):
            data.qpos[:] = qpos[k]
            data.qvel[:] = qvel[k]
            data.ctrl[:] = voltages[k]
            mujoco.mj_step(mj_model, data)

    steps()
    return steps


def bench_mujoco_floor(cfg, result, duration: float, calls: int, repeats: int) -> dict:
    """The floor of any MuJoCo-as-plant loop of this controller, and the native walk over it.

    Each round times the native walk of ``duration`` s (``simulate``, as ``walk_rtf``),
    ``mj_step`` from ``calls`` states of the walk (:func:`mujoco_steps`) and the controller
    step from the same states, one after the other, so that a slow phase of the machine
    hits all three.

    Returns
    -------
    dict
        ``mujoco_step_us`` and ``floor_controller_us``: the medians per call;
        ``mujoco_floor_rtf``: ``1 ms / (mj_step + controller step)``, what a 1 kHz loop
        of this controller on MuJoCo could reach without any of the verdict bookkeeping
        of the ``engine="mujoco"`` path; ``speedup_vs_mujoco_floor``: the median over
        the rounds of the native walk's real-time factor over that round's floor (each
        round's in ``speedup_vs_mujoco_floor_per_round``); ``floor_walk_rtf``: the
        native walk's real-time factor in these rounds.
    """
    from ..sim import simulate
    from ..sim.driver import resolve_controller
    from .walks import require_ok

    steps = mujoco_steps(result, cfg.robot, calls)
    control = _ControlStep(resolve_controller("fuzzy", cfg), walk_states(result, calls))

    def walk():
        require_ok(simulate(cfg, "fuzzy", duration))

    control()
    times = interleaved({"walk": walk, "mj_step": steps, "control": control}, repeats)
    sample_us = 1e3  # a control sample of 1 ms (the floor is that of a 1 kHz loop)
    per_round = [
        (duration / walk_s) / (sample_us / ((step_s + control_s) / calls * 1e6))
        for walk_s, step_s, control_s in zip(times["walk"], times["mj_step"], times["control"])
    ]
    step_us = median(times["mj_step"]) / calls * 1e6
    control_us = median(times["control"]) / calls * 1e6
    return {
        "mujoco_step_us": step_us,
        "floor_controller_us": control_us,
        "mujoco_floor_rtf": sample_us / (step_us + control_us),
        "speedup_vs_mujoco_floor": median(per_round),
        "speedup_vs_mujoco_floor_per_round": per_round,
        "floor_walk_rtf": duration / median(times["walk"]),
    }
