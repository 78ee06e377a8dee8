"""The compiled closed loop: one control sample after another, with contacts and impacts.

The plant (true parameters) runs under a controller (nominal parameters) sampled at
``control.sample_time`` with a zero-order hold. Between samples the constrained
dynamics of the stance feet are integrated by a fourth-order Runge-Kutta-Nystrom method
(:func:`rkn4_step_k`, ``simulation.substeps`` steps per sample), each step followed by a
projection onto the contact constraints (positions by Gauss-Newton, velocities by the
plastic projection). Touchdowns are located inside the step (:func:`locate_touchdown_k`:
the Illinois method on the step fraction, the swing foot's height bracketed to 1e-13 s),
followed by the plastic impact (eq 9) with every foot down; lift-offs happen at the
sample where the support phase ends.
The verdict rules are stated in :mod:`fuzzyquad.sim.status` and applied here.

Names of the kernels' arguments (one meaning each, here and in the driver):

============  ==========================================================================
``plant``     ModelArrays of the true robot (:mod:`fuzzyquad.model.layout`)
``nominal``   ModelArrays of the controller's model
``gait``      GaitArrays of the planner (:mod:`fuzzyquad.control.gait`)
``ctrl``      ControlArrays of the controller (:mod:`fuzzyquad.control.backstepping`)
``fuzzy``     FuzzyArrays of the gain scheduler (:mod:`fuzzyquad.control.fuzzy`)
``limits``    :class:`Limits`: sample time, substeps, failure criteria
``state``     :class:`RunState`: everything carried from one sample to the next
``stance``    (4,) bool, the feet on the ground (apart: records hold no bool arrays)
``out``       :class:`Output`: the time series, one row per sample
``events``    :class:`Events`: the event buffer and the counters
``dyn_ws``    DynWork, scratch of the plant's dynamics
``ctrl_ws``   CtrlWork, scratch of the controller
``sim_ws``    :class:`SimWork`, scratch of this module
============  ==========================================================================

The thin steps are compiled with ``inline="always"``: numba inlines them into their
caller instead of compiling each as a function of its own. Every compiled function
links, optimizes and emits again all that it calls, so each level fewer in the call
chain shortens the first compilation (the results are the same bit for bit).

Record fields go to other kernels as views (``sim_ws.d[:]``, plain C-order arrays):
numba types a record's field by its shape, and would compile a kernel once for each
shape and once more for the plain arrays Python passes.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .._jit import njit
from .._linalg import chol_solve, cholesky, gram
from .._records import as_record
from ..config import MAX_WINDOW_SAMPLES
from ..control.backstepping import (
    CTRL_LIMITED,
    CTRL_QP_FAILED,
    CTRL_RELAXED,
    CTRL_SINGULAR,
    control_k,
    reconstruct_base_k,
)
from ..control.gait import (
    PHASE_SUPPORT,
    PHASE_SWING,
    PS_KIND,
    PS_LEG,
    PS_T0,
    desired_k,
    start_support_k,
    start_swing_k,
)
from ..model.dynamics import (
    KNOWN_DIRECTIONS,
    KNOWN_MODEL,
    KNOWN_NOTHING,
    KNOWN_POSITION,
    STATUS_INCONSISTENT,
    STATUS_NOT_SPD,
    STATUS_OK,
    STATUS_RANK_DEFICIENT,
    forward_dynamics_k,
    impact_k,
    project_sliding_k,
    reduced_dynamics_k,
    sliding_dynamics_k,
)
from ..model.kinematics import (
    directions_k,
    point_jacobian_k,
    point_k,
    point_velocity_k,
    rotated_directions_k,
)
from ..model.layout import (
    BODY_Q,
    FIRST_ANGLE_Q,
    FOOT,
    FRONT_HIP,
    KNEE,
    N_LEGS,
    N_LINKS,
    N_MOTORS,
    N_Q,
)
from .sensing import MAX_SECTIONS, N_CHANNELS, RING, sense_k
from .status import (
    EV_ACTUATOR_LIMITED,
    EV_CONTACTS_SINGULAR,
    EV_CONTROL_SINGULAR,
    EV_FAILURE,
    EV_FRICTION,
    EV_IMPULSE_FRICTION,
    EV_INCONSISTENT,
    EV_JAM,
    EV_LIFTOFF,
    EV_PULL,
    EV_PULL_IMPULSE,
    EV_QP,
    EV_RELAND,
    EV_RELAX_FAILED,
    EV_RELAXED,
    EV_RELEASE,
    EV_SLIDE,
    EV_STICK,
    EV_TOUCHDOWN,
    FLAG_CONE,
    FLAG_PULL,
    MERGE_COUNT,
    MERGE_MAX,
    MERGE_MIN,
    N_SLOTS,
    NO_LEG,
    SLOT_CONE,
    SLOT_LIMITED,
    SLOT_PULL,
    SLOT_QP,
    SLOT_RELAX_FAILED,
    SLOT_RELAXED,
    SLOT_SINGULAR,
    ST_CONTROL,
    ST_DIVERGED,
    ST_FELL,
    ST_INCONSISTENT,
    ST_LIFTED,
    ST_OK,
    ST_SLIPPED,
    ST_TRACKING,
    ST_UNREACHABLE,
    add_event_k,
    codes,
    run_event_k,
    window_push_k,
)

__all__ = [
    "Limits",
    "Output",
    "Events",
    "RunState",
    "SimWork",
    "run_segment_k",
    "locate_touchdown_k",
    "TOUCHDOWN_TOLERANCE",
    "WINDOW_CAPACITY",
    "EVENT_CAPACITY",
]

#: Most samples a sliding window can hold (the ring buffers have a fixed size so that
#: every run shares one compiled loop).
WINDOW_CAPACITY = MAX_WINDOW_SAMPLES
#: Events an :class:`Events` buffer holds at least. The capacity is part of the buffer's
#: dtype, and so of the compiled loop's type: every buffer up to this size gets this size,
#: so that simulations and stride maps share one compilation of the loop.
EVENT_CAPACITY = 100_000
#: Rows of the sliding windows: the four feet, then the controller.
CONTROL_ROW = np.int64(N_LEGS)


class Limits(NamedTuple):
    """Sample time, integration and failure criteria of a run (a record)."""

    dt: float
    substeps: int
    tracking_bound: float
    fall_height: float
    max_rate: float
    mu: float  # the plant's friction coefficient (checks)
    arm_height: float  # a swing foot must rise above this before a touchdown counts
    apex_time: float  # ... or the swing must have lasted this long
    n_window: int  # samples in the sliding window
    n_allowed: int  # violating samples allowed in a window
    impulse_time: float  # s: the pulling impulse allowed is the weight share times this
    strict_controller: bool  # the controller's fallbacks count in the window (control_failed)
    strict_contacts: bool  # bilateral ground, the window rules on pull and cone (no release)
    slip_distance: float  # m: a stance foot's slip beyond this in one stance is slipped
    contact_feedback: bool  # the controller is told which planned stance feet touch
    pitch_bound: float  # rad: the body pitched beyond this is fell
    planner_estimate: bool  # support phases start from the estimated hip state


class Output(NamedTuple):
    """The time series, one row per control sample (a tuple: its shapes vary by run)."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    theta_d: np.ndarray
    theta_d_dot: np.ndarray
    voltages: np.ndarray
    k1: np.ndarray
    k2: np.ndarray
    forces: np.ndarray
    stance: np.ndarray
    accelerations: np.ndarray  # (rows, 11) at the sample's start, with its forces
    measured: np.ndarray  # (rows, 18) the measurement the estimator read: angles, rates
    estimated: np.ndarray  # (rows, 18) what the controller read


def empty_output(rows: int) -> Output:
    """An :class:`Output` of ``rows`` zeroed rows, for the loop to fill."""
    return Output(
        t=np.zeros(rows),
        q=np.zeros((rows, N_Q)),
        qd=np.zeros((rows, N_Q)),
        theta_d=np.zeros((rows, N_LINKS)),
        theta_d_dot=np.zeros((rows, N_LINKS)),
        voltages=np.zeros((rows, N_MOTORS)),
        k1=np.zeros((rows, N_LINKS)),
        k2=np.zeros((rows, N_LINKS)),
        forces=np.zeros((rows, N_LEGS, 2)),
        stance=np.zeros((rows, N_LEGS), dtype=np.bool_),
        accelerations=np.zeros((rows, N_Q)),
        measured=np.zeros((rows, N_CHANNELS)),
        estimated=np.zeros((rows, N_CHANNELS)),
    )


class Events(NamedTuple):
    """The event buffer and the loop's counters (a record: it is passed at every sample)."""

    t: np.ndarray
    kind: np.ndarray
    leg: np.ndarray
    val: np.ndarray
    counters: np.ndarray  # [events added (also past the buffer's end), rows recorded]


class RunState(NamedTuple):
    """Everything the loop carries from one sample (and segment) to the next (a record)."""

    q: np.ndarray  # (11,) plant state
    qd: np.ndarray
    footholds: np.ndarray  # (4, 2) ground points of the feet
    plan: np.ndarray  # (PS_SIZE,) the planner's phase state (fuzzyquad.control.gait)
    armed: int  # the swing foot has risen: a touchdown may count
    window_flags: np.ndarray  # (5, WINDOW_CAPACITY) int8 flags, rows: feet A..D, controller
    window_counts: np.ndarray  # (5, 3) samples in the window with a pull, a cone, any flag
    open_event: np.ndarray  # (N_SLOTS,) 1 + index of the open run event of each slot, or 0
    impact_failure: int  # a status code set by a touchdown whose impulses fail
    impact_failure_leg: int
    stop_leg: int  # end the run just after this leg's next touchdown (-1: never)
    stopped: int  # 1 once it has landed: the state is the one just after the impact
    touchdown_time: float  # of the last touchdown
    # the plant's contacts (fuzzyquad.sim.loop: CONTACT_FREE, CONTACT_STICK, CONTACT_SLIDE);
    # with strict contacts they are the planner's stance
    contact: np.ndarray  # (4,) int
    slide: np.ndarray  # (4,) a sliding foot's F_t / F_n (mu times the friction's sign), else 0
    slip: np.ndarray  # (4,) m, the slides of the current stance that have ended, summed
    contact_since: np.ndarray  # (4,) s, when each foot last came onto the ground
    # the sensing stage's memory (fuzzyquad.sim.sensing); a count of 0 starts it afresh
    sense_count: int  # samples measured
    sense_prev: np.ndarray  # (9,) the last measured angles (backward differences)
    sense_ring: np.ndarray  # (RING, 18) the last measurements (latency)
    sense_filter: np.ndarray  # (18, MAX_SECTIONS, 2) the low-pass sections' states
    sense_kalman: np.ndarray  # (9, 3) each link's Kalman state: angle, rate, acceleration
    hip_estimate: np.ndarray  # (3,) the controller's estimate of x_h, its rate, and its time


