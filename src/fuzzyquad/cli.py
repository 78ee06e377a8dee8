"""The ``fuzzyquad`` command line.

Subcommands:

* ``demo``: load a preset and print the robot's key numbers (mass, mass-matrix
  condition number, standing-pose foot positions); ``--json`` for scripts.
* ``export``: write the robot as MJCF or URDF.
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from .errors import FuzzyquadError

__all__ = ["main"]


def _robot(args):
    from .params import load_robot

    return load_robot(args.preset)


def cmd_demo(args) -> dict:
    from . import model

    robot = _robot(args)
    q = model.standing_pose(robot, args.height)
    M = model.mass_matrix(robot, q)
    Mt = model.mass_matrix(robot, q, armature=True)
    v, forces = model.holding_voltages(robot, q)
    return {
        "preset": robot.name,
        "source": robot.source,
        "total_mass_kg": robot.total_mass,
        "standing_pose": {
            "rear_hip_height_m": args.height,
            "q": q.tolist(),
            "foot_positions_m": {leg: p.tolist() for leg, p in zip("ABCD", model.foot_positions(robot, q))},
            "center_of_mass_m": model.center_of_mass(robot, q).tolist(),
        },
        "mass_matrix_condition_number": float(np.linalg.cond(M)),
        "mass_matrix_with_rotors_condition_number": float(np.linalg.cond(Mt)),
        "holding_voltages_V": dict(zip(model.MOTOR_NAMES, v.tolist())),
        "holding_normal_forces_N": dict(zip("ABCD", forces[:, 1].tolist())),
    }


def _print_demo(res: dict) -> None:
    sp = res["standing_pose"]
    print(f"robot preset      : {res['preset']}  ({res['source']})")
    print(f"total mass        : {res['total_mass_kg']:.3f} kg")
    print(f"cond(M)           : {res['mass_matrix_condition_number']:.4g} (links), "
          f"{res['mass_matrix_with_rotors_condition_number']:.4g} (with rotors)")
    print(f"standing pose     : rear hip at height {sp['rear_hip_height_m']} m, knees forward")
    for leg, (x, y) in sp["foot_positions_m"].items():
        print(f"  foot {leg}          : x = {x:+.6f} m, y = {y:+.2e} m")
    cx, cy = sp["center_of_mass_m"]
    print(f"  centre of mass  : x = {cx:+.6f} m, y = {cy:+.6f} m")
    print("holding voltages  : " + ", ".join(f"{k} {v:+.2f} V" for k, v in res["holding_voltages_V"].items()))
    print("normal forces     : " + ", ".join(f"{k} {v:.2f} N" for k, v in res["holding_normal_forces_N"].items()))


def cmd_export(args) -> dict:
    from .model import standing_pose
    from .model.export import write_model

    robot = _robot(args)
    path = write_model(robot, args.output, fmt=args.format, pose=standing_pose(robot))
    return {"written": str(path)}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="fuzzyquad", description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    demo = sub.add_parser("demo", help="print the robot's key numbers for a preset")
    demo.add_argument("--preset", default="paper", help="preset name or TOML path (default: paper)")
    demo.add_argument("--height", type=float, default=1.05, help="rear hip height of the standing pose, m")
    demo.add_argument("--json", action="store_true", help="print JSON")
    demo.set_defaults(func=cmd_demo, show=_print_demo)
    export = sub.add_parser("export", help="write the robot as MJCF (.xml) or URDF (.urdf)")
    export.add_argument("output", help="output file; the format follows the suffix")
    export.add_argument("--preset", default="paper")
    export.add_argument("--format", choices=("mjcf", "urdf"), default=None)
    export.add_argument("--json", action="store_true")
    export.set_defaults(func=cmd_export, show=lambda r: print(f"wrote {r['written']}"))
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        result = args.func(args)
    except FuzzyquadError as exc:
        print(f"fuzzyquad: error: {exc}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        args.show(result)
    return 0
