"""The immutable result of a run: time series, events, status, and the parameters behind it.

Saved as a folder-free pair of files: ``NAME.npz`` (the recorded arrays, compressed, read
with ``allow_pickle=False``) and ``NAME.json`` (status, events, parameters, summary), both
written atomically; the derived arrays (currents, torques, feet, CoM, ZMP, support) are
recomputed on loading, after every stored array's shape and type are checked.
:meth:`SimulationResult.to_csv` exports the time series.
"""

from __future__ import annotations

import dataclasses
import json
import math
import zipfile
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NoReturn, TypeGuard, cast

import numpy as np

from .._files import (
    read_user_text,
    write_atomic,
)  # write_atomic in __all__: stays importable from here
from ..errors import FuzzyquadError, InputError
from ..model.layout import FIRST_ANGLE_Q, MOTOR_NAMES, N_LEGS, N_LINKS, N_MOTORS, N_Q
from .status import EVENT_NAMES, FAILURE_STATUSES, STATUS_NAMES

__all__ = ["SimulationResult", "load_result", "write_atomic"]

_ARRAYS = (
    "t",
    "q",
    "qd",
    "theta_desired",
    "theta_desired_dot",
    "voltages",
    "currents",
    "torques",
    "k1",
    "k2",
    "forces",
    "stance",
    "accelerations",
    "measured",
    "estimated",
    "zmp",
    "zmp_multibody",
    "support",
    "feet",
)
#: What a result file stores; the rest is recomputed on loading (fuzzyquad.sim.derived).
_STORED = (
    "t",
    "q",
    "qd",
    "theta_desired",
    "theta_desired_dot",
    "voltages",
    "k1",
    "k2",
    "forces",
    "stance",
    "accelerations",
    "measured",
    "estimated",
)
#: Arrays a result saved before the sensing stage lacks: NaN on loading.
_OPTIONAL = ("measured", "estimated")
#: Each array's shape after its n rows, as :meth:`SimulationResult.save` writes it (a
#: decimated result's derived arrays and ``com`` too). Every one is float64 but ``stance``,
#: bool: the compiled kernels that rebuild the derived arrays index them by these shapes.
_SHAPES = {
    "t": (),
    "q": (N_Q,),
    "qd": (N_Q,),
    "theta_desired": (N_LINKS,),
    "theta_desired_dot": (N_LINKS,),
    "voltages": (N_MOTORS,),
    "k1": (N_LINKS,),
    "k2": (N_LINKS,),
    "forces": (N_LEGS, 2),
    "stance": (N_LEGS,),
    "accelerations": (N_Q,),
    "measured": (2 * N_LINKS,),
    "estimated": (2 * N_LINKS,),
    "currents": (N_MOTORS,),
    "torques": (N_MOTORS,),
    "zmp": (),
    "zmp_multibody": (),
    "support": (2,),
    "feet": (N_LEGS, 2),
    "com": (2,),
}


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """Everything a run produced. Arrays are read-only; ``n`` is the number of control samples.

    Attributes
    ----------
    t : (n,) sample times, s
    q, qd : (n, 11) state at each sample
    theta_desired, theta_desired_dot : (n, 9) the plan
    voltages : (n, 8) commanded (held over the sample); currents, torques (n, 8) at the
        sample (torques without the rotor-inertia term)
    k1, k2 : (n, 9) gains in use
    forces : (n, 4, 2) ground force on the feet A, B, C, D (zero off the ground)
    stance : (n, 4) bool
    accelerations : (n, 11) the plant's accelerations at the start of each sample (where
        ``forces`` are)
    measured, estimated : (n, 18) the nine angles then the nine rates as the estimator
        read them (the sensors' output after the latency) and as the controller read
        them (the estimator's output; :mod:`fuzzyquad.sim.sensing`); NaN where no
        command was computed
    zmp : (n,) x of the centre of pressure of the ground forces (NaN where their normal
        components sum to zero or less: no centre of pressure exists)
    zmp_multibody : (n,) x of the ZMP from the links' motion and the external torque
        (:mod:`fuzzyquad.model.zmp`); equal to ``zmp`` up to round-off
    support : (n, 2) [min x, max x] of the stance feet
    feet : (n, 4, 2) foot positions
    events : tuple of dicts with ``time``, ``kind``, ``leg`` and ``value``
    status : "ok" or a failure name; ``ok`` is True when it is "ok"
    controller, scenario, seed, params, perturbations : what produced it
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    theta_desired: np.ndarray
    theta_desired_dot: np.ndarray
    voltages: np.ndarray
    currents: np.ndarray
    torques: np.ndarray
    k1: np.ndarray
    k2: np.ndarray
    forces: np.ndarray
    stance: np.ndarray
    accelerations: np.ndarray
    measured: np.ndarray
    estimated: np.ndarray
    zmp: np.ndarray
    zmp_multibody: np.ndarray
    support: np.ndarray
    feet: np.ndarray
    events: tuple
    status: str
    controller: str
    scenario: str
    seed: int
    params: dict
    perturbations: tuple = ()
    meta: dict = field(default_factory=dict)

    def __post_init__(self):
        # read-only views, not copies: a result holds about 16 MB per 20 s of walking
        for name in _ARRAYS:
            arr = np.asarray(getattr(self, name)).view()
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    # ------------------------------------------------------------------ derived
    @property
    def ok(self) -> bool:
        return self.status == "ok"

    @property
    def theta(self) -> np.ndarray:
        """(n, 9) the nine angles."""
        return self.q[:, FIRST_ANGLE_Q:]

    @property
    def tracking_error(self) -> np.ndarray:
        """(n, 9) th - th_d."""
        return self.q[:, FIRST_ANGLE_Q:] - self.theta_desired

    def events_of(self, kind: str) -> list[dict]:
        return [e for e in self.events if e["kind"] == kind]

    def center_of_mass(self) -> np.ndarray:
        """(n, 2) whole-robot CoM."""
        return np.asarray(self.meta["com"])

    def summary(self) -> dict[str, Any]:
        """Scalar figures of the run (JSON-serializable)."""
        err = self.tracking_error
        n = self.t.size
        stance = self.stance
        fn = self.forces[:, :, 1]
        fn_stance = np.where(stance, fn, np.inf)
        kinds: dict[str, int] = {}
        for e in self.events:
            kinds[e["kind"]] = kinds.get(e["kind"], 0) + 1
        com = self.center_of_mass()
        td = self.events_of("touchdown")
        out = {
            "status": self.status,
            "controller": self.controller,
            "scenario": self.scenario,
            "seed": self.seed,
            "duration_s": float(self.t[-1]) if n else 0.0,
            "samples": int(n),
            "com_x_start_m": float(com[0, 0]) if n else None,
            "com_x_end_m": float(com[-1, 0]) if n else None,
            "touchdowns": len(td),
            "touchdown_order": "".join(e["leg"] for e in td[:8]),
            "rms_tracking_error_rad": dict(
                zip([f"th{i}" for i in range(1, 10)], np.sqrt(np.mean(err**2, axis=0)).tolist())
            ),
            "max_tracking_error_rad": float(np.abs(err).max()) if n else None,
            "min_normal_force_N": float(fn_stance.min()) if n else None,
            "max_friction_ratio": float(
                np.max(
                    np.where(
                        stance & (fn > 0),
                        np.abs(self.forces[:, :, 0]) / np.where(fn > 0, fn, 1),
                        0.0,
                    )
                )
            )
            if n
            else None,
            "peak_voltage_V": dict(zip(MOTOR_NAMES, np.abs(self.voltages).max(axis=0).tolist())),
            "rms_voltage_V": dict(
                zip(MOTOR_NAMES, np.sqrt(np.mean(self.voltages**2, axis=0)).tolist())
            ),
            "peak_current_A": dict(zip(MOTOR_NAMES, np.abs(self.currents).max(axis=0).tolist())),
            "rms_current_A": dict(
                zip(MOTOR_NAMES, np.sqrt(np.mean(self.currents**2, axis=0)).tolist())
            ),
            "events": kinds,
            "actuator_limited_s": self._sample_seconds("actuator_limited"),
            "qp_infeasible_s": self._sample_seconds("qp_infeasible"),
            "tracking_relaxed_s": self._sample_seconds("qp_infeasible")
            - self._sample_seconds("relaxation_failed"),
            "max_relaxation_rad_s2": float(
                max([e["value"] for e in self.events_of("tracking_relaxed")], default=0.0)
            ),
            "relaxation_failed_s": self._sample_seconds("relaxation_failed"),
            "control_singular_s": self._sample_seconds("control_singular"),
            "time_at_voltage_limit_s": self._time_at_voltage_limit(),
            "max_pulling_impulse_Ns": float(
                min([e["value"] for e in self.events_of("pulling_impulse")], default=0.0)
            ),
            "zmp_margin_min_m": _nanmin(
                np.minimum(self.zmp - self.support[:, 0], self.support[:, 1] - self.zmp)
            ),
            "zmp_undefined_samples": int(np.count_nonzero(~np.isfinite(self.zmp))),
            **self._estimation_errors(),
        }
        out.update(self.meta.get("extra_summary", {}))
        return out

    def every(self, step: int) -> SimulationResult:
        """A lighter copy with every ``step``-th sample (and the last): for figures, viewers and
        caches. Its ``summary()`` describes the kept samples; ``meta["decimated"]`` is ``step``."""
        if isinstance(step, bool) or not isinstance(step, int) or step < 1:
            raise InputError(f"step: expected a positive integer, got {step!r}")
        idx = np.arange(0, self.t.size, step)
        if self.t.size and idx[-1] != self.t.size - 1:
            idx = np.append(idx, self.t.size - 1)
        meta = dict(self.meta)
        meta["com"] = self.center_of_mass()[idx]
        meta["decimated"] = step * int(meta.get("decimated", 1))
        return dataclasses.replace(
            self, **{name: getattr(self, name)[idx] for name in _ARRAYS}, meta=meta
        )

    def _estimation_errors(self) -> dict[str, float | None]:
        """RMS and largest error of the controller's angles and rates (estimate - truth)."""
        err = self.estimated - np.concatenate(
            [self.q[:, FIRST_ANGLE_Q:], self.qd[:, FIRST_ANGLE_Q:]], axis=1
        )
        rows = np.all(np.isfinite(err), axis=1)
        out: dict[str, float | None] = {}
        for name, cols in (("angle_rad", slice(0, N_LINKS)), ("rate_rad_s", slice(N_LINKS, None))):
            e = err[rows, cols]
            out[f"estimation_rms_{name}"] = float(np.sqrt(np.mean(e**2))) if e.size else None
            out[f"estimation_max_{name}"] = float(np.abs(e).max()) if e.size else None
        return out

    def _sample_seconds(self, kind: str) -> float:
        """Seconds of the control samples counted by the events of ``kind``."""
        samples = sum(e["value"] for e in self.events_of(kind))
        return float(samples * self.meta.get("sample_time", 1e-3))

    def _time_at_voltage_limit(self) -> float:
        """Time (s) with a commanded voltage at or beyond the motors' V_t."""
        v_t = np.asarray(
            self.meta.get("plant", {}).get("motor", {}).get("V_t", np.inf), dtype=float
        )
        dt = self.meta.get("sample_time", 1e-3)
        if self.t.size == 0:
            return 0.0
        # a decimated result's rows stand for meta["decimated"] samples each
        rows = np.count_nonzero(np.any(np.abs(self.voltages) >= v_t * (1 - 1e-9), axis=1))
        return float(rows * dt * self.meta.get("decimated", 1))

    # ------------------------------------------------------------------ files
    def save(self, path) -> tuple[Path, Path]:
        """Write ``path.npz`` and ``path.json`` atomically; returns both paths."""
        path = _stem(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        # a decimated result keeps its derived arrays: they cannot be recomputed from its rows
        names = _ARRAYS if self.meta.get("decimated", 1) > 1 else _STORED
        arrays = {name: getattr(self, name) for name in names}
        _elide_exact_sensing(arrays, self.q, self.qd)
        if self.meta.get("decimated", 1) > 1:
            arrays["com"] = self.center_of_mass()
        npz = write_atomic(_with(path, ".npz"), lambda fh: np.savez_compressed(fh, **arrays))
        meta = {
            "format": "fuzzyquad-result-1",
            "status": self.status,
            "controller": self.controller,
            "scenario": self.scenario,
            "seed": self.seed,
            "params": self.params,
            "events": list(self.events),
            "perturbations": [dict(p) for p in self.perturbations],
            "meta": {k: v for k, v in self.meta.items() if k not in ("com",)},
            "summary": self.summary(),
        }
        js = write_atomic(_with(path, ".json"), json.dumps(meta, indent=1, default=_json_default))
        return npz, js

    def to_csv(self, path) -> Path:
        """Time series as CSV: t, q (11), qd (11), theta_d (9), voltages (8), k1, k2 (9), forces (8), stance (4)."""
        cols = (
            ["t"]
            + [f"q_{n}" for n in _QN]
            + [f"qd_{n}" for n in _QN]
            + [f"theta_d_{i}" for i in range(1, 10)]
        )
        cols += (
            [f"v_{m}" for m in MOTOR_NAMES]
            + [f"k1_{i}" for i in range(1, 10)]
            + [f"k2_{i}" for i in range(1, 10)]
        )
        cols += [f"F{c}_{leg}" for leg in "ABCD" for c in "xy"] + [
            f"stance_{leg}" for leg in "ABCD"
        ]
        data = np.column_stack(
            [
                self.t,
                self.q,
                self.qd,
                self.theta_desired,
                self.voltages,
                self.k1,
                self.k2,
                self.forces.reshape(-1, 2 * N_LEGS),
                self.stance.astype(float),
            ]
        )
        # nine significant digits (what a reader of a table needs; the .npz keeps every
        # bit), the stance flags as 0/1
        fmt = ["%.9g"] * (data.shape[1] - 4) + ["%d"] * 4
        return write_atomic(
            path,
            lambda fh: np.savetxt(
                fh, data, delimiter=",", fmt=fmt, header=",".join(cols), comments=""
            ),
            text=True,
        )

    def plot(self, what: str = "tracking", ax=None):
        """Plot a view of the run (see :mod:`fuzzyquad.report.figures`); returns the figure.

        A convenience that calls the report layer when used (as python-control's
        ``TimeResponseData.plot``); nothing in the simulation layer imports it.
        """
        from ..report import figures

        return figures.plot_result(self, what, ax=ax)


def _nanmin(x) -> float | None:
    """Smallest finite value, or None when there is none (e.g. the ZMP where the ground pulls)."""
    x = np.asarray(x, dtype=float)
    finite = x[np.isfinite(x)]
    return float(finite.min()) if finite.size else None


_QN = ("x_h", "y_h") + tuple(f"th{i}" for i in range(1, 10))


def _json_default(x):
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    raise TypeError(f"not JSON serializable: {type(x).__name__}")


def _stem(path) -> Path:
    """The common stem of NAME.npz and NAME.json (dots inside NAME are kept)."""
    path = Path(path)
    return (
        path.with_name(path.name[: -len(path.suffix)]) if path.suffix in (".npz", ".json") else path
    )


def _with(stem: Path, suffix: str) -> Path:
    return stem.parent / (stem.name + suffix)


def load_result(path) -> SimulationResult:
    """Read a result written by :meth:`SimulationResult.save` (no pickle involved).

    Parameters
    ----------
    path : str or path
        ``NAME``, ``NAME.npz`` or ``NAME.json``: the pair of files ``save`` wrote.

    Returns
    -------
    SimulationResult
        Equal to the saved one (the derived quantities recomputed by the same code).

    Raises
    ------
    InputError
        When a file is missing, or is not a whole fuzzyquad result (corrupt, truncated,
        from another program, or with an array of another shape or type than ``save``
        writes, or a header field of another type or range: a sample time that is not
        positive, a requested duration that does not fit the recorded rows, a plant that is
        not a valid robot, a malformed perturbation or event), naming the file and the
        array or field. Floating-point arrays of fewer bits
        (float16, float32) are widened to float64, which changes no value; integers,
        complex numbers, wider floats and a ``stance`` that is not bool are refused.
    """
    path = _stem(path)
    js, npz = _with(path, ".json"), _with(path, ".npz")
    for file in (js, npz):
        if not file.exists():
            raise InputError(f"{path}: no saved result ({file} missing)")
    # read apart from the JSON parse so that a file that is not UTF-8 is named as such
    text = read_user_text(js, "fuzzyquad result file", InputError)
    try:
        meta = json.loads(text)
    except ValueError as exc:
        raise InputError(f"{js}: not a readable fuzzyquad result (not JSON: {exc})") from None
    if not isinstance(meta, dict) or meta.get("format") != "fuzzyquad-result-1":
        raise InputError(f"{js}: not a fuzzyquad result file (no format 'fuzzyquad-result-1')")
    missing = [
        k
        for k in ("events", "status", "controller", "scenario", "seed", "params", "meta")
        if k not in meta
    ]
    if missing:
        raise InputError(f"{path}: incomplete fuzzyquad result: {missing[0]} missing")
    header = _checked_header(
        js, meta
    )  # before the archive: a bad field is named even beside a bad .npz
    try:
        # opened here, so that it is closed when numpy fails to read the archive (a file numpy
        # opens itself stays open when its zip directory is damaged)
        with open(npz, "rb") as fh:
            z = np.load(fh, allow_pickle=False)
            if not isinstance(z, np.lib.npyio.NpzFile):  # a single .npy array
                raise ValueError(f"{npz.name} holds one array, not the archive of a result")
            with z:
                arrays = {k: z[k] for k in z.files}
    except FileNotFoundError as exc:
        raise InputError(f"{path}: no saved result ({exc.filename} missing)") from None
    # a damaged archive fails in zipfile (a bad header, a compression method or an encryption
    # flag it does not have: NotImplementedError, RuntimeError), in zlib (a bad deflate
    # stream) or in numpy (a bad array header, or one whose shape asks for more memory than
    # there is); deeply nested JSON in the parser's recursion
    except (
        ValueError,
        OSError,
        EOFError,
        zipfile.BadZipFile,
        UnicodeDecodeError,
        zlib.error,
        NotImplementedError,
        RuntimeError,
        MemoryError,
    ) as exc:
        raise InputError(
            f"{path}: not a readable fuzzyquad result ({type(exc).__name__}: {exc})"
        ) from None
    missing = [k for k in _STORED if k not in arrays and k not in _OPTIONAL]
    if missing:
        raise InputError(f"{path}: incomplete fuzzyquad result: {missing[0]} missing")
    if arrays["t"].ndim != 1 or arrays["t"].shape[0] == 0:
        raise InputError(
            f"{npz}: t: expected shape (n,) with n >= 1 (a run records its start), got "
            f"{arrays['t'].shape}"
        )
    n = arrays["t"].shape[0]
    _restore_exact_sensing(npz, arrays, n)
    if header["decimated"] == 1 and n > header["samples"] + 1:
        raise InputError(
            f"{js}: meta.requested_duration: {header['samples']} samples at meta.sample_time = "
            f"{header['sample_time']:g} s, but the file records {n} (at most one more)"
        )
    extra = dict(meta["meta"])
    decimated = header["decimated"] > 1
    if decimated:
        missing = [k for k in _ARRAYS + ("com",) if k not in arrays]
        if missing:
            raise InputError(f"{path}: incomplete decimated result: {missing[0]} missing")
    for k in _ARRAYS + ("com",) if decimated else _STORED:
        arrays[k] = _conforming(npz, k, arrays[k], n)
    if decimated:
        derived = {k: arrays[k] for k in _ARRAYS if k not in _STORED}
        extra["com"] = arrays["com"]
    else:
        try:
            derived = _recompute(arrays, header)
        except (
            FuzzyquadError
        ) as exc:  # a mass change that makes the plant invalid (an infinite mass)
            raise InputError(f"{js}: cannot rebuild the plant of this result: {exc}") from None
        extra["com"] = derived.pop("com")
    return SimulationResult(
        **{k: arrays[k] for k in _STORED},
        **derived,
        events=tuple(meta["events"]),
        status=meta["status"],
        controller=meta["controller"],
        scenario=meta["scenario"],
        seed=meta["seed"],
        params=meta["params"],
        perturbations=tuple(meta.get("perturbations", [])),
        meta=extra,
    )


#: The fields of each kind of perturbation in a result file (as :meth:`SimulationResult.save` writes them).
_PERTURBATION_FIELDS = {
    "MassChange": ("time", "factor", "link"),
    "TorquePulse": ("start", "duration", "torque"),
    "ForcePulse": ("start", "duration", "force"),
    "SensorNoise": ("level",),
}


def _real(x: Any) -> TypeGuard[float]:
    """A JSON number that is a float (an integer beyond the floats is not)."""
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        return False
    try:
        float(x)
    except OverflowError:
        return False
    return True


def _shown(x) -> str:
    """A value for a message: its repr, cut short (a file may hold anything)."""
    try:
        text = repr(x)
    except ValueError:  # an integer of more digits than Python prints
        text = f"an integer of {x.bit_length()} bits"
    return text if len(text) <= 80 else text[:77] + "..."


def _checked_header(js, meta: dict) -> dict:
    """The fields of a result file's JSON that loading and the result's methods use, each
    checked for its type and range before use (one :class:`~fuzzyquad.errors.InputError`
    naming the field): the plant, the mass changes and pulses, the sample time and the
    requested duration that rebuild the derived arrays, the events that
    :meth:`SimulationResult.summary` counts. Returns ``decimated``, ``plant``,
    ``perturbations`` (the objects), ``sample_time`` and ``samples`` (the run's planned
    control samples)."""
    from ..params import robot_from_dict
    from .driver import MAX_DURATION, MAX_SAMPLES
    from .scenario import ForcePulse, MassChange, SensorNoise, TorquePulse

    def bad(where: str, message: str) -> NoReturn:
        raise InputError(f"{js}: {where}: {message}")

    for key in ("status", "controller", "scenario"):
        if not isinstance(meta[key], str):
            bad(key, f"expected a string, got {_shown(meta[key])}")
    if meta["status"] not in STATUS_NAMES:
        bad("status", f"expected one of {', '.join(STATUS_NAMES)}, got {_shown(meta['status'])}")
    seed = meta["seed"]
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        bad("seed", f"expected a non-negative integer, got {_shown(seed)}")
    if not isinstance(meta["params"], dict):
        bad("params", f"expected a table, got {_shown(meta['params'])}")
    if not isinstance(meta["events"], list):
        bad("events", f"expected a list, got {_shown(meta['events'])}")
    for i, e in enumerate(meta["events"]):
        where = f"events[{i}]"
        if not isinstance(e, dict) or set(e) != {"time", "kind", "leg", "value"}:
            bad(where, f"expected a table of time, kind, leg and value, got {_shown(e)}")
        if not _real(e["time"]):
            bad(f"{where}.time", f"expected a number, got {_shown(e['time'])}")
        if not isinstance(e["kind"], str) or e["kind"] not in EVENT_NAMES:
            bad(
                f"{where}.kind",
                f"expected one of {', '.join(EVENT_NAMES)}, got {_shown(e['kind'])}",
            )
        if e["leg"] is not None and e["leg"] not in ("A", "B", "C", "D"):
            bad(f"{where}.leg", f"expected A, B, C, D or null, got {_shown(e['leg'])}")
        if e["kind"] == "failure":
            if not isinstance(e["value"], str) or e["value"] not in FAILURE_STATUSES:
                bad(f"{where}.value", f"expected a failure status, got {_shown(e['value'])}")
        elif not _real(e["value"]):
            bad(f"{where}.value", f"expected a number, got {_shown(e['value'])}")

    listed = meta.get("perturbations", [])
    if not isinstance(listed, list):
        bad("perturbations", f"expected a list, got {_shown(listed)}")
    kinds = {
        "MassChange": MassChange,
        "TorquePulse": TorquePulse,
        "ForcePulse": ForcePulse,
        "SensorNoise": SensorNoise,
    }
    perturbations = []
    for i, p in enumerate(listed):
        where = f"perturbations[{i}]"
        kind = p.get("type") if isinstance(p, dict) else None
        if not isinstance(kind, str) or kind not in kinds:
            bad(where, f"expected a table with type {', '.join(kinds)}, got {_shown(p)}")
        fields = _PERTURBATION_FIELDS[kind]
        if set(p) != {"type", *fields}:
            bad(where, f"a {kind} has the fields {', '.join(fields)}, got {', '.join(map(str, p))}")
        for f in fields:
            if not _real(p[f]):
                bad(f"{where}.{f}", f"expected a number, got {_shown(p[f])}")
        try:
            perturbations.append(kinds[kind](**{f: p[f] for f in fields}))
        except InputError as exc:
            bad(where, str(exc))

    extra = meta["meta"]
    if not isinstance(extra, dict):
        bad("meta", f"expected a table, got {_shown(extra)}")
    decimated = extra.get("decimated", 1)
    if isinstance(decimated, bool) or not isinstance(decimated, int) or not 1 <= decimated < 2**63:
        bad(
            "meta.decimated",
            f"expected a positive integer (samples per row), got {_shown(decimated)}",
        )
    if "extra_summary" in extra and not isinstance(extra["extra_summary"], dict):
        bad("meta.extra_summary", f"expected a table, got {_shown(extra['extra_summary'])}")
    out: dict[str, Any] = {
        "decimated": decimated,
        "perturbations": tuple(perturbations),
        "plant": None,
    }
    if "sample_time" in extra or decimated == 1:
        dt = extra.get("sample_time")
        if not _real(dt) or not (math.isfinite(dt) and dt > 0):
            bad("meta.sample_time", f"expected a positive number of seconds, got {_shown(dt)}")
        out["sample_time"] = float(dt)
    if "plant" in extra or decimated == 1:
        try:
            # a missing plant (None) is a ConfigError of robot_from_dict's
            out["plant"] = robot_from_dict(cast(Any, extra.get("plant")), source="plant")
        except FuzzyquadError as exc:
            bad("meta.plant", str(exc))
    if decimated == 1:  # the derived arrays are rebuilt over the run's planned samples
        duration = extra.get("requested_duration")
        if not _real(duration) or not (math.isfinite(duration) and 0 < duration <= MAX_DURATION):
            bad(
                "meta.requested_duration",
                f"expected a positive number of seconds up to {MAX_DURATION:g}, got "
                f"{_shown(duration)}",
            )
        samples = duration / out["sample_time"]
        if not samples < MAX_SAMPLES + 1:
            bad(
                "meta.requested_duration",
                f"{duration:g} s at meta.sample_time = {out['sample_time']:g} s is "
                f"{samples:.3g} samples, at most {MAX_SAMPLES:.3g}",
            )
        out["samples"] = int(round(samples))
    return out


def _truth_channels(q, qd) -> np.ndarray:
    return np.concatenate([q[:, FIRST_ANGLE_Q:], qd[:, FIRST_ANGLE_Q:]], axis=1)


def _elide_exact_sensing(arrays: dict, q, qd) -> None:
    """Exact sensing records the state itself: saved as the rows without a command only
    (``NAME_no_command``, bool), so that ideal sensors cost no space. Bit for bit: the
    rows with a command must equal the state's, sign of zero included."""
    truth = _truth_channels(np.asarray(q), np.asarray(qd))
    for name in _OPTIONAL:
        arr = np.asarray(arrays[name])
        empty = np.all(np.isnan(arr), axis=1)
        same = np.array_equal(
            arr[~empty].view(np.int64), np.ascontiguousarray(truth[~empty]).view(np.int64)
        )
        if same:
            del arrays[name]
            arrays[f"{name}_no_command"] = empty


def _restore_exact_sensing(npz, arrays: dict, n: int) -> None:
    """The sensing records of a saved result (:func:`_elide_exact_sensing`); NaN for a
    result saved before the sensing stage recorded them."""
    for name in _OPTIONAL:
        mask = arrays.pop(f"{name}_no_command", None)
        if name in arrays:
            continue
        if mask is None:
            arrays[name] = np.full((n, 2 * N_LINKS), np.nan)
            continue
        if mask.shape != (n,) or mask.dtype != np.bool_:
            raise InputError(
                f"{npz}: {name}_no_command: expected ({n},) booleans, got {mask.shape} {mask.dtype}"
            )
        q = _conforming(npz, "q", arrays["q"], n)
        qd = _conforming(npz, "qd", arrays["qd"], n)
        values = _truth_channels(q, qd)
        values[mask] = np.nan
        arrays[name] = values


def _conforming(npz, name, arr, n) -> np.ndarray:
    """``arr`` as :data:`_SHAPES` and the dtype say (widened to float64 when that is exact,
    C-ordered), or an :class:`~fuzzyquad.errors.InputError` naming the member: a kernel fed
    another shape would read past its rows, and another dtype would compile a new version."""
    shape = (n,) + _SHAPES[name]
    if arr.shape != shape:
        rows = f" ({n} rows like t)" if arr.ndim == 0 or arr.shape[0] != n else ""
        raise InputError(f"{npz}: {name}: expected shape {shape}{rows}, got {arr.shape}")
    if name == "stance":
        if arr.dtype != np.bool_:
            raise InputError(f"{npz}: stance: expected booleans (bool), got {arr.dtype}")
        return np.ascontiguousarray(arr)
    # float16 and float32 values are all float64 values; an int64 or float128 may not be
    if arr.dtype.kind != "f" or arr.dtype.itemsize > 8:
        raise InputError(
            f"{npz}: {name}: expected floating-point numbers (float64), got {arr.dtype}"
        )
    return np.ascontiguousarray(arr, dtype=np.float64)


def _recompute(arrays, header) -> dict:
    """The derived arrays of a loaded result, from its (checked) plant, mass changes and pushes."""
    from .derived import derived_quantities, external_moments, plant_segments

    dt, n = header["sample_time"], header["samples"]
    perturbations = header["perturbations"]
    return derived_quantities(
        plant_segments(header["plant"], perturbations, dt, n),
        arrays["q"],
        arrays["qd"],
        arrays["voltages"],
        arrays["forces"],
        arrays["stance"],
        arrays["accelerations"],
        external_moments(perturbations, arrays["q"][:, 1], dt, n),
    )