#: ``RunState.contact``: a foot off the ground (a swing, or released), held at its foothold,
#: or sliding along the ground with Coulomb friction.
CONTACT_FREE, CONTACT_STICK, CONTACT_SLIDE = codes(3)
#: Witnesses of a contact event within a step: none, a foot in contact whose normal force
#: reaches zero, a sticking foot whose |F_t| reaches mu F_n, a sliding foot whose velocity
#: reaches zero, a released foot that reaches the ground.
W_NONE, W_RELEASE, W_CONE, W_STICK, W_LAND = codes(5)
#: Contact switches (and touchdowns) a substep may take; the last step is then taken as is.
MAX_SWITCHES = 8

#: ``SimWork.dirs_of``: whose link directions ``SimWork.d``, ``dp`` hold.
DIRS_UNKNOWN, DIRS_STATE, DIRS_NEW = codes(3)
#: ``SimWork.model_of``: whether the plant's ``DynWork`` holds its model at the state.
MODEL_UNKNOWN, MODEL_STATE = codes(2)


class SimWork(NamedTuple):
    """Scratch arrays of this module, allocated once per run (a record)."""

    d: np.ndarray
    dp: np.ndarray
    p: np.ndarray
    J: np.ndarray
    phi: np.ndarray
    JJ: np.ndarray
    L: np.ndarray
    q_new: np.ndarray
    qd_new: np.ndarray
    qd_plus: np.ndarray
    impulses: np.ndarray
    stage: np.ndarray  # (12, 11) the step's stages: accelerations, then states
    stage_d: np.ndarray  # (9, 2) link directions of the step's start, and their derivatives
    stage_dp: np.ndarray
    stage_delta: np.ndarray  # (9,) a stage's angles less the start's
    stage_forces: np.ndarray  # (4, 4, 2) contact forces of the step's stages
    forces0: np.ndarray  # (4, 2) contact forces at the start of the sample
    qdd0: np.ndarray  # (11,) accelerations at the start of the sample
    step_fn_min: np.ndarray  # (4,) per foot over the stages of one step
    step_ratio_max: np.ndarray
    sample_fn_min: np.ndarray  # (4,) per foot over the accepted steps of a sample
    sample_ratio_max: np.ndarray
    theta_d: np.ndarray  # (9,) the plan at the sample
    theta_d_dot: np.ndarray
    theta_d_ddot: np.ndarray
    ik_tmp: np.ndarray  # (3, 2)
    theta_meas: np.ndarray  # (9,) the controller's angles and rates (the estimate)
    theta_dot_meas: np.ndarray
    measured: np.ndarray  # (18,) the sample's measurement (fuzzyquad.sim.sensing)
    estimated: np.ndarray  # (18,) and its estimate
    q_meas: np.ndarray  # (11,) the controller's state estimate
    qd_meas: np.ndarray
    voltages: np.ndarray  # (8,)
    k1: np.ndarray  # (9,)
    k2: np.ndarray
    planned_forces: np.ndarray  # (4, 2)
    # what d, dp hold the link directions of: DIRS_UNKNOWN, DIRS_STATE (state.q) or DIRS_NEW
    # (q_new). The directions of the state after a sample are needed five times (swing-foot
    # height, projection, motion check, the next step's first stage): computed once.
    dirs_of: int
    # 1 when the plant's model is the controller's (ModelArrays equal field by field; set by
    # whoever runs the loop, 0 by default): without measurement noise the controller's M,
    # h, N, qdd_p, J are then the plant's at the sample's start (none depends on the base
    # position or velocity, the only part of the state the controller estimates)
    share_model: int
    # MODEL_STATE when the plant's DynWork holds them (the controller left them there)
    model_of: int
    # samples whose first stage (of the first substep) took the controller's model (a
    # count, for the tests)
    shared_stages: int
    # steps taken to locate touchdowns within a step (a count, for the tests)
    touchdown_steps: int
    slide: np.ndarray  # (4,) state.slide of the feet in contact now (the dynamics' input)
    n_sliding: int  # feet sliding now: the dynamics is the sliding one when above 0
    witness_qdd: np.ndarray  # (11,) scratch of a witness evaluation
    witness_forces: np.ndarray  # (4, 2)
    contact_normal: np.ndarray  # (4,) the contact verdict's inputs
    contact_ratio: np.ndarray
    contact_drift: np.ndarray
    switches: int  # contact mode switches (releases, slides, sticks, relandings; for tests)


def run_state(q0, footholds, plan, n_window: int, qd0=None, stop_leg: int = -1) -> np.record:
    """A fresh :class:`RunState` record (at rest unless ``qd0`` is given)."""
    if not 1 <= n_window <= WINDOW_CAPACITY:
        raise ValueError(f"n_window: expected 1..{WINDOW_CAPACITY}, got {n_window}")
    return as_record(
        RunState(
            q=np.array(q0, dtype=float),
            qd=np.zeros(N_Q) if qd0 is None else np.array(qd0, dtype=float),
            footholds=np.array(footholds, dtype=float),
            plan=np.array(plan, dtype=float),
            armed=0,
            window_flags=np.zeros((N_LEGS + 1, WINDOW_CAPACITY), dtype=np.int8),
            window_counts=np.zeros((N_LEGS + 1, 3), dtype=np.int64),
            open_event=np.zeros(N_SLOTS, dtype=np.int64),
            impact_failure=0,
            impact_failure_leg=-1,
            stop_leg=stop_leg,
            stopped=0,
            touchdown_time=np.nan,
            contact=np.full(N_LEGS, CONTACT_STICK, dtype=np.int64),
            slide=np.zeros(N_LEGS),
            slip=np.zeros(N_LEGS),
            contact_since=np.zeros(N_LEGS),
            sense_count=0,
            sense_prev=np.zeros(N_LINKS),
            sense_ring=np.zeros((RING, N_CHANNELS)),
            sense_filter=np.zeros((N_CHANNELS, MAX_SECTIONS, 2)),
            sense_kalman=np.zeros((N_LINKS, 3)),
            hip_estimate=np.zeros(3),
        ),
        readonly=False,
    )


def sim_work() -> np.record:
    """A fresh :class:`SimWork` record."""
    e = np.empty
    return as_record(
        SimWork(
            d=e((N_LINKS, 2)),
            dp=e((N_LINKS, 2)),
            p=e(2),
            J=e((2 * N_LEGS, N_Q)),
            phi=e((2 * N_LEGS, 1)),
            JJ=e((2 * N_LEGS, 2 * N_LEGS)),
            L=e((2 * N_LEGS, 2 * N_LEGS)),
            q_new=e(N_Q),
            qd_new=e(N_Q),
            qd_plus=e(N_Q),
            impulses=e((N_LEGS, 2)),
            stage=e((12, N_Q)),
            stage_d=e((N_LINKS, 2)),
            stage_dp=e((N_LINKS, 2)),
            stage_delta=e(N_LINKS),
            stage_forces=e((4, N_LEGS, 2)),
            forces0=e((N_LEGS, 2)),
            qdd0=e(N_Q),
            step_fn_min=e(N_LEGS),
            step_ratio_max=e(N_LEGS),
            sample_fn_min=e(N_LEGS),
            sample_ratio_max=e(N_LEGS),
            theta_d=e(N_LINKS),
            theta_d_dot=e(N_LINKS),
            theta_d_ddot=e(N_LINKS),
            ik_tmp=e((3, 2)),
            theta_meas=e(N_LINKS),
            theta_dot_meas=e(N_LINKS),
            measured=e(N_CHANNELS),
            estimated=e(N_CHANNELS),
            q_meas=e(N_Q),
            qd_meas=e(N_Q),
            voltages=e(N_MOTORS),
            k1=e(N_LINKS),
            k2=e(N_LINKS),
            planned_forces=e((N_LEGS, 2)),
            dirs_of=DIRS_UNKNOWN,
            share_model=0,
            model_of=MODEL_UNKNOWN,
            shared_stages=0,
            touchdown_steps=0,
            slide=np.zeros(N_LEGS),
            n_sliding=0,
            witness_qdd=e(N_Q),
            witness_forces=e((N_LEGS, 2)),
            contact_normal=e(N_LEGS),
            contact_ratio=e(N_LEGS),
            contact_drift=e(N_LEGS),
            switches=0,
        ),
        readonly=False,
    )


def events_buffer(capacity: int = EVENT_CAPACITY) -> np.record:
    """A fresh :class:`Events` record for ``max(capacity, EVENT_CAPACITY)`` events (zeros).

    The fields and dtypes of ``as_record(Events(...))``, allocated as zeros directly (3 MB
    for 100 000 events, which ``as_record`` would fill by copying arrays of zeros). Only
    the entries below ``counters[0]`` are ever read, so a buffer can be reused by
    resetting its counters. A larger capacity compiles the loop once more for its type.
    """
    capacity = max(int(capacity), EVENT_CAPACITY)
    fields = [("t", np.float64), ("kind", np.int64), ("leg", np.int64), ("val", np.float64)]
    dtype = np.dtype(
        [(name, dt, (capacity,)) for name, dt in fields] + [("counters", np.int64, (2,))]
    )
    assert dtype.names == Events._fields
    return np.zeros(1, dtype=dtype).view(np.recarray)[0]


# ----------------------------------------------------------------------------- integration
@njit(error_model="numpy")
def _copy_k(source, target):
    """``target[:] = source`` for vectors, element by element: numba's slice assignment
    from an array brings in its shape-mismatch message (string formatting), about a
    tenth of the first compilation of the loop."""
    for i in range(source.shape[0]):
        target[i] = source[i]


@njit(error_model="numpy")
def _copy_directions_k(d, dp, d_to, dp_to):
    """Link directions (9, 2) and their derivatives into another scratch's, element by
    element (as :func:`_copy_k`)."""
    for j in range(N_LINKS):
        d_to[j, 0] = d[j, 0]
        d_to[j, 1] = d[j, 1]
        dp_to[j, 0] = dp[j, 0]
        dp_to[j, 1] = dp[j, 1]


@njit(error_model="numpy")
def _fill_k(target, value):
    """``target[:] = value`` for a vector, element by element (as :func:`_copy_k`)."""
    for i in range(target.shape[0]):
        target[i] = value


