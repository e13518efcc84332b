"""glibc's `exp`, written out so that LLVM can vectorize it, with the same bits.

The network's tanh needs one exp per node and swimmer-step, and a call into libm
cannot be vectorized: that call was a third of the time loop. This is the algorithm
of glibc's exp (since 2.28; from Arm's optimized-routines) as the x86-64 build with
FMA runs it: the operations, their order and the fused multiply-adds are read off
the machine code of glibc 2.36's `__exp_fma`, and the 128-entry table is computed
here from its definition (2^(k/128) = H_k (1 + T_k); the tests pin it to glibc's).
Every operation is IEEE (the fma is a true fused multiply-add on any CPU; without
hardware FMA, LLVM calls libm's fma, which is exact but slow), so the result is the
same on every machine, and the same as libm's wherever libm runs `__exp_fma`
(x86-64 with FMA and AVX2; tested bit for bit on random arguments).

Only glibc's main path is written out, which covers what the network needs:
-512 < x <= 0 (below 2^-54 in magnitude exp is 1 + x, as in glibc; below -512 the
result is undefined). NaN gives NaN. With NUMBA_DISABLE_JIT set, the intrinsics
cannot run and libm's exp stands in (the same bits where libm is `__exp_fma`).
"""

from __future__ import annotations

import math
from decimal import Decimal, localcontext

import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

from biflag._jit import jit_inline

_N = 128  # table entries: 2^(k/N), k = 0..N-1
_INV_LN2_N = float.fromhex("0x1.71547652b82fep+7")  # N / ln 2
_NEG_LN2_HI_N = float.fromhex("-0x1.62e42fefa0000p-8")  # -ln 2 / N, high part
_NEG_LN2_LO_N = float.fromhex("-0x1.cf79abc9e3b3ap-47")  # and low part
_SHIFT = float.fromhex("0x1.8p52")  # adding it rounds to an integer
_C2 = float.fromhex("0x1.ffffffffffdbdp-2")  # exp(r) - 1 ~ r + C2 r^2 + ... + C5 r^5
_C3 = float.fromhex("0x1.555555555543cp-3")
_C4 = float.fromhex("0x1.55555cf172b91p-5")
_C5 = float.fromhex("0x1.1111167a4d017p-7")
_TINY = 2.0**-54


def _table() -> tuple[np.ndarray, np.ndarray]:
    """glibc's __exp_data.tab: T_k as double bits, and bits(H_k) - (k << 52)/N."""
    tail, head = np.zeros(_N, dtype=np.int64), np.zeros(_N, dtype=np.int64)
    with localcontext() as ctx:
        ctx.prec = 60
        for k in range(_N):
            exact = Decimal(2) ** (Decimal(k) / _N)
            h = float(exact)
            tail[k] = np.float64(float(exact / Decimal(h) - 1)).view(np.int64)
            head[k] = np.float64(h).view(np.int64) - (k << 45)
    return tail, head


_TAIL, _HEAD = _table()


@intrinsic
def _fma(typingctx, a, b, c):  # noqa: ARG001 (numba's intrinsic signature)
    """a * b + c with one rounding (LLVM's llvm.fma)."""
    sig = types.float64(types.float64, types.float64, types.float64)

    def codegen(context, builder, signature, args):
        d = ir.DoubleType()
        fn = builder.module.declare_intrinsic("llvm.fma", [d], ir.FunctionType(d, [d, d, d]))
        return builder.call(fn, args)

    return sig, codegen


@intrinsic
def _bits(typingctx, x):  # noqa: ARG001
    """The IEEE bits of a double, as int64."""
    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.IntType(64))

    return types.int64(types.float64), codegen


@intrinsic
def _double(typingctx, i):  # noqa: ARG001
    """The double with these IEEE bits."""
    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.DoubleType())

    return types.float64(types.int64), codegen


@jit_inline
def exp_nonpositive(x: float) -> float:
    """exp(x) for -512 < x <= 0 (or NaN), bit for bit as glibc's __exp_fma."""
    kd = _fma(x, _INV_LN2_N, _SHIFT)
    ki = _bits(kd)
    kd -= _SHIFT
    r = _fma(kd, _NEG_LN2_HI_N, x)
    r = _fma(kd, _NEG_LN2_LO_N, r)
    k = ki & (_N - 1)
    tail = _double(_TAIL[k])
    scale = _double(_HEAD[k] + (ki << 45))  # cannot overflow for |x| < 512: the terms differ in sign or are small
    r2 = r * r
    tmp = _fma(_fma(r, _C3, _C2), r2, tail + r)
    tmp = _fma(r2 * r2, _fma(r, _C5, _C4), tmp)
    e = _fma(scale, tmp, scale)
    return 1.0 + x if abs(x) < _TINY else e


if numba.config.DISABLE_JIT:  # plain Python (debugging, coverage)
    exp_nonpositive = math.exp  # noqa: F811
