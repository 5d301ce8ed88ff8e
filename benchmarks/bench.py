"""``make bench``: performance figures from one run on this machine, printed and written to
results/bench.json. Timings are measured here, never asserted in unit tests.

Figures: bare PyBullet step [ms] (the iCub world with torque control, nothing else); the full loop
per physics step [ms] of each available controller's scenario (state read, model, controller,
actuation, step, logging at the scenario's rate); each loop's ratio to the bare step; the
real-time factor.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from balancectl.paths import results_dir

ROOT = Path(__file__).resolve().parents[1]
# controller name -> (scenario, overrides) timed for the loop figures
LOOPS = {
    "posture_pd": ("scenarios/stand.yaml", []),
    "momentum_two_feet": ("scenarios/nava_two_feet.yaml", []),
    "ramv": ("scenarios/ramv_rav_modes.yaml", []),
}
SIM_SECONDS = 3.0


def bare_step_ms(steps: int = 3000) -> float:
    from balancectl.model.robot import load_robot
    from balancectl.sim.world import World

    robot = load_robot("icub")
    world = World(robot)
    world.set_state(robot.standing_state())
    tau = np.zeros(robot.n)
    for _ in range(100):
        world.apply_torques(tau)
        world.step()
    t0 = time.perf_counter()
    for _ in range(steps):
        world.apply_torques(tau)
        world.step()
    dt = (time.perf_counter() - t0) / steps
    world.close()
    return 1e3 * dt


def loop_ms(scenario: str, overrides: list[str], tmp: Path) -> tuple[float, float]:
    """(ms per physics step of the whole loop, real-time factor) over SIM_SECONDS."""
    from balancectl.runner import run
    from balancectl.scenario import load_scenario

    loaded = load_scenario(ROOT / scenario, [f"duration={SIM_SECONDS}", *overrides])
    result = run(loaded, tmp, force=True)
    if result.status != "completed":
        print(
            f"  note: {scenario} ended {result.status} ({result.reason}) at t = {result.t_end:.2f} s"
        )
    steps = max(1, int(round(result.t_end / loaded.scenario.dt_sim)))
    return 1e3 * result.wall_time / steps, result.metrics["real_time_factor"]


def main() -> None:
    out = results_dir()
    out.mkdir(parents=True, exist_ok=True)
    figures: dict = {"bare_step_ms": None, "loop_ms": {}, "loop_ratio": {}, "real_time_factor": {}}
    bare = bare_step_ms()
    figures["bare_step_ms"] = bare
    print(f"bare PyBullet step (iCub, torque control): {bare:.3f} ms")
    for name, (scenario, overrides) in LOOPS.items():
        if not (ROOT / scenario).exists():
            print(f"{name:<20} skipped: {scenario} does not exist yet")
            continue
        ms, rtf = loop_ms(scenario, overrides, out / "bench_runs" / name)
        figures["loop_ms"][name] = ms
        figures["loop_ratio"][name] = ms / bare
        figures["real_time_factor"][name] = rtf
        print(
            f"{name:<20} full loop {ms:.3f} ms/step   ratio to bare {ms / bare:.2f}   real-time factor {rtf:.2f}"
        )
    (out / "bench.json").write_text(json.dumps(figures, indent=2))
    print(f"wrote {out / 'bench.json'}")


if __name__ == "__main__":
    main()
