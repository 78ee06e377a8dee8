"""The fuzzy bank against an independent evaluation of eq (42) with simpful, on the rules
transcribed from the paper's Tables 2 and 3 (not the package's own tables)."""

from __future__ import annotations

import numpy as np
import pytest
import simpful  # a test dependency: missing it is a failure, not a skip

import fuzzyquad as fq
from fuzzyquad.config import TABLE4_K1, TABLE4_K2, Fuzzy
from fuzzyquad.control.fuzzy import RULES_K1, RULES_K2, SET_NAMES, FuzzyBank


def simpful_system(xmax_e, xmax_d, y_small, y_big, rules):
    """One of the 18 systems in simpful: product AND, crisp (singleton) consequents."""
    FS = simpful.FuzzySystem(show_banner=False, operators=["AND_PRODUCT"])
    for name, xmax in (("e", xmax_e), ("edot", xmax_d)):
        step = xmax / 3.0
        sets = []
        for k, label in enumerate(SET_NAMES):
            c = -xmax + k * step
            if k == 0:
                pts = [[c - 10 * xmax, 1.0], [c, 1.0], [c + step, 0.0]]
            elif k == 6:
                pts = [[c - step, 0.0], [c, 1.0], [c + 10 * xmax, 1.0]]
            else:
                pts = [[c - step, 0.0], [c, 1.0], [c + step, 0.0]]
            sets.append(simpful.FuzzySet(points=pts, term=label))
        FS.add_linguistic_variable(
            name, simpful.LinguisticVariable(sets, universe_of_discourse=[-20 * xmax, 20 * xmax])
        )
    FS.set_crisp_output_value("S", y_small)
    FS.set_crisp_output_value("B", y_big)
    text = []
    for a, ea in enumerate(SET_NAMES):
        for b, eb in enumerate(SET_NAMES):
            out = "B" if rules[a, b] else "S"
            text.append(f"IF (e IS {ea}) AND (edot IS {eb}) THEN (k IS {out})")
    FS.add_rules(text)
    return FS


#: Tables 2 and 3 of the paper transcribed as printed: rows e = NB .. PB, columns
#: edot = NB .. PB (Table 3's header is misaligned in print; its rows have seven cells).
TABLE2_K1 = ("BBBBBBB", "SBBBBBS", "SSBBBSS", "SSSBSSS", "SSBBBSS", "SBBBBBS", "BBBBBBB")
TABLE3_K2 = ("SSSSSSS", "BSSSSSB", "BBSSSBB", "BBBSBBB", "BBSSSBB", "BSSSSSB", "SSSSSSS")


def printed(table) -> np.ndarray:
    return np.array([[c == "B" for c in row] for row in table], dtype=int)


def test_rule_tables_are_tables_2_and_3():
    """The package's rule tables, every cell, against the transcription of the paper's."""
    np.testing.assert_array_equal(RULES_K1, printed(TABLE2_K1))
    np.testing.assert_array_equal(RULES_K2, printed(TABLE3_K2))
    assert tuple(SET_NAMES) == ("NB", "NM", "NS", "ZO", "PS", "PM", "PB")


def test_gains_at_zero_error():
    bank = FuzzyBank(Fuzzy())
    k1, k2 = bank.gains_at_zero()
    # measured 0 (one rule fires, with weight 1); bound a few ulp
    np.testing.assert_allclose(
        k1, np.array(TABLE4_K1) * 1.0, rtol=1e-15
    )  # ZO/ZO -> k1 B, y_big = 1
    np.testing.assert_allclose(
        k2, np.array(TABLE4_K2) * 0.5, rtol=1e-15
    )  # ZO/ZO -> k2 S, y_small = 0.5


def test_memberships_partition_of_unity():
    bank = FuzzyBank(Fuzzy())
    for x in np.linspace(-0.3, 0.3, 61):
        mu = bank.memberships(x, 0.1)
        # measured 0; bound at the float64 floor
        assert (
            mu.sum() == pytest.approx(1.0, abs=1e-15)
            and np.all(mu >= 0)
            and np.count_nonzero(mu) <= 2
        )


def test_bank_matches_simpful_on_a_grid():
    params = Fuzzy(
        e_max=[0.1, 0.05, 0.2, 0.1, 0.1, 0.1, 0.1, 0.1, 0.3], edot_max=1.5, y_small=0.3, y_big=0.9
    )
    bank = FuzzyBank(params)
    angles = [0, 1, 8]  # different ranges and Table 4 maxima
    systems = {
        (i, j): simpful_system(params.e_max[i], params.edot_max[i], 0.3, 0.9, r)
        for i in angles
        for j, r in ((1, printed(TABLE2_K1)), (2, printed(TABLE3_K2)))
    }
    worst = 0.0
    for u in np.linspace(-1.3, 1.3, 27):  # beyond the ranges too (saturation)
        for w in np.linspace(-1.3, 1.3, 27):
            e = np.array(params.e_max) * u
            ed = np.array(params.edot_max) * w
            k1, k2 = bank.gains(e, ed)
            for i in angles:
                for j, k, kmax in ((1, k1, params.k1_max), (2, k2, params.k2_max)):
                    FS = systems[(i, j)]
                    FS.set_variable("e", e[i])
                    FS.set_variable("edot", ed[i])
                    ref = FS.Sugeno_inference(["k"])["k"] * kmax[i]
                    worst = max(worst, abs(k[i] - ref))
    assert worst < 1e-12, worst  # measured 1.4e-13 (gains up to 270); bound 7x


def test_bad_inputs():
    bank = FuzzyBank(Fuzzy())
    with pytest.raises(fq.InputError, match="e: expected 9"):
        bank.gains(np.zeros(8), np.zeros(9))
    with pytest.raises(fq.ConfigError, match="y_small"):
        Fuzzy(y_small=0.9, y_big=0.5)


def test_zero_error_rate_gives_the_fixed_gains():
    """Tables 2-3: in the column edot = ZO, k1 is B and k2 is S for every e. So at edot = 0
    the bank returns exactly y_big k1_max and y_small k2_max (the fixed gains of the
    baseline) whatever the error, inside and beyond the input range (docs/paper-map.md,
    Tables 2-3). The gains differ only while the error moves."""
    bank = FuzzyBank(Fuzzy())
    fixed_k1 = bank.y_big * np.array(TABLE4_K1)
    fixed_k2 = bank.y_small * np.array(TABLE4_K2)
    rng = np.random.default_rng(11)
    for e in [
        np.zeros(9),
        np.full(9, 0.03),
        np.full(9, -0.07),
        rng.uniform(-0.3, 0.3, size=9),
        np.full(9, 5.0),
    ]:
        k1, k2 = bank.gains(e, np.zeros(9))
        np.testing.assert_array_equal(k1, fixed_k1)
        np.testing.assert_array_equal(k2, fixed_k2)
    # not a triviality of the bank: with a non-zero rate the same errors change the gains
    k1, k2 = bank.gains(np.full(9, 0.02), np.full(9, 0.5))
    np.testing.assert_allclose(
        k1, 0.65 * np.array(TABLE4_K1), rtol=1e-15
    )  # measured 195 of 300 for th1
    assert np.all(k2 > fixed_k2)
