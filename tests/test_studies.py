"""The studies (balancectl/studies/): claims as data that name only variants their sections run,
metrics and rules that exist, verdicts from the rules, and every section's runs on the plant engine
it is given (the demo's MuJoCo pass once ran the Kanamiya ensembles on PyBullet)."""

from __future__ import annotations

import numpy as np
import pytest

from balancectl.experiments.variants import parse_vary
from balancectl.studies import PRESETS
from balancectl.studies.kanamiya2018 import claims as kanamiya
from balancectl.studies.kanamiya2018 import sections as kanamiya_sections
from balancectl.studies.nava2016 import claims as nava
from balancectl.studies.nava2016 import sections as nava_sections
from balancectl.studies.runs import DemoRuns

KANAMIYA_RULES = {"beats_the_other_mode", "falls", "recovers", "does_not_recover"}


@pytest.mark.parametrize("case", [*nava.CASES, *kanamiya.CASES], ids=lambda c: c.name)
def test_each_claim_names_a_variant_its_section_runs_and_a_known_rule(case):
    _, values = parse_vary(case.vary)
    for spec in case.claims:
        assert spec.variant == "*" or spec.variant in values, spec
        if case in nava.CASES:
            assert spec.rule in nava.RULES and spec.metric in ("momentum_error", "joint_error")
            assert spec.reading == "" or spec.reading in nava.READINGS
        else:
            assert spec.rule in KANAMIYA_RULES and spec.metric in (
                "|l_C|",
                "|H_C dtheta|",
                "status",
                "time_to_flat",
            )


def test_nava_verdicts_come_from_the_rules():
    """A growing strobe: the classical claim agrees and the corrected one disagrees; the
    statement names the reading of Lemma 2 the run used."""
    case = nava.CASES[0]  # nava_one_foot
    growing = nava.Measure("completed", np.linspace(0.1, 0.4, 12), (True, 1e-3, 1.0), 0.0)
    classical = nava_sections.judge(case, "classical", growing)
    assert [c.source for c in classical] == ["Nava Fig. 1", "Nava Fig. 2"]
    assert classical[1].agrees and classical[1].statement.startswith("classical (eqs. 12, 15c)")
    assert "per-period |q_j - q_j^d| [rad]: 0.100" in classical[1].measured
    corrected = nava_sections.judge(case, "corrected", growing)
    assert [c.source for c in corrected] == ["Nava Fig. 1", "Nava Fig. 4"]
    assert not corrected[1].agrees
    settled = nava.Measure("completed", np.full(12, 0.2), (False, 0.5, 1.0), 0.0)
    corrected = nava_sections.judge(case, "corrected", settled)
    assert corrected[1].agrees and not corrected[0].agrees


class _Stop(Exception):
    pass


@pytest.mark.parametrize(
    "section",
    [
        lambda runs: nava_sections.case_section(nava.CASES[2], runs),
        kanamiya_sections.rav_modes_section,
        lambda runs: kanamiya_sections.foot_roll_section(kanamiya.FOOT_ROLL[0], runs),
    ],
    ids=["nava_two_feet", "ramv_rav_modes", "ramv_foot_roll"],
)
def test_every_section_runs_on_the_plant_engine_it_is_given(section, tmp_path, monkeypatch):
    """The compare a section starts carries ``plant.engine`` and the scaled duration."""
    seen = {}

    def compare_scenario(scenario, varies, sets, *args, **kwargs):
        seen.update(scenario=scenario, sets=list(sets), ensemble=kwargs.get("ensemble"))
        raise _Stop

    monkeypatch.setattr("balancectl.experiments.compare.compare_scenario", compare_scenario)
    with pytest.raises(_Stop):
        section(DemoRuns(tmp_path, "mujoco", 0.01))
    assert "plant.engine=mujoco" in seen["sets"]
    (duration,) = [float(s.split("=")[1]) for s in seen["sets"] if s.startswith("duration=")]
    assert duration in (0.6, 0.06, 0.05)  # 60 s, 6 s, 5 s at scale 0.01


def test_the_studies_presets_are_their_controllers():
    assert PRESETS["classical"] == ("controller.variant=classical",)
    assert PRESETS["ramv"] == ("controller={type: ramv, rav: reaction_null_space}",)


