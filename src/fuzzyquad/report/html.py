"""The report's page: one self-contained ``index.html`` (no network, no scripts from elsewhere)."""

from __future__ import annotations

import html
from typing import Any, cast

from .paper import PAPER_MARGINS

__all__ = ["render", "verdicts", "DIFFERENCES"]

#: How this model differs from the paper (the full list is docs/paper-map.md).
DIFFERENCES = (
    "Eight motors, not nine: point feet have no ankle (Table 1 counts nine servos).",
    "Rotor inertia read as J_m = 0.51 kg cm^2 (the printed 0.51 kg m^2 reflects to 51 kg m^2 on every joint); "
    "the literal value is the preset paper-literal.",
    "The motor model is the standard reflected one (armature N^2 J_m, viscous and back-EMF damping); eqs (14)-(15) "
    "as printed are not dimensionally consistent.",
    "All four feet are contact constraints (the paper's swing phase constrains none); touchdowns are plastic impacts "
    "with every foot down; the ground may only push: a run is ok only if no foot needed a pull or slid beyond its cone.",
    "Gait numbers (step 0.3 m, swing 0.6 s, support 0.25 s, hip 1.05 m) are ours: the paper gives none. Feet land "
    "with 0.05 m/s downward speed (eq 19 has 0) and by the gait pattern relative to the mean foothold "
    "(the literal rule leaves the foot spacing neutral).",
    "Membership functions (Fig 5, not printed) are ours: seven even triangles on +-0.1 rad and +-1 rad/s.",
    "The voltages realize the backstepping accelerations by constraint-consistent inverse dynamics with a QP for the "
    "internal forces (eq 40 is written for an unconstrained robot with nine motors).",
    "The Poincare map lives on the 9 admissible states just after D's touchdown, not the paper's 18.",
    "The 8% SNR noise is white noise of 8% of the planned motion's RMS on every measured angle and rate.",
)


def _v(ok):
    return "reproduced" if ok else "not reproduced"


def verdicts(results) -> list[dict]:
    """The paper's claims, one by one, with our numbers: ``{"claim", "verdict", "why"}``."""
    out = []
    nominal = results["poincare"].get("paper/fuzzy/mass+0")
    if nominal:
        rho = nominal["spectral_radius"]
        out.append(
            {
                "claim": "Nominal fuzzy-backstepping gait: every eigenvalue inside the unit circle, max |lambda| "
                "0.696 (Fig 12).",
                "verdict": _v(rho < 1.0),
                "why": f"Our spectral radius is {rho:.3f}: inside, but the spectrum differs (9 eigenvalues; the "
                "three non-zero ones are the foot-placement rule's, the body's are deadbeat).",
            }
        )
    heavy = results["poincare"].get("paper/fuzzy/mass+0.42")
    if heavy:
        out.append(
            {
                "claim": "+42% body mass: eigenvalues outside the unit circle (Fig 14).",
                "verdict": _v(heavy["spectral_radius"] >= 1.0),
                "why": f"Our spectral radius at +42% is {heavy['spectral_radius']:.3f}.",
            }
        )
    m = results["margins"].get("paper/fuzzy")
    b = results["margins"].get("paper/backstepping")
    if m and b:
        for kind, _unit, scale in (
            ("mass", "body mass", 100),
            ("push", "N m", 1),
            ("noise", "noise", 100),
        ):
            survived, failed = PAPER_MARGINS["fuzzy"][kind]
            ours = m[kind]
            if survived is not None:
                out.append(
                    {
                        "claim": f"Fuzzy survives {survived * scale:g}{'%' if scale == 100 else ' N m'} ({kind}).",
                        "verdict": _v(
                            ours["survived"] is not None and ours["survived"] >= survived
                        ),
                        "why": f"Ours survives {_fmt(ours['survived'], '.4g')} and fails {_fmt(ours['failed'], '.4g')} "
                        f"({ours['reason']}).",
                    }
                )
            if failed is not None:
                claim = (
                    f"Fuzzy fails at {failed * scale:g}{'%' if scale == 100 else ' N m'} ({kind})."
                )
                out.append(_failure_verdict(claim, ours, failed, "survives", "fails"))
            fb = cast(float, PAPER_MARGINS["backstepping"][kind][1])  # given for each kind
            claim = f"Fixed gains fail at {fb * scale:g}{'%' if scale == 100 else ' N m'} ({kind})."
            out.append(_failure_verdict(claim, b[kind], fb, "survive", "fail"))
    else:
        out.append(
            {
                "claim": "Robustness margins (Sect. 6.1).",
                "verdict": "not comparable",
                "why": "Not computed in this run (--quick): the scenario table below gives the verdicts.",
            }
        )
    return out


def _failure_verdict(claim, ours, failed, survive_word, fail_word) -> dict:
    """The verdict on a claim that the robot fails at ``failed``: reproduced when ours fails
    at or below it. A margin whose unperturbed run fails already (``survived`` None) says
    nothing about where the perturbation breaks the gait: not comparable."""
    if ours["survived"] is None:
        return {
            "claim": claim,
            "verdict": "not comparable",
            "why": f"Our unperturbed run fails already ({ours['reason']}): there is no margin to compare.",
        }
    if ours["bound_reached"]:
        why = f"Ours {survive_word} {_fmt(ours['survived'], '.4g')} up to the search bound."
    else:
        why = f"Ours {survive_word} {_fmt(ours['survived'], '.4g')}, {fail_word} {ours['failed']:.4g} ({ours['reason']})."
    return {
        "claim": claim,
        "verdict": _v(ours["failed"] is not None and ours["failed"] <= failed),
        "why": why,
    }


