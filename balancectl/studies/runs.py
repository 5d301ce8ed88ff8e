"""What every study's demo sections share: the :class:`Section` they fill, and :class:`DemoRuns`,
how they run their variants (``balancectl compare``'s engine, on one plant engine, at one scale of
the simulated durations, on one batch engine for the whole demo) and the tables and figures they
take from the compare.

The plant engine is an argument (``DemoRuns.plant``), never a global: a section run on MuJoCo is
the same code with ``plant="mujoco"``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from balancectl.experiments.engine import BatchEngine
from balancectl.paths import scenarios_dir


@dataclass
class Section:
    title: str
    paper: str  # which paper figure(s) this reproduces
    text: list[str] = field(default_factory=list)  # markdown paragraphs / tables
    figures: list[tuple[str, Path]] = field(default_factory=list)  # (caption, file)
    claims: list = field(default_factory=list)
    engine: str = ""  # the plant engine of its runs
    plant: str = ""  # the plant of its runs as their logs record it: control rate, joint damping


# The metrics of a section's table (``balancectl compare``'s, read from each log's /metrics).
TABLE_KEYS = (
    "status",
    "t_end",
    "joint_error_norm_end",
    "joint_error_norm_max",
    "com_error_rms",
    "momentum_error_rms",
    "joint_limit_fraction",
)
ENSEMBLE_KEYS = ("status", "t_end", "com_error_rms", "momentum_error_rms", "joint_limit_fraction")


@dataclass(frozen=True)
class DemoRuns:
    """Where and how a study's sections run: the output folder, the plant engine (None: each
    scenario's own), the scale of the simulated durations and the batch engine."""

    out: Path
    plant: str | None = None
    scale: float = 1.0
    batch: BatchEngine | None = None

    def sets(self, duration: float, extra: Sequence[str] = ()) -> list[str]:
        """``--set`` overrides of a section's runs: the scaled duration, the plant engine."""
        sets = [f"duration={duration * self.scale:.6g}", *extra]
        if self.plant is not None:
            sets.append(f"plant.engine={self.plant}")
        return sets

    def compare(
        self,
        name: str,
        scenario: str,
        vary: str,
        duration: float,
        extra: Sequence[str] = (),
        ensemble: int = 1,
    ) -> Any:
        """``balancectl compare scenarios/SCENARIO --vary VARY`` into ``out/name``."""
        from balancectl.experiments.compare import compare_scenario

        return compare_scenario(
            scenarios_dir() / scenario,
            [vary],
            self.sets(duration, extra),
            self.out / name,
            force=True,
            formats=("png",),
            ensemble=ensemble,
            engine=self.batch,
        )

    def logs(self, result: Any) -> dict[str, Path]:
        """{value of the varied key: log} of a compare's variants."""
        return {o.variant.label.split("=", 1)[-1]: o.variant.log_path for o in result.outcomes}

    def ensemble_logs(self, result: Any) -> dict[str, list[Path]]:
        """{value of the varied key: [log per seed]} of a compare's ensembles."""
        logs: dict[str, list[Path]] = {}
        for o in result.outcomes:
            logs.setdefault(o.variant.group.split("=", 1)[-1], []).append(o.variant.log_path)
        return logs

    def summary_figure(self, log_path: Path, name: str, stem: str) -> Path:
        """The run's summary sheet, ``out/name/stem.png``."""
        from balancectl.analysis.plots import figures, save_figures
        from balancectl.log import RunLog

        with RunLog(log_path) as log:
            figs = figures(log, only=["summary"])
            return save_figures({stem: figs["summary"]}, self.out / name, ["png"])[0]


def plant_label(log_path: Path) -> str:
    """A run's plant as its log records it: control rate, joint damping D and, for a controller
    with the option, whether it compensates D (e.g. '100 Hz, D = 1 N m s/rad, uncompensated')."""
    import json

    import yaml

    from balancectl.log import RunLog

    with RunLog(log_path) as log:
        rate = 1.0 / float(log.attrs["dt_control"])
        values = sorted(set(json.loads(log.attrs.get("joint_damping_values", "{}")).values()))
        controller = (yaml.safe_load(log.resolved_yaml) or {}).get("controller", {})
    if not values or values == [0.0]:
        damping = "no joint damping"
    elif len(values) == 1:
        damping = f"D = {values[0]:g} N m s/rad"
    else:
        damping = f"D = {values[0]:g}..{values[-1]:g} N m s/rad"
    if "compensate_joint_damping" in controller and damping != "no joint damping":
        damping += ", compensated" if controller["compensate_joint_damping"] else ", uncompensated"
    return f"{rate:g} Hz, {damping}"


def metrics_table(result: Any, keys: Sequence[str] = TABLE_KEYS) -> str:
    """A compare's metrics as a Markdown table, a row per run."""
    rows = ["| run | " + " | ".join(keys) + " |", "|" + " --- |" * (len(keys) + 1)]
    for i, run in enumerate(result.runs.entries):
        cells = []
        for k in keys:
            v = result.runs.value(i, k)
            cells.append(f"{v:.4g}" if isinstance(v, float) else str(v))
        rows.append(f"| {run.label} | " + " | ".join(cells) + " |")
    return "\n".join(rows)


def ensemble_table(result: Any, keys: Sequence[str] = ENSEMBLE_KEYS) -> list[str]:
    """A compare's ensembles as Markdown table rows ("median [min, max]" per metric)."""
    rows = ["| run | " + " | ".join(keys) + " |", "|" + " --- |" * (len(keys) + 1)]
    for e in result.ensembles:
        rows.append(f"| {e.label} | " + " | ".join(e.text(k) for k in keys) + " |")
    return rows
