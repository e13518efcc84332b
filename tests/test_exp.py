"""The written-out exp against libm's, bit for bit (where libm runs glibc's FMA variant)."""

from __future__ import annotations

import math
import platform
from pathlib import Path

import numpy as np
import pytest

from biflag._exp import exp_nonpositive
from biflag._jit import jit


def _glibc_with_fma() -> bool:
    cpuinfo = Path("/proc/cpuinfo")
    flags = cpuinfo.read_text().split() if cpuinfo.exists() else []
    return platform.libc_ver()[0] == "glibc" and "fma" in flags and "avx2" in flags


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
