"""The debugging path `_jit.py` advertises: with NUMBA_DISABLE_JIT=1 the kernel runs as plain Python and gives
the compiled kernel's numbers (to rounding: plain Python's math may differ from LLVM's in the last bits)."""

import json
import os
import subprocess
import sys

import numpy as np

from biflag.model.kernel import population_integrals
from biflag.model.params import Params
from biflag.model.policies import sign_policy

_SWIM = """
import json, sys
from biflag.model.kernel import population_integrals
from biflag.model.params import Params
from biflag.model.policies import sign_policy
out = {}
for kT in (0.0, 0.01):
    p = Params(R_b=5.0, kT=kT)
    policies = [sign_policy(0.3, 9.0, -0.5), sign_policy(-0.2, 8.8, -0.7)]
    i = population_integrals(policies, p, p.initial_positions(), 150)
    out[kT] = [i.speed.tolist(), i.work.tolist()]
print(json.dumps(out))
"""


def test_the_kernel_runs_uncompiled_and_agrees_with_the_compiled_one():
    env = {**os.environ, "NUMBA_DISABLE_JIT": "1"}
    proc = subprocess.run([sys.executable, "-c", _SWIM], env=env, capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr
    plain = json.loads(proc.stdout)
    for kT in (0.0, 0.01):
        p = Params(R_b=5.0, kT=kT)
        policies = [sign_policy(0.3, 9.0, -0.5), sign_policy(-0.2, 8.8, -0.7)]
        compiled = population_integrals(policies, p, p.initial_positions(), 150)
        speed, work = plain[repr(kT)]
        np.testing.assert_allclose(speed, compiled.speed, rtol=1e-10, atol=1e-14)
        np.testing.assert_allclose(work, compiled.work, rtol=1e-10)