@njit(error_model="numpy")
def project_k(plant, state, stance, sim_ws):
    """Put the stance feet back on their footholds (positions) and at rest (velocities).

    Positions: Gauss-Newton steps ``dq = -J^T (J J^T)^-1 phi`` until the residual is below
    1e-14 m (usually none is needed: the step keeps the feet within ~1e-15 m over a sample).
    Velocities: when a stance foot moves faster than 1e-12 m/s, the plastic projection
    (the impact map onto the same feet), which takes out the constraint-violating part in
    the inertia metric.

    Takes the whole ``state`` (its ``q``, ``qd``, ``footholds``): the driver's call before
    the first sample and the loop's then share one compiled specialization.
    """
    q, qd, footholds = state.q[:], state.qd[:], state.footholds[:]
    nc = np.int64(0)  # not a literal: one specialization of the callee (sim/status.py: codes)
    for m in range(N_LEGS):
        if stance[m]:
            nc += 2
    if nc == 0:
        return STATUS_OK
    d, dp, J, phi = sim_ws.d[:], sim_ws.dp[:], sim_ws.J[:], sim_ws.phi[:]
    JJ, L, p = sim_ws.JJ[:], sim_ws.L[:], sim_ws.p[:]
    for _ in range(3):
        if sim_ws.dirs_of != DIRS_STATE:
            directions_k(plant, q, d, dp)
            sim_ws.dirs_of = DIRS_STATE
        r = np.int64(0)
        worst = 0.0
        for m in range(N_LEGS):
            if stance[m]:
                point_k(plant, FOOT[m], q, d, p)
                phi[r, 0] = p[0] - footholds[m, 0]
                phi[r + 1, 0] = p[1] - footholds[m, 1]
                worst = max(worst, abs(phi[r, 0]), abs(phi[r + 1, 0]))
                r += 2
        if worst < 1e-14:
            break
        r = np.int64(0)
        for m in range(N_LEGS):
            if stance[m]:
                point_jacobian_k(plant, FOOT[m], dp, J, r)
                r += 2
        gram(J, nc, N_Q, JJ)
        if not cholesky(JJ, nc, L, 1e-12):
            return STATUS_RANK_DEFICIENT  # a straight stance leg: reported as an event
        chol_solve(L, nc, phi, np.int64(1))
        for k in range(N_Q):
            s = 0.0
            for a in range(nc):
                s += J[a, k] * phi[a, 0]
            q[k] -= s
        sim_ws.dirs_of = DIRS_UNKNOWN
    # velocities: project only when the stance feet move by more than 1e-12 m/s
    if sim_ws.dirs_of != DIRS_STATE:
        directions_k(plant, q, d, dp)
        sim_ws.dirs_of = DIRS_STATE
    vmax = 0.0
    for m in range(N_LEGS):
        if stance[m]:
            point_velocity_k(plant, FOOT[m], dp, qd, p)
            vmax = max(vmax, abs(p[0]), abs(p[1]))
    if vmax < 1e-12:
        return STATUS_OK
    status = impact_k(plant, q, qd, stance, sim_ws.qd_plus[:], sim_ws.impulses[:])
    _copy_k(sim_ws.qd_plus, qd)
    return status


@njit(error_model="numpy", inline="always")
def _stage_k(plant, q, qd, v, stance, external, qdd, forces, dyn_ws, sim_ws, known):
    """One stage of the step: accelerations and contact forces, these folded into the
    step's extrema; ``known`` as in :func:`~fuzzyquad.model.dynamics.reduced_dynamics_k`.
    With a foot sliding (``sim_ws.n_sliding``), the sliding feet's dynamics instead (it
    takes nothing from ``dyn_ws``)."""
    if sim_ws.n_sliding > 0:
        status = sliding_dynamics_k(plant, q, qd, v, stance, sim_ws.slide[:], external, qdd, forces)
    else:
        status = reduced_dynamics_k(
            plant, q, qd, v, stance, external, qdd, forces, True, known, dyn_ws
        )
    for m in range(N_LEGS):
        if stance[m]:
            fn = forces[m, 1]
            sim_ws.step_fn_min[m] = min(sim_ws.step_fn_min[m], fn)
            if fn > 0.0:
                sim_ws.step_ratio_max[m] = max(sim_ws.step_ratio_max[m], abs(forces[m, 0]) / fn)
    return status


@njit(error_model="numpy", inline="always")
def _stage_directions_k(q_stage, q, dyn_ws, sim_ws):
    """The link directions of a later stage into ``dyn_ws``, turned from the first
    stage's (``sim_ws.stage_d``, ``stage_dp``) by the stage's angle increments: what the
    stage then knows (``KNOWN_DIRECTIONS``, or ``KNOWN_NOTHING`` with nothing written when
    an increment is too large for that: then they are computed)."""
    delta = sim_ws.stage_delta[:]
    for j in range(N_LINKS):
        delta[j] = q_stage[FIRST_ANGLE_Q + j] - q[FIRST_ANGLE_Q + j]
    if rotated_directions_k(
        sim_ws.stage_d[:], sim_ws.stage_dp[:], delta, dyn_ws.d[:], dyn_ws.dp[:]
    ):
        return KNOWN_DIRECTIONS
    return KNOWN_NOTHING


@njit(error_model="numpy")
def rkn4_step_k(plant, q, qd, v, stance, external, h, dyn_ws, sim_ws):
    """One fourth-order Runge-Kutta-Nystrom step of the constrained dynamics into
    ``sim_ws.q_new``, ``qd_new``.

    Nystrom's method for ``qdd = f(q, qd)`` (Kreyszig, *Advanced Engineering
    Mathematics*, Sect. 21.3; fourth order for a right-hand side that depends on the
    rates too)::

        a1 = f(q, qd)
        a2 = f(q + h/2 qd + h^2/8 a1, qd + h/2 a1)
        a3 = f(q + h/2 qd + h^2/8 a1, qd + h/2 a2)      (the positions of a2)
        a4 = f(q + h qd + h^2/2 a3, qd + h a3)
        q+ = q + h qd + h^2/6 (a1 + a2 + a3),  qd+ = qd + h/6 (a1 + 2 a2 + 2 a3 + a4)

    The classical RK4 of the first-order system takes four evaluations at four
    different positions; here the second and third share theirs, so the third reuses
    everything that depends on the angles alone (``KNOWN_POSITION``: the constraint
    basis, the foot Jacobians, the mass matrix and the Cholesky factor of the reduced
    one), about half of an evaluation. Both are fourth order; on the nominal walk the
    two are within 4e-11 rad of a 16-step reference.

    The accelerations and contact forces of the four stages are left in the rows of
    ``sim_ws.stage`` and ``sim_ws.stage_forces`` (the first: those at the start of the
    step); ``sim_ws.step_fn_min`` and ``step_ratio_max`` get the smallest normal force
    and the largest ``|F_t|/F_n`` of each stance foot over the stages. Returns the worst
    status.

    Every stage reads its state from a row of ``sim_ws.stage`` (the first one a copy of
    ``q``, ``qd``): the stages then share one compiled specialization of the dynamics.
    ``q``, ``qd`` are the run state's, whose directions ``sim_ws`` may hold.
    """
    n = N_Q
    K = sim_ws.stage[:]
    a1, a2, a3, a4 = K[0], K[1], K[2], K[3]
    q1, qd1, q2, qd2, q3, qd3, q4, qd4 = K[4], K[5], K[6], K[7], K[8], K[9], K[10], K[11]
    q_new, qd_new = sim_ws.q_new[:], sim_ws.qd_new[:]
    for m in range(N_LEGS):
        sim_ws.step_fn_min[m] = np.inf
        sim_ws.step_ratio_max[m] = 0.0
    for i in range(n):
        q1[i] = q[i]
        qd1[i] = qd[i]
    stage_forces = sim_ws.stage_forces[:]
    # the first stage is at the step's start: its directions may be known already
    known = KNOWN_NOTHING
    if sim_ws.dirs_of == DIRS_STATE:
        known = KNOWN_DIRECTIONS
        _copy_directions_k(sim_ws.d[:], sim_ws.dp[:], dyn_ws.d[:], dyn_ws.dp[:])
    if sim_ws.dirs_of == DIRS_NEW:
        sim_ws.dirs_of = DIRS_UNKNOWN  # q_new is about to change
    # ... and so may the model (the controller's, at the sample's start)
    if known == KNOWN_DIRECTIONS and sim_ws.model_of == MODEL_STATE:
        known = KNOWN_MODEL
        sim_ws.shared_stages += 1
    sim_ws.model_of = MODEL_UNKNOWN  # dyn_ws is about to change
    status = _stage_k(
        plant, q1, qd1, v, stance, external, a1, stage_forces[0], dyn_ws, sim_ws, known
    )
    # the later stages' directions turned from the first's (a sine and a cosine of each
    # angle were about a fifth of a stage)
    _copy_directions_k(dyn_ws.d[:], dyn_ws.dp[:], sim_ws.stage_d[:], sim_ws.stage_dp[:])
    for i in range(n):
        q2[i] = q[i] + 0.5 * h * qd[i] + 0.125 * h * h * a1[i]
        qd2[i] = qd[i] + 0.5 * h * a1[i]
    known = _stage_directions_k(q2, q, dyn_ws, sim_ws)
    status = max(
        status,
        _stage_k(plant, q2, qd2, v, stance, external, a2, stage_forces[1], dyn_ws, sim_ws, known),
    )
    for i in range(n):
        q3[i] = q2[i]
        qd3[i] = qd[i] + 0.5 * h * a2[i]
    status = max(
        status,
        _stage_k(
            plant, q3, qd3, v, stance, external, a3, stage_forces[2], dyn_ws, sim_ws, KNOWN_POSITION
        ),
    )
    for i in range(n):
        q4[i] = q[i] + h * qd[i] + 0.5 * h * h * a3[i]
        qd4[i] = qd[i] + h * a3[i]
    known = _stage_directions_k(q4, q, dyn_ws, sim_ws)
    status = max(
        status,
        _stage_k(plant, q4, qd4, v, stance, external, a4, stage_forces[3], dyn_ws, sim_ws, known),
    )
    for i in range(n):
        q_new[i] = q[i] + h * qd[i] + h * h / 6.0 * (a1[i] + a2[i] + a3[i])
        qd_new[i] = qd[i] + h / 6.0 * (a1[i] + 2.0 * a2[i] + 2.0 * a3[i] + a4[i])
    return status


@njit(error_model="numpy", inline="always")
def _keep_start_k(sim_ws):
    """The contact forces and accelerations at the start of the step just computed, kept
    as those of the sample (``sim_ws.forces0``, ``qdd0``)."""
    for m in range(N_LEGS):
        sim_ws.forces0[m, 0] = sim_ws.stage_forces[0, m, 0]
        sim_ws.forces0[m, 1] = sim_ws.stage_forces[0, m, 1]
    for i in range(N_Q):
        sim_ws.qdd0[i] = sim_ws.stage[0, i]


