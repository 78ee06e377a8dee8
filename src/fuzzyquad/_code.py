"""What code made a result: the package's source hash and the versions it ran with.

A cached run, a sweep row or a compiled kernel is only as good as the code that made it;
the package's version string does not change with every edit, so results are keyed by
the contents of the source files instead, together with the releases of the libraries
whose arithmetic they depend on. Used by the report's cache keys, the sweep's case ids,
``results.json`` and the folder of numba's compiled kernels (:mod:`fuzzyquad._jit`).
"""

from __future__ import annotations

import functools
import hashlib
import platform
from importlib import metadata
from pathlib import Path

__all__ = ["source_hash", "kernel_source_hash", "versions", "code_identity", "KERNEL_LAYERS"]

PACKAGE = Path(__file__).resolve().parent
#: The package's own folders whose modules may define or be called by compiled kernels:
#: the layers below the analyses (lower layers never import higher ones, a test checks),
#: the benchmarks (which compile wrappers around the loop's kernels), with the top-level
#: modules. Editing only ``stability``, ``report``, ``sweep`` or the command line leaves
#: the compiled kernels valid.
KERNEL_LAYERS = ("model", "control", "sim", "bench")
#: The libraries whose releases a result depends on (their arithmetic, or the second plant).
LIBRARIES = ("numpy", "scipy", "numba", "llvmlite", "mujoco")


def _files(folders: tuple[str, ...] | None) -> list[Path]:
    files = [
        p
        for p in PACKAGE.rglob("*")
        if p.suffix in (".py", ".toml") and "__pycache__" not in p.parts
    ]
    if folders is not None:  # the modules of these folders and the top-level ones
        files = [
            p
            for p in files
            if p.suffix == ".py"
            and (
                len(p.relative_to(PACKAGE).parts) == 1 or p.relative_to(PACKAGE).parts[0] in folders
            )
        ]
    return sorted(files, key=lambda p: p.relative_to(PACKAGE).as_posix())


def _digest(files: list[Path]) -> str:
    h = hashlib.sha256()
    for p in files:
        # the name with its content, so that moving code between files changes the hash too
        h.update(p.relative_to(PACKAGE).as_posix().encode() + b"\0")
        data = p.read_bytes()
        h.update(len(data).to_bytes(8, "little") + data)
    return h.hexdigest()


@functools.cache
def source_hash() -> str:
    """SHA-256 of every source file of the installed package (``*.py``, the preset TOML
    files), names and contents: any edit anywhere changes it."""
    return _digest(_files(None))


@functools.cache
def kernel_source_hash() -> str:
    """SHA-256 of the source files a compiled kernel can depend on: the top-level modules
    and :data:`KERNEL_LAYERS` (not the presets: data reach kernels only as
    arguments). numba keys its cache on each function's own file only, so
    an edited callee in another module would leave its callers' machine code stale; a
    cache folder named by this hash cannot."""
    return _digest(_files(KERNEL_LAYERS))


def _version(name: str) -> str | None:
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return None


@functools.cache
def versions() -> dict[str, str | None]:
    """The releases this process runs with: Python, fuzzyquad and :data:`LIBRARIES`
    (``None`` for one that is not installed), read from the installed metadata."""
    from ._version import __version__

    return {
        "python": platform.python_version(),
        "fuzzyquad": __version__,
        **{name: _version(name) for name in LIBRARIES},
    }


def code_identity() -> dict[str, object]:
    """What a result's cache key or case id includes about the code: the source hash and
    :func:`versions`."""
    return {"source": source_hash(), "versions": versions()}
