"""``make demo``: the main job. Runs what balancectl can reproduce so far into results/demo/.

Now: the model report (both engines agree) and the posture-baseline scenarios (stand, push,
foot roll), with their metrics in results/demo/index.md. Each paper's comparisons join here as their
controllers land (issues 4-6).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from balancectl.paths import results_dir, scenarios_dir

SCENARIOS = ["stand.yaml", "push_forward.yaml", "foot_roll_toes.yaml"]


def main() -> int:
    from balancectl.model.report import format_report, model_report
    from balancectl.runner import run
    from balancectl.scenario import load_scenario

    out = results_dir() / "demo"
    out.mkdir(parents=True, exist_ok=True)
    report = model_report("icub")
    text = format_report(report)
    print(text)
    (out / "model_report.json").write_text(json.dumps(report, indent=2))
    rows = []
    for name in SCENARIOS:
        loaded = load_scenario(scenarios_dir() / name)
        result = run(loaded, out / Path(name).stem, force=True)
        m = result.metrics
        print(
            f"{loaded.scenario.name}: {result.status} at t = {result.t_end:.2f} s, "
            f"|q_j - q_j^d| end {m['joint_error_norm_end']:.4f} rad, max {m['joint_error_norm_max']:.4f} rad, "
            f"min CoP margin {m['cop_margin_min'] * 1e3:.1f} mm, RTF {m['real_time_factor']:.2f}"
        )
        rows.append((loaded.scenario.name, result, m))
    lines = [
        "# balancectl demo",
        "",
        "Made by `make demo`. Each run's log is `results/demo/<scenario>/run.h5`.",
        "",
        "## The model (`balancectl model info icub`)",
        "",
        "```",
        text,
        "```",
        "",
        "## Posture baseline (gravity compensation on the contacts + joint PD)",
        "",
        "| scenario | status | t_end [s] | joint error end [rad] | joint error max [rad] | min CoP margin [mm] | RTF |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for name, result, m in rows:
        lines.append(
            f"| {name} | {result.status} | {result.t_end:.2f} | {m['joint_error_norm_end']:.4f} | "
            f"{m['joint_error_norm_max']:.4f} | {m['cop_margin_min'] * 1e3:.1f} | {m['real_time_factor']:.2f} |"
        )
    lines += [
        "",
        "The papers' comparisons (Nava et al. 2016; Kanamiya 2018) are added as their controllers land.",
    ]
    (out / "index.md").write_text("\n".join(lines) + "\n")
    print(f"wrote {out / 'index.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