@njit(error_model="numpy", inline="always")
def _accept_step_k(state, sim_ws):
    """Take the step just computed; fold its force extrema into the sample's."""
    sim_ws.dirs_of = DIRS_STATE if sim_ws.dirs_of == DIRS_NEW else DIRS_UNKNOWN
    for i in range(N_Q):
        state.q[i] = sim_ws.q_new[i]
        state.qd[i] = sim_ws.qd_new[i]
    for m in range(N_LEGS):
        sim_ws.sample_fn_min[m] = min(sim_ws.sample_fn_min[m], sim_ws.step_fn_min[m])
        sim_ws.sample_ratio_max[m] = max(sim_ws.sample_ratio_max[m], sim_ws.step_ratio_max[m])


@njit(error_model="numpy")
def _foot_position_k(plant, q, leg, sim_ws, dirs_of):
    """Position of ``leg``'s foot; ``dirs_of`` names ``q`` (``DIRS_STATE`` or ``DIRS_NEW``)."""
    if sim_ws.dirs_of != dirs_of:
        directions_k(plant, q, sim_ws.d[:], sim_ws.dp[:])
        sim_ws.dirs_of = dirs_of
    point_k(plant, FOOT[leg], q, sim_ws.d[:], sim_ws.p[:])
    return sim_ws.p[0], sim_ws.p[1]


@njit(error_model="numpy", inline="always")
def _contact_mask_k(state, mask, sim_ws):
    """The plant's feet on the ground into ``mask`` and their friction factors into
    ``sim_ws.slide``; returns (and keeps in ``sim_ws.n_sliding``) the number sliding."""
    n = 0
    for m in range(N_LEGS):
        mask[m] = state.contact[m] != CONTACT_FREE
        sliding = state.contact[m] == CONTACT_SLIDE
        sim_ws.slide[m] = state.slide[m] if sliding else 0.0
        if sliding:
            n += 1
    sim_ws.n_sliding = n
    return n


@njit(error_model="numpy")
def _stick_at_k(plant, state, leg, t, sim_ws):
    """``leg`` held where its foot is now (its slide, if it slid, added to its slip)."""
    x, _ = _foot_position_k(plant, state.q[:], leg, sim_ws, DIRS_STATE)
    if state.contact[leg] == CONTACT_SLIDE:
        state.slip[leg] += abs(x - state.footholds[leg, 0])
    elif state.contact[leg] == CONTACT_FREE:
        state.contact_since[leg] = t
    state.footholds[leg, 0] = x
    state.footholds[leg, 1] = 0.0
    state.contact[leg] = CONTACT_STICK
    state.slide[leg] = 0.0


@njit(error_model="numpy")
def _impact_k(plant, limits, state, events, t, sim_ws):
    """Plastic impact (eq 9) onto the plant's feet in contact; returns the status.

    Every foot in contact ends the impact at rest (a sliding one too: it sticks where it
    is). With unilateral contacts a foot whose normal impulse would pull by more than
    its share of the weight supplies in ``limits.impulse_time`` is released and the
    impact is solved again without it, the most pulling first, until none pulls by that
    much (at most three feet leave). A smaller pull stays, as with strict contacts: the
    plastic impact of rigid feet is an idealization, and the preload of a foot that
    carries its share of the weight absorbs it. With strict contacts the impulses are
    checked against the rules of :mod:`fuzzyquad.sim.status`.
    """
    q, qd = state.q[:], state.qd[:]
    mask = np.empty(N_LEGS, dtype=np.bool_)
    impulses = sim_ws.impulses[:]
    status = STATUS_OK
    for _ in range(N_LEGS):
        n_stance = 0
        for m in range(N_LEGS):
            mask[m] = state.contact[m] != CONTACT_FREE
            if mask[m]:
                n_stance += 1
        status = impact_k(plant, q, qd, mask, sim_ws.qd_plus[:], impulses)
        if limits.strict_contacts or status != STATUS_OK:
            break
        allowed = plant.mtot * plant.g / n_stance * limits.impulse_time
        worst, leg = -allowed, NO_LEG
        for m in range(N_LEGS):
            if mask[m] and impulses[m, 1] < worst:
                worst, leg = impulses[m, 1], m
        if leg < 0 or n_stance == 1:
            break
        add_event_k(events, t, EV_PULL_IMPULSE, leg, worst)
        add_event_k(events, t, EV_RELEASE, leg, t - state.contact_since[leg])
        state.contact[leg] = CONTACT_FREE
        state.slide[leg] = 0.0
        sim_ws.switches += 1
    _copy_k(sim_ws.qd_plus, qd)
    for m in range(N_LEGS):
        if mask[m] and state.contact[m] == CONTACT_SLIDE:
            _stick_at_k(plant, state, m, t, sim_ws)
    return status


@njit(error_model="numpy")
def _impulse_checks_k(plant, limits, state, events, t, sim_ws):
    """The impulses of the impact just made (``sim_ws.impulses``) against the cone, and
    with strict contacts against the ground's pull (events, ``state.impact_failure``)."""
    impulses = sim_ws.impulses[:]
    n_stance = 0
    for m in range(N_LEGS):
        if state.contact[m] != CONTACT_FREE:
            n_stance += 1
    allowed = plant.mtot * plant.g / max(n_stance, 1) * limits.impulse_time
    for m in range(N_LEGS):
        if state.contact[m] == CONTACT_FREE:
            continue
        pn, pt = impulses[m, 1], abs(impulses[m, 0])
        if pn < 0.0:
            add_event_k(events, t, EV_PULL_IMPULSE, m, pn)
            if limits.strict_contacts:
                if -pn > allowed and state.impact_failure == ST_OK:
                    state.impact_failure = ST_LIFTED
                    state.impact_failure_leg = m
        elif pt > limits.mu * pn:
            add_event_k(events, t, EV_IMPULSE_FRICTION, m, pt / pn if pn > 0.0 else np.inf)
            if (
                limits.strict_contacts
                and pt - limits.mu * pn > allowed
                and state.impact_failure == ST_OK
            ):
                state.impact_failure = ST_SLIPPED
                state.impact_failure_leg = m


@njit(error_model="numpy")
def touchdown_k(plant, gait, limits, state, stance, events, t, leg, sim_ws):
    """Plastic impact of ``leg`` at ``t``, with its impulse checks; re-anchor; start the support.

    With strict contacts every pulling impulse is an event with its size; one beyond the
    foot's weight share times ``limits.impulse_time`` (or a tangential impulse beyond the
    cone by as much) sets ``state.impact_failure`` (rules in :mod:`fuzzyquad.sim.status`).
    With unilateral contacts a foot the impulse would pull on is released instead
    (:func:`_impact_k`).
    """
    x, _ = _foot_position_k(plant, state.q[:], leg, sim_ws, DIRS_STATE)
    state.footholds[leg, 0] = x
    state.footholds[leg, 1] = 0.0
    stance[leg] = True
    state.contact[leg] = CONTACT_STICK
    state.slide[leg] = 0.0
    state.slip[leg] = 0.0
    state.contact_since[leg] = t
    status = _impact_k(plant, limits, state, events, t, sim_ws)
    add_event_k(events, t, EV_TOUCHDOWN, leg, sim_ws.impulses[leg, 1])
    if status != STATUS_OK:
        add_event_k(events, t, EV_CONTACTS_SINGULAR, leg, float(status))
    _impulse_checks_k(plant, limits, state, events, t, sim_ws)
    _start_support_k(gait, limits, state, t)
    state.armed = 0
    state.touchdown_time = t
    if leg == state.stop_leg:
        state.stopped = 1


#: False-position iterates of :func:`locate_touchdown_k` before it falls back to bisection.
SECANT_ITERATES = 20
#: Bisection halvings after them: 2**-47 of any step up to a second is below 1e-14 s, so
#: any bracket the false-position iterates leave closes to :data:`TOUCHDOWN_TOLERANCE`.
BISECTION_ITERATES = 47
#: Width of the bracket, in seconds, at which a touchdown is located.
TOUCHDOWN_TOLERANCE = 1e-13


@njit(error_model="numpy")
def _witness_k(plant, limits, q, qd, v, stance, external, leg, kind, dirs_of, dyn_ws, sim_ws):
    """The value at ``(q, qd)`` of the witness ``kind`` (``W_*``) of ``leg``: positive before
    its event, zero or below at it. ``W_LAND``: the foot's height; ``W_RELEASE``: its
    normal force; ``W_CONE``: ``mu F_n - |F_t|``; ``W_STICK``: the sliding velocity along
    the friction's opposite, ``-sign(F_t) v_t``. The forces are those of the plant's
    dynamics at that state (one evaluation, into ``sim_ws.witness_forces``). ``dirs_of``
    names ``q`` as in :func:`_foot_position_k`."""
    if kind == W_LAND:
        _, y = _foot_position_k(plant, q, leg, sim_ws, dirs_of)
        return y
    if kind == W_STICK:
        _foot_position_k(plant, q, leg, sim_ws, dirs_of)
        point_velocity_k(plant, FOOT[leg], sim_ws.dp[:], qd, sim_ws.p[:])
        return -math.copysign(1.0, sim_ws.slide[leg]) * sim_ws.p[0]
    forces = sim_ws.witness_forces[:]
    if sim_ws.n_sliding > 0:
        sliding_dynamics_k(
            plant, q, qd, v, stance, sim_ws.slide[:], external, sim_ws.witness_qdd[:], forces
        )
    else:
        reduced_dynamics_k(
            plant,
            q,
            qd,
            v,
            stance,
            external,
            sim_ws.witness_qdd[:],
            forces,
            True,
            KNOWN_NOTHING,
            dyn_ws,
        )
    if kind == W_RELEASE:
        return forces[leg, 1]
    return limits.mu * forces[leg, 1] - abs(forces[leg, 0])


@njit(error_model="numpy")
def _locate_k(plant, limits, state, stance, v, external, h, leg, kind, g_lo, g_hi, dyn_ws, sim_ws):
    """The fraction of a step of ``h`` seconds from ``state`` at which the witness ``kind``
    of ``leg`` (:func:`_witness_k`) reaches zero, from its values ``g_lo`` at the step's
    start and ``g_hi <= 0`` at its end: the method of :func:`locate_touchdown_k`."""
    lo, hi = 0.0, 1.0
    y_lo = g_lo
    y_hi = g_hi
    moved = 0  # the end the last iterate replaced: -1 lo, +1 hi
    for iterate in range(SECANT_ITERATES + BISECTION_ITERATES):
        mid = 0.5 * (lo + hi)
        if iterate < SECANT_ITERATES and y_lo > 0.0 and y_hi <= 0.0 and y_lo - y_hi > 0.0:
            secant = lo + (hi - lo) * y_lo / (y_lo - y_hi)
            if lo < secant < hi:
                mid = secant
        rkn4_step_k(plant, state.q[:], state.qd[:], v, stance, external, mid * h, dyn_ws, sim_ws)
        sim_ws.touchdown_steps += 1
        y = _witness_k(
            plant,
            limits,
            sim_ws.q_new[:],
            sim_ws.qd_new[:],
            v,
            stance,
            external,
            leg,
            kind,
            DIRS_NEW,
            dyn_ws,
            sim_ws,
        )
        if y > 0.0:
            lo, y_lo = mid, y
            if moved == -1:
                y_hi *= 0.5
            moved = -1
        else:
            hi, y_hi = mid, y
            if moved == 1:
                y_lo *= 0.5
            moved = 1
        if (hi - lo) * h < TOUCHDOWN_TOLERANCE:
            break
    return hi


