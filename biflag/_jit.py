"""The one place where numba compilation options are set.

Every kernel of the package is compiled through `jit` (serial) or `jit_parallel`
(prange over swimmers), so caching and error model are uniform. fastmath stays off:
results must be bit-reproducible and equal to the plain-Python references.
Set NUMBA_DISABLE_JIT=1 to run everything as plain Python (debugging, coverage).
"""

from __future__ import annotations

import numba

_OPTIONS = dict(cache=True, fastmath=False, error_model="numpy", nogil=True)

jit = numba.njit(**_OPTIONS)
jit_parallel = numba.njit(parallel=True, **_OPTIONS)
prange = numba.prange


def set_threads(n: int | None) -> None:
    """Set the number of numba threads (None: all cores numba sees)."""
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS if n is None else int(n))

#: For small helpers of the time loop: inlined into the caller at numba-IR level, so the
#: loop passes no arrays through function calls.
jit_inline = numba.njit(inline="always", **_OPTIONS)
