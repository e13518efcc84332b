"""biflag: the three-bead biflagellate microswimmer of Bulusu & Zoettl, trained with NEAT."""

from biflag.params import Params, Units

#: Recorded in every run's metadata. 0.2: the time loop runs swimmers side by side
#: (SIMD lanes), with the same results as 0.1's scalar loop, about twice as fast.
__version__ = "0.2.0"

__all__ = ["Params", "Units", "__version__"]
