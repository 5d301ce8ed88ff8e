"""``balancectl plot``, ``compare`` and ``render``: messages, progress and exit codes around
:mod:`balancectl.analysis.plots`, :mod:`~balancectl.experiments.compare` and
:mod:`~balancectl.analysis.render`.

Kept apart from cli.py so that ``balancectl --help`` imports nothing heavy. Exit codes as in
cli.py: 0 done, 2 bad input (a missing or invalid log or scenario, a bad option), 3 internal
error (an unexpected exception, or a compare variant that ended in ``error`` or left no log),
130 interrupted.
"""

from __future__ import annotations

import sys
from pathlib import Path

from rich.console import Console
from rich.markup import escape

from balancectl.cli.exits import (
    EXIT_BAD_INPUT,
    EXIT_INTERNAL,
    EXIT_INTERRUPTED,
    EXIT_OK,
)
from balancectl.cli.exits import console as _console
from balancectl.cli.exits import failure as _failure
from balancectl.errors import BalancectlError

LOG_SUFFIXES = (".h5", ".hdf5")
SCENARIO_SUFFIXES = (".yaml", ".yml")


def plot_and_report(log: Path, out: Path | None, formats: str) -> int:
    console = _console()
    try:
        from balancectl.analysis.plots import default_plot_dir, parse_formats, plot_log

        fmts = parse_formats(formats)
        written = plot_log(log, out, fmts)
    except Exception as exc:
        return _failure(console, exc)
    stems = sorted({p.stem for p in written})
    folder = out or default_plot_dir(log)
    print(f"{len(stems)} figure(s) ({', '.join(fmts)}) in {folder}: {', '.join(stems)}")
    return EXIT_OK


def _table_width(n_runs: int) -> int | None:
    """Console width for the table: the terminal's, or wide enough when not a terminal."""
    return None if sys.stdout.isatty() else max(80, 30 + 24 * n_runs)


def compare_and_report(
    inputs: list[Path],
    varies: list[str],
    sets: list[str],
    out: Path | None,
    workers: int | None,
    force: bool,
    formats: str,
    ensemble: int = 1,
    scheduler: str | None = None,
    log_y: bool | None = None,
    replay: bool = False,
    json_out: bool = False,
    reuse: bool = False,
) -> int:
    console = _console()
    if not inputs:
        console.print("[red]error:[/red] give one scenario with --vary, or two or more logs")
        return EXIT_BAD_INPUT
    kinds = {p.suffix.lower() for p in inputs}
    is_logs = kinds <= set(LOG_SUFFIXES)
    is_scenario = len(inputs) == 1 and kinds <= set(SCENARIO_SUFFIXES)
    if not (is_logs or is_scenario):
        console.print(
            "[red]error:[/red] expected one scenario (.yaml) with --vary, or logs (.h5);"
            f" got {[str(p) for p in inputs]}"
        )
        return EXIT_BAD_INPUT
    if is_logs and ensemble != 1:
        console.print("[red]error:[/red] --ensemble applies to a scenario, not to logs")
        return EXIT_BAD_INPUT
    if is_logs and (varies or sets):
        console.print("[red]error:[/red] --vary and --set apply to a scenario, not to logs")
        return EXIT_BAD_INPUT
    try:
        from balancectl.experiments.compare import compare_logs, compare_scenario

        if is_logs:
            result = compare_logs(inputs, out, formats, log_y=log_y)
        else:
            from balancectl.outputs import check_writable
            from balancectl.paths import results_dir

            # read-only, unwritable or full, before any variant or pool starts (one line, exit 2)
            check_writable(out if out is not None else results_dir())

            def progress(outcome, done: int, total: int) -> None:
                what = outcome.status or f"no log: {outcome.error}"
                cache = " (from the cache)" if outcome.cached else ""
                console.print(
                    f"[{done}/{total}] {outcome.variant.label}: {escape(str(what))}{cache}"
                )

            def announce(variants, processes: int) -> None:
                console.print(
                    f"running {len(variants)} variant(s) of {inputs[0]} on {processes} process(es)"
                )

            result = compare_scenario(
                inputs[0],
                varies,
                sets,
                out,
                workers,
                force,
                formats,
                progress,
                on_plan=announce,
                ensemble=ensemble,
                scheduler=scheduler,
                log_y=log_y,
                reuse=reuse,
            )
        if replay:
            from balancectl.viz.replay import save_replays

            result.written += save_replays([r.path for r in result.runs.entries])
        from balancectl.report.compare_page import write_compare_report

        result.written.append(write_compare_report(result))
    except BaseException as exc:  # mapped to an exit code, or re-raised
        return _failure(console, exc)
    if result.ensembles:
        from balancectl.experiments.ensemble import ensemble_table

        table = ensemble_table(result.ensembles)
        width = _table_width(len(result.ensembles))
    else:
        table, width = result.runs.table(), _table_width(len(result.runs.entries))
    if json_out:  # the table's JSON (compare.json's, or compare_ensemble.json's) alone on stdout
        from balancectl.cli.output import json_text

        print(json_text(table.to_json_data()))
    else:
        Console(width=width).print(table.to_rich())
    for path in result.written:
        console.print(f"wrote {path}")
    if result.cached:
        console.print(f"{len(result.cached)} of {len(result.outcomes)} runs from the cache")
    statuses = [r.status for r in result.runs.entries]
    if result.failed:
        for o in result.failed:
            console.print(f"[red]error:[/red] {o.variant.label}: {escape(str(o.error))}")
        return EXIT_INTERNAL
    if "interrupted" in statuses:
        return EXIT_INTERRUPTED
    if not is_logs and "error" in statuses:
        return EXIT_INTERNAL
    return EXIT_OK


