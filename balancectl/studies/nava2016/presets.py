"""Nava et al. 2016's controller variants by name (``max-push`` variants of the study): the
classical momentum-based torque controller (eqs. 12, 15) and the integral-corrected one (Lemma 2,
eqs. 22-23)."""

from __future__ import annotations

PRESETS: dict[str, tuple[str, ...]] = {
    "classical": ("controller.variant=classical",),
    "corrected": ("controller.variant=corrected",),
}
