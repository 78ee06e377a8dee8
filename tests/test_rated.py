"""The `rated` preset: Table 1's motors held to 48 V, the voltage-aware controller, the
gait of the documented search (docs/rated_gait.py, docs/motors.md and its table
docs/data/rated-gait-search.csv)."""

from __future__ import annotations

import csv
import dataclasses
import importlib.util
from pathlib import Path

import numpy as np
import pytest

import fuzzyquad as fq

DOCS = Path(__file__).resolve().parents[1] / "docs"


#: Each motor's peak |commanded voltage| in the 20 s rated walk, V (measured; the same with
#: both controllers: hip A, knee A, hip B, knee B, ... hip D, knee D).
RATED_PEAKS_V = [18.1262, 44.7841, 18.7766, 40.5707, 20.9848, 39.4198, 24.2765, 35.3527]


@pytest.mark.parametrize("controller", ["fuzzy", "backstepping"])
def test_rated_walk_stays_within_the_rating(controller):
    """With ideal sensors (the gait search's, docs/rated_gait.py; the preset's own sensors
    are the next test's): 20 s, status ok, the controller's own voltages within the rating: the CoM advances
    S_L = 0.3 m per 6.8 s cycle (measured 0.3000012-0.3000016; bound 1e-5); worst
    tracking error 9.6e-5 rad (bound 3e-4).

    The commanded voltages are the controller's solution, not the clamp's: control_k clamps
    to +-V_t after the QP, which maps anything beyond 48 V to exactly 48 V, and no sample
    reaches it (time at the limit 0; the highest peak 44.78 V, 3.2 V below); the relaxed
    QP never ran (no actuator_limited event) and no QP failed (whose fallback clips). Each
    motor's peak is the measured one to 1e-3 V (printed to 1e-4, deterministic), and they
    span the 18-45 V docs/motors.md states: 18.13 V (hip A) to 44.78 V (knee A)."""
    cfg = dataclasses.replace(fq.load_config("rated"), sensing=fq.config.Sensing())
    assert cfg.robot.motors.saturate and cfg.control.voltage_aware
    assert cfg.robot.motors.V_t == 48.0
    r = fq.simulate(cfg, controller, 20.0)
    assert r.status == "ok"
    s = r.summary()
    assert s["time_at_voltage_limit_s"] == 0.0 and s["actuator_limited_s"] == 0.0
    assert not r.events_of("actuator_limited") and not r.events_of("qp_infeasible")
    peaks = np.abs(r.voltages).max(axis=0)
    np.testing.assert_allclose(peaks, RATED_PEAKS_V, rtol=0, atol=1e-3)
    assert 18.0 <= peaks.min() and peaks.max() <= 45.0  # docs/motors.md: "peaks 18-45 V"
    com = r.center_of_mass()[:, 0]
    marks = np.searchsorted(r.t, np.arange(0.0, 20.0, cfg.gait.cycle_time))
    np.testing.assert_allclose(np.diff(com[marks]), 0.3, atol=1e-5)
    assert np.abs(r.tracking_error).max() < 3e-4


@pytest.mark.parametrize("controller", ["fuzzy", "backstepping"])
def test_rated_sensors_use_up_the_voltage_headroom(controller):
    """The preset's own sensors (14-bit encoders differenced, an IMU with a 2 mrad pitch
    bias, 1 ms latency, the Kalman filter): the walk still advances as planned, but the
    3.2 V the ideal walk leaves below 48 V go to the estimate's noise: the voltage-aware
    QP meets the rating in 8.7 s (fuzzy) and 8.2 s (fixed gains) of the 20 (bound: more
    than 4 s). The estimate's angle error is the IMU's bias carried to every link
    (measured RMS 2.31e-3 rad; within 5 %), and the tracking error follows it (RMS
    1.97e-3 and 1.94e-3 rad; bound 3e-3)."""
    cfg = fq.load_config("rated")
    assert cfg.sensing.estimator == "kalman" and cfg.sensing.imu_angle_bias == 2e-3
    r = fq.simulate(cfg, controller, 20.0)
    assert r.status == "ok"
    s = r.summary()
    assert s["actuator_limited_s"] > 4.0
    assert s["estimation_rms_angle_rad"] == pytest.approx(2.31e-3, rel=0.05)
    assert np.sqrt(np.mean(r.tracking_error**2)) < 3e-3
    com = r.center_of_mass()[:, 0]
    assert com[-1] - com[0] == pytest.approx(0.883, abs=0.005)