@njit(error_model="numpy")
def locate_touchdown_k(plant, limits, state, stance, v, external, h, leg, y_end, dyn_ws, sim_ws):
    """The fraction of a step of ``h`` seconds at which ``leg``'s foot reaches the ground.

    The step from ``state`` (:func:`rkn4_step_k`) ends with the swing foot at height
    ``y_end <= 0``. The fraction is bracketed in ``[lo, hi]``: the foot above the ground
    after a step of ``lo * h``, on or below it after ``hi * h``, each iterate a step of its
    own from ``state``. The Illinois method (false position; when the same end moves twice
    in a row, the other end's height is halved, so that both ends close in) takes about 8
    steps where bisection took about 36. Bisection instead when the step's start is not
    above the ground (a foot that has not risen: no sign change to interpolate), and after
    :data:`SECANT_ITERATES` iterates (a grazing contact, heights at round-off, where false
    position could close in slowly): then :data:`BISECTION_ITERATES` halvings bring any
    bracket below :data:`TOUCHDOWN_TOLERANCE`.

    Returns ``hi``: the foot is on or below the ground after a step of ``hi * h`` (at
    worst ``hi = 1``, the step itself), and above it, or at the step's start, at most
    ``TOUCHDOWN_TOLERANCE`` s before (unless the iterates run out first). Counts its
    steps in ``sim_ws.touchdown_steps``; leaves the last iterate's step in ``sim_ws``.
    """
    _, y_lo = _foot_position_k(plant, state.q[:], leg, sim_ws, DIRS_STATE)
    return _locate_k(
        plant, limits, state, stance, v, external, h, leg, W_LAND, y_lo, y_end, dyn_ws, sim_ws
    )


@njit(error_model="numpy")
def _switch_k(plant, limits, state, events, t, leg, kind, sign, sim_ws):
    """Change ``leg``'s contact at ``t`` by the witness ``kind`` that reached zero (the state
    is the one at the event); ``sign``: the friction's sign of a foot that starts sliding."""
    sim_ws.switches += 1
    if kind == W_RELEASE:
        if state.contact[leg] == CONTACT_SLIDE:
            x, _ = _foot_position_k(plant, state.q[:], leg, sim_ws, DIRS_STATE)
            state.slip[leg] += abs(x - state.footholds[leg, 0])
        add_event_k(events, t, EV_RELEASE, leg, t - state.contact_since[leg])
        state.contact[leg] = CONTACT_FREE
        state.slide[leg] = 0.0
    elif kind == W_CONE:
        state.contact[leg] = CONTACT_SLIDE
        state.slide[leg] = limits.mu * sign
        add_event_k(events, t, EV_SLIDE, leg, sign)
    elif kind == W_STICK:
        _stick_at_k(plant, state, leg, t, sim_ws)
        add_event_k(events, t, EV_STICK, leg, state.slip[leg])
    else:  # W_LAND
        _stick_at_k(plant, state, leg, t, sim_ws)
        status = _impact_k(plant, limits, state, events, t, sim_ws)
        add_event_k(events, t, EV_RELAND, leg, sim_ws.impulses[leg, 1])
        if status != STATUS_OK:
            add_event_k(events, t, EV_CONTACTS_SINGULAR, leg, float(status))
        _impulse_checks_k(plant, limits, state, events, t, sim_ws)


#: Bisection steps locating where a step meets Painleve's case (the step's fraction to
#: 2**-40, about 1e-15 s at 1 ms).
JAM_BISECTIONS = 40
#: A sliding foot slower than this (m/s) does not jam: a plastic tangential impact on a foot
#: at rest changes nothing, and Painleve's case at the cone's edge is not resolved by one.
JAM_MIN_SPEED = 1e-9


@njit(error_model="numpy")
def _locate_inconsistency_k(plant, state, mask, v, external, h, dyn_ws, sim_ws):
    """The largest fraction of a step of ``h`` whose stages are all consistent (a step to
    it is left in ``sim_ws.q_new``, ``qd_new``), by bisection: the sliding rows' pivot is
    continuous along the motion, so the step meets Painleve's case at one instant, where
    it becomes zero."""
    lo, hi = 0.0, 1.0
    for _ in range(JAM_BISECTIONS):
        mid = 0.5 * (lo + hi)
        status = rkn4_step_k(
            plant, state.q[:], state.qd[:], v, mask, external, mid * h, dyn_ws, sim_ws
        )
        if status == STATUS_INCONSISTENT:
            hi = mid
        else:
            lo = mid
    return lo


@njit(error_model="numpy")
def _lift_rate_k(plant, state, leg, v, external, dyn_ws, sim_ws):
    """The normal (vertical) acceleration ``leg``'s foot would have if it were released
    now, the other contacts as they are: a_p = qdd_xy + sum_j C[p, j] (d'_j thdd_j - d_j
    thd_j^2)."""
    mask = np.empty(N_LEGS, dtype=np.bool_)
    _contact_mask_k(state, mask, sim_ws)
    mask[leg] = False
    slide = sim_ws.slide[:].copy()
    slide[leg] = 0.0
    qdd, forces = sim_ws.witness_qdd[:], sim_ws.witness_forces[:]
    n_sliding = 0
    for m in range(N_LEGS):
        if mask[m] and slide[m] != 0.0:
            n_sliding += 1
    if n_sliding > 0:
        status = sliding_dynamics_k(
            plant, state.q[:], state.qd[:], v, mask, slide, external, qdd, forces
        )
    else:
        status = reduced_dynamics_k(
            plant, state.q[:], state.qd[:], v, mask, external, qdd, forces, True,
            KNOWN_NOTHING, dyn_ws,
        )  # fmt: skip
    if status != STATUS_OK:
        return -np.inf
    directions_k(plant, state.q[:], sim_ws.d[:], sim_ws.dp[:])
    sim_ws.dirs_of = DIRS_STATE
    a = qdd[1]
    point = FOOT[leg]
    for j in range(N_LINKS):
        c = plant.C[point, j]
        if c != 0.0:
            w = state.qd[FIRST_ANGLE_Q + j]
            a += c * (sim_ws.dp[j, 1] * qdd[FIRST_ANGLE_Q + j] - sim_ws.d[j, 1] * w * w)
    return a


@njit(error_model="numpy")
def _jam_k(plant, limits, state, events, t, v, external, dyn_ws, sim_ws):
    """Painleve's case at ``t`` (the state is the one at that instant), resolved where the
    rigid-contact problem has a consistent answer; returns False where it has none that
    this engine takes (the run then ends ``contact_inconsistent``).

    * A sliding foot that moves: every sliding foot stops by a plastic tangential
      impact and sticks where it is (the impact without collision of Genot and Brogliato
      1999), as :func:`_impact_k` stops every foot in contact; the impulses are checked
      against the cone.
    * A foot that has just reached its cone (sliding at zero speed): sliding has either
      no consistent normal force or two, one of them zero. Where the foot, released,
      would accelerate away from the ground, the zero one is consistent: the foot is
      released (it lifts off; Painleve's non-uniqueness resolved by lift-off). Otherwise
      there is no consistent answer.
    """
    any_moving = False
    for m in range(N_LEGS):
        if state.contact[m] == CONTACT_SLIDE:
            _foot_position_k(plant, state.q[:], m, sim_ws, DIRS_STATE)
            point_velocity_k(plant, FOOT[m], sim_ws.dp[:], state.qd[:], sim_ws.p[:])
            any_moving = any_moving or abs(sim_ws.p[0]) > JAM_MIN_SPEED
    if any_moving:
        sliding = np.zeros(N_LEGS, dtype=np.bool_)
        for m in range(N_LEGS):
            sliding[m] = state.contact[m] == CONTACT_SLIDE
        sim_ws.switches += 1
        status = _impact_k(plant, limits, state, events, t, sim_ws)
        for m in range(N_LEGS):
            if sliding[m]:
                add_event_k(events, t, EV_JAM, m, sim_ws.impulses[m, 0])
        if status != STATUS_OK:
            add_event_k(events, t, EV_CONTACTS_SINGULAR, NO_LEG, float(status))
        _impulse_checks_k(plant, limits, state, events, t, sim_ws)
        return True
    released = False
    for m in range(N_LEGS):
        if (
            state.contact[m] == CONTACT_SLIDE
            and _lift_rate_k(plant, state, m, v, external, dyn_ws, sim_ws) > 0.0
        ):
            sim_ws.switches += 1
            add_event_k(events, t, EV_RELEASE, m, t - state.contact_since[m])
            state.contact[m] = CONTACT_FREE
            state.slide[m] = 0.0
            released = True
            break
    return released


