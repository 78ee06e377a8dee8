"""Run statuses, event kinds and the rules that turn violations into a verdict.

A run is ``ok`` only if it stayed physically plausible throughout. By default the native
engine's ground is unilateral (the rules under **Unilateral contacts** below, MuJoCo's
too). With ``simulation.strict_contacts = true`` its contacts are bilateral constraints,
so the ground *can* pull on a foot or hold it beyond its friction cone; the loop then
checks this at every stage of every accepted integration step and at every impact, and
these rules decide when it ends the run:

* **Sliding window on the feet.** A sample counts against a stance foot when, at any of
  its integration stages, the ground pulls on it (``F_n < 0``) or holds it outside the
  friction cone (``|F_t| > mu F_n``). A foot fails when more than ``violation_time``
  (default 5 ms) of such samples fall in any window of ``violation_window`` (default
  50 ms): ``foot_lifted`` when most of them pulled, ``slipped`` otherwise. The window
  slides; a clean sample does not reset it, and pulling and slipping add up.
* **Impulses.** At a touchdown (the plastic impact with every foot down) a stance foot
  would lift if the ground had to pull on it with an impulse larger than its share of
  the weight supplies in ``impulse_time`` (default 1 ms, one control sample):
  ``-p_n > (m g / n_stance) * impulse_time`` ends the run as ``foot_lifted``; a
  tangential impulse exceeding the cone by as much, ``|p_t| - mu p_n``, as ``slipped``.
  Smaller pulling impulses are events with their size.
* **The controller's fallbacks are measurements.** A sample whose internal-force QP had
  no solution (the tracking relaxed to keep the feet on the ground, or, where even that
  has none, the clipped minimum-norm voltages) or whose inverse dynamics was singular
  (zero voltages) is an event, and ``summary()`` gives their seconds; the robot's motion
  decides the verdict. With ``simulation.strict_controller = true`` such samples count
  against the controller in the same sliding window, and more than ``violation_time``
  of them in ``violation_window`` is ``control_failed`` (the rule before physical
  verdicts).
* **Unilateral contacts** (the default, ``simulation.strict_contacts = false``). The
  native ground does not hold a foot: a foot whose normal force reaches zero is released (a
  free body until it lands again), one whose ``|F_t|`` reaches ``mu F_n`` slides with
  ``F_t = -mu F_n sign(v_t)`` and sticks again where its sliding velocity returns to
  zero, each located inside the integration step like a touchdown. The rules are then
  MuJoCo's: a planned stance foot off the ground in more than ``violation_time`` of
  any ``violation_window`` is ``foot_lifted``; a stance foot that slid more than
  ``slip_distance`` (default 5 mm, the slides of its stance summed) is ``slipped``; at a
  touchdown a foot that the impact would pull on by more than the impulse bound above is
  released (a smaller pull stays, absorbed by the foot's preload). A sliding contact
  whose normal force has no consistent solution (Painleve's case) ends the run as
  ``contact_inconsistent``.
* **Numerics.** A non-finite state, a rate above ``max_rate`` or an inertia matrix that
  is not positive definite is ``diverged``.
* **Motion.** The hip, the front hip or a knee below ``fall_height``, or the body pitched
  beyond ``pitch_bound`` (default 0.5 rad), is ``fell``; a
  tracking error above ``tracking_bound`` is ``tracking_lost``; a plan out of the legs'
  reach is ``unreachable``.
"""

from __future__ import annotations

import numpy as np

from .._jit import njit

__all__ = ["STATUS_NAMES", "EVENT_NAMES", "FAILURE_STATUSES"]


def codes(n: int) -> tuple:
    """``n`` consecutive codes 0, 1, ... as numpy integers.

    The kernels pass codes on to other kernels. numba types a global Python ``int`` as a
    literal and compiles the callee once more for each literal value (fifteen
    specializations of :func:`add_event_k` and five of :func:`run_event_k` in one run); a
    numpy integer is typed ``int64``, one specialization for all. In Python they serve as
    tuple indices, dictionary keys and in comparisons; they are not ``int`` instances and
    ``json`` does not take them (``int(code)`` where a code leaves the package).
    """
    return tuple(np.int64(i) for i in range(n))


# run statuses (index = code)
(
    ST_OK,
    ST_FELL,
    ST_SLIPPED,
    ST_DIVERGED,
    ST_TRACKING,
    ST_UNREACHABLE,
    ST_LIFTED,
    ST_CONTROL,
    ST_INCONSISTENT,
) = codes(9)
STATUS_NAMES = (
    "ok",
    "fell",
    "slipped",
    "diverged",
    "tracking_lost",
    "unreachable",
    "foot_lifted",
    "control_failed",
    "contact_inconsistent",
)
FAILURE_STATUSES = STATUS_NAMES[1:]