def parse_size(text: str) -> tuple[int, int]:
    """``"320x240"`` -> (320, 240)."""
    w, sep, h = text.lower().partition("x")
    try:
        if not sep:
            raise ValueError
        return int(w), int(h)
    except ValueError:
        raise BalancectlError(f"--size {text!r}: expected WIDTHxHEIGHT, e.g. 320x240") from None


def render_and_report(
    log: Path, out: Path, fps: float, size: str, speed: float, workers: int | None = None
) -> int:
    console = _console()
    try:
        from balancectl.analysis.render import render_log

        width_height = parse_size(size)
        if sys.stderr.isatty():
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeRemainingColumn

            with Progress(
                "render", BarColumn(), MofNCompleteColumn(), TimeRemainingColumn(), console=console
            ) as bar:
                task = bar.add_task("render", total=None)
                result = render_log(
                    log,
                    out,
                    fps,
                    width_height,
                    speed,
                    lambda k, n: bar.update(task, completed=k, total=n),
                    workers,
                )
        else:
            result = render_log(log, out, fps, width_height, speed, workers=workers)
    except Exception as exc:
        return _failure(console, exc)
    for line in result.notes:
        console.print(f"note: {escape(str(line))}")
    w, h = result.size
    print(
        f"wrote {result.path}: {result.frames} frames, {w}x{h} px, {result.fps:g} fps,"
        f" in {result.wall_time:.1f} s (drawn by {result.renderer})"
    )
    return EXIT_OK


def _point_progress(console: Console, total_hint: str = "points") -> tuple[object, object]:
    """(context manager, callback(outcome, done, total)): a progress bar across points on a
    terminal (each point's end printed above it), else one line per point."""
    import contextlib

    if not sys.stderr.isatty():

        def line(outcome, done: int, total: int) -> None:
            what = "skipped (done)" if outcome.skipped else outcome.table_status
            if outcome.error:
                what += f": {outcome.error}"
            console.print(f"[{done}/{total}] {outcome.point.label}: {escape(str(what))}")

        return contextlib.nullcontext(), line
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeRemainingColumn

    bar = Progress(
        total_hint, BarColumn(), MofNCompleteColumn(), TimeRemainingColumn(), console=console
    )
    task = bar.add_task(total_hint, total=None)

    def update(outcome, done: int, total: int) -> None:
        if outcome.error or (not outcome.skipped and outcome.status != "completed"):
            what = outcome.error or outcome.table_status
            bar.console.print(f"{outcome.point.label}: {escape(str(what))}")
        bar.update(task, completed=done, total=total)

    return bar, update


