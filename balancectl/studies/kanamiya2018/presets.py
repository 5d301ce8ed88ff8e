"""Kanamiya 2018's controller by name (a ``max-push`` variant of the study): the velocity-resolved
RAM/V controller (eq. 15) with the reaction-null-space RAV input (eq. 20)."""

from __future__ import annotations

PRESETS: dict[str, tuple[str, ...]] = {
    "ramv": ("controller={type: ramv, rav: reaction_null_space}",),
}