# event kinds (index = code)
(
    EV_LIFTOFF,
    EV_TOUCHDOWN,
    EV_PULL,
    EV_FRICTION,
    EV_PULL_IMPULSE,
    EV_QP,
    EV_CONTACTS_SINGULAR,
    EV_FAILURE,
    EV_IMPULSE_FRICTION,
    EV_CONTROL_SINGULAR,
    EV_ACTUATOR_LIMITED,
    EV_RELAXED,
    EV_RELAX_FAILED,
    EV_RELEASE,
    EV_SLIDE,
    EV_STICK,
    EV_RELAND,
    EV_INCONSISTENT,
    EV_JAM,
) = codes(19)
NO_LEG = np.int64(-1)  # the leg of an event that concerns no leg
EVENT_NAMES = (
    "liftoff",
    "touchdown",
    "pulling_force",
    "friction_exceeded",
    "pulling_impulse",
    "qp_infeasible",
    "contacts_singular",
    "failure",
    "impulse_friction_exceeded",
    "control_singular",
    "actuator_limited",
    "tracking_relaxed",
    "relaxation_failed",
    "foot_released",
    "sliding_started",
    "sliding_stopped",
    "foot_relanded",
    "contact_inconsistent",
    "foot_jammed",
)
# "pulling_force", "friction_exceeded", "qp_infeasible", "control_singular" and
# "actuator_limited" stand for a run of consecutive samples: their time is the run's start,
# their value the most negative normal force, the largest |F_t|/F_n, or the number of
# samples (for "actuator_limited": samples in which the voltage-aware controller relaxed
# the tracking to stay within the motors' rating; not a failure). "qp_infeasible": samples
# whose QP with the ground's constraints (F_n >= F_min, the cone) had no solution with exact
# tracking; of these, "tracking_relaxed" are those the relaxed QP solved (its value the
# largest |E qdd - a*|, rad/s^2) and "relaxation_failed" those it did not (a sample count:
# the minimum-norm voltages, clipped to the rating, were used). The unilateral contacts
# of the native engine: "foot_released" (a foot in contact whose normal force reached zero;
# value: the time it had been in contact since its last touchdown or relanding, s),
# "sliding_started" (|F_t| reached mu F_n; value: the sign of the friction force),
# "sliding_stopped" (the sliding velocity reached zero; value: the foot's slip so far in
# this stance, m), "foot_relanded" (a released foot back on the ground; value: its normal
# impulse, N s), "foot_jammed" (Painleve's case met by a sliding foot: the sliding rows
# have no consistent normal force, and the foot stops by a tangential impact, Genot and
# Brogliato's impact without collision; value: its tangential impulse, N s),
# "contact_inconsistent" (Painleve's case that a jam does not resolve: the run ends).

# flags of one sample in a sliding window
FLAG_PULL = 1
FLAG_CONE = 2

# slots of the open event runs (RunState.open_event): pull A..D, cone A..D, QP, singular,
# limited, relaxed, relaxation failed
SLOT_PULL, SLOT_CONE, SLOT_QP, SLOT_SINGULAR, SLOT_LIMITED, SLOT_RELAXED, SLOT_RELAX_FAILED = (
    np.int64(i) for i in (0, 4, 8, 9, 10, 11, 12)
)
N_SLOTS = 13
# how a run of samples merges into its event's value
MERGE_MIN, MERGE_MAX, MERGE_COUNT = codes(3)


@njit(error_model="numpy")
def add_event_k(events, t, kind, leg, value):
    """Append an event; past the buffer's end it is only counted."""
    n = events.counters[0]
    if n < events.t.shape[0]:
        events.t[n] = t
        events.kind[n] = kind
        events.leg[n] = leg
        events.val[n] = value
    events.counters[0] = n + 1


@njit(error_model="numpy")
def run_event_k(events, open_event, slot, active, t, kind, leg, value, merge):
    """One event per run of consecutive samples in which a condition holds.

    ``open_event[slot]`` is 1 + the index of the run's event, or 0 when no run is open.
    While ``active``, the first sample opens the event and later ones merge ``value``
    into it (minimum, maximum or a sample count); an inactive sample closes the run.
    """
    if not active:
        open_event[slot] = 0
        return
    if open_event[slot] == 0:
        add_event_k(events, t, kind, leg, 1.0 if merge == MERGE_COUNT else value)
        open_event[slot] = events.counters[0]
        return
    e = open_event[slot] - 1
    if e < events.val.shape[0]:
        if merge == MERGE_MIN:
            events.val[e] = min(events.val[e], value)
        elif merge == MERGE_MAX:
            events.val[e] = max(events.val[e], value)
        else:
            events.val[e] += 1.0


@njit(error_model="numpy")
def window_push_k(flags, counts, row, k, new_flags):
    """Slide the window of ``row`` by one sample (sample index ``k``) holding ``new_flags``.

    ``flags`` (rows, n_window) holds the bit flags of the last ``n_window`` samples of
    every row, ``counts`` (rows, 3) the number of samples in the window with a pull flag,
    a cone flag and any flag. The window is a ring indexed by ``k % n_window``: a
    sample's flags leave it exactly ``n_window`` samples later.
    """
    pos = k % flags.shape[1]
    old = flags[row, pos]
    if old & FLAG_PULL:
        counts[row, 0] -= 1
    if old & FLAG_CONE:
        counts[row, 1] -= 1
    if old != 0:
        counts[row, 2] -= 1
    flags[row, pos] = new_flags
    if new_flags & FLAG_PULL:
        counts[row, 0] += 1
    if new_flags & FLAG_CONE:
        counts[row, 1] += 1
    if new_flags != 0:
        counts[row, 2] += 1
    return counts[row, 2]
