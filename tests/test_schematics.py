"""Figs 1 and 4 (fuzzyquad.report.schematics): the robot drawn where the model puts it,
each angle's arc sweeping the model's value in the paper's sense, the block diagram's
blocks naming real functions and its edges closing the loop, and the committed docs
figures drawing what a fresh generation draws."""

from __future__ import annotations

import importlib
import importlib.util
import itertools
import math
import re
from collections import deque
from pathlib import Path

import numpy as np
import pytest

import fuzzyquad as fq
from fuzzyquad.report import schematics as sc

DOCS = Path(__file__).resolve().parents[1] / "docs"

#: The design's conventions (docs/paper-map.md, "Coordinates and conventions"), written
#: out here independently of the module: angle -> (vertex, far end, zero reference,
#: sense), points as named by fuzzyquad.model.points (leg index 0..3 = A..D).
PAPER_ANGLES = {
    1: (("foot", 0), ("knee", 0), (0.0, 1.0), -1.0),  # leg A from the foot up, clockwise
    2: (("knee", 0), ("rear_hip",), (0.0, 1.0), -1.0),
    3: (("rear_hip",), ("knee", 1), (0.0, -1.0), 1.0),  # B, C, D from the hip down
    4: (("knee", 1), ("foot", 1), (0.0, -1.0), 1.0),
    5: (("knee", 2), ("foot", 2), (0.0, -1.0), 1.0),
    6: (("front_hip",), ("knee", 2), (0.0, -1.0), 1.0),
    7: (("front_hip",), ("knee", 3), (0.0, -1.0), 1.0),
    8: (("knee", 3), ("foot", 3), (0.0, -1.0), 1.0),
    9: (("rear_hip",), ("front_hip",), (1.0, 0.0), 1.0),  # body, from +x
}
#: Link -> (from, to): the body, then each leg's thigh and shank (Table 5's numbering).
LINKS = {
    9: (("rear_hip",), ("front_hip",)),
    2: (("rear_hip",), ("knee", 0)),
    1: (("knee", 0), ("foot", 0)),
    3: (("rear_hip",), ("knee", 1)),
    4: (("knee", 1), ("foot", 1)),
    6: (("front_hip",), ("knee", 2)),
    5: (("knee", 2), ("foot", 2)),
    7: (("front_hip",), ("knee", 3)),
    8: (("knee", 3), ("foot", 3)),
}


def _at(p, name):
    return np.asarray(p[name[0]] if len(name) == 1 else p[name[0]][name[1]])


@pytest.fixture(scope="module")
def fig1():
    cfg = fq.load_config("paper")
    q = sc.schematic_pose(cfg)
    fig = sc.plot_robot_schematic(cfg)
    data = sc.drawing_data(fig)
    yield cfg, q, fq.model.points(cfg.robot, q), data
    import matplotlib.pyplot as plt

    plt.close(fig)


def _xy(element):
    return np.column_stack([element["x"], element["y"]])


def test_pose_is_the_gait_start_with_the_feet_down(fig1):
    cfg, q, p, _ = fig1
    from fuzzyquad.control import GaitPlan

    q0, footholds = GaitPlan(cfg.robot, cfg.gait).initial_state()
    assert q[10] == 0.1  # the stated pitch, so that th9's arc is not empty
    assert q[:2] == pytest.approx(q0[:2], abs=0)  # the gait's rear hip
    # feet on the ground at the gait's offsets from their hips (IK: measured 1.1e-16 m)
    assert np.abs(p["foot"][:, 1]).max() < 1e-12
    hips0 = fq.model.points(cfg.robot, q0)
    for m, hip in enumerate(("rear_hip", "rear_hip", "front_hip", "front_hip")):
        offset0 = footholds[m, 0] - hips0[hip][0]
        assert p["foot"][m, 0] - p[hip][0] == pytest.approx(offset0, abs=1e-12)


