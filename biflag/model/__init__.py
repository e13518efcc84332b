"""The model: parameters, the mobility, the policies, the rewards, and the compiled time loop (`kernel`).

The layer everything else stands on; it imports nothing from the layers above. The
kernel's two entry points are importable from here too, as `biflag.model.population_integrals`
and `biflag.model.simulate` (the names scripts used before the layers got folders); they load
the kernel on first use, so that importing a light module of this layer stays light.
"""

from __future__ import annotations

from typing import Any

_KERNEL_NAMES = {"population_integrals", "simulate", "Integrals"}


def __getattr__(name: str) -> Any:
    if name in _KERNEL_NAMES:
        from biflag.model import kernel

        return getattr(kernel, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
