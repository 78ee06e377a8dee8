"""Fresh processes and their peak memory: the command's own and its whole tree's.

The peak of the largest process comes from ``ru_maxrss`` through a small launcher
(:mod:`fuzzyquad.bench._launcher`); the tree's, shared pages counted once, is sampled
from ``/proc`` (Linux only).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

__all__ = ["run_measured", "tree_memory_bytes", "fuzzyquad_command", "checked", "LAUNCHER"]

#: The launcher script, run by its path (see its docstring for why).
LAUNCHER = Path(__file__).with_name("_launcher.py")
#: Seconds between two samples of the process tree's memory.
SAMPLE_INTERVAL = 0.2


def _proportional_set_bytes(pid: int, page: int) -> int:
    """The proportional set size of ``pid`` (its resident pages, each shared page divided
    among the processes that share it: forked workers share their parent's), from
    ``/proc/PID/smaps_rollup``; the resident set where that file is missing."""
    try:
        for line in Path(f"/proc/{pid}/smaps_rollup").read_text().splitlines():
            if line.startswith("Pss:"):
                return int(line.split()[1]) * 1024
    except (OSError, IndexError, ValueError):
        pass
    return int(Path(f"/proc/{pid}/statm").read_text().split()[1]) * page


def tree_memory_bytes(root: int) -> int:
    """Memory of ``root`` and all its descendants, shared pages counted once.

    The sum of their proportional set sizes, from Linux's ``/proc``; 0 where there is
    no ``/proc``.
    """
    children: dict[int, list[int]] = {}
    try:
        entries = os.listdir("/proc")
    except OSError:
        return 0
    for entry in entries:
        if not entry.isdigit():
            continue
        try:
            stat = Path(f"/proc/{entry}/stat").read_text()
        except OSError:
            continue
        # the command name, in parentheses, may hold spaces: the fields after it are split
        parent = int(stat.rsplit(")", 1)[1].split()[1])
        children.setdefault(parent, []).append(int(entry))
    total, todo = 0, [root]
    page = os.sysconf("SC_PAGE_SIZE")
    while todo:
        pid = todo.pop()
        todo.extend(children.get(pid, ()))
        try:
            total += _proportional_set_bytes(pid, page)
        except (OSError, IndexError, ValueError):
            pass  # the process ended meanwhile
    return total


def _maxrss_mib(maxrss: int) -> float:
    """An ``ru_maxrss`` in MiB: it is in kibibytes on Linux, in bytes on macOS."""
    return maxrss / (2**20 if sys.platform == "darwin" else 2**10)


def run_measured(cmd, *, env=None, cwd=None, sample_tree: bool = False) -> dict:
    """Run ``cmd`` in a fresh process; its wall time, exit code, output and peak memory.

    Parameters
    ----------
    cmd : list of str
        The command.
    env : dict, optional
        Its environment (default: this process's).
    cwd : path, optional
        Its working folder.
    sample_tree : bool
        Also sample the memory of its whole process tree.

    Returns
    -------
    dict
        ``wall_s``, ``returncode``, ``stdout``, ``stderr``; ``peak_mb``: the peak
        resident set of the largest single process of its tree (the command, or one of
        its own children: ``ru_maxrss`` as ``wait4`` reports it), in MiB, taken by the
        launcher (:data:`LAUNCHER`); ``tree_peak_mb`` with ``sample_tree``: the largest
        memory of the whole tree, shared pages counted once, sampled every
        :data:`SAMPLE_INTERVAL` s (Linux; None elsewhere or without ``sample_tree``): it
        can miss a short peak.
    """
    with (
        tempfile.TemporaryFile() as out,
        tempfile.TemporaryFile() as err,
        tempfile.NamedTemporaryFile("r", suffix=".maxrss") as maxrss,
    ):
        t0 = time.perf_counter()
        proc = subprocess.Popen(
            [sys.executable, "-I", str(LAUNCHER), maxrss.name, *cmd],
            env=env,
            cwd=cwd,
            stdout=out,
            stderr=err,
            stdin=subprocess.DEVNULL,
        )
        peak = [0]
        stop = threading.Event()

        def sample():
            while not stop.is_set():
                peak[0] = max(peak[0], tree_memory_bytes(proc.pid))
                stop.wait(SAMPLE_INTERVAL)

        sampler = None
        if sample_tree and sys.platform.startswith("linux"):
            sampler = threading.Thread(target=sample, daemon=True)
            sampler.start()
        _, status, usage = os.wait4(proc.pid, 0)
        wall = time.perf_counter() - t0
        stop.set()
        if sampler is not None:
            sampler.join()
        proc.returncode = os.waitstatus_to_exitcode(status)
        out.seek(0)
        err.seek(0)
        try:
            peak_mb = _maxrss_mib(int(Path(maxrss.name).read_text()))
        except ValueError:  # the launcher itself failed: its own figure is all there is
            peak_mb = _maxrss_mib(usage.ru_maxrss)
        return {
            "wall_s": wall,
            "returncode": proc.returncode,
            "stdout": out.read().decode(errors="replace"),
            "stderr": err.read().decode(errors="replace"),
            "peak_mb": peak_mb,
            "tree_peak_mb": peak[0] / 2**20 if sampler is not None else None,
        }


def fuzzyquad_command() -> list[str]:
    """``fuzzyquad`` as installed beside this interpreter, else ``python -m fuzzyquad``."""
    exe = Path(sys.executable).parent / ("fuzzyquad.exe" if os.name == "nt" else "fuzzyquad")
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "fuzzyquad"]


def checked(res: dict, what: str) -> dict:
    """``res`` of :func:`run_measured`, or a RuntimeError with the tail of its stderr."""
    if res["returncode"] != 0:
        tail = "\n".join(res["stderr"].strip().splitlines()[-15:])
        raise RuntimeError(f"bench: {what} exited with code {res['returncode']}:\n{tail}")
    return res
