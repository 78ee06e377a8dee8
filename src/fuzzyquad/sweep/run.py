"""Running a sweep: cases on local processes, each finished case written at once, resumable.

Layout of a sweep folder::

    DIR/spec.json            the validated spec
    DIR/parts/<case_id>.json one row per finished case (written atomically: a temporary
                             file, then a rename), also for cases that failed or raised
    DIR/table.parquet        the merged table (pyarrow), DIR/table.csv its CSV export

A rerun with the same folder runs only the cases that have no readable row (no part file,
or one that is empty, torn or not that case's row: see :func:`read_part`), never one
twice; changing the spec reuses every case whose id (the hash of its configuration and
seed) is unchanged.
"""

from __future__ import annotations

import json
import sys
import time
import traceback
from concurrent.futures import as_completed
from pathlib import Path

from .._code import source_hash
from .._cores import check_workers, worker_pool
from .._files import atomic_path, read_user_text, write_atomic
from .._version import __version__
from ..errors import InputError
from .spec import MARGIN_MEASURES, SweepSpec

__all__ = [
    "run_case",
    "run_sweep",
    "read_rows",
    "read_part",
    "read_record",
    "check_resumable",
    "check_scheduler",
    "write_table",
    "sweep_status",
    "spec_record",
]


def _row_head(case: dict) -> dict:
    """The columns that say which case a row is: config, controller, perturbation, seed, ..."""
    return {
        "case_id": case["case_id"],
        "config": case["config"],
        "controller": case["controller"],
        "baseline": case["baseline"],
        **{f"perturbation:{k}": v for k, v in case["perturbation"].items()},
        "seed": case["seed"],
        "duration": case["duration"],
        "engine": case.get("engine", "native"),
        "version": __version__,
        "source": source_hash()[:16],
        **{f"param:{k}": v for k, v in sorted(case["parameters"].items())},
    }


def run_case(case: dict) -> dict:
    """One case's row: every parameter, the status and the measures, the wall time, the
    version. A case that raises is a row with status ``"error"`` and the message.

    With margin measures, the status is that of the unperturbed run, ``KIND_margin`` the
    margin (:func:`fuzzyquad.stability.margin` at the paper's onset and the case's seed:
    the largest value that survives with every value checked below it; None when even
    zero failed) and ``KIND_margin_fails`` the smallest found to fail (None when the bound
    survived; 0.0 when zero failed).
    """
    from ..config import load_config
    from ..sim import simulate
    from ..stability.margins import perturbations_of

    row = _row_head(case)
    t0 = time.perf_counter()
    try:
        cfg = load_config(case["config"], overrides=case["parameters"] or None)
        perturbations = tuple(
            p for kind, value in case["perturbation"].items() for p in perturbations_of(kind, value)
        )
        r = simulate(
            cfg,
            case["controller"],
            case["duration"],
            perturbations,
            case["seed"],
            engine=case.get("engine", "native"),
        )
        s = r.summary()
        row["status"] = r.status
        row["message"] = ""
        for m in case["measures"]:
            if m == "status":
                continue
            if m == "peak_voltage_V":
                row[m] = max(s[m].values())
            elif m == "spectral_radius":
                row[m] = _spectral_radius(cfg, case)
            elif m in MARGIN_MEASURES:
                row[m], row[f"{m}_fails"] = _margin(cfg, case, m.removesuffix("_margin"))
            else:
                row[m] = s[m]
    except Exception as exc:
        row["status"] = "error"
        row["message"] = f"{type(exc).__name__}: {exc}"
        row["traceback"] = traceback.format_exc(limit=5)
    row["wall_s"] = time.perf_counter() - t0
    return row