def sweep_and_report(
    scenario: Path,
    grid: list[str],
    sets: list[str],
    workers: int | None,
    scheduler: str | None,
    out: Path | None,
    force: bool,
    plots: list[str],
    x: str | None,
    y: str | None,
    formats: str,
) -> int:
    """``balancectl sweep``: exit 0 when every point has a finished log (a fall is a result),
    2 for bad input or an invalid point (the others still run), 3 for a point whose task failed
    or whose worker died, 130 interrupted (re-run the same command to resume)."""
    console = _console()
    try:
        from balancectl.scenario.yaml_reader import read_capped

        # a FIFO, a device, a folder or an oversized file: refused before Dask is even imported
        read_capped(scenario, str(scenario))
        from balancectl.experiments.sweep import (
            DEFAULT_PLOTS,
            is_sweep_file,
            load_sweep_file,
            parse_grid,
            run_sweep,
        )

        axes = [parse_grid(g) for g in grid]
        if is_sweep_file(scenario):
            spec = load_sweep_file(scenario)
            cli_keys = {a.key for a in axes}
            axes = [a for a in spec.grid if a.key not in cli_keys] + axes
            scenario = spec.scenario
            sets = [*spec.sets, *sets]
            workers = workers or spec.workers
            scheduler = scheduler or spec.scheduler
            out = out or spec.out
            plots = plots or list(spec.plots)
            x, y = x or spec.x, y or spec.y
        bar, progress = _point_progress(console)

        def announce(plan, engine) -> None:
            console.print(
                f"sweep of {scenario}: {len(plan.points)} point(s)"
                f" ({len(plan.invalid)} invalid) on {engine.description}; logs in"
                f" {plan.out_dir / 'runs'}"
            )

        with bar:  # type: ignore[attr-defined]
            result = run_sweep(
                scenario,
                axes,
                sets,
                out,
                workers,
                scheduler,
                force,
                plots or DEFAULT_PLOTS,
                formats,
                x,
                y,
                progress,  # type: ignore[arg-type]
                announce,
            )
    except BaseException as exc:  # mapped to an exit code, or re-raised
        return _failure(
            console,
            exc,
            "interrupted: re-run the same command to resume (finished points are kept)",
        )
    Console(width=None if sys.stdout.isatty() else 160).print(result.rows.table().to_rich())
    for path in result.written:
        console.print(f"wrote {path}")
    n, skipped = len(result.outcomes), len(result.skipped)
    console.print(f"{n} point(s): {skipped} already done, {n - skipped} run or reported")
    for o in result.invalid:
        console.print(f"[red]invalid point[/red] {o.point.label}: {escape(str(o.error))}")
    for o in result.failed:
        console.print(
            f"[red]failed point[/red] {o.point.label}: {escape(str(o.error or o.status))}"
        )
    if any(o.status == "interrupted" for o in result.outcomes):
        return EXIT_INTERRUPTED
    if result.failed:
        return EXIT_INTERNAL
    if result.invalid:
        return EXIT_BAD_INPUT
    return EXIT_OK


def max_push_and_report(
    scenario: Path,
    link: str,
    direction: str,
    duration: float,
    t_start: float | None,
    variants: list[str],
    sets: list[str],
    bounds: tuple[float, float, float, float],
    workers: int | None,
    scheduler: str | None,
    out: Path | None,
    force: bool,
    verify: int = 3,
) -> int:
    """``balancectl max-push``: exit 0 when every variant is bracketed, 2 for bad input (or an
    invalid variant), 3 for a variant whose trial failed, 130 interrupted."""
    console = _console()
    if verify < 0:
        console.print(f"[red]error:[/red] --verify must be >= 0, got {verify}")
        return EXIT_BAD_INPUT
    low, high, tol, max_force = bounds
    try:
        from balancectl.experiments.maxpush import max_push

        def progress(round_: int, label: str, force_n: float, outcome) -> None:
            what = "done before" if outcome.skipped else outcome.table_status
            if outcome.error:
                what += f": {outcome.error}"
            console.print(f"round {round_}  {label:<16} F = {force_n:8.3f} N  {escape(str(what))}")

        report = max_push(
            scenario,
            link,
            direction,
            duration,
            variants,
            sets,
            t_start,
            low,
            high,
            tol,
            max_force,
            out,
            workers,
            scheduler,
            force,
            progress,
            verify=verify,
        )
    except BaseException as exc:  # mapped to an exit code, or re-raised
        return _failure(
            console, exc, "interrupted: re-run the same command to resume (finished runs are kept)"
        )
    Console(width=None if sys.stdout.isatty() else 140).print(report.table().to_rich())
    for path in report.written:
        console.print(f"wrote {path}")
    for r in report.rows:
        if r.survived_log or r.failed_log:
            console.print(f"{r.label}: survived {r.survived_log}; failed {r.failed_log}")
    if report.failed:
        invalid = all((r.error or "").startswith("invalid variant") for r in report.failed)
        for r in report.failed:
            console.print(f"[red]error:[/red] {r.label}: {escape(str(r.error))}")
        return EXIT_BAD_INPUT if invalid else EXIT_INTERNAL
    return EXIT_OK
