"""Writing output files atomically, and reading the user's text files with one clear error.

A reader of a file written here finds the old file or the whole new one, never a part.

Every file the package writes (results, sweep rows and tables, figures, animations, the
report's pages and log, the viewer, the exported model) goes through this module::

    write_atomic(path, text_or_bytes)
    write_atomic(path, lambda fh: np.savez_compressed(fh, **arrays))
    with atomic_path(path) as tmp:      # for writers that want a file name
        pq.write_table(table, tmp)

The data goes to a temporary file in the destination's folder (so that the rename stays
on one file system), is flushed and ``fsync``-ed, gets a normal file's mode, replaces the
destination with :func:`os.replace`, and the folder is ``fsync``-ed so that the rename
itself survives a power cut (POSIX; best effort elsewhere). On any exception, a
``KeyboardInterrupt`` too, the temporary file is removed and the destination is left as
it was. Temporary files are named ``NAME.<random>.tmp``: readers that glob ``*.json``
or ``*.png`` never see them.

The files a user hands in (presets, sweep specs, saved results, a sweep folder's
``spec.json``) are read with :func:`read_user_text`, which turns a missing file, a folder,
an unreadable file and bytes that are not UTF-8 into one error naming the file.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO, Any

__all__ = ["atomic_path", "write_atomic", "read_user_text"]


def write_atomic(path, data: str | bytes | Callable[[IO[Any]], Any], *, text: bool = False) -> Path:
    """Write a file atomically.

    Parameters
    ----------
    path : str or path
        The destination; its folder is made when missing.
    data : str, bytes or callable
        A ``str`` is written as UTF-8 text, ``bytes`` as they are. A callable is called
        once with the open temporary file (binary, or UTF-8 text with ``text``) and
        writes the contents itself, e.g. ``lambda fh: fig.savefig(fh, format="png")``;
        it must not close the file.
    text : bool
        For a callable: give it a text file instead of a binary one.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    TypeError
        When ``data`` is none of the three.
    BaseException
        Whatever the writing raised, after the temporary file was removed (the
        destination is untouched).
    """
    if isinstance(data, str):
        write, text = (lambda fh: fh.write(data)), True
    elif isinstance(data, (bytes, bytearray, memoryview)):
        write, text = (lambda fh: fh.write(data)), False
    elif callable(data):
        write = data
    else:
        raise TypeError(
            f"data: expected str, bytes or a function of a file, got {type(data).__name__}"
        )
    path = Path(path)
    fd, tmp = _temporary(path)
    with _removed_on_error(tmp, path):
        with os.fdopen(fd, "w" if text else "wb", encoding="utf-8" if text else None) as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        _commit(tmp, path)
    return path


@contextlib.contextmanager
def atomic_path(path) -> Iterator[Path]:
    """A temporary file name in the folder of ``path`` that becomes ``path`` when the block ends.

    For writers that take a file name rather than a file (pyarrow's ``write_table``,
    ``write_csv``, an ffmpeg command). The file exists (empty) when the block starts; the
    writer replaces or overwrites it. Its name ends in ``.tmp``, not in ``path``'s suffix:
    a writer that picks its format from the suffix must be told the format.

    Parameters
    ----------
    path : str or path
        The destination; its folder is made when missing.

    Yields
    ------
    Path
        The temporary file. When the block ends normally, it is ``fsync``-ed and renamed
        to ``path``; when the block raises, it is removed and the exception propagates.
    """
    path = Path(path)
    fd, tmp = _temporary(path)
    os.close(fd)
    with _removed_on_error(tmp, path):
        yield tmp
        _fsync_file(tmp)
        _commit(tmp, path)


@contextlib.contextmanager
def _removed_on_error(tmp: Path, path: Path) -> Iterator[None]:
    """On any exception in the block (Ctrl-C too) remove ``tmp`` and re-raise; an
    :class:`OSError` about ``tmp`` is raised naming ``path``, the file asked for."""
    try:
        yield
    except OSError as exc:
        _discard(tmp)
        if exc.filename is not None and Path(exc.filename) == tmp:
            raise _named(exc, path) from None
        raise
    except BaseException:
        _discard(tmp)
        raise


def _temporary(path: Path) -> tuple[int, Path]:
    """A new, empty temporary file beside ``path``: its descriptor and name. An
    :class:`OSError` names ``path``, the file asked for, not the temporary one."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name + ".", suffix=".tmp")
    except OSError as exc:
        raise _named(exc, path) from None
    return fd, Path(tmp)


def _named(exc: OSError, path: Path) -> OSError:
    """``exc`` as an error about writing ``path`` (a folder on its way that is a file said so)."""
    reason = exc.strerror or str(exc)
    blocking = next((p for p in path.parents if p.exists() and not p.is_dir()), None)
    if blocking is not None:
        reason = f"{blocking} is a file, not a folder"
    return type(exc)(exc.errno, f"cannot write this file: {reason}", str(path))


def _commit(tmp: Path, path: Path) -> None:
    """Give the written temporary file its final mode and name, and make the rename durable."""
    os.chmod(
        tmp, 0o666 & ~_umask()
    )  # mkstemp makes the file private (0600); give it a normal file's mode
    os.replace(tmp, path)
    _fsync_dir(path.parent)


def _discard(tmp: Path) -> None:
    # after a successful rename the name is gone: nothing to remove then
    with contextlib.suppress(OSError):
        tmp.unlink(missing_ok=True)


def _fsync_file(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _fsync_dir(folder: Path) -> None:
    """Flush a folder's entries (the rename); skipped where folders cannot be opened (Windows)."""
    try:
        fd = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:  # some file systems refuse fsync on a folder; the rename is done regardless
        pass
    finally:
        os.close(fd)


def _umask() -> int:
    """The process's umask.

    Read from ``/proc`` where it is there: the only portable way, setting a umask and
    restoring it, leaves the process-wide mask at 0 for a moment, when a file another
    thread creates would be writable by everyone.
    """
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def read_user_text(path, what: str, error: type[Exception]) -> str:
    """The UTF-8 text of a file the user gave, or one ``error`` naming the file.

    Parameters
    ----------
    path : str or path
        The file.
    what : str
        What the file should be, for the message (``"sweep spec"``, ``"parameter file"``).
    error : type
        The exception to raise: :class:`~fuzzyquad.errors.ConfigError` for parameter
        files and specs, :class:`~fuzzyquad.errors.InputError` for results and sweep folders.

    Returns
    -------
    str
        The file's text.

    Raises
    ------
    error
        When the file is missing, is a folder, cannot be read (permissions, I/O), or is not
        UTF-8 text (a binary file, or text saved in another encoding): the message names
        the file and, for bad bytes, the first one and its offset.
    """
    path = Path(path)
    try:
        if path.is_dir():
            raise error(f"{path}: a folder, not a {what}")
        data = path.read_bytes()
    except FileNotFoundError:
        raise error(f"{path}: no such {what}") from None
    except OSError as exc:
        raise error(f"{path}: cannot read the {what}: {exc.strerror or exc}") from None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        # decoded here rather than by read_text so that the message can name the byte: the
        # codec's own message does not say which file, and a traceback says less still
        raise error(
            f"{path}: not UTF-8 text (byte {data[exc.start]:#04x} at offset {exc.start}); "
            f"a {what} must be saved as UTF-8"
        ) from None
