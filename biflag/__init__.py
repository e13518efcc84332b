"""biflag: the three-bead biflagellate microswimmer of Bulusu & Zoettl, trained with NEAT.

`biflag.Params` and `biflag.Units` load the model's parameters on first use, so that importing the package (the
`biflag` command does, before it can catch a Ctrl-C) loads no numba.
"""

from __future__ import annotations

from typing import Any

#: Recorded in every run's metadata. 0.2: the time loop runs swimmers side by side
#: (SIMD lanes), with the same results as 0.1's scalar loop, about twice as fast.
#: 0.3: exp written out so that the network vectorizes (same bits again); fewer checkpoint writes,
#: which now count in a run's wall time. 0.5: neat-python's speciation compiled (same species).
#: 0.6: under thermal noise the generalized Rotne-Prager-Yamakawa mobility, and no stop where beads touch
#: (noise-free: the same bits).
__version__ = "0.6.0"

__all__ = ["Params", "Units", "__version__"]


def __getattr__(name: str) -> Any:
    if name in ("Params", "Units"):
        from biflag.model import params

        return getattr(params, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