def _margin(cfg, case, quantity):
    """One margin of the case's configuration, in this process: the paper's onset (t = 3
    s) and the scenarios' sign for a push, the case's seed for the noise (one point: the
    margins over gait phases and seeds are ``fuzzyquad margin``'s)."""
    from ..stability.margins import PAPER_POINT, margin

    found = margin(
        cfg,
        case["controller"],
        quantity,
        **PAPER_POINT,
        seed=case["seed"],
        duration=case["duration"],
        workers=1,
    )
    return found.margin, found.failed


def _spectral_radius(cfg, case) -> float | None:
    """The stride map's spectral radius of the case's gait (with its persistent mass change)."""
    from ..errors import AnalysisError
    from ..sim import MassChange
    from ..stability import StrideMap, analyze

    mass = case["perturbation"].get("mass", 0.0)
    plant = MassChange(0.0, 1.0 + mass).apply(cfg.robot) if mass else None
    try:
        P = StrideMap(
            cfg, case["controller"], plant=plant, workers=1
        )  # cases share the cores as processes
        return analyze(P, P.initial_guess(), sweep=(1.0,), second_jacobian=False).spectral_radius
    except AnalysisError:
        return None


def _in_worker(case, flags):
    """Run a case in a pool worker, with a flag file while it runs: when the worker dies,
    the flags left behind name the cases that were running."""
    flag = Path(flags) / case["case_id"]
    flag.touch()
    row = run_case(case)  # looked up at call time, in the worker: what the worker's module holds
    flag.unlink(missing_ok=True)
    return row


#: How often a case whose worker died is retried before it is recorded as lost.
MAX_RETRIES = 2


def _run_local(todo, workers, done, retried, max_retries, flags: Path):
    """Cases on a pool of local processes. A worker that dies breaks the pool; the cases
    that were running then (their flag files are left) are retried one at a time, each in
    a fresh process, so that a death is the fault of the case that caused it: such a case
    is retried ``max_retries`` times, then recorded as lost. The other unfinished cases go
    back to a new pool."""
    from concurrent.futures.process import BrokenProcessPool

    flags.mkdir(parents=True, exist_ok=True)
    for f in flags.iterdir():  # flags of an earlier, killed driver
        f.unlink()
    remaining = {c["case_id"]: c for c in todo}
    while remaining:
        pool = worker_pool(workers)
        try:
            for fut in as_completed(
                [pool.submit(_in_worker, c, str(flags)) for c in remaining.values()]
            ):
                row = fut.result()
                del remaining[row["case_id"]]
                done(row)
        except BrokenProcessPool:
            pass
        except BaseException:
            # Ctrl-C, SIGTERM (or an error here): drop the queued cases and end the workers
            # at once, their running cases unrecorded; every row written so far stays
            pool.stop()
            raise
        pool.shutdown(wait=True)
        suspects = [remaining[f.name] for f in flags.iterdir() if f.name in remaining]
        for f in flags.iterdir():
            f.unlink()
        if remaining and not suspects:  # died before any flag was written: everyone is a suspect
            suspects = list(remaining.values())
        for c in suspects:
            if max_retries < 1:
                done(
                    {
                        **_row_head(c),
                        "status": "lost",
                        "message": "its worker process died",
                        "wall_s": None,
                    }
                )
            for attempt in range(1, max_retries + 1):
                retried(c)
                try:
                    with worker_pool(1) as pool:
                        done(pool.submit(_in_worker, c, str(flags)).result())
                    break
                except BrokenProcessPool:
                    if attempt == max_retries:
                        done(
                            {
                                **_row_head(c),
                                "status": "lost",
                                "message": f"its worker process died {attempt + 1} times",
                                "wall_s": None,
                            }
                        )
            (flags / c["case_id"]).unlink(missing_ok=True)
            del remaining[c["case_id"]]


