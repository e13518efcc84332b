"""Kept where it was before the layers got folders, for scripts that import it: now `biflag.model.policies`."""

from biflag.model.policies import *  # noqa: F403
