"""How many processes a command starts (fuzzyquad._cores)."""

from __future__ import annotations

import os

import pytest

import fuzzyquad as fq
from fuzzyquad._cores import check_workers, usable_cores
from fuzzyquad.report.reproduce import reproduce


def test_usable_cores_are_the_affinity():
    """The cores the scheduler lets this process use (Linux: its affinity), not the machine's."""
    if hasattr(os, "sched_getaffinity"):
        assert usable_cores() == len(os.sched_getaffinity(0))
    assert 1 <= usable_cores() <= (os.cpu_count() or 1)


def test_check_workers_defaults_and_caps():
    assert check_workers(None) == usable_cores()
    assert check_workers(None, cap=1) == 1
    assert check_workers(None, cap=100) == usable_cores()
    assert check_workers(3) == 3  # an explicit count is kept, even above the cores


@pytest.mark.parametrize("bad", [0, -2, 1.5, True, "2"])
def test_check_workers_rejects(bad):
    with pytest.raises(fq.InputError, match="workers: expected a positive integer"):
        check_workers(bad)


def test_reproduce_rejects_bad_workers_before_writing(tmp_path):
    """``reproduce(workers=0)`` fails at once, before its folder is made."""
    out = tmp_path / "report"
    with pytest.raises(fq.InputError, match="workers"):
        reproduce(out, workers=0)
    assert not out.exists()
