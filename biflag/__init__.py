"""biflag: the three-bead biflagellate microswimmer of Bulusu & Zoettl, trained with NEAT."""

from biflag.model.params import Params, Units

#: Recorded in every run's metadata. 0.2: the time loop runs swimmers side by side
#: (SIMD lanes), with the same results as 0.1's scalar loop, about twice as fast.
#: 0.3: exp written out so that the network vectorizes (same bits again); fewer checkpoint writes,
#: which now count in a run's wall time. 0.5: neat-python's speciation compiled (same species).
#: 0.6: under thermal noise the generalized Rotne-Prager-Yamakawa mobility, and no stop where beads touch
#: (noise-free: the same bits).
__version__ = "0.6.0"

__all__ = ["Params", "Units", "__version__"]
