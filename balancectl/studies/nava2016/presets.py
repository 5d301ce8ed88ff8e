"""Nava et al. 2016's controller variants by name (``max-push`` variants of the study): the
classical momentum-based torque controller (eqs. 12, 15) and the integral-corrected one (Lemma 2,
eqs. 22-23). The data is ``presets.yaml`` beside this module (the CLI reads it without importing
the study: :mod:`balancectl.experiments.presets`)."""

from __future__ import annotations

from pathlib import Path

from balancectl.experiments.presets import read_preset_file

PRESETS: dict[str, tuple[str, ...]] = {
    name: p.overrides
    for name, p in read_preset_file(Path(__file__).with_name("presets.yaml")).items()
}
