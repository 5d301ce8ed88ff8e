"""Change one gain of a scenario, run both versions, and plot one signal of each.

    python examples/compare_gain.py [OUT_FOLDER]      (default ./results/example_gain)

The momentum-based controller of Nava et al. 2016 on two feet (scenarios/nava_two_feet.yaml),
2 s, with the CoM position gain of eq. (11a)'s Hdot* at its scenario value and at a quarter of
it; the figure shows the CoM error |x_com - x_com^d| of both runs. Every number comes from the
runs' logs. The test suite runs this script (tests/test_examples.py).
"""

from __future__ import annotations

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from balancectl import RunLog, load_scenario, run  # noqa: E402
from balancectl.model.config import load_robot_config  # noqa: E402
from balancectl.paths import scenarios_dir  # noqa: E402

SCENARIO = scenarios_dir() / "nava_two_feet.yaml"
DURATION = 2.0  # [s]
# The CoM position gain K_i^L of Nava et al. 2016 eq. (11a) [1/s^2] per axis: iCub's default,
# read from models/icub.yaml (the public robotology torque-balancing values).
KP_COM = [float(k) for k in load_robot_config("icub").gains("momentum")["kp_com"]]


def main(out: Path) -> Path:
    kp = KP_COM
    kp_low = [k / 4 for k in kp]
    logs = {}
    for label, gain in (("kp_com as given", kp), ("kp_com / 4", kp_low)):
        loaded = load_scenario(
            SCENARIO, [f"duration={DURATION}", f"controller.gains.kp_com={gain}"]
        )
        result = run(
            loaded, out / label.replace(" ", "_").replace("/", "over") / "run.h5", force=True
        )
        logs[label] = result.path
        print(
            f"{label}: kp_com = {gain}, status {result.status}, "
            f"CoM error RMS {result.metrics['com_error_rms']:.3g} m"
        )

    fig, ax = plt.subplots(figsize=(6, 3.5), constrained_layout=True)
    for label, path in logs.items():
        with RunLog(path) as log:
            err = np.linalg.norm(log["com/position"] - log["com/position_desired"], axis=1)
            ax.plot(log.time, 1e3 * err, label=label)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("|x_com - x_com^d| [mm]")
    ax.set_title("CoM error, nava_two_feet (PyBullet)")
    ax.legend()
    figure = out / "com_error.png"
    fig.savefig(figure, dpi=100)
    print(f"wrote {figure}")
    return figure


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("results") / "example_gain")
