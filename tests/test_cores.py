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


def _alive(pid: int) -> bool:
    """Whether ``pid`` runs (a zombie, dead but not yet reaped by its new parent, does not)."""
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def _descendants(pid: int) -> list[int]:
    """Every process below ``pid`` (a pool's workers are its children, or a fork server's)."""
    out = []
    try:
        for task in os.listdir(f"/proc/{pid}/task"):
            with open(f"/proc/{pid}/task/{task}/children") as fh:
                out += [int(x) for x in fh.read().split()]
    except FileNotFoundError:
        return []
    return out + [d for child in out for d in _descendants(child)]


def _all_end_within(pids, seconds: float) -> bool:
    """Whether every process of ``pids`` has ended within ``seconds`` (polled every 50 ms)."""
    import time

    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline and any(_alive(p) for p in pids):
        time.sleep(0.05)
    return not any(_alive(p) for p in pids)


_POOL_DRIVER = """
import time
from fuzzyquad._cores import worker_pool
pool = worker_pool(2)
futures = [pool.submit(time.sleep, 300) for _ in range(4)]
time.sleep(0.5)
print("READY", flush=True)
time.sleep(300)
"""


@pytest.mark.skipif(
    not os.path.exists("/proc/self/task"), reason="reads the process tree from Linux's /proc"
)
def test_pool_workers_end_with_a_killed_parent():
    """SIGKILL the process that owns a worker pool while its workers are busy (a 300 s
    sleep each): both workers end within 2 s (they poll every 0.2 s), instead of
    sleeping on and then waiting for work forever."""
    import signal
    import subprocess
    import sys

    proc = subprocess.Popen([sys.executable, "-c", _POOL_DRIVER], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "READY"
        workers = _descendants(proc.pid)
        assert len(workers) >= 2 and all(_alive(w) for w in workers)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        assert _all_end_within(workers, 2.0)
    finally:
        proc.kill()