def _started(builders, runs, monkeypatch) -> list:
    """The compares the section builders start (each stopped at its compare)."""
    started = []

    def compare(self, spec):
        started.append(spec)
        raise _Stop

    monkeypatch.setattr(DemoRuns, "compare", compare)
    for build in builders:
        with pytest.raises(_Stop):
            build(runs)
    return started


def test_a_studys_compares_are_the_ones_its_sections_start(tmp_path, monkeypatch):
    """demo_compares (the demo's plan) lists exactly the compares the sections start, in order,
    so the plan runs what the sections read; each variant's log under out/<compare name>."""
    from balancectl.studies import kanamiya2018, nava2016

    runs = DemoRuns(tmp_path, "mujoco", 0.01)
    nava_builders = [lambda r, c=c: nava_sections.case_section(c, r) for c in nava.CASES]
    kanamiya_builders = [
        kanamiya_sections.rav_modes_section,
        *(lambda r, c=c: kanamiya_sections.foot_roll_section(c, r) for c in kanamiya.FOOT_ROLL),
    ]
    for study, builders in ((nava2016, nava_builders), (kanamiya2018, kanamiya_builders)):
        planned = study.demo_compares(runs)
        assert _started(builders, runs, monkeypatch) == planned
        for spec in planned:
            variants = runs.variants(spec)
            assert variants and all(
                v.log_path.is_relative_to(tmp_path / spec.name) for v in variants
            )
            assert all("plant.engine=mujoco" in v.overrides for v in variants)


def test_a_section_is_read_back_only_when_every_run_is_the_same_and_came_from_the_cache(tmp_path):
    """DemoRuns.section keeps what build() made; it reads it back (build not called) when the
    plan's keys are the stored ones and every run came from the cache, and builds it again when a
    key changed, a run was simulated, or a figure is gone."""
    from balancectl.studies.claims import Claim
    from balancectl.studies.runs import Section

    figure = tmp_path / "cmp" / "f.png"
    figure.parent.mkdir()
    figure.write_bytes(b"png")
    built = []

    def build():
        built.append(1)
        sec = Section("t", "Fig. 1", ["| a |"], [("cap", figure)], plant="100 Hz")
        sec.claims = [Claim("Nava Fig. 1", "holds", f"{len(built)} s", True)]
        return sec

    runs = DemoRuns(tmp_path)
    runs.run_keys["cmp"], runs.from_cache["cmp"] = ["k1", "k2"], (0, 2)
    first = runs.section("cmp", build)
    runs.from_cache["cmp"] = (2, 2)
    again = runs.section("cmp", build)
    assert len(built) == 1
    assert again.claims == first.claims and again.figures == first.figures
    assert again.text == first.text and again.plant == first.plant
    assert again.from_cache == (2, 2)
    runs.run_keys["cmp"] = ["k1", "k3"]  # a scenario or the code changed
    runs.section("cmp", build)
    assert len(built) == 2
    runs.from_cache["cmp"] = (1, 2)  # a run was simulated (its log was interrupted, say)
    runs.section("cmp", build)
    assert len(built) == 3
    runs.from_cache["cmp"] = (2, 2)
    figure.unlink()
    runs.section("cmp", build)
    assert len(built) == 4


@pytest.mark.parametrize(
    ("sets", "label"),
    [
        ((), "PD servo (K, D: models/icub.yaml defaults.servo)"),
        (
            ("controller.servo.stiffness=500", "controller.servo.gravity_feedforward=true"),
            "PD servo (K, D: models/icub.yaml defaults.servo but stiffness as set in the "
            "scenario, gravity feed-forward)",
        ),
        (("controller.servo.type=rigid_engine",), "the engine's position servo (kp 0.5, kd 1)"),
        (("controller={type: momentum}",), "joint torques"),
    ],
)
def test_the_kanamiya_verdicts_name_the_actuator_their_logs_record(sets, label, tmp_path):
    """The actuator a Kanamiya verdict names is read from the run's log (its actuation and
    resolved controller.servo), not written by hand."""
    from balancectl.paths import scenarios_dir
    from balancectl.runner import run
    from balancectl.scenario import load_scenario
    from balancectl.studies.runs import actuator_label

    loaded = load_scenario(scenarios_dir() / "ramv_stand.yaml", ["duration=0.01", *sets])
    result = run(loaded, tmp_path / "run.h5")
    assert actuator_label(result.path) == label