def _table(head, rows):
    h = "".join(f"<th>{html.escape(str(c))}</th>" for c in head)
    body = "".join(
        "<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in r) + "</tr>" for r in rows
    )
    return f"<table><thead><tr>{h}</tr></thead><tbody>{body}</tbody></table>"


def _fmt(x, spec=".3g"):
    if x is None:
        return "-"
    if isinstance(x, float):
        return format(x, spec)
    return str(x)


def render(results, runs=None) -> str:
    """The page; every number in it comes from ``results`` (as written to results.json)."""
    parts = [
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>",
        "<title>fuzzyquad: reproduction of Shakourzadeh &amp; Farrokhi</title>",
        "<style>body{font-family:sans-serif;max-width:1100px;margin:auto;padding:1em;line-height:1.4}"
        "table{border-collapse:collapse;margin:1em 0;font-size:13px}td,th{border:1px solid #bbb;padding:3px 6px}"
        "th{background:#eee}.reproduced{color:#070}.not{color:#a00}figure{margin:1.5em 0}"
        "img{max-width:100%;border:1px solid #ddd}</style></head><body>",
        "<h1>Fuzzy-backstepping control of quadruped robots: the study in this model</h1>",
        f"<p>fuzzyquad {html.escape(results['version'])}; runs of {results['duration_s']:g} s"
        f"{' (quick smoke test)' if results['quick'] else ''}. Every number on this page is in "
        "<a href='results.json'>results.json</a> (and <a href='results.csv'>results.csv</a>).</p>",
        "<h2>The paper's claims, one by one</h2>",
    ]
    rows: list[tuple[Any, ...]] = []
    for v in verdicts(results):
        rows.append((v["claim"], v["verdict"], v["why"]))
    parts.append(_table(("claim", "verdict", "why"), rows))
    parts.append("<h2>Scenarios (Sect. 6)</h2>")
    if results.get("mujoco_unavailable"):
        parts.append(
            f"<p>MuJoCo verdicts: not available ({html.escape(results['mujoco_unavailable'])}).</p>"
        )
    rows = []
    for key, s in results["scenarios"].items():
        mj = results["mujoco"].get(key, {})
        rows.append(
            (
                s["preset"],
                s["scenario"],
                s["controller"],
                s["paper_outcome"] or "-",
                s["status"],
                _fmt(s["ended_s"], ".3f"),
                mj.get("status", "-"),
                _fmt(s["max_tracking_error_rad"]),
                _fmt(s["peak_voltage_V"], ".0f"),
                _fmt(s["com_x_end_m"], ".4f"),
            )
        )
    parts.append(
        _table(
            (
                "preset",
                "scenario",
                "controller",
                "paper",
                "status",
                "ended (s)",
                "MuJoCo",
                "max error (rad)",
                "peak V",
                "final CoM x (m)",
            ),
            rows,
        )
    )
    parts.append("<h2>Poincare analyses</h2>")
    rows = []
    for key, p in results["poincare"].items():
        eig = ", ".join(f"{abs(complex(re, im)):.3g}" for re, im in p["eigenvalues"][:4])
        rows.append(
            (
                key,
                p["dimension"],
                _fmt(p["fixed_point_residual"], ".1e"),
                _fmt(p["spectral_radius"], ".6f"),
                eig,
                _fmt(p["jacobian_max_rel_diff"], ".1e"),
            )
        )
    parts.append(
        _table(
            (
                "case",
                "dimension",
                "residual",
                "spectral radius",
                "largest |lambda|",
                "Jacobians differ",
            ),
            rows,
        )
    )
    if results["margins"]:
        parts.append("<h2>Margins</h2>")
        rows = []
        for key, m in results["margins"].items():
            for kind in ("mass", "push", "noise"):
                g = m[kind]
                rows.append(
                    (
                        key,
                        kind,
                        _fmt(g["survived"], ".4g"),
                        "none to the bound" if g["bound_reached"] else _fmt(g["failed"], ".4g"),
                        g["reason"],
                    )
                )
        parts.append(
            _table(("preset/controller", "quantity", "survived", "failed", "reason"), rows)
        )
    if results.get("animations"):
        parts.append("<h2>Animations (Figs 10, 17)</h2>")
        for name, a in results["animations"].items():
            gif = next(f for f in a["files"] if f.endswith(".gif"))
            what = (
                "the nominal fuzzy walk (Fig 10)"
                if name.startswith("fig10")
                else f"a 300 N m push beyond the margin, {a['status']} at {a['ended_s']:.3f} s, the last frame red "
                "(an analogue of Fig 17)"
            )
            parts.append(
                f"<figure><img src='{html.escape(gif)}' alt='{html.escape(name)}'>"
                f"<figcaption>{html.escape(what)}</figcaption></figure>"
            )
    if results.get("viewers"):
        parts.append(
            "<h2>Viewers</h2><p>Each run in the browser (time slider, play, speed; forces, ZMP, support, "
            "tracking errors and voltages):</p><ul>"
        )
        for key, path in results["viewers"].items():
            parts.append(f"<li><a href='{html.escape(path)}'>{html.escape(key)}</a></li>")
        parts.append("</ul>")
    parts.append("<h2>Figures</h2>")
    for name, f in results["figures"].items():
        parts.append(
            f"<figure><img src='{html.escape(f['file'])}' alt='{html.escape(name)}'>"
            f"<figcaption>{html.escape(f['caption'])}</figcaption></figure>"
        )
    parts.append("<h2>How this model differs from the paper</h2><ul>")
    parts += [f"<li>{html.escape(d)}</li>" for d in DIFFERENCES]
    parts.append(
        "</ul><p>Every interpretation, equation by equation, is in the project's docs/paper-map.md.</p>"
    )
    parts.append("</body></html>")
    return "\n".join(parts)
