"""The gait of the `rated` preset, found by a documented search (python docs/rated_gait.py).

The robot of Table 1 saturates its motors at V_t = 48 V. This script scans the gait's
knee direction, hip height, step length, swing and support times and touchdown speed
(apex 0.05 m, at mid swing) and runs the nominal 20 s walk of each with both controllers, twice:

1. *unlimited*: the `paper` motors (no saturation, the controller unaware of the limit);
   the peak commanded voltage of every motor is recorded;
2. *rated*: the plant saturates at 48 V and the controller keeps its voltages within it
   (`control.voltage_aware`).

**The rule.** A gait qualifies when both controllers walk 20 s with status `ok` in both
settings, and in the unlimited one every motor's peak stays within the rating with a 10%
margin (<= 43.2 V), so that the rating is respected by the gait itself and not only by the
limiter. Among those, the fastest (step length / cycle time) is chosen; ties go to the
lower peak voltage. When no gait qualifies, the closest one is kept: among the gaits
that walk in every setting, the one with the lowest unlimited peak. A summary (the rule,
the outcome, the chosen gait and the few nearest to it) goes to docs/motors.md between
the markers, every scanned gait to docs/data/rated-gait-search.csv; ``--dry`` prints both
instead.
"""

from __future__ import annotations

import csv
import io
import itertools
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import fuzzyquad as fq

V_T = 48.0
MARGIN = 0.9
GRID = {
    "knee": ("back", "front"),
    "hip_height": (1.05, 1.10, 1.125, 1.15),
    "step_length": (0.15, 0.20, 0.25, 0.30),
    "swing_time": (0.6, 0.9, 1.2),
    "support_time": (0.25, 0.5),
    "touchdown_speed": (0.05, 0.02),
}
FIXED = {"apex_height": 0.05}
BEGIN, END = "<!-- rated-gait-table: begin -->", "<!-- rated-gait-table: end -->"


def gaits():
    keys = list(GRID)
    for values in itertools.product(*(GRID[k] for k in keys)):
        yield dict(zip(keys, values), **FIXED)


def evaluate(gait: dict) -> dict:
    """Both controllers, unlimited and rated; a gait out of the legs' reach is marked so."""
    overrides = {f"gait.{k}": v for k, v in gait.items()}
    row = dict(gait)
    try:
        unlimited = fq.load_config("paper", overrides=overrides)
        rated = fq.load_config(
            "paper", overrides={**overrides, "motor.saturate": True, "control.voltage_aware": True}
        )
        runs = {}
        for ctrl in ("fuzzy", "backstepping"):
            runs["unlimited", ctrl] = fq.simulate(unlimited, ctrl, 20.0).summary()
            runs["rated", ctrl] = fq.simulate(rated, ctrl, 20.0).summary()
    except fq.ConfigError:
        row.update(status="out of reach", qualifies=False)
        return row
    cycle = 4 * (gait["swing_time"] + gait["support_time"])
    row["speed"] = gait["step_length"] / cycle
    row["peak_unlimited"] = max(
        max(runs["unlimited", c]["peak_voltage_V"].values()) for c in ("fuzzy", "backstepping")
    )
    row["statuses"] = {f"{k[0]} {k[1]}": v["status"] for k, v in runs.items()}
    row["limited_s"] = max(
        runs["rated", c]["actuator_limited_s"] for c in ("fuzzy", "backstepping")
    )
    all_ok = all(v["status"] == "ok" for v in runs.values())
    row["status"] = (
        "ok" if all_ok else ", ".join(f"{k}: {v}" for k, v in row["statuses"].items() if v != "ok")
    )
    row["qualifies"] = all_ok and row["peak_unlimited"] <= MARGIN * V_T
    return row


def search(workers: int = 2):
    with ProcessPoolExecutor(max_workers=workers) as pool:
        rows = list(pool.map(evaluate, gaits()))
    qualified = [r for r in rows if r["qualifies"]]
    if qualified:
        return (
            rows,
            max(qualified, key=lambda r: (round(r["speed"], 9), -r["peak_unlimited"])),
            True,
        )
    walking = [r for r in rows if r.get("status") == "ok"]
    closest = min(walking, key=lambda r: (r["peak_unlimited"], -r["speed"])) if walking else None
    return rows, closest, False


#: Where every scanned gait goes (the page shows a summary and links it).
CSV = Path(__file__).parent / "data" / "rated-gait-search.csv"
#: The CSV's columns, the values printed as on the page.
COLUMNS = (
    "knee",
    "hip_height_m",
    "step_length_m",
    "swing_time_s",
    "support_time_s",
    "touchdown_speed_m_s",
    "speed_m_s",
    "unlimited_peak_V",
    "rated_time_limited_s",
    "status",
    "qualifies",
)
#: Rows of the page's table: the chosen gait and those that walk with the next lowest peaks.
SHOWN = 5


def _ordered(rows):
    """Qualifying gaits first, then by speed (fastest first) and unlimited peak."""
    return sorted(
        rows, key=lambda r: (not r["qualifies"], -r.get("speed", 0.0), r.get("peak_unlimited", 0.0))
    )