def test_links_joints_and_feet_are_the_models_forward_kinematics(fig1):
    """Every drawn vertex is a copy of fuzzyquad.model.points at the pose: equal to
    round-off (measured 0; bound 1e-12 m)."""
    _, _, p, data = fig1
    for link, (a, b) in LINKS.items():
        drawn = _xy(data[f"fq:link-{link}"])
        assert drawn.shape == (2, 2)
        assert np.abs(drawn - [_at(p, a), _at(p, b)]).max() < 1e-12, link
    for name in ("rear_hip", "front_hip"):
        assert np.abs(_xy(data[f"fq:joint-{name}"])[0] - p[name]).max() < 1e-12
    for m, leg in enumerate("ABCD"):
        assert np.abs(_xy(data[f"fq:joint-knee-{leg}"])[0] - p["knee"][m]).max() < 1e-12
        assert np.abs(_xy(data[f"fq:foot-{leg}"])[0] - p["foot"][m]).max() < 1e-12
        label = data[f"fq:label-foot-{leg}"]
        assert label["text"] == leg
        assert np.abs(np.array(label["xy"]) - p["foot"][m]).max() < 1e-12


def test_each_arc_spans_the_models_angle_in_the_papers_sense(fig1):
    """Arc i starts on the zero reference, ends on link i (as the model's kinematics
    place it) and sweeps q's value of th_i in the sense of the paper: the swept angle to
    1e-9 rad (measured 5.6e-16), the end on the link to 1e-12 rad (measured 6.1e-16)."""
    _, q, p, data = fig1
    for i, (vertex, end, ref, sense) in PAPER_ANGLES.items():
        theta = q[1 + i]
        c = _at(p, vertex)
        arc = _xy(data[f"fq:arc-th{i}"]) - c
        radius = np.hypot(arc[:, 0], arc[:, 1])
        assert np.ptp(radius) < 1e-12 and radius[0] > 0.05, i
        # first point on the reference, last on the link
        assert np.abs(arc[0] / radius[0] - ref).max() < 1e-12, i
        link = _at(p, end) - c
        last = arc[-1] / radius[-1]
        cross = last[0] * link[1] - last[1] * link[0]
        assert abs(cross) / np.linalg.norm(link) < 1e-12 and last @ link > 0, i
        # the signed sweep, unwrapped along the arc, counted in the angle's own sense
        phi = np.unwrap(np.arctan2(arc[:, 1], arc[:, 0]))
        assert sense * (phi[-1] - phi[0]) == pytest.approx(theta, abs=1e-9), i
        assert np.all(sense * np.sign(theta) * np.diff(phi) >= 0), i  # monotone, one way
        # the dashed zero reference leaves the vertex along ref
        line = _xy(data[f"fq:ref-th{i}"]) - c
        assert np.abs(line[0]).max() < 1e-12
        assert np.abs(line[1] / np.linalg.norm(line[1]) - ref).max() < 1e-12
        # the label names the angle and prints its value with its sign (0.1 degree)
        text = data[f"fq:label-th{i}"]["text"]
        assert text.startswith(f"$\\theta_{i}$ = "), text
        value = float(re.search(r"= ([+\u2212])([\d.]+)", text).group(0)[2:].replace("\u2212", "-"))
        assert value == pytest.approx(math.degrees(theta), abs=0.051), i
        assert (value > 0) == (theta > 0), i


