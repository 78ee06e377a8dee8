"""Sweeps: many runs over grids of parameters, perturbations and seeds, resumable.

Data flow: ... -> simulation, stability -> **sweep** -> report and CLI. A spec (TOML)
expands to cases (:mod:`.spec`); they run on local processes, each finished case written
at once, and merge into a Parquet table (:mod:`.run`).
"""

from .run import read_rows, run_case, run_sweep, sweep_status, write_table
from .spec import MEASURES, SweepSpec, load_spec, spec_from_dict

__all__ = [
    "SweepSpec",
    "load_spec",
    "spec_from_dict",
    "MEASURES",
    "run_case",
    "run_sweep",
    "read_rows",
    "write_table",
    "sweep_status",
]
