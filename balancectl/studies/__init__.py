"""The studies of the papers balancectl reproduces, apart from the tool: each paper's package holds
its demo sections, its claims as data, its studies and its presets.

* :mod:`.nava2016`: Nava et al. 2016, momentum-based control with the integral correction
  (Figs. 1-5; the Fig. 2 drift study, :mod:`.nava2016.drift`).
* :mod:`.kanamiya2018`: Kanamiya 2018, RAM/V balance control (Secs. 6, 7; the toe-edge roll
  analysis, :mod:`.kanamiya2018.edge_roll`).

Only the studies and ``balancectl/demo.py`` import a study; the tool's packages (scenario, model,
controllers, sim, runner, log, analysis, experiments, cli) import none (``tests/test_layers.py``).
"""

from __future__ import annotations

from balancectl.studies.kanamiya2018.presets import PRESETS as _KANAMIYA
from balancectl.studies.nava2016.presets import PRESETS as _NAVA

# Every study's max-push presets (``max_push(..., presets=PRESETS)``), by name.
PRESETS: dict[str, tuple[str, ...]] = {**_NAVA, **_KANAMIYA}