@njit(error_model="numpy")
def _next_switch_k(plant, limits, state, stance, mask, v, external, h, swing, dyn_ws, sim_ws):
    """The first contact event within the step just computed (``sim_ws.q_new``): returns
    ``(fraction, leg, kind, sign)``, ``kind = W_NONE`` when there is none, the fraction 0
    when the witness is already at zero at the step's start.

    Candidates: a foot in contact whose normal force fell below zero at a stage of the
    step (release), a sticking foot beyond the cone at a stage (slide), a sliding foot
    whose sliding velocity changed sign (stick), a released foot (not the planned swing
    leg, ``swing``) below the ground (relanding). Each is confirmed at the step's end
    (a witness back above zero by then was a dip inside the step, and is let pass) and
    located by :func:`_locate_k`."""
    first, first_leg, first_kind, first_sign = 2.0, NO_LEG, W_NONE, 0.0
    any_candidate = False
    for m in range(N_LEGS):
        contact = state.contact[m]
        any_candidate = any_candidate or (
            (contact != CONTACT_FREE and sim_ws.step_fn_min[m] < 0.0)
            or (contact == CONTACT_STICK and sim_ws.step_ratio_max[m] > limits.mu)
            or contact == CONTACT_SLIDE
            or (contact == CONTACT_FREE and m != swing)
        )
    if not any_candidate:  # the common case: nothing is computed
        return first, first_leg, first_kind, first_sign
    # the witnesses at the step's start (its first stage), before a locating step
    # overwrites the stages
    kinds = np.zeros(N_LEGS, dtype=np.int64)
    g_start = np.zeros(N_LEGS)
    signs = np.zeros(N_LEGS)
    for m in range(N_LEGS):
        contact = state.contact[m]
        fn, ft = sim_ws.stage_forces[0, m, 1], sim_ws.stage_forces[0, m, 0]
        if contact != CONTACT_FREE and sim_ws.step_fn_min[m] < 0.0:
            kinds[m] = W_RELEASE
            g_start[m] = fn
        elif contact == CONTACT_STICK and sim_ws.step_ratio_max[m] > limits.mu:
            kinds[m] = W_CONE
            g_start[m] = limits.mu * fn - abs(ft)
            signs[m] = math.copysign(1.0, ft)
        elif contact == CONTACT_SLIDE:
            kinds[m] = W_STICK
        elif contact == CONTACT_FREE and m != swing:
            kinds[m] = W_LAND
    for m in range(N_LEGS):
        kind = kinds[m]
        if kind == W_NONE:
            continue
        if kind == W_STICK or kind == W_LAND:
            g_start[m] = _witness_k(
                plant,
                limits,
                state.q[:],
                state.qd[:],
                v,
                mask,
                external,
                m,
                kind,
                DIRS_STATE,
                dyn_ws,
                sim_ws,
            )
    # the step's end, once for all: the later witnesses take their own steps
    q_end = sim_ws.stage[11]  # scratch rows of the stages (the step is recomputed after)
    qd_end = sim_ws.stage[10]
    _copy_k(sim_ws.q_new, q_end)
    _copy_k(sim_ws.qd_new, qd_end)
    for m in range(N_LEGS):
        kind = kinds[m]
        if kind == W_NONE:
            continue
        g_end = _witness_k(
            plant, limits, q_end, qd_end, v, mask, external, m, kind, DIRS_NEW, dyn_ws, sim_ws
        )
        if kind == W_LAND:
            # a released foot lands when it comes down from above the ground, or is a
            # picometre below it (a foot released on the ground may not rise at all)
            if not (g_end < -1e-12 or (g_end <= 0.0 and g_start[m] > 0.0)):
                continue
        elif kind == W_STICK:
            # a slide that has just started has no velocity yet: it sticks only once its
            # velocity, having been along the slide, has come back to zero
            if g_end > 0.0:
                continue
        elif g_end > 0.0 and g_start[m] > 0.0:
            continue  # a dip below zero inside the step, back above by its end
        if g_start[m] <= 0.0 and kind != W_LAND:
            fraction = 0.0
        elif g_start[m] <= 0.0:
            fraction = 1.0  # no sign change to interpolate: landed within the step, at its end
        else:
            fraction = _locate_k(
                plant,
                limits,
                state,
                mask,
                v,
                external,
                h,
                m,
                kind,
                g_start[m],
                g_end,
                dyn_ws,
                sim_ws,
            )
        if fraction < first:
            first, first_leg, first_kind, first_sign = fraction, m, kind, signs[m]
    return first, first_leg, first_kind, first_sign


@njit(error_model="numpy")
def integrate_sample_k(plant, gait, limits, state, stance, events, v, external, t0, dyn_ws, sim_ws):
    """Advance the plant over one control sample, with touchdowns located inside it.

    ``sim_ws.forces0`` gets the contact forces at the start of the sample, and
    ``sample_fn_min`` / ``sample_ratio_max`` the extrema over every stage of the
    accepted steps. With unilateral contacts (``limits.strict_contacts`` false) the
    plant's contacts change inside the sample as well: releases, slides, sticks and
    relandings (:func:`_next_switch_k`), each located within its step like a touchdown.
    Returns the worst dynamics status.
    """
    h = limits.dt / limits.substeps
    mask = np.empty(N_LEGS, dtype=np.bool_)
    _contact_mask_k(state, mask, sim_ws)
    for m in range(N_LEGS):
        sim_ws.sample_fn_min[m] = np.inf
        sim_ws.sample_ratio_max[m] = 0.0
    worst = STATUS_OK
    at_start = True  # no step taken yet: a switch at fraction 0 changes the sample's start
    for s in range(limits.substeps):
        t_sub = t0 + s * h
        remaining = h
        for attempt in range(MAX_SWITCHES):
            status = rkn4_step_k(
                plant, state.q[:], state.qd[:], v, mask, external, remaining, dyn_ws, sim_ws
            )
            if at_start:  # the forces of the contacts the sample starts with, after switches
                _keep_start_k(sim_ws)
            if (
                status == STATUS_INCONSISTENT
                and not limits.strict_contacts
                and attempt < MAX_SWITCHES - 1
            ):
                # Painleve's case inside the step: step to it, and the sliding feet jam
                hi = _locate_inconsistency_k(
                    plant, state, mask, v, external, remaining, dyn_ws, sim_ws
                )
                if hi > 0.0:
                    rkn4_step_k(
                        plant, state.q[:], state.qd[:], v, mask, external, hi * remaining,
                        dyn_ws, sim_ws,
                    )  # fmt: skip
                    _accept_step_k(state, sim_ws)
                    at_start = False
                t_event = t_sub + hi * remaining
                if not _jam_k(plant, limits, state, events, t_event, v, external, dyn_ws, sim_ws):
                    return status
                _contact_mask_k(state, mask, sim_ws)
                t_sub = t_event
                remaining = (1.0 - hi) * remaining
                if remaining <= 1e-15:
                    break
                continue
            worst = max(worst, status)
            if status == STATUS_INCONSISTENT:
                return status
            leg = int(state.plan[PS_LEG]) if state.plan[PS_KIND] == PHASE_SWING else -1
            hit = False
            if leg >= 0:
                _, y = _foot_position_k(plant, sim_ws.q_new[:], leg, sim_ws, DIRS_NEW)
                if state.armed == 0 and (
                    y > limits.arm_height
                    or t_sub + remaining - state.plan[PS_T0] > limits.apex_time
                ):
                    state.armed = 1
                hit = y <= 0.0 and (state.armed == 1 or y < -1e-4)
            fraction, switch_leg, kind, sign = 2.0, NO_LEG, W_NONE, 0.0
            if not limits.strict_contacts and attempt < MAX_SWITCHES - 1:
                fraction, switch_leg, kind, sign = _next_switch_k(
                    plant, limits, state, stance, mask, v, external, remaining, leg, dyn_ws, sim_ws
                )
            if not hit and kind == W_NONE:
                _accept_step_k(state, sim_ws)
                at_start = False
                break
            hi = 2.0
            if hit:
                hi = locate_touchdown_k(
                    plant, limits, state, mask, v, external, remaining, leg, y, dyn_ws, sim_ws
                )
            if kind != W_NONE and fraction <= hi:
                hi = fraction
                hit = False
            if hi > 0.0:
                worst = max(
                    worst,
                    rkn4_step_k(
                        plant,
                        state.q[:],
                        state.qd[:],
                        v,
                        mask,
                        external,
                        hi * remaining,
                        dyn_ws,
                        sim_ws,
                    ),
                )
                _accept_step_k(state, sim_ws)
                at_start = False
            t_event = t_sub + hi * remaining
            if hit:
                touchdown_k(plant, gait, limits, state, stance, events, t_event, leg, sim_ws)
                if state.stopped == 1:
                    return worst  # the section: just after the impact
            else:
                _switch_k(plant, limits, state, events, t_event, switch_leg, kind, sign, sim_ws)
            _contact_mask_k(state, mask, sim_ws)
            t_sub = t_event
            remaining = (1.0 - hi) * remaining
            if remaining <= 1e-15:
                break
        if sim_ws.n_sliding > 0:
            worst = max(
                worst,
                project_sliding_k(
                    plant, state.q[:], state.qd[:], mask, sim_ws.slide[:], state.footholds[:]
                ),
            )
            sim_ws.dirs_of = DIRS_UNKNOWN
        else:
            worst = max(worst, project_k(plant, state, mask, sim_ws))
    return worst


# ----------------------------------------------------------------------------- one sample
@njit(error_model="numpy")
def _planned_liftoff_k(plant, gait, state, stance, events, t, sim_ws):
    """Lift-off of the next leg when the support phase ends."""
    if state.plan[PS_KIND] == PHASE_SUPPORT and t - state.plan[PS_T0] >= gait.T_sup - 1e-9:
        leg = start_swing_k(gait, state.plan[:], t, state.footholds[:])
        stance[leg] = False
        if state.contact[leg] == CONTACT_SLIDE:  # its slide ends with the stance
            x, _ = _foot_position_k(plant, state.q[:], leg, sim_ws, DIRS_STATE)
            state.slip[leg] += abs(x - state.footholds[leg, 0])
        state.contact[leg] = CONTACT_FREE
        state.slide[leg] = 0.0
        state.armed = 0
        add_event_k(events, t, EV_LIFTOFF, leg, 0.0)


@njit(error_model="numpy")
def _state_valid_k(state, limits):
    """A finite state with every rate below ``max_rate``."""
    for i in range(N_Q):
        if (
            not math.isfinite(state.q[i])
            or not math.isfinite(state.qd[i])
            or abs(state.qd[i]) > limits.max_rate
        ):
            return False
    return True


@njit(error_model="numpy", inline="always")
def _control_step_k(
    nominal, ctrl, fuzzy, noise, sensors, k, state, stance, dyn_ws, ctrl_ws, sim_ws
):
    """Sense (:func:`~fuzzyquad.sim.sensing.sense_k`), estimate the base by leg odometry,
    and compute the voltages.

    The controller leaves its model's ``M``, ``h``, ``N``, ``qdd_p``, ``J`` in the plant's
    ``dyn_ws``: the sample's first stage (of its first substep, at the state the
    controller saw) takes them from there when both models are one and the
    measurement is exact (``sim_ws.share_model``)."""
    exact = sim_ws.dirs_of == DIRS_STATE
    rates_exact = True
    sense_k(sensors, noise, k, state, sim_ws.measured[:], sim_ws.estimated[:])
    for i in range(N_LINKS):
        sim_ws.theta_meas[i] = sim_ws.estimated[i]
        sim_ws.theta_dot_meas[i] = sim_ws.estimated[N_LINKS + i]
        exact = exact and sim_ws.theta_meas[i] == state.q[FIRST_ANGLE_Q + i]
        rates_exact = rates_exact and sim_ws.theta_dot_meas[i] == state.qd[FIRST_ANGLE_Q + i]
    # measured angles without noise: the state's link directions are theirs (one direction
    # table serves every robot, layout.ModelArrays.dirs), copied instead of computed again
    if exact:
        _copy_directions_k(sim_ws.d[:], sim_ws.dp[:], ctrl_ws.d[:], ctrl_ws.dp[:])
    known = reconstruct_base_k(
        nominal,
        sim_ws.theta_meas[:],
        sim_ws.theta_dot_meas[:],
        stance,
        state.footholds[:],
        sim_ws.q_meas[:],
        sim_ws.qd_meas[:],
        exact,
        ctrl_ws,
    )  # True: the directions of q_meas are known
    state.hip_estimate[0] = sim_ws.q_meas[0]
    state.hip_estimate[1] = sim_ws.qd_meas[0]
    state.hip_estimate[2] = k * sensors.dt
    status = control_k(
        nominal,
        ctrl,
        fuzzy,
        sim_ws.q_meas[:],
        sim_ws.qd_meas[:],
        stance,
        sim_ws.theta_d[:],
        sim_ws.theta_d_dot[:],
        sim_ws.theta_d_ddot[:],
        sim_ws.voltages[:],
        sim_ws.k1[:],
        sim_ws.k2[:],
        sim_ws.planned_forces[:],
        known,
        ctrl_ws,
        dyn_ws,
    )
    # bit for bit the plant's at state.q, state.qd (the same kernels on equal inputs), when
    # the controller's stance is the plant's contact set with no foot sliding
    same_contacts = True
    for m in range(N_LEGS):
        contact = state.contact[m]
        same_contacts = same_contacts and contact != CONTACT_SLIDE
        same_contacts = same_contacts and (contact == CONTACT_STICK) == stance[m]
    shared = (
        exact
        and rates_exact
        and same_contacts
        and sim_ws.share_model == 1
        and status != CTRL_SINGULAR
    )
    sim_ws.model_of = MODEL_STATE if shared else MODEL_UNKNOWN
    if status == CTRL_SINGULAR:
        _fill_k(sim_ws.voltages[:], 0.0)
    return status


