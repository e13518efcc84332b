"""Kept where it was before the layers got folders, for scripts that import it: now `biflag.model.params`."""

from biflag.model.params import *  # noqa: F403