def _cells(r, best) -> list[str]:
    """One gait's values as printed, in the order of :data:`COLUMNS`."""
    gait = [
        r["knee"],
        str(r["hip_height"]),
        str(r["step_length"]),
        str(r["swing_time"]),
        str(r["support_time"]),
        str(r["touchdown_speed"]),
    ]
    if r["status"] == "out of reach":
        return gait + ["", "", "", "out of reach", "no"]
    return gait + [
        f"{r['speed']:.4f}",
        f"{r['peak_unlimited']:.1f}",
        f"{r['limited_s']:.3f}",
        r["status"],
        "chosen" if r is best else ("yes" if r["qualifies"] else "no"),
    ]


def csv_text(rows, best) -> str:
    """Every scanned gait, one CSV row each (:data:`COLUMNS`)."""
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(COLUMNS)
    for r in _ordered(rows):
        writer.writerow(_cells(r, best))
    return out.getvalue()


def table(rows, best, qualified) -> str:
    """The page's summary between the markers: the rule, the outcome, the chosen gait and
    the few gaits nearest to it; the whole search is the CSV (:func:`csv_text`)."""
    lines = [
        BEGIN,
        "",
        f"Searched by `python docs/rated_gait.py`: {len(rows)} gaits (apex 0.05 m at mid swing), each "
        "with both controllers, unlimited and rated (20 s each). Rule: both controllers `ok` in both "
        f"settings and every unlimited peak <= {MARGIN * V_T:.1f} V; the fastest wins.",
        "",
    ]
    n_ok = sum(1 for r in rows if r.get("status") == "ok")
    n_out = sum(1 for r in rows if r.get("status") == "out of reach")
    if best is None:
        lines.append("No gait in the searched range walks.")
    else:
        if not qualified:
            lines.append(
                f"**No gait meets the rule.** {n_ok} walk 20 s with both controllers, unlimited and "
                f"rated, but the lowest unlimited peak among them is {best['peak_unlimited']:.1f} V: "
                f"within the {V_T:.0f} V rating, not within its 10% margin ({MARGIN * V_T:.1f} V). The "
                "peaks are set by statics (the front knee holding the body in a three-legged stance) "
                "more than by speed. The closest is kept."
            )
            lines.append("")
        lines.append(
            f"**Chosen** (the `rated` preset): knee {best['knee']}, hip height {best['hip_height']} m, "
            f"step {best['step_length']} m, swing {best['swing_time']} s, support {best['support_time']} s, "
            f"touchdown speed {best['touchdown_speed']} m/s: "
            f"{best['speed']:.4f} m/s, unlimited peak {best['peak_unlimited']:.1f} V."
        )
    lines += [
        "",
        f"Of the {len(rows)} gaits, {n_ok} walk in every setting, {len(rows) - n_ok - n_out} end "
        f"with a failure status in at least one, and {n_out} are out of the legs' reach."
        + (
            f" The chosen gait and the {SHOWN - 1} others that walk in every setting with the "
            "lowest unlimited peaks:"
            if best is not None
            else ""
        ),
    ]
    walking = [best] if best is not None else []
    walking += sorted(
        (r for r in rows if r.get("status") == "ok" and r is not best),
        key=lambda r: (r["peak_unlimited"], -r["speed"]),
    )[: SHOWN - len(walking)]
    if walking:
        lines += [
            "",
            "| knee | H_h (m) | S_L (m) | T_s (s) | T_sup (s) | v_td (m/s) | speed (m/s) | "
            "unlimited peak (V) | rated: time limited (s) | status | qualifies |",
            "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | --- | --- |",
        ]
        for r in walking:
            cells = _cells(r, best)
            if cells[-1] == "chosen":
                cells[-1] = "**chosen**"
            lines.append("| " + " | ".join(cells) + " |")
    lines += [
        "",
        f"Every scanned gait, with its speed, unlimited peak, time at the limit and the statuses "
        f"of the runs that failed: [{CSV.parent.name}/{CSV.name}]({CSV.parent.name}/{CSV.name}).",
        "",
        END,
    ]
    return "\n".join(lines)


def main(argv=None) -> None:
    argv = list(sys.argv[1:] if argv is None else argv)
    rows, best, qualified = search()
    text = table(rows, best, qualified)
    if "--dry" in argv:
        print(text)
        print(csv_text(rows, best), end="")
        return
    path = Path(__file__).parent / "motors.md"
    doc = path.read_text()
    if BEGIN in doc:
        doc = doc[: doc.index(BEGIN)] + text + doc[doc.index(END) + len(END) :]
    else:
        doc = doc.rstrip() + "\n\n## The `rated` gait\n\n" + text + "\n"
    path.write_text(doc)
    CSV.parent.mkdir(exist_ok=True)
    CSV.write_text(csv_text(rows, best))
    if best is not None:
        print(f"chosen: {best}")


if __name__ == "__main__":
    main()
