"""The atomic writer (fuzzyquad._files): the old file or the whole new one, never a part,
no temporary file left behind, the data on disk before the rename; and every output file
of the package written through it."""

from __future__ import annotations

import ast
import os
import stat
from pathlib import Path

import numpy as np
import pytest

import fuzzyquad as fq
from fuzzyquad._files import _umask, atomic_path, write_atomic

SRC = Path(fq.__file__).parent


class Midway(Exception):
    """Raised by a writer after it has written part of its file."""


def _half_then(exc):
    def write(fh):
        fh.write(b"NEW CONTENT, FIRST HALF")
        fh.flush()  # the half is in the temporary file, not only in a buffer
        raise exc

    return write


@pytest.mark.parametrize("exc", [Midway("disk full"), KeyboardInterrupt()], ids=["error", "ctrl-c"])
def test_a_write_that_stops_midway_leaves_the_old_file_and_no_temporary(tmp_path, exc):
    """An exception or a Ctrl-C inside the writing function: it propagates, the old
    contents are intact byte for byte, and the folder holds nothing else."""
    path = tmp_path / "row.json"
    path.write_bytes(b'{"old": true}')
    with pytest.raises(type(exc)):
        write_atomic(path, _half_then(exc))
    assert path.read_bytes() == b'{"old": true}'
    assert sorted(p.name for p in tmp_path.iterdir()) == ["row.json"]


@pytest.mark.parametrize(
    "exc", [Midway("writer failed"), KeyboardInterrupt()], ids=["error", "ctrl-c"]
)
def test_a_path_writer_that_stops_midway_leaves_the_old_file_and_no_temporary(tmp_path, exc):
    """The same for writers that take a file name (pyarrow, ffmpeg): the half-written
    temporary file is removed, the destination untouched."""
    path = tmp_path / "table.parquet"
    path.write_bytes(b"old table")
    with pytest.raises(type(exc)):
        with atomic_path(path) as tmp:
            assert tmp.parent == tmp_path and tmp.name.endswith(".tmp")
            tmp.write_bytes(b"half of a new table")
            raise exc
    assert path.read_bytes() == b"old table"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["table.parquet"]


def test_the_file_is_fsynced_before_the_rename_and_the_folder_after(tmp_path, monkeypatch):
    """The order that makes a rename safe across a power cut: the file's data is flushed to
    disk (fsync on the file, all of it written by then), then it is renamed over the old
    one, then the folder's entry is flushed (fsync on the folder)."""
    events = []
    fsync, replace = os.fsync, os.replace

    def recording_fsync(fd):
        st = os.fstat(fd)
        events.append(("fsync folder",) if stat.S_ISDIR(st.st_mode) else ("fsync file", st.st_size))
        fsync(fd)

    def recording_replace(src, dst):
        events.append(("replace", Path(dst).name))
        replace(src, dst)

    monkeypatch.setattr(os, "fsync", recording_fsync)
    monkeypatch.setattr(os, "replace", recording_replace)
    write_atomic(tmp_path / "a.json", "0123456789")
    with atomic_path(tmp_path / "b.csv") as tmp:
        tmp.write_text("abc")
    assert events == [
        ("fsync file", 10),
        ("replace", "a.json"),
        ("fsync folder",),
        ("fsync file", 3),
        ("replace", "b.csv"),
        ("fsync folder",),
    ]


@pytest.mark.parametrize("mask", [0o022, 0o077, 0o002])
def test_the_file_gets_a_normal_mode_under_the_umask(tmp_path, mask):
    """mkstemp makes its files 0600; the written file has what ``open`` would have given it,
    0666 less the umask (0644 under 022), however the file was written."""
    old = os.umask(mask)
    try:
        assert _umask() == mask  # read without changing the mask
        a = write_atomic(tmp_path / "a.txt", "x")
        with atomic_path(tmp_path / "b.bin") as tmp:
            tmp.write_bytes(b"x")
    finally:
        os.umask(old)
    assert (
        stat.S_IMODE(a.stat().st_mode)
        == stat.S_IMODE((tmp_path / "b.bin").stat().st_mode)
        == 0o666 & ~mask
    )


