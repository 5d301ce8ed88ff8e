"""Kanamiya 2018's controller by name (a ``max-push`` variant of the study): the
velocity-resolved RAM/V controller (eq. 15) with the reaction-null-space RAV input (eq. 20). The
data is ``presets.yaml`` beside this module (the CLI reads it without importing the study:
:mod:`balancectl.experiments.presets`)."""

from __future__ import annotations

from pathlib import Path

from balancectl.experiments.presets import read_preset_file

PRESETS: dict[str, tuple[str, ...]] = {
    name: p.overrides
    for name, p in read_preset_file(Path(__file__).with_name("presets.yaml")).items()
}
