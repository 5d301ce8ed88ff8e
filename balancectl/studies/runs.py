"""What every study's demo sections share: the :class:`Section` they fill, the
:class:`CompareSpec` of each compare a section reads, and :class:`DemoRuns`, how they run their
variants (``balancectl compare``'s engine, on one plant engine, at one scale of the simulated
durations, on one batch engine for the whole demo, through the run cache) and the tables and
figures they take from the compare.

A study says which runs its sections read (``demo_compares(runs)``: a CompareSpec per compare)
apart from how a section is built from their logs (``demo_builds()``: a ``(name, build)`` per
section, ``build(runs)`` a module-level function of plain data), so that the demo can run every
section's runs as one plan first and then build the sections in worker processes, in parallel
(``balancectl/demo.py``, :func:`build_section`); a section's compare finds each of its runs in
the run cache (:mod:`balancectl.experiments.cache`) and only reads the logs.

The plant engine is an argument (``DemoRuns.plant``), never a global: a section run on MuJoCo is
the same code with ``plant="mujoco"``.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from functools import partial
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
    from_cache: tuple[int, int] | None = None  # (runs taken from the run cache, runs) of the plan


@dataclass(frozen=True)
class CompareSpec:
    """``balancectl compare scenarios/SCENARIO --vary VARY --set duration=... --set EXTRA...
    [--ensemble N]`` of a section, into ``out/name``; ``duration`` [s] at scale 1. ``figures``:
    the stems of the compare's overlay figures the section shows (the only ones drawn)."""

    name: str
    scenario: str
    vary: str
    duration: float
    extra: tuple[str, ...] = ()
    ensemble: int = 1
    figures: tuple[str, ...] = ()


def section_json(sec: Section) -> dict[str, Any]:
    """``sec`` as plain JSON data (its figures' paths as text, its claims as dicts)."""
    data = asdict(sec)
    data["figures"] = [[caption, str(path)] for caption, path in sec.figures]
    return data


def section_from_json(data: dict[str, Any]) -> Section:
    """The Section :func:`section_json` wrote."""
    from balancectl.studies.claims import Claim

    sec = Section(**{k: v for k, v in data.items() if k not in ("figures", "claims")})
    sec.figures = [(caption, Path(path)) for caption, path in data["figures"]]
    sec.claims = [Claim(**c) for c in data["claims"]]
    sec.from_cache = tuple(data["from_cache"]) if data.get("from_cache") else None  # type: ignore[assignment]
    return sec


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
    scenario's own), the scale of the simulated durations and the batch engine. ``from_cache``:
    {compare name: (runs taken from the run cache, runs)}, filled by the demo's plan (else by each
    compare); ``run_keys``: {compare name: the run cache key digest of each of its runs}, filled by
    the demo's plan (:meth:`section`)."""

    out: Path
    plant: str | None = None
    scale: float = 1.0
    batch: BatchEngine | None = None
    from_cache: dict[str, tuple[int, int]] = field(default_factory=dict, compare=False)
    run_keys: dict[str, list[str]] = field(default_factory=dict, compare=False)

    def sets(self, duration: float, extra: Sequence[str] = ()) -> list[str]:
        """``--set`` overrides of a section's runs: the scaled duration, the plant engine."""
        sets = [f"duration={duration * self.scale:.6g}", *extra]
        if self.plant is not None:
            sets.append(f"plant.engine={self.plant}")
        return sets

    def variants(self, spec: CompareSpec) -> list[Any]:
        """The variants (:class:`balancectl.experiments.variants.Variant`) the compare of
        ``spec`` runs, validated, with their log paths."""
        from balancectl.experiments.variants import plan_variants

        return plan_variants(
            scenarios_dir() / spec.scenario,
            [spec.vary],
            self.sets(spec.duration, spec.extra),
            self.out / spec.name,
            spec.ensemble,
        )[0]

    def compare(self, spec: CompareSpec) -> Any:
        """``balancectl compare --reuse`` of ``spec`` into ``out/name``: a run whose log is
        already there from the same run (the demo's plan ran it) is read, not run."""
        from balancectl.experiments.compare import compare_scenario

        result = compare_scenario(
            scenarios_dir() / spec.scenario,
            [spec.vary],
            self.sets(spec.duration, spec.extra),
            self.out / spec.name,
            workers=1,  # without a batch engine (a worker building a section): in this process
            force=True,
            formats=("png",),
            figures=set(spec.figures),
            ensemble=spec.ensemble,
            engine=self.batch,
            reuse=True,
        )
        self.from_cache.setdefault(spec.name, (len(result.cached), len(result.outcomes)))
        return result

    def section(self, name: str, build: Callable[[], Section]) -> Section:
        """``build()``, the section that reads compare ``name``, kept in ``out/name/section.json``
        with the key digests of its runs; read back instead of built again when every one of its
        runs came from the run cache, with the same keys, and every figure it shows is there (a
        section is a function of its logs and of the code, and the keys name both)."""
        store = self.out / name / "section.json"
        keys = self.run_keys.get(name)
        cached, total = self.from_cache.get(name, (0, -1))
        if keys is not None and cached == total and store.is_file():
            data = json.loads(store.read_text())
            sec = section_from_json(data["section"])
            if data["runs"] == keys and all(path.is_file() for _, path in sec.figures):
                print(f"[demo] {name}: every run from the cache, the section as built", flush=True)
                sec.from_cache = (cached, total)
                return sec
        sec = build()
        if keys is not None:
            store.write_text(json.dumps({"runs": keys, "section": section_json(sec)}, indent=1))
        return sec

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


def build_section(
    runs: DemoRuns, name: str, build: Callable[[DemoRuns], Section]
) -> dict[str, Any]:
    """The task of one demo section (in a worker of the demo's batch engine): ``build(runs)``
    through :meth:`DemoRuns.section` (kept in, or read back from, ``section.json``), as plain
    JSON data (:func:`section_json`). ``runs`` carries the plan's ``from_cache`` and
    ``run_keys``, and no batch engine (a run missing from the cache runs in the worker)."""
    return {"section": section_json(runs.section(name, partial(build, runs)))}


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


def actuator_label(log_path: Path) -> str:
    """A run's joint actuator as its log records it (``actuation`` and the resolved scenario's
    ``controller.servo``), e.g. 'PD servo (K, D: models/icub.yaml defaults.servo)'; 'joint
    torques' for a torque-controlled run."""
    import yaml

    from balancectl.log import RunLog

    with RunLog(log_path) as log:
        actuation, robot = log.attrs.get("actuation"), log.attrs.get("robot")
        controller = (yaml.safe_load(log.resolved_yaml) or {}).get("controller", {})
    servo = controller.get("servo") or {}
    if actuation != "servo":
        return "joint torques"
    if servo.get("type") == "rigid_engine":
        return f"the engine's position servo (kp {servo['kp']:g}, kd {servo['kd']:g})"
    given = [k for k in ("stiffness", "damping") if servo.get(k) is not None]
    gains = (
        "K, D as set in the scenario"
        if len(given) == 2
        else (
            f"K, D: models/{robot}.yaml defaults.servo"
            + (f" but {given[0]} as set in the scenario" if given else "")
        )
    )
    ff = ", gravity feed-forward" if servo.get("gravity_feedforward") else ""
    return f"PD servo ({gains}{ff})"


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
