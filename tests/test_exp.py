"""The written-out exp against libm's, bit for bit (where libm runs glibc's FMA variant)."""

from __future__ import annotations

import hashlib
import math
import platform
from pathlib import Path

import numpy as np
import pytest

from biflag._jit import jit
from biflag.model._exp import _HEAD, _TAIL, exp_nonpositive


def _glibc_with_fma() -> bool:
    """Whether libm's exp is glibc's __exp_fma: glibc >= 2.28 (the algorithm) on a CPU with FMA and AVX2."""
    cpuinfo = Path("/proc/cpuinfo")
    flags = cpuinfo.read_text().split() if cpuinfo.exists() else []
    libc, version = platform.libc_ver()
    return libc == "glibc" and tuple(map(int, version.split("."))) >= (2, 28) and {"fma", "avx2"} <= set(flags)


@jit
def _exp_all(x: np.ndarray, out: np.ndarray) -> None:
    for i in range(x.size):
        out[i] = exp_nonpositive(x[i])


@pytest.mark.skipif(not _glibc_with_fma(), reason="libm is not glibc's __exp_fma here")
def test_exp_is_libm_exp_bit_for_bit():
    rng = np.random.default_rng(0)
    x = np.concatenate([
        -rng.uniform(0, 40, 1_000_000),  # what tanh needs: exp(-2|x|), |x| < 20
        -rng.uniform(40, 512, 100_000),
        -np.logspace(-30, 0, 10_000),  # across the tiny threshold 2^-54 and up
        [0.0, -0.0, -(2.0**-54), -np.nextafter(2.0**-54, 0), -np.nextafter(2.0**-54, 1)],
    ])
    got = np.empty_like(x)
    _exp_all(x, got)
    expected = np.array([math.exp(v) for v in x])
    mismatch = got.view(np.int64) != expected.view(np.int64)
    assert not mismatch.any(), f"{mismatch.sum()} differ, first at x = {x[mismatch][:3]}"


def test_exp_of_nan_is_nan():
    out = np.empty(1)
    _exp_all(np.array([np.nan]), out)
    assert np.isnan(out[0])


def test_table_is_glibcs():
    """__exp_data.tab of glibc's exp_data.c: its first entries, and a hash of all 256 words."""
    words = np.empty(256, dtype="<i8")
    words[0::2], words[1::2] = _TAIL, _HEAD
    assert [hex(w) for w in words[2:6].view("<u8")] == [
        "0x3c9b3b4f1a88bf6e", "0x3feff63da9fb3335", "0xbc7160139cd8dc5d", "0x3fefec9a3e778061"]
    assert hashlib.sha256(words.tobytes()).hexdigest() == (
        "a4014caf214c2bab90ea0fdf3f57941e0235ae04dc2282a6c2f72e7a480c87e4")  # read off libm 2.36 on x86-64
