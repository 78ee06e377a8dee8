"""The gait's stride map: one gait cycle of the closed loop, on the admissible states.

The section is the instant just after the touchdown of the last leg in the gait order
(D in the crawl A, C, B, D): all four feet are on the ground and at rest. There the
closed loop has no other memory: the planner restarts its support phase from the hip
state and the footholds, the fuzzy gains depend on the current error only, and the
controller's sample clock is restarted at the section (a digital controller whose clock
ran on would carry the phase of the touchdown within a sample and the voltage held
since the last sample as two more states; restarting it makes the map a function of the
mechanical state alone; docs/paper-map.md).

**Coordinates (dimension 9).** With four feet pinned, the eleven coordinates ``q`` have
three degrees of freedom for given footholds, and the footholds add three more (their
spacing; the common translation is removed); the velocities that keep the feet at rest
have three. So::

    x = (x_h - x_A, y_h, th9, x_B - x_A, x_C - x_A, x_D - x_A, xd_h, yd_h, thd9)

the rear hip relative to foot A, its height, the body pitch, feet B, C, D relative to
foot A, and the rear hip's and the body's rates. The legs' angles and rates follow by
inverse kinematics (knees as in the gait). Every ``x`` is admissible, and every
admissible state has one ``x``: perturbations never leave the set on which the gait lives.
"""

from __future__ import annotations

import dataclasses
import threading
from concurrent.futures import ThreadPoolExecutor
from typing import NamedTuple

import numpy as np

from .._cores import check_workers
from ..control.backstepping import ctrl_work
from ..control.gait import GaitPlan, start_support_k
from ..errors import AnalysisError, InputError, ReachError
from ..model.dynamics import dyn_work
from ..model.ik import leg_ik
from ..model.layout import (
    BODY_LINK,
    BODY_Q,
    LEGS,
    N_LEGS,
    N_LINKS,
    N_Q,
    SHANK_Q,
    THIGH_Q,
    same_model,
)
from ..params import Robot
from ..sim.driver import limits_record, resolve_config, resolve_controller
from ..sim.loop import Output, empty_output, events_buffer, run_segment_k, run_state, sim_work
from ..sim.sensing import sensor_arrays
from ..sim.status import ST_OK, STATUS_NAMES

__all__ = ["StrideMap", "COORDINATES"]


class _Lane(NamedTuple):
    """The arrays one gait cycle writes: one lane per thread of :meth:`StrideMap.map_many`."""

    out: Output
    events: np.record
    noise: np.ndarray
    external: np.ndarray
    dyn_ws: np.record
    ctrl_ws: np.record
    sim_ws: np.record


#: Names of the section coordinates.
COORDINATES = (
    "x_h - x_A",
    "y_h",
    "th9",
    "x_B - x_A",
    "x_C - x_A",
    "x_D - x_A",
    "xd_h",
    "yd_h",
    "thd9",
)


