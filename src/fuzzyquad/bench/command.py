"""``python -m fuzzyquad.bench``: the suite or one of its parts, as JSON."""

from __future__ import annotations

import argparse
import json

from .suite import SuiteSizes, machine_info, run_suite

__all__ = ["main"]

#: Default timed runs of each part.
_REPEATS = {"walk": 5, "kernels": 5, "stability": 3}


def _walk(args) -> dict:
    from ..config import load_config
    from .walks import bench_walks

    sizes = SuiteSizes(
        repeats=args.repeats, walk_duration=args.duration, mujoco_duration=args.duration
    )
    out = bench_walks(load_config(args.preset), sizes, args.mujoco, args.controller)
    del out["result"]
    return {"controller": args.controller, "simulated_s": args.duration, **out}


def _kernels(args) -> dict:
    from ..config import load_config
    from ..sim import simulate
    from ..sim.driver import resolve_controller
    from .kernels import bench_kernels

    cfg = load_config(args.preset)
    walk = simulate(cfg, "fuzzy", args.duration)  # the states the kernels are timed at
    controller = resolve_controller("fuzzy", cfg)
    return {
        "calls": args.calls,
        **bench_kernels(walk, cfg.robot, controller, args.calls, args.repeats),
    }


def _stability(args) -> dict:
    from .tools import bench_stability_tools

    return bench_stability_tools(args.preset, args.repeats)


def main(argv: list[str] | None = None) -> int:
    """Run the part named on the command line; print its figures as JSON. Returns 0."""
    parser = argparse.ArgumentParser(
        prog="python -m fuzzyquad.bench",
        description="the benchmark suite (fuzzyquad bench) or one of its parts, as JSON",
    )
    parser.add_argument(
        "which",
        choices=["suite", "walk", "kernels", "stability"],
        help="suite: every figure; walk: the nominal walk; kernels: the loop's kernels "
        "over the walk's states; stability: stride map, Poincare analysis, margins",
    )
    parser.add_argument("--preset", default="paper", help="preset name or TOML file")
    parser.add_argument("--repeats", type=int, default=None, help="timed runs (rounds)")
    parser.add_argument(
        "--duration", type=float, default=20.0, help="walk, kernels: simulated seconds"
    )
    parser.add_argument("--calls", type=int, default=4000, help="kernels: states per run")
    parser.add_argument(
        "--controller", default="fuzzy", choices=["fuzzy", "backstepping"], help="walk"
    )
    parser.add_argument(
        "--mujoco", action="store_true", help="walk: also the MuJoCo-plant walk, interleaved"
    )
    parser.add_argument(
        "--quick", action="store_true", help="suite: skip stability, sweeps, reproduce"
    )
    args = parser.parse_args(argv)
    if args.which == "suite":
        print(json.dumps(run_suite(quick=args.quick, preset=args.preset, progress=True), indent=2))
        return 0
    args.repeats = args.repeats or _REPEATS[args.which]
    if args.calls < 1 or args.repeats < 1 or not args.duration > 0:
        parser.error("--calls, --repeats and --duration must be positive")
    part = {"walk": _walk, "kernels": _kernels, "stability": _stability}[args.which]
    out = {
        "benchmark": args.which,
        "preset": args.preset,
        "repeats": args.repeats,
        **part(args),
        "machine": machine_info(),
    }
    print(json.dumps(out, indent=2))
    return 0