def test_the_voltage_aware_controller_only_delays_the_end_of_a_saturated_gait():
    """The `paper` gait asks for up to 102 V. With the plant clipping at 48 V (measured,
    bounds two samples):

    * unaware of the limit, the controller commands up to 1414.8 V, which the plant clips,
      and a foot leaves the ground: ``foot_lifted`` (leg C) at 0.705 s (``control_failed``
      at 0.704 s with the strict rule; on the bilateral ground it was ``slipped``, B, 0.702 s,
      at 1062.0 V);
    * aware of it, the robot lasts until 5.735 s (``tracking_lost``), 5.137 s of it at the
      limit, 3.294 s of samples whose QP had no exact solution (the tracking relaxed);
    * with ``strict_controller`` the aware run is ``control_failed`` at 1.256 s, as before
      physical verdicts: the limiter active for 98 ms (bound 5 ms), 48 V on six motors
      (1.038 s at the limit), below it on hip C (46.02 V) and hip A (41.34 V). (That the
      QP's own solution keeps within the box, before control_k's final clamp, is not
      visible in a record where the limit binds.)"""
    saturated = fq.load_config("paper", overrides={"motor.saturate": True})
    aware_cfg = saturated.with_overrides({"control.voltage_aware": True})
    unaware = fq.simulate(saturated, "fuzzy", 8.0)
    assert unaware.status == "foot_lifted" and unaware.t[-1] == pytest.approx(0.705, abs=0.002)
    assert unaware.events_of("failure")[0]["leg"] == "C"
    assert np.abs(unaware.voltages).max() == pytest.approx(1414.8, abs=0.1)
    strict_unaware = saturated.with_overrides({"simulation.strict_controller": True})
    assert fq.simulate(strict_unaware, "fuzzy", 8.0).status == "control_failed"
    aware = fq.simulate(aware_cfg, "fuzzy", 8.0)
    s = aware.summary()
    assert aware.status == "tracking_lost" and aware.t[-1] == pytest.approx(5.735, abs=0.002)
    assert s["time_at_voltage_limit_s"] == pytest.approx(5.137, abs=0.002)
    assert s["qp_infeasible_s"] == pytest.approx(3.294, abs=0.002)
    assert np.abs(aware.voltages).max() == 48.0
    strict = fq.simulate(
        aware_cfg.with_overrides({"simulation.strict_controller": True}), "fuzzy", 8.0
    )
    assert strict.status == "control_failed"
    assert strict.t[-1] == pytest.approx(1.256, abs=0.002)
    assert strict.events_of("actuator_limited")
    assert strict.summary()["actuator_limited_s"] == pytest.approx(0.098, abs=0.005)
    peaks = np.abs(strict.voltages).max(axis=0)  # hip A, knee A, hip B, ... knee D
    np.testing.assert_allclose(peaks, [41.342, 48, 48, 48, 46.021, 48, 48, 48], atol=1e-3)
    assert strict.summary()["time_at_voltage_limit_s"] == pytest.approx(1.038, abs=0.002)


def _search():
    spec = importlib.util.spec_from_file_location("rated_gait", DOCS / "rated_gait.py")
    search = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(search)
    return search


def test_the_search_reproduces_its_chosen_row():
    """The row of the chosen gait in docs/data/rated-gait-search.csv, recomputed by
    docs/rated_gait.py's own evaluation (the whole search, 384 gaits, takes about 2
    minutes: python docs/rated_gait.py); docs/motors.md's summary states that row and
    links the CSV."""
    search = _search()
    with open(search.CSV, newline="") as f:
        rows = list(csv.DictReader(f))
    assert tuple(rows[0]) == search.COLUMNS
    (chosen,) = [r for r in rows if r["qualifies"] == "chosen"]
    gait = {
        "knee": chosen["knee"],
        "hip_height": float(chosen["hip_height_m"]),
        "step_length": float(chosen["step_length_m"]),
        "swing_time": float(chosen["swing_time_s"]),
        "support_time": float(chosen["support_time_s"]),
        "touchdown_speed": float(chosen["touchdown_speed_m_s"]),
        **search.FIXED,
    }
    fresh = search.evaluate(gait)
    assert fresh["status"] == chosen["status"] == "ok"
    # the printed digits within one unit of their last place (a value on a rounding boundary
    # prints either way on another CPU), as the docs pages are compared (tests/test_docs.py)
    for value, cell in (
        (fresh["speed"], chosen["speed_m_s"]),
        (fresh["peak_unlimited"], chosen["unlimited_peak_V"]),
        (fresh["limited_s"], chosen["rated_time_limited_s"]),
    ):
        decimals = len(cell.partition(".")[2])
        assert abs(value - float(cell)) <= 10.0**-decimals, (value, cell)
    # and the preset is that gait
    g = fq.load_config("rated").gait
    assert (
        g.knee,
        g.hip_height,
        g.step_length,
        g.swing_time,
        g.support_time,
        g.touchdown_speed,
    ) == (
        gait["knee"],
        gait["hip_height"],
        gait["step_length"],
        gait["swing_time"],
        gait["support_time"],
        gait["touchdown_speed"],
    )


