"""Numba settings, decided in one place (as stumpy's ``config.py``).

- ``cache=True``: compiled kernels are stored next to the sources, so a new process
  loads them instead of compiling (cached start-up well under a second).
- No ``parallel=True``: every kernel, the input check included, is compiled serially
  and runs on several threads by :mod:`spnkit._threads` (a ``prange`` compilation of an
  upward-pass kernel cost ~10 s on a cold cache, and a numba thread pool left spinning
  after a parallel region took the second core from the query threads: B=64 on 2
  threads ran at half the 1-thread rate).
- ``nogil=True``: kernels release the GIL, so threads querying one network (each
  with its own work buffers, see :mod:`spnkit.workspace`) run in parallel.
- ``FASTMATH``: reassociation/contraction/approximate functions, but *not* the
  ``nnan``/``ninf`` flags, because the kernels rely on ``-inf`` (log 0) and NaN checks.

Numba keys a cached kernel on its own source file only, so a kernel that inlines a
helper from another module (every kernel calls ``kernels.scaled.scaled_up_chunk``)
would keep running the old helper after an upgrade or a ``git pull``: silently wrong
values. :func:`purge_stale_cache` therefore hashes every kernel source at import and
deletes spnkit's cached kernels when the hash changed.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Sequence
from pathlib import Path

import numba

CACHE = os.environ.get("SPNKIT_NUMBA_CACHE", "1") != "0"
_PACKAGE = Path(__file__).resolve().parent
_STAMP = "spnkit-kernel-sources.sha256"


def kernel_sources(package: Path = _PACKAGE) -> list[Path]:
    """The files whose code the cached kernels contain."""
    return sorted((package / "kernels").glob("*.py")) + [package / "_numba_config.py"]


def kernel_cache_indexes() -> list[str]:
    """File names of the cached kernels' index files (``<module>.<function>-<line>
    .<python>.nbi``): in ``NUMBA_CACHE_DIR`` if set (numba mirrors the source tree
    there), else next to the kernel sources."""
    root = os.environ.get("NUMBA_CACHE_DIR")
    files = Path(root).rglob("*.nbi") if root else (_PACKAGE / "kernels" / "__pycache__").glob("*.nbi")
    return [f.name for f in files]


def purge_stale_cache(package: Path = _PACKAGE, sources: Sequence[Path] | None = None) -> bool:
    """Delete ``package``'s cached numba kernels (``**/__pycache__/*.nbi|*.nbc``) if
    ``sources`` (default: spnkit's kernel files) changed since they were written;
    returns True if it purged. Read-only installs are left alone (numba cannot write
    a cache there either). Public as ``spnkit.purge_stale_numba_cache`` for packages
    and plugins whose jitted functions call each other across modules."""
    package = Path(package)
    digest = hashlib.sha256()
    for f in sorted(Path(f) for f in (kernel_sources(package) if sources is None else sources)):
        digest.update(f.name.encode() + b"\0" + f.read_bytes())
    want = digest.hexdigest()
    stamp = package / "__pycache__" / _STAMP
    try:
        if stamp.read_text() == want:
            return False
    except OSError:
        pass
    try:
        for f in [*package.rglob("__pycache__/*.nbi"), *package.rglob("__pycache__/*.nbc")]:
            f.unlink(missing_ok=True)
        stamp.parent.mkdir(exist_ok=True)
        tmp = stamp.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(want)
        os.replace(tmp, stamp)
    except OSError:
        return False
    return True


if CACHE:
    purge_stale_cache()
FASTMATH = {"nsz", "arcp", "contract", "afn", "reassoc"}

#: options for serial helpers called from kernels
SERIAL_OPTS = {"cache": CACHE, "fastmath": FASTMATH, "nogil": True}


def njit_serial(fn):
    """Decorate a serial (inlined into kernels) helper with the project's options."""
    return numba.njit(**SERIAL_OPTS)(fn)


def njit_inline(fn):
    """A helper inlined into its callers at numba IR level (no call / refcount cost)."""
    return numba.njit(inline="always", **SERIAL_OPTS)(fn)


def num_threads() -> int:
    """Number of threads the parallel kernels use."""
    return numba.get_num_threads()