@njit(error_model="numpy", inline="always")
def _start_support_k(gait, limits, state, t):
    """The support phase after a touchdown, from the true hip state or (with
    ``limits.planner_estimate``) the controller's estimate at the last sample, carried to
    ``t`` at its estimated speed."""
    if limits.planner_estimate:
        v = state.hip_estimate[1]
        x = state.hip_estimate[0] + v * (t - state.hip_estimate[2])
    else:
        x, v = state.q[0], state.qd[0]
    start_support_k(gait, state.plan[:], t, x, v, state.footholds[:])


@njit(error_model="numpy", inline="always")
def _no_command_k(sim_ws):
    """No plan (out of reach) or no valid state: nothing made-up goes into the record."""
    _fill_k(sim_ws.theta_d[:], np.nan)
    _fill_k(sim_ws.theta_d_dot[:], np.nan)
    _fill_k(sim_ws.k1[:], np.nan)
    _fill_k(sim_ws.k2[:], np.nan)
    _fill_k(sim_ws.measured[:], np.nan)
    _fill_k(sim_ws.estimated[:], np.nan)
    _fill_k(sim_ws.voltages[:], 0.0)


@njit(error_model="numpy", inline="always")
def _record_k(
    out_t,
    out_q,
    out_qd,
    out_theta_d,
    out_theta_d_dot,
    out_voltages,
    out_k1,
    out_k2,
    out_forces,
    out_stance,
    out_accelerations,
    out_measured,
    out_estimated,
    events,
    t,
    state,
    stance,
    sim_ws,
):
    """Write the sample's row (its forces and accelerations, NaN until the dynamics of
    the sample are evaluated, come after the integration); return the row."""
    # element loops: a row assignment (out_q[row] = state.q) goes through numba's general
    # broadcasting setitem: the row took 3 % of a sample, the element loops a third of that
    row = events.counters[1]
    out_t[row] = t
    for i in range(N_Q):
        out_q[row, i] = state.q[i]
        out_qd[row, i] = state.qd[i]
        out_accelerations[row, i] = np.nan
    for i in range(N_LINKS):
        out_theta_d[row, i] = sim_ws.theta_d[i]
        out_theta_d_dot[row, i] = sim_ws.theta_d_dot[i]
        out_k1[row, i] = sim_ws.k1[i]
        out_k2[row, i] = sim_ws.k2[i]
    for c in range(N_CHANNELS):
        out_measured[row, c] = sim_ws.measured[c]
        out_estimated[row, c] = sim_ws.estimated[c]
    for mo in range(N_MOTORS):
        out_voltages[row, mo] = sim_ws.voltages[mo]
    for m in range(N_LEGS):
        out_stance[row, m] = stance[m]
        out_forces[row, m, 0] = 0.0
        out_forces[row, m, 1] = 0.0
    events.counters[1] = row + 1
    return row


@njit(error_model="numpy")
def _record_dynamics_k(out_forces, out_accelerations, row, forces, qdd):
    """The contact forces and accelerations of row ``row`` (element loops, as above)."""
    for m in range(N_LEGS):
        out_forces[row, m, 0] = forces[m, 0]
        out_forces[row, m, 1] = forces[m, 1]
    for i in range(N_Q):
        out_accelerations[row, i] = qdd[i]


@njit(error_model="numpy")
def _motion_status_k(plant, limits, state, sim_ws):
    """``fell`` (hip, front hip or a knee below ``fall_height``, or the body pitched beyond
    ``pitch_bound``), ``tracking_lost``, or ok."""
    q, d, dp, p = state.q[:], sim_ws.d[:], sim_ws.dp[:], sim_ws.p[:]
    if sim_ws.dirs_of != DIRS_STATE:
        directions_k(plant, q, d, dp)
        sim_ws.dirs_of = DIRS_STATE
    point_k(plant, np.int64(FRONT_HIP), q, d, p)
    low = min(q[1], p[1])
    for m in range(N_LEGS):
        point_k(plant, KNEE[m], q, d, p)
        low = min(low, p[1] + limits.fall_height)  # a knee on the ground counts as a fall
    if low < limits.fall_height or abs(q[BODY_Q]) > limits.pitch_bound:
        return ST_FELL
    err = 0.0
    for i in range(N_LINKS):
        err = max(err, abs(state.q[FIRST_ANGLE_Q + i] - sim_ws.theta_d[i]))
    if err > limits.tracking_bound:
        return ST_TRACKING
    return ST_OK


@njit(error_model="numpy")
def _control_verdict_k(limits, state, events, k, t, control_status, relax_size):
    """Events for the controller's fallbacks; with ``strict_controller``, the sliding-window
    rule on them (``relax_size``: the relaxation of a ``CTRL_RELAXED`` sample, rad/s^2)."""
    relaxed = control_status == CTRL_RELAXED
    relax_failed = control_status == CTRL_QP_FAILED
    failed_qp = relaxed or relax_failed
    singular = control_status == CTRL_SINGULAR
    run_event_k(events, state.open_event, SLOT_QP, failed_qp, t, EV_QP, NO_LEG, 0.0, MERGE_COUNT)
    run_event_k(
        events,
        state.open_event,
        SLOT_RELAXED,
        relaxed,
        t,
        EV_RELAXED,
        NO_LEG,
        relax_size,
        MERGE_MAX,
    )
    run_event_k(
        events,
        state.open_event,
        SLOT_RELAX_FAILED,
        relax_failed,
        t,
        EV_RELAX_FAILED,
        NO_LEG,
        0.0,
        MERGE_COUNT,
    )
    run_event_k(
        events,
        state.open_event,
        SLOT_SINGULAR,
        singular,
        t,
        EV_CONTROL_SINGULAR,
        NO_LEG,
        0.0,
        MERGE_COUNT,
    )
    run_event_k(
        events,
        state.open_event,
        SLOT_LIMITED,
        control_status == CTRL_LIMITED,
        t,
        EV_ACTUATOR_LIMITED,
        NO_LEG,
        0.0,
        MERGE_COUNT,
    )
    flag = FLAG_PULL if limits.strict_controller and (failed_qp or singular) else 0
    if (
        window_push_k(
            state.window_flags[:, : limits.n_window], state.window_counts, CONTROL_ROW, k, flag
        )
        > limits.n_allowed
    ):
        return ST_CONTROL
    return ST_OK


@njit(error_model="numpy")
def _contact_verdict_k(limits, state, events, k, t, sim_ws):
    """Events for pulling and slipping feet and the sliding-window rule on them.

    Returns ``(status, leg)``.
    """
    for m in range(N_LEGS):
        fn = sim_ws.sample_fn_min[m]
        ratio = sim_ws.sample_ratio_max[m]
        pull = fn < 0.0
        cone = (not pull) and ratio > limits.mu
        run_event_k(events, state.open_event, SLOT_PULL + m, pull, t, EV_PULL, m, fn, MERGE_MIN)
        run_event_k(
            events, state.open_event, SLOT_CONE + m, cone, t, EV_FRICTION, m, ratio, MERGE_MAX
        )
        flag = (FLAG_PULL if pull else 0) | (FLAG_CONE if cone else 0)
        if (
            window_push_k(state.window_flags[:, : limits.n_window], state.window_counts, m, k, flag)
            > limits.n_allowed
        ):
            counts = state.window_counts[m]
            return (ST_LIFTED if counts[0] >= counts[1] else ST_SLIPPED), m
    return ST_OK, -1


@njit(error_model="numpy")
def _unilateral_verdict_k(plant, limits, state, stance, events, k, t, sim_ws):
    """The contact verdict of the native engine with unilateral contacts: the rule of a
    plant that simulates what a foot does (:func:`external_contact_verdict_k`, MuJoCo's
    too), a planned stance foot off the ground counted in the sliding window, its slip
    in this stance (the slides that ended, and the current one's distance) against
    ``slip_distance``. Returns ``(status, leg)``."""
    normal, ratio, drift = (
        sim_ws.contact_normal[:],
        sim_ws.contact_ratio[:],
        sim_ws.contact_drift[:],
    )
    for m in range(N_LEGS):
        contact = state.contact[m]
        normal[m] = 1.0 if contact != CONTACT_FREE else 0.0
        ratio[m] = sim_ws.sample_ratio_max[m] if contact != CONTACT_FREE else 0.0
        drift[m] = state.slip[m]
        if contact == CONTACT_SLIDE:
            x, _ = _foot_position_k(plant, state.q[:], m, sim_ws, DIRS_STATE)
            drift[m] += abs(x - state.footholds[m, 0])
    return external_contact_verdict_k(
        limits, state, events, k, t, stance, normal, ratio, drift, limits.slip_distance
    )