def spec_record(spec: SweepSpec, cases: list[dict]) -> dict:
    """What ``DIR/spec.json`` holds: the spec's axes and case ids (for plots and ``--status``;
    rows of cases that a changed spec no longer has stay on disk but are not counted)."""
    return {
        "source": spec.source,
        "name": spec.name,
        "cases": len(cases),
        "case_ids": [c["case_id"] for c in cases],
        "configs": list(spec.configs),
        "controllers": list(spec.controllers),
        "baseline": list(spec.baseline),
        "baseline_parameters": list(spec.baseline_parameters),
        "seeds": spec.seeds,
        "duration": spec.duration,
        "engine": spec.engine,
        "measures": list(spec.measures),
        "perturbation": {k: list(v) for k, v in spec.perturbation},
        "parameters": {k: list(v) for k, v in spec.parameters},
    }


def _part(folder: Path, case_id: str) -> Path:
    return folder / "parts" / f"{case_id}.json"


def read_part(path) -> dict | None:
    """The row in a part file ``parts/<case_id>.json``, or None when it holds no row to trust.

    A row is a JSON object with the file's case id as ``case_id`` and a ``status``
    string. Parts are written atomically and ``fsync``-ed, so a torn one is rare, but what
    the writer does not control can make one: a machine that stopped on a file system that
    does not honour ``fsync``, a copy or a sync of the folder that stopped part way, an
    edit by hand. Whatever the reason, a file that is missing, unreadable, empty, not
    JSON, or not this case's row counts as no row: :func:`run_sweep` runs that case again
    and overwrites the file, and :func:`read_rows` and :func:`sweep_status` leave it out.
    The three share this function so that they agree on which cases are done.
    """
    path = Path(path)
    try:
        row = json.loads(path.read_text(encoding="utf-8"))
    except (ValueError, OSError):  # missing, unreadable, not UTF-8 (a ValueError), not JSON
        return None
    if (
        not isinstance(row, dict)
        or row.get("case_id") != path.stem
        or not isinstance(row.get("status"), str)
    ):
        return None
    return row


def require_pyarrow():
    """The ``pyarrow`` module (the sweep's table), or an :class:`~fuzzyquad.errors.InputError`
    saying how to install it: checked before a sweep runs its first case."""
    try:
        import pyarrow
    except ImportError:
        raise InputError(
            'sweeps write their table with pyarrow: pip install "fuzzyquad[sweep]"'
        ) from None
    return pyarrow


def require_dask():
    """``dask.distributed`` (the sweep extra), or an :class:`~fuzzyquad.errors.InputError`
    saying how to install it: checked before a sweep with a scheduler writes anything."""
    try:
        import dask.distributed as distributed
    except ImportError:
        raise InputError('--scheduler needs dask: pip install "fuzzyquad[sweep]"') from None
    return distributed


def check_scheduler(address: str):
    """``dask.distributed`` after checking that ``address`` is a scheduler's address as Dask
    parses it (``tcp://HOST:PORT``, ``HOST:PORT``, ``tls://...``, ``inproc://...``), or one
    :class:`~fuzzyquad.errors.InputError` naming it: before a sweep writes anything."""
    distributed = require_dask()
    from distributed.comm import parse_address
    from distributed.comm.addressing import parse_host_port

    try:
        scheme, location = parse_address(address)
        if scheme in ("tcp", "tls"):
            parse_host_port(location)
    except (ValueError, TypeError) as exc:
        raise InputError(
            f"--scheduler: {address!r} is not a Dask scheduler address ({exc}); "
            "expected tcp://HOST:PORT"
        ) from None
    return distributed


def _connect(distributed, address: str):
    """A client of the scheduler at ``address``, or one InputError naming it when none answers."""
    try:
        return distributed.Client(address)
    except (OSError, TimeoutError) as exc:  # refused, unreachable, timed out
        raise InputError(
            f"--scheduler {address}: no Dask scheduler answers there "
            f"({type(exc).__name__}: {str(exc).strip(': ') or 'no answer'})"
        ) from None