def test_conventions_hold_at_random_poses(rng):
    """The module's table (ANGLE_CONVENTIONS) against the model at poses far from the
    drawn one: turning the zero reference by sense * th_i gives link i's direction from
    fuzzyquad.model.points, to 1e-12 (measured 3.6e-16)."""
    robot = fq.load_robot("paper")
    assert [c.angle for c in sc.ANGLE_CONVENTIONS] == list(range(1, 10))
    for _ in range(20):
        q = np.concatenate([rng.uniform(-1, 1, 2), rng.uniform(-np.pi, np.pi, 9)])
        p = fq.model.points(robot, q)
        for c in sc.ANGLE_CONVENTIONS:
            assert (c.vertex, c.end, c.reference, c.sense) == PAPER_ANGLES[c.angle]
            a = c.sense * q[1 + c.angle]
            r = np.array(c.reference)
            turned = np.array(
                [np.cos(a) * r[0] - np.sin(a) * r[1], np.sin(a) * r[0] + np.cos(a) * r[1]]
            )
            d = _at(p, c.end) - _at(p, c.vertex)
            assert np.abs(turned - d / np.linalg.norm(d)).max() < 1e-12


def test_rear_hip_coordinates_are_drawn_to_scale(fig1):
    _, q, _, data = fig1
    x_h = _xy(data["fq:dim-x_h"])
    y_h = _xy(data["fq:dim-y_h"])
    assert x_h[:, 0] == pytest.approx([0.0, q[0]], abs=1e-12)
    assert y_h[:, 1] == pytest.approx([0.0, q[1]], abs=1e-12)
    assert f"{q[0]:.3f}".replace("-", "\u2212") in data["fq:label-rear_hip"]["text"]


def test_a_pose_given_is_the_pose_drawn(rng):
    """Any pose: the drawing follows the model there too (not only the default)."""
    import matplotlib.pyplot as plt

    robot = fq.load_robot("paper")
    q = fq.model.standing_pose(robot, 1.0, pitch=-0.15, foot_offsets=(0.1, -0.1, 0.2, -0.2))
    fig = sc.plot_robot_schematic("paper", q)
    data = sc.drawing_data(fig)
    plt.close(fig)
    p = fq.model.points(robot, q)
    assert np.abs(_xy(data["fq:foot-D"])[0] - p["foot"][3]).max() < 1e-12
    arc = _xy(data["fq:arc-th9"]) - p["rear_hip"]
    phi = np.unwrap(np.arctan2(arc[:, 1], arc[:, 0]))
    assert phi[-1] - phi[0] == pytest.approx(-0.15, abs=1e-9)


# ----------------------------------------------------------------------------- Fig 4
def _resolve(name):
    module, _, attr = name.rpartition(".")
    return getattr(importlib.import_module(f"fuzzyquad.{module}"), attr)


def test_blocks_name_functions_that_exist():
    for b in sc.BLOCKS:
        assert b.code, b.name
        for name in b.code:
            assert callable(_resolve(name)), name


def test_the_named_functions_do_what_their_block_says():
    """A spot check of the mapping: the fuzzy block's function is the one the fuzzy
    controller calls (its gains equal FuzzyBank.gains), the motors' gives the model's
    motor torques."""
    from fuzzyquad.control.fuzzy import FuzzyBank

    bank = FuzzyBank(fq.load_config("paper").fuzzy)
    e, edot = np.linspace(-0.05, 0.05, 9), np.linspace(0.5, -0.5, 9)
    k1, k2 = np.empty(9), np.empty(9)
    _resolve(sc.BLOCK_CODE["fuzzy"][0])(bank.arrays, e, edot, k1, k2)
    assert np.array_equal((k1, k2), bank.gains(e, edot))
    robot = fq.load_robot("paper")
    qd, v = np.linspace(-1, 1, 11), np.linspace(-20, 20, 8)
    out = np.empty(11)
    _resolve(sc.BLOCK_CODE["motors"][0])(robot.arrays, qd, v, np.zeros(11), out)
    assert out == pytest.approx(fq.model.motor_generalized_force(robot, qd, v), abs=1e-12)


