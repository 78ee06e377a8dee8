"""The package's compiled kernels: ``numba.njit`` with a cache folder named by the source.

numba's on-disk cache checks only the source file a function is defined in, so after an
edit of a kernel in one module its callers in other modules would load machine code that
still inlines the old callee. Every kernel of the package is therefore decorated by
:func:`njit`, which puts its cache in a folder named by
:func:`fuzzyquad._code.kernel_source_hash` (and the numba release): an edit anywhere in
the layers that kernels can reach starts an empty folder, and the first run compiles
again (about a minute). The folder is chosen once per process:

- ``FUZZYQUAD_CACHE_DIR``, if set, else ``NUMBA_CACHE_DIR``, else the user's cache folder
  (``$XDG_CACHE_HOME`` or ``~/.cache`` on Linux, ``~/Library/Caches`` on macOS,
  ``%LOCALAPPDATA%`` on Windows), then ``fuzzyquad/numba/``;
- inside it, ``<hash>-numba<release>-py<major><minor>`` (``-boundscheck`` appended under
  ``NUMBA_BOUNDSCHECK=1``, which numba's own cache does not tell apart);
- a folder that cannot be written falls back to the temporary folder.

Only the package's kernels use it: numba's global setting is restored after each
decoration, so other libraries' caches are where they would be without fuzzyquad.
Folders of other sources not used for :data:`KEEP_DAYS` days are removed when a new one
is made.
"""

from __future__ import annotations

import functools
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numba
from numba.core import config as _numba_config

from ._code import kernel_source_hash

__all__ = ["njit", "kernel_cache_dir", "CACHE_VARIABLE", "KEEP_DAYS"]

#: Environment variable with the base folder of the package's kernel cache.
CACHE_VARIABLE = "FUZZYQUAD_CACHE_DIR"
#: Cache folders of other sources unused this long are removed when a new one is made.
KEEP_DAYS = 14
_MARKER = "last-used"


def _user_cache_base() -> Path:
    if sys.platform == "darwin":
        return Path.home() / "Library" / "Caches"
    if sys.platform.startswith("win"):
        return Path(os.environ.get("LOCALAPPDATA") or Path.home() / "AppData" / "Local")
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")


def _base() -> Path:
    for variable in (CACHE_VARIABLE, "NUMBA_CACHE_DIR"):
        value = os.environ.get(variable, "").strip()
        if value:
            return Path(value).expanduser()
    return _user_cache_base() / "fuzzyquad" / "numba"


def _folder_name() -> str:
    # numba's cache index does not record NUMBA_BOUNDSCHECK: bounds-checked machine code
    # gets a folder of its own, or a checked run could load unchecked code (and the reverse)
    # (numba.config sets its options at run time, out of sight of a type checker)
    checked = "-boundscheck" if _numba_config.BOUNDSCHECK else ""  # type: ignore[attr-defined]
    return (
        f"{kernel_source_hash()[:16]}-numba{numba.__version__}"
        f"-py{sys.version_info[0]}{sys.version_info[1]}{checked}"
    )


def _usable(folder: Path) -> bool:
    try:
        folder.mkdir(parents=True, exist_ok=True)
        probe = tempfile.NamedTemporaryFile(dir=folder, prefix=".probe-", delete=True)
        probe.close()
        return True
    except OSError:
        return False


def _prune(base: Path, keep: str) -> None:
    """Remove sibling cache folders (of other sources) unused for :data:`KEEP_DAYS` days."""
    limit = time.time() - KEEP_DAYS * 86400.0
    try:
        siblings = [
            p for p in base.iterdir() if p.is_dir() and p.name != keep and (p / _MARKER).exists()
        ]
    except OSError:
        return
    for p in siblings:
        try:
            if (p / _MARKER).stat().st_mtime < limit:
                shutil.rmtree(p, ignore_errors=True)
        except OSError:
            continue


@functools.cache
def kernel_cache_dir() -> Path:
    """The folder of this process's compiled kernels (see the module docstring)."""
    name = _folder_name()
    user = os.getuid() if hasattr(os, "getuid") else 0
    for base in (_base(), Path(tempfile.gettempdir()) / f"fuzzyquad-numba-{user}"):
        folder = base / name
        new = not folder.exists()
        if _usable(folder):
            try:
                (folder / _MARKER).touch()
            except OSError:
                pass
            if new:
                _prune(base, name)
            return folder
    raise OSError(
        f"no writable folder for numba's cache (tried {_base() / name} and the temporary folder)"
    )


def njit(*args, **options):
    """``numba.njit`` with ``cache=True`` in :func:`kernel_cache_dir`.

    Takes numba's options (``error_model``, ``inline``, ...); used as ``@njit(...)``.
    """
    if args:
        raise TypeError("use the decorator as @njit(...) with keyword options")
    options.setdefault("cache", True)

    def decorate(func):
        # numba fixes a function's cache folder when it is decorated, from its global
        # setting: set it for this decoration only
        saved = _numba_config.CACHE_DIR
        _numba_config.CACHE_DIR = str(kernel_cache_dir())
        try:
            return numba.njit(**options)(func)
        finally:
            _numba_config.CACHE_DIR = saved

    return decorate