class StrideMap:
    """The Poincare map of the walking closed loop (plant + digital controller + planner).

    Parameters
    ----------
    config : Config, preset name or TOML path
    controller : "fuzzy", "backstepping" or a Controller
    plant : Robot, optional
        The true robot (default the nominal one): a persistent model error such as a
        heavier body gives the perturbed gait's map.
    max_cycles : float
        A cycle that has not ended after this many nominal cycle times is an error.
    workers : int, optional
        Threads of :meth:`map_many` (the compiled cycle runs without the GIL); default
        the usable cores. Use 1 inside processes that already share the cores.

    Notes
    -----
    ``P = StrideMap(...)``; ``P(x)`` runs one compiled gait cycle from the section
    state ``x`` (:data:`COORDINATES`) to the same touchdown one cycle later and returns
    its section coordinates, translation removed. A cycle that fails (a failure status,
    a leg out of reach) raises :class:`~fuzzyquad.errors.AnalysisError`.

    The cycle runs the configuration's sensing stage without noise (the map is
    deterministic) and without the encoders' quantization: a quantized loop's map is a
    staircase (Jacobian zero or infinite) with no exact fixed point, and the
    quantization, half a count (1.9e-5 rad on `rated`), is a bounded error about the
    smooth loop's orbit. Biases, differences, latency and the estimator stay in. The
    estimator starts afresh at the section (docs/sensing.md shows it is forgotten
    within a stride).
    """

    dimension = len(COORDINATES)
    coordinates = COORDINATES

    def __init__(
        self,
        config="paper",
        controller="fuzzy",
        *,
        plant=None,
        max_cycles: float = 1.5,
        workers: int | None = None,
    ):
        self.config = cfg = resolve_config(config)
        self.controller = ctrl = resolve_controller(controller, cfg)
        if plant is not None and not isinstance(plant, Robot):
            raise InputError(f"plant: expected a Robot or None, got {plant!r}")
        if not (isinstance(max_cycles, (int, float)) and 1.0 < max_cycles < 100.0):
            raise InputError(f"max_cycles: expected a number in (1, 100), got {max_cycles!r}")
        self.workers = check_workers(workers)
        self.nominal = ctrl.robot
        self.plant = self.nominal if plant is None else plant
        self.plan = GaitPlan(self.nominal, cfg.gait)
        self.last_leg = int(self.plan.arrays.order[-1])
        self.n_max = int(round(max_cycles * cfg.gait.cycle_time / cfg.control.sample_time))
        self._limits = limits_record(cfg, self.plant, self.plan)
        # the sensing stage starts afresh at the section (docs/sensing.md: it forgets its
        # start within a stride); the map is of the loop without the encoders'
        # quantization, a bounded error (half a count) that makes the map a staircase
        # whose Jacobian is zero or infinite, and leaves no exact fixed point to find
        smooth = dataclasses.replace(
            cfg, sensing=dataclasses.replace(cfg.sensing, encoder_counts=0)
        )
        self._sensors = sensor_arrays(smooth, self.plant.motors.gear_ratio)
        self._lanes = [self._lane()]
        self.evaluations = 0
        self.last_cycle_time = np.nan
        self._knee = cfg.gait.knee

    def _lane(self) -> _Lane:
        rows = self.n_max + 1
        out = empty_output(rows)
        # the events buffer has the simulations' size, so that both share one compiled loop
        return _Lane(
            out,
            events_buffer(),
            np.zeros((rows, 2 * N_LINKS)),
            np.zeros(N_Q),
            dyn_work(),
            ctrl_work(),
            sim_work(),
        )

    # ------------------------------------------------------------------ coordinates
    def state(self, x) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(q, qd, footholds)`` of the section coordinates ``x`` (foot A at x = 0)."""
        x = np.asarray(x, dtype=float)
        if x.shape != (self.dimension,) or not np.all(np.isfinite(x)):
            raise InputError(f"x: expected {self.dimension} finite section coordinates, got {x!r}")
        robot = self.nominal
        xh, yh, th9, xb, xc, xd, vx, vy, w9 = x
        footholds = np.array([[0.0, 0.0], [xb, 0.0], [xc, 0.0], [xd, 0.0]])
        l9 = robot.links.length[BODY_LINK]
        rear = np.array([xh, yh])
        front = rear + l9 * np.array([np.cos(th9), np.sin(th9)])
        v_rear = np.array([vx, vy])
        v_front = v_rear + l9 * w9 * np.array([-np.sin(th9), np.cos(th9)])
        q = np.zeros(N_Q)
        qd = np.zeros(N_Q)
        q[:2], q[BODY_Q] = rear, th9
        qd[:2], qd[BODY_Q] = v_rear, w9
        for m, leg in enumerate(LEGS):
            hip, v_hip = (rear, v_rear) if m < 2 else (front, v_front)
            try:
                angles, rates = leg_ik(
                    robot,
                    leg,
                    hip,
                    footholds[m],
                    knee=self._knee,
                    hip_velocity=v_hip,
                    foot_velocity=(0.0, 0.0),
                )
            except ReachError as exc:
                raise AnalysisError(
                    f"stride map: section state out of the legs' reach: {exc}"
                ) from None
            q[THIGH_Q[m]], q[SHANK_Q[m]] = angles
            qd[THIGH_Q[m]], qd[SHANK_Q[m]] = rates
        return q, qd, footholds

    def coordinates_of(self, q, qd, footholds) -> np.ndarray:
        """Section coordinates of a state with all four feet down (translation removed)."""
        xa = footholds[0, 0]
        return np.array(
            [
                q[0] - xa,
                q[1],
                q[BODY_Q],
                footholds[1, 0] - xa,
                footholds[2, 0] - xa,
                footholds[3, 0] - xa,
                qd[0],
                qd[1],
                qd[BODY_Q],
            ]
        )

    # ------------------------------------------------------------------ the map
    def _cycle(self, x, lane: _Lane):
        q, qd, footholds = self.state(x)
        plan = np.zeros_like(self.plan.initial_plan_state(q, footholds))
        start_support_k(self.plan.arrays, plan, 0.0, float(q[0]), float(qd[0]), footholds)
        st = run_state(q, footholds, plan, self._limits.n_window, qd0=qd, stop_leg=self.last_leg)
        stance = np.ones(N_LEGS, dtype=np.bool_)
        events = lane.events
        events.counters[:] = 0  # only entries below the counters are read: the buffer is as new
        lane.sim_ws.share_model = int(
            same_model(self.plant.arrays, self.nominal.arrays)
        )  # (plant is public)
        status = run_segment_k(
            self.plant.arrays,
            self.nominal.arrays,
            self.plan.arrays,
            self.controller.arrays,
            self.controller.fuzzy.arrays,
            self._limits,
            lane.external,
            lane.noise,
            self._sensors,
            0,
            self.n_max,
            st,
            stance,
            lane.out,
            events,
            lane.dyn_ws,
            lane.ctrl_ws,
            lane.sim_ws,
        )
        rows = int(events.counters[1])
        if status != ST_OK:
            raise AnalysisError(
                f"stride map: the cycle ended as {STATUS_NAMES[status]} at "
                f"t = {lane.out.t[max(rows - 1, 0)]:.4f} s"
            )
        if not st.stopped:
            raise AnalysisError(
                f"stride map: leg {LEGS[self.last_leg]} did not land within "
                f"{self.n_max * self._limits.dt:.3f} s"
            )
        return st, rows

    def __call__(self, x) -> np.ndarray:
        self.evaluations += 1
        st, _ = self._cycle(x, self._lanes[0])
        self.last_cycle_time = float(st.touchdown_time)
        return self.coordinates_of(st.q, st.qd, st.footholds)

    def map_many(self, xs) -> list[np.ndarray]:
        """``[P(x) for x in xs]``, the cycles run side by side on :attr:`workers` threads.

        Each thread has its own arrays and takes the next ``x`` not yet taken (a thread
        slowed by the machine takes fewer); a cycle's result does not depend on the
        arrays' history, so the results are those of the sequential calls, bit for bit.
        The first failing ``x`` (in the order of ``xs``) raises its error (an
        :class:`~fuzzyquad.errors.AnalysisError` for a cycle that failed, an
        :class:`~fuzzyquad.errors.InputError` for a malformed ``x``) after all cycles have
        run; :attr:`evaluations` counts every cycle run. ``last_cycle_time`` is that of
        the last ``x``.
        """
        xs = list(xs)
        threads = min(self.workers, len(xs))
        if threads <= 1:
            return [self(x) for x in xs]
        while len(self._lanes) < threads:
            self._lanes.append(self._lane())
        results: list = [None] * len(xs)
        taken = iter(range(len(xs)))
        lock = threading.Lock()

        def run(lane):
            while True:
                with lock:
                    i = next(taken, None)
                if i is None:
                    return
                try:
                    st, _ = self._cycle(xs[i], lane)
                    results[i] = (
                        self.coordinates_of(st.q, st.qd, st.footholds),
                        float(st.touchdown_time),
                    )
                except Exception as exc:
                    results[i] = exc

        with ThreadPoolExecutor(threads) as pool:
            list(pool.map(run, self._lanes[:threads]))
        self.evaluations += len(xs)
        for r in results:
            if isinstance(r, Exception):
                raise r
        self.last_cycle_time = results[-1][1]
        return [y for y, _ in results]

    def trajectory(self, x) -> dict:
        """One cycle from ``x``, sample by sample: ``t``, ``q``, ``qd`` (copies), and the
        cycle's duration ``T``."""
        self.evaluations += 1
        lane = self._lanes[0]
        st, rows = self._cycle(x, lane)
        return {
            "t": lane.out.t[:rows].copy(),
            "q": lane.out.q[:rows].copy(),
            "qd": lane.out.qd[:rows].copy(),
            "T": float(st.touchdown_time),
        }

    def initial_guess(self, cycles: int = 3) -> np.ndarray:
        """The section state after ``cycles`` cycles of the walk from the standing start
        (which is itself a section state: feet where the nominal gait has them at the last
        leg's touchdown, at rest)."""
        q0, footholds = self.plan.initial_state()
        x = self.coordinates_of(q0, np.zeros(N_Q), footholds)
        for _ in range(cycles):
            x = self(x)
        return x

    def __repr__(self) -> str:
        return (
            f"StrideMap(controller={self.controller.name!r}, plant={self.plant.name!r}, "
            f"dimension={self.dimension})"
        )