def test_edges_close_the_loop():
    names = {b.name for b in sc.BLOCKS}
    edges = {(e.source, e.target) for e in sc.EDGES}
    assert all(a in names and b in names for a, b in edges)
    loop = (
        "planner",
        "errors",
        "backstepping",
        "inverse_dynamics",
        "qp",
        "hold",
        "motors",
        "plant",
        "sensing",
        "odometry",
        "errors",
    )
    for a, b in itertools.pairwise(loop):
        assert (a, b) in edges, (a, b)
    assert {("errors", "fuzzy"), ("fuzzy", "backstepping"), ("plant", "planner")} <= edges
    assert ("odometry", "inverse_dynamics") in edges  # the estimated base enters the model

    def reachable(start):
        seen, todo = {start}, deque([start])
        while todo:
            n = todo.popleft()
            for a, b in edges:
                if a == n and b not in seen:
                    seen.add(b)
                    todo.append(b)
        return seen

    # every block lies on the loop: from the plant through the sensing back to the plant
    assert reachable("plant") == names - {"perturbations"}
    assert "plant" in reachable("perturbations")
    # the touchdown feedback is the only edge passed at events, not every sample
    assert [(e.source, e.target) for e in sc.EDGES if e.event] == [("plant", "planner")]


def _on_boundary(point, block, tol=1e-12):
    (cx, cy), (w, h) = block.center, block.size
    dx, dy = abs(point[0] - cx), abs(point[1] - cy)
    return (abs(dx - w / 2) < tol and dy <= h / 2 + tol) or (
        abs(dy - h / 2) < tol and dx <= w / 2 + tol
    )


def test_drawn_edges_run_from_box_to_box():
    """Each edge as drawn: its first vertex on the source's box, its last (the arrow's tip)
    on the target's, every segment horizontal or vertical; each box drawn where the block
    says; no two boxes overlap."""
    import matplotlib.pyplot as plt

    fig = sc.plot_block_diagram("paper")
    data = sc.drawing_data(fig)
    plt.close(fig)
    blocks = {b.name: b for b in sc.BLOCKS}
    for b in sc.BLOCKS:
        x, y, w, h = data[f"fq:block-{b.name}"]["box"]
        assert (x + w / 2, y + h / 2, w, h) == pytest.approx((*b.center, *b.size), abs=1e-12)
    for e in sc.EDGES:
        path = _xy(data[f"fq:edge-{e.source}-{e.target}"])
        assert np.array_equal(path, np.array(e.path))
        assert _on_boundary(path[0], blocks[e.source]), e
        assert _on_boundary(path[-1], blocks[e.target]), e
        steps = np.diff(path, axis=0)
        assert np.all((steps[:, 0] == 0) | (steps[:, 1] == 0)), e
        assert data[f"fq:signal-{e.source}-{e.target}"]["text"] == e.signal
    boxes = [(b.center[0], b.center[1], b.size[0] / 2, b.size[1] / 2) for b in sc.BLOCKS]
    for i, a in enumerate(boxes):
        for b in boxes[i + 1 :]:
            assert abs(a[0] - b[0]) >= a[2] + b[2] or abs(a[1] - b[1]) >= a[3] + b[3]


def test_block_text_fits_in_its_box():
    """Rendered (Agg, the fonts matplotlib ships): every line of a block inside its box.
    The tightest line leaves 4.5 px at 100 dpi (the inverse dynamics' title); the bound
    allows 1 px beyond the box for font-metric differences between machines."""
    import matplotlib.pyplot as plt

    fig = sc.plot_block_diagram("paper")
    fig.set_dpi(100)
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    ax = fig.axes[0]
    boxes = {a.get_gid(): a.get_window_extent(renderer) for a in ax.patches}
    margins = []
    for text in ax.texts:
        gid = text.get_gid() or ""
        if not gid.startswith("fq:text-"):
            continue
        box = boxes[f"fq:block-{gid[len('fq:text-') :].rsplit('-', 1)[0]}"]
        t = text.get_window_extent(renderer)
        margins.append(min(t.x0 - box.x0, box.x1 - t.x1, t.y0 - box.y0, box.y1 - t.y1))
        assert margins[-1] > -1.0, (gid, text.get_text())
    plt.close(fig)
    assert len(margins) > 40