def run_sweep(
    spec: SweepSpec,
    out,
    *,
    workers: int | None = None,
    progress: bool = True,
    scheduler: str | None = None,
    max_retries: int = MAX_RETRIES,
) -> dict:
    """Run the cases of ``spec`` that ``out`` has no readable row for (:func:`read_part`);
    returns counts.

    ``workers``: local processes (default: the usable cores; 1 runs in this process).
    ``scheduler``: the address of a Dask distributed scheduler (``tcp://host:port``, the
    ``sweep`` extra): the cases run on its workers instead, rows written here as they come.
    ``max_retries``: a case whose worker process dies is run again this many times, then
    recorded with status ``"lost"``.
    """
    require_pyarrow()
    workers = check_workers(workers)
    out = Path(out)
    check_resumable(out)
    # connected before the folder is written: an unreachable scheduler leaves nothing behind
    client = _connect(check_scheduler(scheduler), scheduler) if scheduler is not None else None
    (out / "parts").mkdir(parents=True, exist_ok=True)
    cases = spec.cases()
    write_atomic(out / "spec.json", json.dumps(spec_record(spec, cases), indent=1))
    todo = [c for c in cases if read_part(_part(out, c["case_id"])) is None]
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(
            total=len(cases),
            initial=len(cases) - len(todo),
            desc=f"sweep {spec.name}",
            unit="case",
            file=sys.stderr,
        )
    counts = {"failed": 0, "errors": 0, "retried": 0}

    def show():
        if bar is not None:
            bar.set_postfix(counts, refresh=False)

    def done(row):
        write_atomic(_part(out, row["case_id"]), json.dumps(row))
        counts["failed"] += row["status"] != "ok"
        counts["errors"] += row["status"] in ("error", "lost")
        if bar is not None:
            show()
            bar.update(1)

    def retried(case):
        counts["retried"] += 1
        show()

    if client is not None:
        import dask.distributed as distributed

        with client:
            futures = {
                client.submit(run_case, c, key=f"case-{c['case_id']}", pure=False): c for c in todo
            }
            for fut in distributed.as_completed(futures):
                try:
                    row = fut.result()
                except Exception as exc:
                    row = {
                        **_row_head(futures[fut]),
                        "status": "lost",
                        "message": f"{type(exc).__name__}: {exc}",
                        "wall_s": None,
                    }
                done(row)
    elif workers == 1:
        for c in todo:
            done(run_case(c))
    else:
        _run_local(todo, workers, done, retried, max_retries, out / "running")
    if bar is not None:
        bar.close()
    write_table(out, [c["case_id"] for c in cases])
    return {
        "cases": len(cases),
        "ran": len(todo),
        "reused": len(cases) - len(todo),
        "failed_in_this_run": counts["failed"],
        "errors_in_this_run": counts["errors"],
        "retried_in_this_run": counts["retried"],
    }


def read_rows(out, case_ids=None) -> list[dict]:
    """The readable rows on disk (:func:`read_part`; for ``case_ids`` only, in that order,
    when given). A part file without a readable row is left out: the next
    :func:`run_sweep` runs its case again."""
    folder = Path(out) / "parts"
    files = (
        sorted(folder.glob("*.json"))
        if case_ids is None
        else [folder / f"{c}.json" for c in case_ids]
    )
    return [row for row in map(read_part, files) if row is not None]


def write_table(out, case_ids=None) -> Path:
    """Merge the rows into ``table.parquet`` (and ``table.csv``)."""
    import pyarrow as pa
    import pyarrow.csv as pacsv
    import pyarrow.parquet as pq

    rows = read_rows(out, case_ids)
    columns = sorted({k for r in rows for k in r if k != "traceback"})
    table = pa.table({c: [r.get(c) for r in rows] for c in columns}) if rows else pa.table({})
    path = Path(out) / "table.parquet"
    with atomic_path(path) as tmp:
        pq.write_table(table, tmp)
    if rows:
        with atomic_path(path.with_suffix(".csv")) as tmp:
            pacsv.write_csv(table, tmp)
    return path


