"""The one place where numba compilation options are set.

Every kernel of the package is compiled through `jit` (serial), `jit_inline` (small
helpers of the time loop, inlined into their caller at numba-IR level) or
`jit_parallel` (prange over swimmers), so caching and error model are uniform.
fastmath stays off: results must be bit-reproducible and match the plain references.
Set NUMBA_DISABLE_JIT=1 to run everything as plain Python (debugging, coverage).

Compiled code is cached on disk, but numba re-validates a cache entry only against
the source file of the function itself, not the helpers it inlined from other files.
So the cache lives in a folder named after a hash of all of biflag's sources: any
change anywhere in the package starts a fresh cache (unless NUMBA_CACHE_DIR is set).
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numba


def source_digest() -> str:
    """A hash of all of biflag's sources: what a cache of computed results is valid for."""
    package = Path(__file__).parent
    return hashlib.sha256(b"".join(p.read_bytes() for p in sorted(package.rglob("*.py")))).hexdigest()[:16]


def _cache_dir() -> Path:
    base = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache"))
    return base / "biflag" / "numba" / source_digest()


if not os.environ.get("NUMBA_CACHE_DIR"):
    numba.config.CACHE_DIR = str(_cache_dir())

_OPTIONS = dict(cache=True, fastmath=False, error_model="numpy", nogil=True)

jit = numba.njit(**_OPTIONS)
jit_inline = numba.njit(inline="always", **_OPTIONS)
jit_parallel = numba.njit(parallel=True, **_OPTIONS)
prange = numba.prange


def set_threads(n: int | None) -> None:
    """Set the number of numba threads (None: all cores numba sees)."""
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS if n is None else int(n))