def test_the_motors_page_summarizes_the_search_table():
    """docs/motors.md shows the search's outcome, not its 384 rows: the counts, the chosen
    gait and the rows of its table are those of the CSV, the page links the CSV, and no
    qualifying gait exists (the rule's verdict the preset's comment relies on)."""
    search = _search()
    with open(search.CSV, newline="") as f:
        rows = list(csv.DictReader(f))
    text = (DOCS / "motors.md").read_text()
    summary = text[text.index(search.BEGIN) : text.index(search.END)]
    assert f"{len(rows)} gaits" in summary and len(rows) == 384
    walking = [r for r in rows if r["status"] == "ok"]
    out_of_reach = [r for r in rows if r["status"] == "out of reach"]
    assert f"**No gait meets the rule.** {len(walking)} walk 20 s" in summary
    assert not any(r["qualifies"] == "yes" for r in rows)
    assert (
        f"Of the {len(rows)} gaits, {len(walking)} walk in every setting, "
        f"{len(rows) - len(walking) - len(out_of_reach)} end with a failure status in at least "
        f"one, and {len(out_of_reach)} are out of the legs' reach." in summary
    )
    (chosen,) = [r for r in rows if r["qualifies"] == "chosen"]
    assert (
        f"**Chosen** (the `rated` preset): knee {chosen['knee']}, hip height "
        f"{chosen['hip_height_m']} m, step {chosen['step_length_m']} m, swing "
        f"{chosen['swing_time_s']} s, support {chosen['support_time_s']} s, touchdown speed "
        f"{chosen['touchdown_speed_m_s']} m/s: {chosen['speed_m_s']} m/s, unlimited peak "
        f"{chosen['unlimited_peak_V']} V." in summary
    )
    assert float(chosen["unlimited_peak_V"]) == min(float(r["unlimited_peak_V"]) for r in walking)
    # the page's table: a few rows, each a row of the CSV, the chosen one first
    table = [line for line in summary.splitlines() if line.startswith("| ") and "---" not in line]
    shown = [[c.strip() for c in line.strip("|").split("|")] for line in table[1:]]
    assert 1 <= len(shown) <= search.SHOWN and shown[0][-1] == "**chosen**"
    by_cells = {tuple(r.values()): r for r in rows}
    for cells in shown:
        cells[-1] = cells[-1].strip("*")
        assert tuple(cells) in by_cells, cells
    assert "](data/rated-gait-search.csv)" in summary
    assert len(text.splitlines()) < 120


def test_a_ground_the_controller_cannot_meet_is_not_blamed_on_the_rating():
    """F_min = 200 N at each foot cannot hold under a 530 N robot with three or four feet
    down, whatever the voltages: the voltage-aware controller must report that as a QP
    without an exact solution (the ground's, not time at the voltage limit). Before the
    cause was checked, 63 ms of this run counted as actuator_limited. By default the
    robot then fails by what it does: feet A, B and C leave the ground at 0.060 s and D,
    alone, reaches its cone into Painleve's case and lifts off too (released at 0.060 s);
    the planned stance feet stay off and the run is ``foot_lifted`` at 0.065 s (on the
    bilateral ground ``foot_lifted``, A, 0.068 s); with ``strict_controller`` it is
    ``control_failed`` after 5 ms."""
    cfg = fq.load_config("rated", overrides={"control.min_normal_force": 200.0})
    r = fq.simulate(cfg, "fuzzy", 2.0)
    assert r.status == "foot_lifted" and r.t[-1] == pytest.approx(0.065, abs=1e-12)
    assert [e["leg"] for e in r.events_of("foot_released") if e["time"] < 0.0605] == list("ABCD")
    assert r.summary()["actuator_limited_s"] == 0.0
    assert r.events_of("qp_infeasible") and not r.events_of("actuator_limited")
    strict = fq.simulate(cfg.with_overrides({"simulation.strict_controller": True}), "fuzzy", 2.0)
    assert strict.status == "control_failed" and strict.t[-1] == pytest.approx(0.005, abs=1e-12)