def test_block_text_is_the_blocks_and_follows_the_config():
    """The functions appear in the figure grouped by module; the settings come from the
    configuration: rated saturates and limits the QP's voltages, a slower sample shows."""
    import matplotlib.pyplot as plt

    fig = sc.plot_block_diagram("paper")
    data = sc.drawing_data(fig)
    plt.close(fig)
    for b in sc.BLOCKS:
        text = " ".join(v["text"] for k, v in data.items() if k.startswith(f"fq:text-{b.name}-"))
        for name in b.code:
            module, _, function = name.rpartition(".")
            assert f"{module}:" in text and function in text, name
    by = {b.name: b for b in sc.block_diagram("paper")[0]}
    assert "no clamp" in " ".join(by["motors"].lines)
    assert "1 kHz" in by["hold"].lines[0]
    assert not any("V_t" in line for line in by["qp"].lines)
    rated = fq.load_config("rated")
    assert rated.robot.motors.saturate and rated.control.voltage_aware
    by = {b.name: b for b in sc.block_diagram(rated)[0]}
    assert "clamped to" in " ".join(by["motors"].lines)
    assert any("V_t" in line for line in by["qp"].lines)
    slow = fq.load_config("paper").with_overrides({"control.sample_time": 2e-3})
    assert "500 Hz" in {b.name: b for b in sc.block_diagram(slow)[0]}["hold"].lines[0]


# ----------------------------------------------------------------------------- the PNGs
def _same_drawing(a: dict, b: dict, tol: float = 1e-12) -> list[str]:
    """Where two drawing_data digests differ: the same elements, the same strings, numbers
    within ``tol`` (the model's sines and cosines may round differently elsewhere)."""
    if set(a) != set(b):
        return [f"elements differ: {sorted(set(a) ^ set(b))}"]
    out = []
    for gid in a:
        x, y = a[gid], b[gid]
        if set(x) != set(y):
            out.append(f"{gid}: fields differ")
            continue
        for k in x:
            if isinstance(x[k], str):
                if x[k] != y[k]:
                    out.append(f"{gid}.{k}: {x[k]!r} != {y[k]!r}")
            elif len(x[k]) != len(y[k]) or not np.allclose(x[k], y[k], rtol=0, atol=tol):
                out.append(f"{gid}.{k} differs")
    return out


def test_png_holds_its_drawing(tmp_path):
    import matplotlib.pyplot as plt

    paths = sc.save_schematics(tmp_path)
    assert [p.name for p in paths] == ["fig1-robot.png", "fig4-block-diagram.png"]
    for path, draw in zip(paths, (sc.plot_robot_schematic, sc.plot_block_diagram)):
        stored = sc.read_drawing_data(path)
        assert stored["format"] == sc.DRAWING_FORMAT and stored["figure"] == path.stem
        fig = draw("paper")
        assert stored["elements"] == sc.drawing_data(fig)  # JSON keeps floats exactly
        plt.close(fig)
    assert not list(tmp_path.glob("*.tmp"))  # written atomically


def test_committed_docs_figures_are_current(tmp_path):
    """docs/figures/fig1-robot.png and fig4-block-diagram.png draw what docs/figures.py
    draws now (compared by their drawing data, not their bytes, which differ between
    matplotlib releases); regenerate with python docs/figures.py."""
    spec = importlib.util.spec_from_file_location("figures_page", DOCS / "figures.py")
    page = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(page)
    fresh = page.generate(tmp_path)
    for path in fresh:
        committed = DOCS / "figures" / path.name
        assert committed.exists(), committed
        new, old = sc.read_drawing_data(path), sc.read_drawing_data(committed)
        assert new["format"] == old["format"], f"{path.name}: python docs/figures.py"
        differences = _same_drawing(new["elements"], old["elements"])
        assert not differences, f"{path.name} is stale (python docs/figures.py): {differences[:5]}"