def test_text_bytes_and_functions_of_a_file(tmp_path):
    """A str is UTF-8 text, bytes are written as they are, a function gets a binary file
    (or a text one with ``text``); the folder is made when missing."""
    assert write_atomic(tmp_path / "new" / "deeper" / "a.txt", "µ\n").read_bytes() == "µ\n".encode()
    assert write_atomic(tmp_path / "b.bin", b"\x00\xff").read_bytes() == b"\x00\xff"
    arrays = {"t": np.arange(3.0)}
    with np.load(
        write_atomic(tmp_path / "c.npz", lambda fh: np.savez_compressed(fh, **arrays))
    ) as z:
        np.testing.assert_array_equal(z["t"], arrays["t"])
    write_atomic(tmp_path / "d.csv", lambda fh: fh.write("1,2\n"), text=True)
    assert (tmp_path / "d.csv").read_text() == "1,2\n"
    with pytest.raises(TypeError, match="expected str, bytes or a function"):
        write_atomic(tmp_path / "e.json", {"not": "serialized"})
    assert not (tmp_path / "e.json").exists()
    assert not list(tmp_path.rglob("*.tmp"))


def test_write_atomic_stays_importable_from_sim_result():
    """Code that imports the writer from where it was defined before gets the same one."""
    from fuzzyquad.sim.result import write_atomic as from_result

    assert from_result is write_atomic


# ---------------------------------------------------------------- every output file
#: Calls that write or rename a file by themselves; outside _files.py each would be an
#: output file written without the atomic writer.
_FORBIDDEN = {"write_text", "write_bytes", "replace", "rename", "mkstemp"}


def _direct_writes(path: Path):
    """Calls in a source file that write a file other than through fuzzyquad._files."""
    for node in ast.walk(ast.parse(path.read_text())):
        if not isinstance(node, ast.Call):
            continue
        func = node.func
        name = (
            func.attr
            if isinstance(func, ast.Attribute)
            else func.id
            if isinstance(func, ast.Name)
            else ""
        )
        owner = (
            func.value.id
            if isinstance(func, ast.Attribute) and isinstance(func.value, ast.Name)
            else ""
        )
        where = f"{path.relative_to(SRC)}:{node.lineno} {name}"
        renames = owner == "os" or (len(node.args) == 1 and owner != "dataclasses")
        if name in _FORBIDDEN and (name not in ("replace", "rename") or renames):
            # os.replace(a, b) and Path.replace(b) rename a file; str.replace(old, new) and
            # dataclasses.replace(obj, **changes) do not
            yield where
        elif name == "savefig" and not any(k.arg == "format" for k in node.keywords):
            yield where  # savefig(path) writes the file itself; savefig(fh, format=...) goes through a writer
        elif name == "open" and owner in ("", "io", "os"):
            modes = [a.value for a in node.args[1:2] if isinstance(a, ast.Constant)]
            modes += [
                k.value.value
                for k in node.keywords
                if k.arg == "mode" and isinstance(k.value, ast.Constant)
            ]
            if any(isinstance(m, str) and set(m) & set("wax+") for m in modes):
                yield where


# Scripts run by their path in isolated mode, which cannot import the package: the benchmark's
# launcher writes one number into a temporary file its parent reads and deletes.
_STANDALONE = {"bench/_launcher.py"}


def test_no_module_writes_a_file_past_the_atomic_writer():
    """Every output file goes through fuzzyquad._files: no module but it writes or renames
    a file by itself (matplotlib writes into the writer's file, pyarrow and ffmpeg into its
    temporary path). The scan finds such a call where one is (a check of the scan)."""
    found = [
        w
        for p in sorted(SRC.rglob("*.py"))
        if p.name != "_files.py" and p.relative_to(SRC).as_posix() not in _STANDALONE
        for w in _direct_writes(p)
    ]
    assert found == []
    assert all((SRC / name).is_file() for name in _STANDALONE)  # no stale exemption
    assert list(_direct_writes(SRC / "_files.py")) != []  # the writer's own mkstemp and os.replace


def test_an_unwritable_destination_is_named_not_the_temporary_file(tmp_path):
    """The messages named the temporary file (``x.html.ll4mjsf1.tmp``) instead of the file
    asked for; a folder on the way that is a file is said to be one."""
    (tmp_path / "afile").write_text("")
    with pytest.raises(OSError) as info:
        write_atomic(tmp_path / "afile" / "x.html", "text")
    assert info.value.filename == str(tmp_path / "afile" / "x.html")
    assert f"{tmp_path / 'afile'} is a file, not a folder" in str(info.value)
    with pytest.raises(OSError) as info:
        with atomic_path(tmp_path / "afile" / "t.parquet"):
            pass
    assert info.value.filename == str(tmp_path / "afile" / "t.parquet") and ".tmp" not in str(
        info.value
    )
