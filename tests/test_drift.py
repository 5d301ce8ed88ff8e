"""balancectl.studies.nava2016.drift (Fig. 2 of Nava et al. 2016): the gain family and one short run."""

from __future__ import annotations

import numpy as np

from balancectl.analysis.linearize import public_gains
from balancectl.studies.nava2016 import drift


def test_spread_case_sets_spread_postural_gains(icub):
    """A spread case overrides kp_postural with the public gains spread about their geometric mean:
    same geometric mean, max/min ratio raised to the exponent; classical always."""
    base = public_gains(icub)
    case = next(c for c in drift.CASES if c.spread == 2.0)
    sets = drift._sets(case, base)
    assert sets[0] == "controller.variant=classical"
    kp = np.array(eval(sets[-1].split("=", 1)[1]))  # a YAML/Python list of numbers
    kp0 = np.asarray(base["kp_postural"], dtype=float)
    assert np.isclose(np.exp(np.mean(np.log(kp))), np.exp(np.mean(np.log(kp0))), rtol=1e-5)
    assert np.isclose(kp.max() / kp.min(), (kp0.max() / kp0.min()) ** 2, rtol=1e-4)


def test_measure_one_short_run(tmp_path):
    """One case, 4 s (a single strobe sample): the linear prediction (3 zero eigenvalues, the rest
    stable) beside the strobe; the table has one row per case."""
    res = drift.measure(drift.CASES[0], 4.0, tmp_path)
    assert res.zero_eigenvalues == 3 and res.spectral_abscissa < 0
    assert res.status == "completed" and len(res.strobe) == 1 and 0 < res.strobe[0] < 0.2
    assert res.limit_fraction == 0.0 and not res.grows
    table = drift.format_results([res])
    assert table.count("\n") == 2 and "public gains" in table
