"""``balancectl scenarios list|copy``: the shipped scenarios (the papers' experiments), reachable
from an installed balancectl as well as from a checkout (balancectl/paths.py says where they are).

``copy`` writes a scenario with every file it refers to (``extends:`` of a scenario, ``scenario:``
of a sweep file), at the same relative paths, so the copy runs from wherever it was put.
"""

from __future__ import annotations

import filecmp
import shutil
from pathlib import Path
from typing import Annotated

import typer

from balancectl.errors import BalancectlError, UnknownNameError
from balancectl.paths import scenarios_dir, shipped_scenarios

scenarios_app = typer.Typer(
    help="The shipped scenarios: list them, copy them out to edit and run.", no_args_is_help=True
)

# Keys whose value is a path to another scenario file, relative to the file holding it.
_REFERENCE_KEYS = ("extends", "scenario")


def _read(path: Path) -> dict:
    import yaml  # here, not at the top: `balancectl --help` does not need it

    try:
        data = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise BalancectlError(f"{path}: cannot read: {exc}") from exc
    return data if isinstance(data, dict) else {}


def describe(path: Path) -> tuple[str, str]:
    """(robot, the start of the description) of a shipped file, for the listing; ('sweep', what
    it varies) for a sweep file."""
    data = _read(path)
    seen = {path.resolve()}
    while "robot" not in data and isinstance(data.get("extends"), str):
        base = (path.parent / data["extends"]).resolve()
        if base in seen or not base.exists():
            break
        seen.add(base)
        path, data = base, {**_read(base), **{k: v for k, v in data.items() if k != "extends"}}
    if "trials" in data and "stances" in data:
        return "suite", f"scorecard suite of {len(data['trials'] or ())} trials: " + " ".join(
            str(data.get("description", "")).split()
        )[:60]
    if "grid" in data:
        grid = ", ".join(str(k) for k in data["grid"])
        return "sweep", f"sweep of {data.get('scenario', '?')} over {grid}"
    text = " ".join(str(data.get("description", "")).split())
    return str(data.get("robot", "icub")), text[:90] + ("…" if len(text) > 90 else "")


def closure(name: str) -> list[Path]:
    """The shipped file ``name`` and every shipped file it refers to, transitively."""
    shipped = shipped_scenarios()
    if name.endswith((".yaml", ".yml")):
        name = name.rsplit(".", 1)[0]
    if name not in shipped:
        raise UnknownNameError("scenario", name, shipped, where=str(scenarios_dir()))
    root = scenarios_dir().resolve()
    out: list[Path] = []
    todo = [shipped[name].resolve()]
    while todo:
        path = todo.pop()
        if path in out:
            continue
        out.append(path)
        data = _read(path)
        refs = [data.get(key) for key in _REFERENCE_KEYS]
        stances = data.get("stances")  # a scorecard suite: each stance's base scenario
        if isinstance(stances, dict):
            refs += [s.get("scenario") for s in stances.values() if isinstance(s, dict)]
        for ref in refs:
            if isinstance(ref, str) and ref.endswith((".yaml", ".yml")):
                target = (path.parent / ref).resolve()
                if target.is_relative_to(root) and target.exists():
                    todo.append(target)
    return out


def copy_scenario(name: str, dest: Path, force: bool = False) -> list[Path]:
    """Copy ``name`` and what it refers to into ``dest`` (same relative layout). An existing
    different file is an error unless ``force``; the written paths are returned."""
    root = scenarios_dir().resolve()
    files = closure(name)
    targets = [(src, dest / src.relative_to(root)) for src in files]
    clash = [t for s, t in targets if t.exists() and not filecmp.cmp(s, t, shallow=False)]
    if clash and not force:
        raise BalancectlError(
            f"{clash[0]} exists and differs from the shipped {name}: use --force to overwrite"
        )
    for src, target in targets:
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(src, target)
    return [t for _, t in targets]


@scenarios_app.command("list")
def list_cmd() -> None:
    """Every shipped scenario: name, robot (or 'sweep') and what it does."""
    shipped = shipped_scenarios()
    width = max((len(n) for n in shipped), default=0)
    typer.echo(f"{len(shipped)} scenarios in {scenarios_dir()}:")
    for name, path in shipped.items():
        try:
            kind, text = describe(path)
        except BalancectlError as exc:
            kind, text = "?", str(exc)
        typer.echo(f"  {name:<{width}}  {kind:<6} {text}")


@scenarios_app.command("copy")
def copy_cmd(
    name: Annotated[
        str, typer.Argument(help="scenario name, as `balancectl scenarios list` shows")
    ],
    dest: Annotated[Path, typer.Argument(help="destination folder")] = Path("."),
    force: Annotated[bool, typer.Option("--force", help="overwrite different files")] = False,
) -> None:
    """Copy a shipped scenario (and the files it extends) into DEST, to edit and run."""
    try:
        written = copy_scenario(name, dest, force)
    except BalancectlError as exc:
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(2) from None
    for path in written:
        typer.echo(str(path))