#: The fields of ``spec.json`` (:func:`spec_record`) and what each must be.
_RECORD_FIELDS: dict[str, type | tuple[type, ...]] = {
    "name": str,
    "cases": int,
    "case_ids": list,
    "configs": list,
    "controllers": list,
    "baseline": list,
    "baseline_parameters": list,
    "seeds": int,
    "duration": (int, float),
    "measures": list,
    "perturbation": dict,
    "parameters": dict,
}


def read_record(out) -> dict:
    """A sweep folder's ``spec.json`` (:func:`spec_record`).

    Raises
    ------
    InputError
        When ``out`` is not a folder or has no ``spec.json``, or when that file cannot be
        read, is not UTF-8 JSON (truncated, edited, another program's file of that name)
        or not a sweep record (another shape, a field missing or of another type, case
        ids that do not match their count): one message naming the file. Unlike a part
        file, which a resumed sweep rewrites, the record is what ``--status`` and the plots
        trust for the cases a folder should hold, so it is never guessed at.
    """
    out = Path(out)
    path = out / "spec.json"
    if not out.exists():
        raise InputError(f"{out}: no such sweep folder")
    if not out.is_dir():
        raise InputError(f"{out}: a file, not a sweep folder")
    if not path.exists():
        raise InputError(f"{out}: not a sweep folder (no spec.json)")
    text = read_user_text(path, "sweep record", InputError)
    try:
        record = json.loads(text)
    except ValueError as exc:
        raise InputError(f"{path}: not a sweep record: not JSON ({exc})") from None
    if not isinstance(record, dict):
        raise InputError(
            f"{path}: not a sweep record: expected a JSON object, got {type(record).__name__}"
        )
    for key, kind in _RECORD_FIELDS.items():
        if key not in record:
            raise InputError(
                f"{path}: not a sweep record of this fuzzyquad: no {key!r} (an older version's, or "
                "another program's file)"
            )
        if isinstance(record[key], bool) or not isinstance(record[key], kind):
            raise InputError(f"{path}: not a sweep record: {key} is {record[key]!r}")
    ids = record["case_ids"]
    if not all(isinstance(c, str) for c in ids) or len(ids) != record["cases"]:
        raise InputError(f"{path}: not a sweep record: case_ids are not {record['cases']} case ids")
    for key in ("configs", "controllers", "baseline", "baseline_parameters", "measures"):
        if not all(isinstance(v, str) for v in record[key]):
            raise InputError(f"{path}: not a sweep record: {key} is {record[key]!r}")
    for key in ("perturbation", "parameters"):
        if not all(isinstance(v, list) and v for v in record[key].values()):
            raise InputError(f"{path}: not a sweep record: {key} is {record[key]!r}")
    return record


def check_resumable(out) -> None:
    """An :class:`~fuzzyquad.errors.InputError` when ``out`` holds a ``spec.json`` that is
    not a readable sweep record (:func:`read_record`).

    A sweep into ``out`` rewrites that file; one that is not a sweep record may be another
    program's, or the folder another one than meant, so it is refused, not overwritten. A
    folder without ``spec.json`` (a new one) is fine.
    """
    out = Path(out)
    if out.is_dir() and (out / "spec.json").exists():
        try:
            read_record(out)
        except InputError as exc:
            raise InputError(
                f"{exc}; a sweep into {out} would overwrite it: remove the file, or choose another "
                "--out"
            ) from None


def sweep_status(out) -> dict:
    """A summary of a sweep on disk: cases expected, done (with a readable row,
    :func:`read_part`), missing (the cases the next :func:`run_sweep` runs), by status."""
    spec = read_record(out)
    rows = read_rows(out, spec["case_ids"])
    by_status: dict[str, int] = {}
    for r in rows:
        by_status[r["status"]] = by_status.get(r["status"], 0) + 1
    return {
        "name": spec["name"],
        "cases": spec["cases"],
        "done": len(rows),
        "missing": spec["cases"] - len(rows),
        "by_status": by_status,
    }
