"""Result files (fuzzyquad.sim.result): round trip with recomputed derived arrays, and
corrupt, truncated or foreign files rejected with a clear error."""

from __future__ import annotations

import json

import numpy as np
import pytest

import fuzzyquad as fq


@pytest.fixture(scope="module")
def heavy_run():
    """A short run whose plant changes mid-way, so the derived arrays use two plants."""
    return fq.simulate("paper", "fuzzy", 1.0, (fq.MassChange(0.5, 1.3), fq.TorquePulse(0.2, 0.1, 30.0)), seed=2)


def test_round_trip_recomputes_the_derived_arrays_bit_for_bit(heavy_run, tmp_path):
    heavy_run.save(tmp_path / "run")
    back = fq.load_result(tmp_path / "run")
    for name in ("t", "q", "qd", "voltages", "forces", "stance", "currents", "torques", "feet", "zmp", "support"):
        np.testing.assert_array_equal(getattr(back, name), getattr(heavy_run, name), err_msg=name)
    np.testing.assert_array_equal(back.center_of_mass(), heavy_run.center_of_mass())
    # the CoM after the change is the heavier plant's (independently: the model's own function)
    plant = fq.MassChange(0.5, 1.3).apply(fq.load_robot("paper"))
    k = 800
    np.testing.assert_allclose(back.center_of_mass()[k], fq.model.center_of_mass(plant, back.q[k]), atol=1e-12)
    stored = np.load(tmp_path / "run.npz")
    assert "currents" not in stored.files and "feet" not in stored.files


def _saved(run, folder):
    run.save(folder / "run")
    return folder / "run.npz", folder / "run.json"


def test_corrupt_truncated_and_foreign_files(heavy_run, tmp_path):
    npz, js = _saved(heavy_run, tmp_path)
    good = npz.read_bytes()
    # a truncated archive
    npz.write_bytes(good[: len(good) // 2])
    with pytest.raises(fq.InputError, match="not a readable fuzzyquad result"):
        fq.load_result(tmp_path / "run")
    # random bytes
    npz.write_bytes(b"\x00garbage" * 100)
    with pytest.raises(fq.InputError, match="not a readable fuzzyquad result"):
        fq.load_result(tmp_path / "run")
    npz.write_bytes(good)
    # a JSON file from another program
    meta = js.read_text()
    js.write_text(json.dumps({"hello": "world"}))
    with pytest.raises(fq.InputError, match="not a fuzzyquad result file"):
        fq.load_result(tmp_path / "run")
    js.write_text("{ not json")
    with pytest.raises(fq.InputError, match="not a readable fuzzyquad result"):
        fq.load_result(tmp_path / "run")
    # a result whose arrays do not belong together
    js.write_text(meta)
    arrays = dict(np.load(tmp_path / "run.npz"))
    arrays["q"] = arrays["q"][:-3]
    np.savez_compressed(npz, **arrays)
    with pytest.raises(fq.InputError, match="q: expected"):
        fq.load_result(tmp_path / "run")
    del arrays["q"]
    np.savez_compressed(npz, **arrays)
    with pytest.raises(fq.InputError, match="q missing"):
        fq.load_result(tmp_path / "run")
    # an object array (pickle) is refused, never unpickled
    np.savez(npz, t=np.array([object()], dtype=object))
    with pytest.raises(fq.InputError, match="not a readable fuzzyquad result"):
        fq.load_result(tmp_path / "run")
