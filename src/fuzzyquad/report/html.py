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
        out += margin_claims(m, b)
    else:
        out.append(
            {
                "claim": "Robustness margins (Sect. 6.1).",
                "verdict": "not comparable",
                "why": "Not computed in this run (--quick): the scenario table below gives the verdicts.",
            }
        )
    return out


def _amount(kind: str, value: float) -> str:
    return f"{value * 100:g}%" if kind in ("mass", "noise") else f"{value:g} N m"


def _ours(margin: dict, survive_word: str = "survives", fail_word: str = "fails") -> str:
    if margin["survived"] is None:
        return f"ours fails unperturbed ({margin['reason']})"
    if margin["bound_reached"]:
        return f"ours {survive_word} {_fmt(margin['survived'], '.4g')} up to the search bound"
    return (
        f"ours {survive_word} {_fmt(margin['survived'], '.4g')}, {fail_word} "
        f"{margin['failed']:.4g} ({margin['reason']})"
    )


def margin_claims(fuzzy: dict, fixed: dict) -> list[dict]:
    """The paper's Sect. 6.1 claims scored on what each says (``fuzzy``, ``fixed``: the
    margins of each controller by quantity, ``{"survived", "failed", "bound_reached",
    "reason"}``).

    A threshold claim ("+40% survives, +42% fails") is reproduced only if our threshold
    lies between the two values (our bracket within theirs); a comparative claim ("fixed
    gains fail at +10% where fuzzy survives +40%") only if the comparison holds, both of
    its sides; a claim that follows from the model's construction is "consistent, not a
    test". A margin whose unperturbed run fails says nothing: not comparable.
    """
    out = [
        {
            "claim": "Without perturbations the two controllers perform almost the same.",
            "verdict": "consistent, not a test",
            "why": "The fixed gains are the fuzzy bank's gains at zero error rate (Tables 2-3): "
            "without a perturbation the error rate stays near zero and the two laws coincide by "
            "construction, so their agreement says nothing about either.",
        }
    ]
    for kind in ("mass", "push"):
        s, f = (cast(float, x) for x in PAPER_MARGINS["fuzzy"][kind])  # both given for these
        fb = cast(float, PAPER_MARGINS["backstepping"][kind][1])
        ours, base = fuzzy[kind], fixed[kind]
        claim = f"Fuzzy survives {_amount(kind, s)} and fails at {_amount(kind, f)} ({kind}): the threshold lies between."
        if ours["survived"] is None:
            verdict = "not comparable"
        else:
            verdict = _v(
                ours["survived"] >= s and ours["failed"] is not None and ours["failed"] <= f
            )
        why = _ours(ours)
        out.append({"claim": claim, "verdict": verdict, "why": why[:1].upper() + why[1:] + "."})
        claim = f"Fixed gains fail at {_amount(kind, fb)} where fuzzy survives {_amount(kind, s)} ({kind})."
        if ours["survived"] is None or base["survived"] is None:
            verdict = "not comparable"
        else:
            verdict = _v(
                base["failed"] is not None and base["failed"] <= fb and ours["survived"] >= s
            )
        out.append(
            {
                "claim": claim,
                "verdict": verdict,
                "why": f"Fixed gains: {_ours(base, 'survive', 'fail')}; fuzzy: {_ours(ours)}.",
            }
        )
    s = cast(float, PAPER_MARGINS["fuzzy"]["noise"][0])
    fb = cast(float, PAPER_MARGINS["backstepping"]["noise"][1])
    ours, base = fuzzy["noise"], fixed["noise"]
    if ours["survived"] is None or base["survived"] is None:
        verdict = "not comparable"
    else:
        verdict = _v(ours["survived"] >= s and base["failed"] is not None and base["failed"] <= fb)
    out.append(
        {
            "claim": f"At {_amount('noise', s)} noise fuzzy walks where fixed gains fail (noise).",
            "verdict": verdict,
            "why": f"Fuzzy: {_ours(ours)}; fixed gains: {_ours(base, 'survive', 'fail')}.",
        }
    )
    return out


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
            "<p>At the paper's point: the mass from t = 3 s, the push at t = 3 s in the "
            "scenarios' direction, the noise of seed 0.</p>"
        )
        parts.append(
            _table(("preset/controller", "quantity", "survived", "failed", "reason"), rows)
        )
    if results.get("phase_margins") or results.get("seed_margins"):
        parts.append(
            "<h3>Over the gait cycle and over seeds</h3><p>Pushes at 16 onsets over the third "
            "gait cycle, both signs (the smallest threshold over them); the noise over 20 seeds "
            "(the largest level 90% of them survive, with the Wilson interval of that share). "
            "Four levels below each bisection bracket are run as well; monotone says whether "
            "all of them survived.</p>"
        )
        rows = []
        for key, g in results.get("phase_margins", {}).items():
            w = g["worst"]
            where = (
                "-"
                if w is None
                else f"phase {w['phase']:.4f} (t = {w['onset']:.3f} s), sign {w['sign']:+.0f}"
            )
            rows.append(
                (key, f"push ({g['kind']}, {g['unit']})", _fmt(g["margin"], ".4g"), where,
                 str(g["monotone"]), g["reason"])
            )  # fmt: skip
        for key, g in results.get("seed_margins", {}).items():
            low, high = g["interval"] or (float("nan"), float("nan"))
            rows.append(
                (key, "noise (level)", _fmt(g["margin"], ".4g"),
                 f"{g['survivors']} of {len(g['points'])} seeds reach it "
                 f"({g['confidence']:.0%} Wilson {low:.2f}-{high:.2f})", str(g["monotone"]), g["reason"])
            )  # fmt: skip
        parts.append(
            _table(
                ("preset/controller", "quantity", "margin", "worst point", "monotone", "reason"),
                rows,
            )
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