@njit(error_model="numpy", inline="always")
def _plan_and_control_k(
    plant,
    nominal,
    gait,
    ctrl,
    fuzzy,
    limits,
    noise,
    sensors,
    k,
    t,
    state,
    stance,
    events,
    dyn_ws,
    ctrl_ws,
    sim_ws,
):
    """The sample's start: lift-off if the support ends, the state check, the plan and the
    voltages (or no command). Returns ``(valid, planned, control status)``.

    With ``limits.contact_feedback`` the controller's stance is the planned stance feet
    that touch the ground (all of them when none does: its leg odometry needs one)."""
    _planned_liftoff_k(plant, gait, state, stance, events, t, sim_ws)
    ctrl_stance = np.empty(N_LEGS, dtype=np.bool_)
    touching = 0
    for m in range(N_LEGS):
        ctrl_stance[m] = stance[m] and (
            not limits.contact_feedback or state.contact[m] != CONTACT_FREE
        )
        if ctrl_stance[m]:
            touching += 1
    if touching == 0:
        for m in range(N_LEGS):
            ctrl_stance[m] = stance[m]
    valid = _state_valid_k(state, limits)
    planned = valid and desired_k(
        gait,
        state.plan[:],
        t,
        state.footholds[:],
        sim_ws.theta_d[:],
        sim_ws.theta_d_dot[:],
        sim_ws.theta_d_ddot[:],
        sim_ws.ik_tmp[:],
    )
    control_status = 0
    if planned:
        control_status = _control_step_k(
            nominal, ctrl, fuzzy, noise, sensors, k, state, ctrl_stance, dyn_ws, ctrl_ws, sim_ws
        )
    else:
        _no_command_k(sim_ws)
    return valid, planned, control_status


@njit(error_model="numpy", inline="always")
def _failing_state_dynamics_k(plant, state, stance, external, qdd, forces, sim_ws):
    """The accelerations and contact forces at the state where the run fails, for the record
    (the KKT system, eqs 7-8, without Baumgarte terms).

    The state goes through two rows of ``sim_ws.stage`` and the footholds (unused without
    Baumgarte terms) are zeros: the same argument types as the fallback of the reduced
    dynamics, so both share one compiled :func:`forward_dynamics_k`.
    """
    q, qd = sim_ws.stage[4], sim_ws.stage[5]
    for i in range(N_Q):
        q[i] = state.q[i]
        qd[i] = state.qd[i]
    mask = np.empty(N_LEGS, dtype=np.bool_)  # the plant's contacts
    n_sliding = _contact_mask_k(state, mask, sim_ws)
    if n_sliding > 0:
        sliding_dynamics_k(
            plant, q, qd, sim_ws.voltages[:], mask, sim_ws.slide[:], external, qdd, forces
        )
        return
    forward_dynamics_k(
        plant,
        q,
        qd,
        sim_ws.voltages[:],
        mask,
        external,
        np.zeros((N_LEGS, 2)),
        0.0,
        0.0,
        qdd,
        forces,
    )


@njit(error_model="numpy", inline="always")
def _fail_k(events, t, status, leg):
    add_event_k(events, t, EV_FAILURE, leg, float(status))
    return status


@njit(error_model="numpy", nogil=True)  # nogil: stride maps run side by side on threads
def run_segment_k(
    plant,
    nominal,
    gait,
    ctrl,
    fuzzy,
    limits,
    external,
    noise,
    sensors,
    k_start,
    k_end,
    state,
    stance,
    out,
    events,
    dyn_ws,
    ctrl_ws,
    sim_ws,
):
    """Samples ``k_start .. k_end - 1`` of a run; returns a status code (``ST_*``).

    Each sample: lift-off if the support phase ends; check the state; plan and control;
    record; check the motion and the controller; integrate to the next sample; check
    the contacts. A failure is an event and ends the segment with its status. With
    ``state.stop_leg`` set, the segment also ends just after that leg's touchdown
    (``state.stopped``), the state being the one just after the impact.
    """
    # the output arrays, taken out of their tuple once (not at every sample)
    (
        out_t,
        out_q,
        out_qd,
        out_theta_d,
        out_theta_d_dot,
        out_voltages,
        out_k1,
        out_k2,
        out_forces,
        out_stance,
        out_accelerations,
        out_measured,
        out_estimated,
    ) = out
    sim_ws.dirs_of = DIRS_UNKNOWN  # the state may have been set from outside
    sim_ws.model_of = MODEL_UNKNOWN
    for k in range(k_start, k_end):
        t = k * limits.dt
        valid, planned, control_status = _plan_and_control_k(
            plant,
            nominal,
            gait,
            ctrl,
            fuzzy,
            limits,
            noise,
            sensors,
            k,
            t,
            state,
            stance,
            events,
            dyn_ws,
            ctrl_ws,
            sim_ws,
        )
        row = _record_k(
            out_t,
            out_q,
            out_qd,
            out_theta_d,
            out_theta_d_dot,
            out_voltages,
            out_k1,
            out_k2,
            out_forces,
            out_stance,
            out_accelerations,
            out_measured,
            out_estimated,
            events,
            t,
            state,
            stance,
            sim_ws,
        )
        if not valid:
            return _fail_k(events, t, ST_DIVERGED, NO_LEG)
        if not planned:
            return _fail_k(events, t, ST_UNREACHABLE, NO_LEG)
        status = _motion_status_k(plant, limits, state, sim_ws)
        if status == ST_OK:
            status = _control_verdict_k(
                limits, state, events, k, t, control_status, ctrl_ws.relax[0]
            )
        if status != ST_OK:
            _failing_state_dynamics_k(
                plant, state, stance, external, out_accelerations[row], out_forces[row], sim_ws
            )
            return _fail_k(events, t, status, NO_LEG)
        dynamics = integrate_sample_k(
            plant,
            gait,
            limits,
            state,
            stance,
            events,
            sim_ws.voltages[:],
            external,
            t,
            dyn_ws,
            sim_ws,
        )
        _record_dynamics_k(out_forces, out_accelerations, row, sim_ws.forces0, sim_ws.qdd0)
        if dynamics == STATUS_NOT_SPD:
            return _fail_k(events, t, ST_DIVERGED, NO_LEG)
        if dynamics == STATUS_INCONSISTENT:
            add_event_k(events, t, EV_INCONSISTENT, NO_LEG, float(sim_ws.n_sliding))
            return _fail_k(events, t, ST_INCONSISTENT, NO_LEG)
        if dynamics == STATUS_RANK_DEFICIENT:
            add_event_k(events, t, EV_CONTACTS_SINGULAR, NO_LEG, float(dynamics))
        if state.impact_failure != ST_OK:
            return _fail_k(events, t, state.impact_failure, state.impact_failure_leg)
        if limits.strict_contacts:
            status, leg = _contact_verdict_k(limits, state, events, k, t, sim_ws)
        else:
            status, leg = _unilateral_verdict_k(plant, limits, state, stance, events, k, t, sim_ws)
        if status != ST_OK:
            return _fail_k(events, t, status, leg)
        if state.stopped == 1:
            return ST_OK
    return ST_OK


# ----------------------------------------------------------------------------- another plant
@njit(error_model="numpy")
def control_sample_k(
    plant,
    nominal,
    gait,
    ctrl,
    fuzzy,
    limits,
    noise,
    sensors,
    k,
    state,
    stance,
    out,
    events,
    dyn_ws,
    ctrl_ws,
    sim_ws,
):
    """The controller's half of one sample, for a plant integrated elsewhere (MuJoCo).

    The same steps as :func:`run_segment_k` up to the integration: lift-off, state check,
    plan and control, record, motion check, controller verdict. ``plant`` is the model of
    the true robot (for the fall check). Returns ``(status, row)``; the voltages are in
    ``sim_ws.voltages``; ``dyn_ws`` is the controller's model scratch.
    """
    (
        out_t,
        out_q,
        out_qd,
        out_theta_d,
        out_theta_d_dot,
        out_voltages,
        out_k1,
        out_k2,
        out_forces,
        out_stance,
        out_accelerations,
        out_measured,
        out_estimated,
    ) = out
    sim_ws.dirs_of = DIRS_UNKNOWN  # the other plant has moved the state
    t = k * limits.dt
    valid, planned, control_status = _plan_and_control_k(
        plant,
        nominal,
        gait,
        ctrl,
        fuzzy,
        limits,
        noise,
        sensors,
        k,
        t,
        state,
        stance,
        events,
        dyn_ws,
        ctrl_ws,
        sim_ws,
    )
    row = _record_k(
        out_t,
        out_q,
        out_qd,
        out_theta_d,
        out_theta_d_dot,
        out_voltages,
        out_k1,
        out_k2,
        out_forces,
        out_stance,
        out_accelerations,
        out_measured,
        out_estimated,
        events,
        t,
        state,
        stance,
        sim_ws,
    )
    if not valid:
        return _fail_k(events, t, ST_DIVERGED, NO_LEG), row
    if not planned:
        return _fail_k(events, t, ST_UNREACHABLE, NO_LEG), row
    status = _motion_status_k(plant, limits, state, sim_ws)
    if status == ST_OK:
        status = _control_verdict_k(limits, state, events, k, t, control_status, ctrl_ws.relax[0])
    if status != ST_OK:
        return _fail_k(events, t, status, NO_LEG), row
    return ST_OK, row


@njit(error_model="numpy")
def external_touchdown_k(gait, limits, state, stance, events, t, leg, x, value):
    """A touchdown found by another plant at ``t``: re-anchor the foothold at ``x`` and start
    the support phase from the hip state (no impact map: that plant made the impact)."""
    state.footholds[leg, 0] = x
    state.footholds[leg, 1] = 0.0
    stance[leg] = True
    state.contact[leg] = CONTACT_STICK
    add_event_k(events, t, EV_TOUCHDOWN, leg, value)
    _start_support_k(gait, limits, state, t)
    state.armed = 0
    state.touchdown_time = t
    if leg == state.stop_leg:
        state.stopped = 1


@njit(error_model="numpy")
def external_contact_verdict_k(
    limits, state, events, k, t, stance, normal, tangential, drift, slip_distance
):
    """Contact verdict for a plant with unilateral contacts: a stance foot without ground
    force counts as lifted in the sliding window (``foot_lifted``); one that has slid more
    than ``slip_distance`` (``drift``, m) is ``slipped`` at once. ``tangential`` is the
    tangential force (its event's value is ``tangential / normal``). Returns (status, leg)."""
    for m in range(N_LEGS):
        lifted = stance[m] and not normal[m] > 0.0
        ratio = tangential[m] / normal[m] if normal[m] > 0.0 else 0.0
        run_event_k(events, state.open_event, SLOT_PULL + m, lifted, t, EV_PULL, m, 0.0, MERGE_MIN)
        flag = FLAG_PULL if lifted else 0
        if (
            window_push_k(state.window_flags[:, : limits.n_window], state.window_counts, m, k, flag)
            > limits.n_allowed
        ):
            return ST_LIFTED, m
        slid = stance[m] and drift[m] > slip_distance
        if slid:
            run_event_k(
                events, state.open_event, SLOT_CONE + m, slid, t, EV_FRICTION, m, ratio, MERGE_MAX
            )
            return ST_SLIPPED, m
    return ST_OK, -1
