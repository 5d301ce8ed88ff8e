"""Presets (named variants) as data: the studies' ``presets.yaml``, read by the tool without
importing a study; ``max-push --variant NAME`` and ``compare --preset NAME`` take them."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from balancectl.errors import ScenarioError
from balancectl.experiments import maxpush
from balancectl.experiments.presets import (
    expand_preset,
    known_presets,
    merge_presets,
    read_preset_file,
)
from balancectl.experiments.variants import plan_variants

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"


def test_the_tool_reads_every_studys_presets():
    """known_presets() is the union of the studies' own PRESETS (one source: their yaml)."""
    from balancectl.studies import PRESETS

    assert known_presets() == PRESETS
    assert {"classical", "corrected", "ramv"} <= set(PRESETS)


def test_the_cli_knows_the_presets_without_importing_a_study():
    """In a fresh interpreter, the CLI's modules and a preset name's expansion import no study."""
    code = (
        "import sys\n"
        "import balancectl.cli.main, balancectl.cli.analysis\n"
        "from balancectl.experiments import maxpush\n"
        "v = maxpush.parse_variant('corrected')\n"
        "print(v.label, v.overrides)\n"
        "print(sorted(m for m in sys.modules if m.startswith('balancectl.studies')))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True
    ).stdout.splitlines()
    assert out == ["corrected ('controller.variant=corrected',)", "[]"]


@pytest.mark.parametrize(
    "args",
    [
        ["max-push", str(SCENARIOS / "max_push_two_feet.yaml"), "--link", "torso"]
        + ["--variant", "classical", "--variant", "fancy"],
        ["compare", str(SCENARIOS / "nava_one_foot.yaml"), "--preset", "classical,fancy"],
    ],
)
def test_an_unknown_preset_fails_listing_the_known_ones(args, tmp_path):
    """Exit 2 before anything runs, the message naming the bad name and every known one."""
    r = subprocess.run(
        [sys.executable, "-m", "balancectl.cli", *args, "--out", str(tmp_path / "out")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 2, r.stdout + r.stderr
    text = " ".join((r.stdout + r.stderr).split())
    assert "fancy" in text
    for name in known_presets():
        assert name in text
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").rglob("*.h5"))


def test_compare_presets_are_variants_with_the_presets_overrides(tmp_path):
    """--vary preset=a,b (compare --preset a,b): one variant per preset, its overrides after
    --set, combined with another --vary by product; each variant a valid scenario."""
    variants, _ = plan_variants(
        SCENARIOS / "nava_one_foot.yaml",
        ["preset=classical,ramv", "duration=1,2"],
        ["plant.engine=pybullet"],
        tmp_path,
    )
    assert [v.label for v in variants] == [
        "preset=classical, duration=1",
        "preset=classical, duration=2",
        "preset=ramv, duration=1",
        "preset=ramv, duration=2",
    ]
    assert variants[2].overrides == (
        "plant.engine=pybullet",
        *expand_preset("ramv"),
        "duration=1",
    )
    assert len({v.log_path for v in variants}) == 4


def test_preset_files_are_checked(tmp_path):
    """A malformed entry or a name defined twice is an error naming the file(s) and the name."""
    good = tmp_path / "a.yaml"
    good.write_text("soft:\n  overrides: ['controller.gains.kp_com=5']\n  description: soft\n")
    assert read_preset_file(good)["soft"].overrides == ("controller.gains.kp_com=5",)
    twin = tmp_path / "b.yaml"
    twin.write_text("soft:\n  overrides: ['duration=1']\n")
    with pytest.raises(ScenarioError, match=r"'soft' is defined twice: .*a\.yaml and .*b\.yaml"):
        merge_presets([good, twin])
    bad = tmp_path / "c.yaml"
    bad.write_text("soft:\n  overrides: ['no equals sign']\n")
    with pytest.raises(ScenarioError, match=r"c\.yaml: preset 'soft': expected"):
        read_preset_file(bad)
    with pytest.raises(ScenarioError, match="unknown preset 'hard'; known presets: soft"):
        expand_preset("hard", {"soft": ("duration=1",)})
    assert maxpush.parse_variant("soft", {"soft": ("duration=1",)}).overrides == ("duration=1",)
