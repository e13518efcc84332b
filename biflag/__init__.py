"""biflag: the three-bead biflagellate microswimmer of Bulusu & Zoettl, trained with NEAT."""

from biflag.params import Params, Units

__all__ = ["Params", "Units"]
