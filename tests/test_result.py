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
    return fq.simulate(
        "paper",
        "fuzzy",
        1.0,
        (fq.MassChange(0.5, 1.3), fq.TorquePulse(0.2, 0.1, 30.0), fq.ForcePulse(0.6, 0.1, 40.0)),
        seed=2,
    )


@pytest.mark.boundscheck
def test_round_trip_recomputes_the_derived_arrays_bit_for_bit(heavy_run, tmp_path):
    heavy_run.save(tmp_path / "run")
    back = fq.load_result(tmp_path / "run")
    for name in (
        "t",
        "q",
        "qd",
        "voltages",
        "forces",
        "stance",
        "currents",
        "torques",
        "feet",
        "zmp",
        "support",
    ):
        np.testing.assert_array_equal(getattr(back, name), getattr(heavy_run, name), err_msg=name)
    np.testing.assert_array_equal(back.center_of_mass(), heavy_run.center_of_mass())
    # the CoM after the change is the heavier plant's (independently: the model's own function)
    plant = fq.MassChange(0.5, 1.3).apply(fq.load_robot("paper"))
    k = 800
    np.testing.assert_allclose(
        back.center_of_mass()[k], fq.model.center_of_mass(plant, back.q[k]), atol=1e-12
    )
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


def _kernel_state():
    """The versions compiled so far of the kernels that rebuild a loaded result's derived
    arrays, and the files of the kernel cache: a new specialization shows in both."""
    from fuzzyquad._jit import kernel_cache_dir
    from fuzzyquad.model.dynamics import motor_outputs_k
    from fuzzyquad.sim.derived import _geometry_batch_k

    files = sorted(p.name for p in kernel_cache_dir().rglob("*"))
    return len(_geometry_batch_k.signatures), len(motor_outputs_k.signatures), files


CRAFTED = [
    (
        "q",
        lambda a: a[:, :3],
        r"q: expected shape \((\d+), 11\), got \(\1, 3\)",
    ),  # kernels would read past it
    (
        "forces",
        lambda a: a.reshape(-1, 8),
        r"forces: expected shape \((\d+), 4, 2\), got \(\1, 8\)",
    ),
    ("t", lambda a: a[:, None], r"t: expected shape \(n,\)"),
    (
        "q",
        lambda a: a.astype(np.int64),
        "q: expected floating-point numbers \\(float64\\), got int64",
    ),
    ("voltages", lambda a: a.astype(np.complex128), "voltages: expected floating-point numbers"),
    ("stance", lambda a: a.astype(np.float64), "stance: expected booleans \\(bool\\), got float64"),
    ("stance", lambda a: a.astype(np.int8), "stance: expected booleans \\(bool\\), got int8"),
]


@pytest.mark.boundscheck
@pytest.mark.parametrize("member, change, message", CRAFTED, ids=[m for _, _, m in CRAFTED])
def test_arrays_of_another_shape_or_type_are_refused_before_any_kernel_sees_them(
    heavy_run, tmp_path, member, change, message
):
    """Only each array's rows were checked: a (n, 3) q loaded and the compiled kernels read
    past its rows; an int64 q or a float stance compiled new versions of them. Each is one
    InputError naming the file and the member, with nothing compiled."""
    npz, _ = _saved(heavy_run, tmp_path)
    fq.load_result(tmp_path / "run")  # the kernels compiled (or loaded) for the saved types
    before = _kernel_state()
    arrays = dict(np.load(npz))
    arrays[member] = change(arrays[member])
    np.savez_compressed(npz, **arrays)
    with pytest.raises(fq.InputError, match=f"run.npz: {message}"):
        fq.load_result(tmp_path / "run")
    assert _kernel_state() == before


@pytest.mark.boundscheck
def test_narrower_floats_and_other_layouts_are_widened_to_the_saved_values(heavy_run, tmp_path):
    """float32 values are float64 values, so a float32 q loads as exactly those values (in
    float64); a Fortran-ordered or big-endian float64 array is the same numbers in another
    layout. None of them compiles a new kernel version."""
    npz, _ = _saved(heavy_run, tmp_path)
    fq.load_result(tmp_path / "run")
    before = _kernel_state()
    arrays = dict(np.load(npz))
    arrays["q"] = arrays["q"].astype(np.float32)
    arrays["qd"] = np.asfortranarray(arrays["qd"])
    arrays["forces"] = arrays["forces"].astype(">f8")
    np.savez_compressed(npz, **arrays)
    back = fq.load_result(tmp_path / "run")
    assert back.q.dtype == np.float64 and back.q.flags.c_contiguous
    np.testing.assert_array_equal(back.q, heavy_run.q.astype(np.float32))
    np.testing.assert_array_equal(back.qd, heavy_run.qd)
    np.testing.assert_array_equal(back.forces, heavy_run.forces)
    assert back.forces.dtype == np.float64 and back.forces.dtype.isnative
    assert _kernel_state() == before


@pytest.mark.boundscheck
def test_a_decimated_result_is_checked_too(heavy_run, tmp_path):
    light = heavy_run.every(10)
    light.save(tmp_path / "light")
    arrays = dict(np.load(tmp_path / "light.npz"))
    arrays["feet"] = arrays["feet"][:, :3]
    np.savez_compressed(tmp_path / "light.npz", **arrays)
    with pytest.raises(fq.InputError, match=r"light.npz: feet: expected shape \(\d+, 4, 2\)"):
        fq.load_result(tmp_path / "light")
