"""The ``balancectl`` command line: Typer commands only, no logic.

Heavy modules (pybullet, pinocchio, matplotlib) are imported inside the commands, so that
``balancectl --help`` starts fast. Only this module turns errors into messages and exit codes:
0 done, 1 a fall with --fail-on-fall, 2 bad input or an unusable output location (read-only,
claimed by another run, disk full), 3 internal error, 130 interrupted (Ctrl-C), 143 terminated
(SIGTERM, handled like Ctrl-C).
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated

import typer

from balancectl.cli import signals
from balancectl.cli.controllers import controllers_app
from balancectl.cli.exits import (
    EXIT_BAD_INPUT,
    EXIT_INTERRUPTED,
    EXIT_OK,
    EXIT_TERMINATED,
    console,
    failure,
)
from balancectl.cli.output import json_text
from balancectl.cli.scenarios import scenarios_app
from balancectl.errors import BalancectlError

app = typer.Typer(
    name="balancectl",
    help="Experiment runner for humanoid balance control: PyBullet or MuJoCo plant, Pinocchio "
    "model, HDF5 logs.",
    no_args_is_help=True,
    add_completion=True,  # --install-completion / --show-completion for bash, zsh, fish
    pretty_exceptions_enable=False,
    rich_markup_mode=None,  # Click's plain help: `balancectl --help` skips rich's Markdown stack
)
model_app = typer.Typer(help="Inspect robot models (models/<robot>.yaml).", no_args_is_help=True)
app.add_typer(model_app, name="model")
log_app = typer.Typer(help="Maintain run logs (run.h5).", no_args_is_help=True)
app.add_typer(log_app, name="log")
app.add_typer(scenarios_app, name="scenarios")  # balancectl/cli/scenarios.py
app.add_typer(controllers_app, name="controllers")  # balancectl/cli/controllers.py


# --set, shared by every command that takes overrides (a scenario's KEY=VALUE, YAML values).
SetOverrides = Annotated[
    list[str] | None, typer.Option("--set", help="override KEY=VALUE (a YAML value; repeatable)")
]

# --workers, checked here once (an int >= 1) for every command that takes it.
Workers = Annotated[
    int | None, typer.Option(min=1, help="processes (default: one per core)", show_default=False)
]
# Options shared by the commands that run many runs on the batch engine (sweep, max-push).
DaskWorkers = Annotated[
    int | None, typer.Option(min=1, help="local worker processes (default: one per core)")
]
DaskScheduler = Annotated[
    str | None,
    typer.Option(
        help="run on Dask: 'dask' (a local cluster, TLS) or a scheduler, e.g. tls://host:8786"
    ),
]


def _fail(exc: BaseException) -> None:
    """End the command with the exit code and the one line of ``exc`` (balancectl/cli/exits.py)."""
    raise typer.Exit(failure(console(), exc))


@model_app.command("info")
def model_info(
    robot: Annotated[
        str, typer.Argument(help="robot name: a file models/<robot>.yaml, or a plug-in's robot")
    ] = "icub",
    states: Annotated[int, typer.Option(help="random states for the agreement figures")] = 5,
    seed: Annotated[int, typer.Option(help="seed of the random states")] = 0,
    json_out: Annotated[bool, typer.Option("--json", help="print JSON instead of text")] = False,
    engine: Annotated[
        list[str] | None,
        typer.Option("--engine", help="plant engine(s) to check against Pinocchio (repeatable)"),
    ] = None,
) -> None:
    """Controlled joints, mass, CoM at home, sole frames, and Pinocchio-vs-engine agreement."""
    try:
        from balancectl.sim.report import model_report

        engines = tuple(engine) if engine else ("pybullet",)
        report = model_report(robot, n_states=states, seed=seed, engines=engines)
    except BalancectlError as exc:
        _fail(exc)
        return
    if json_out:
        import json

        typer.echo(json.dumps(report, indent=2))
    else:
        from balancectl.sim.report import format_report

        typer.echo(format_report(report))


@log_app.command("info")
def log_info_cmd(
    log: Annotated[Path, typer.Argument(help="run log (run.h5)")],
    json_out: Annotated[bool, typer.Option("--json", help="JSON on stdout")] = False,
) -> None:
    """What a log holds: status, duration, rows, the scenario, every signal with its shape and
    units, and its metrics. Exit 0, or 2 for a damaged or foreign file."""
    try:
        from balancectl.log.info import format_info, log_info

        info = log_info(log)
    except BalancectlError as exc:
        _fail(exc)
        return
    if json_out:
        typer.echo(json_text(info))
    else:
        typer.echo(format_info(info))


@log_app.command("repair")
def log_repair(
    logs: Annotated[list[Path], typer.Argument(help="run logs (run.h5)")],
) -> None:
    """Make logs left by a killed run plain-h5py-readable (every committed row kept, status
    interrupted), on a copy that replaces the log once plain h5py reads it; a log that cannot
    be repaired is left unchanged (exit 2). Every balancectl command that opens such a log does
    it too. Exit 0 or 2."""
    from balancectl.log.reader import repair_log

    code = EXIT_OK
    for log in logs:
        try:
            done = repair_log(log)
        except BalancectlError as exc:
            code = failure(console(), exc)
            continue
        what = "repaired" if done["repaired"] else "nothing to repair"
        typer.echo(f"{log}: {what}; {done['rows']} rows, status {done['status']}")
    raise typer.Exit(code)


def _parse_sets(sets: list[str] | None) -> list[str]:
    return list(sets or [])


@app.command("run")
def run_cmd(
    scenario: Annotated[Path, typer.Argument(help="scenario YAML file")],
    out: Annotated[Path | None, typer.Option("--out", help="output folder (or .h5 path)")] = None,
    sets: SetOverrides = None,
    force: Annotated[bool, typer.Option("--force", help="overwrite an existing log")] = False,
    fail_on_fall: Annotated[
        bool, typer.Option("--fail-on-fall", help="exit 1 on a fall or divergence")
    ] = False,
    json_out: Annotated[
        bool,
        typer.Option("--json", help="the result as JSON on stdout (status, log, metrics)"),
    ] = False,
) -> None:
    """Simulate one scenario and write its HDF5 log (results/<name>/<stamp>/run.h5 by default)."""
    from balancectl.cli.run import run_and_report

    code = run_and_report(scenario, out, _parse_sets(sets), force, fail_on_fall, json_out)
    raise typer.Exit(code)


@app.command("analyze")
def analyze_cmd(
    scenario: Annotated[Path, typer.Argument(help="scenario YAML file (one foot, welded)")],
    controllers: Annotated[
        str,
        typer.Option(
            help="comma separated: classical, corrected (the scenario's controller.postural), "
            "corrected:paper|authors_matlab|authors_simulink|diagonal, or all"
        ),
    ] = "classical,corrected",
    sweep: Annotated[
        str | None, typer.Option(help="KEY=v1,v2,...: spectral abscissa over a gain")
    ] = None,
    sets: SetOverrides = None,
    json_out: Annotated[bool, typer.Option("--json", help="JSON on stdout")] = False,
    plot: Annotated[
        Path | None, typer.Option(help="with --sweep: write the sweep plot here (.png)")
    ] = None,
) -> None:
    """Linearise the closed loop about (q_j^d, 0) (Nava et al. 2016, appendix, eq. 30)."""
    try:
        from balancectl.analysis.linearize import analyze, format_analysis, parse_sweep, plot_sweep
        from balancectl.scenario import load_scenario

        loaded = load_scenario(scenario, _parse_sets(sets))
        result = analyze(
            loaded.scenario,
            [c.strip() for c in controllers.split(",") if c.strip()],
            parse_sweep(sweep) if sweep else None,
        )
    except BalancectlError as exc:
        _fail(exc)
        return
    if json_out:
        import json

        typer.echo(json.dumps(result))
    else:
        typer.echo(format_analysis(result))
    if sweep and plot is not None:
        written = plot_sweep(result, plot)
        typer.echo(f"wrote {written}", err=True)


@app.command("validate")
def validate_cmd(
    files: Annotated[list[Path], typer.Argument(help="scenario YAML files")],
    json_out: Annotated[
        bool, typer.Option("--json", help="JSON on stdout: {valid, files, issues: [...]}")
    ] = False,
) -> None:
    """Check scenario files; print every error as file:line key: message. Exit 0 (valid) or 2."""
    from balancectl.scenario import validate_files

    def check_scenario(loaded):  # the runner (Pinocchio) imported only for a file that parsed
        from balancectl.runner import check_scenario as check

        check(loaded)

    issues = validate_files(files, check=check_scenario)
    if json_out:
        from dataclasses import asdict

        data = {
            "valid": not issues,
            "files": [str(f) for f in files],
            "issues": [asdict(i) for i in issues],
        }
        typer.echo(json_text(data))
    else:
        for issue in issues:
            typer.echo(str(issue))
        if not issues:
            typer.echo(f"{len(files)} file(s) valid")
    if issues:
        raise typer.Exit(EXIT_BAD_INPUT)


@app.command("schema")
def schema_cmd() -> None:
    """Print the JSON schema of scenario files (for editors)."""
    import json

    from balancectl.scenario import json_schema

    typer.echo(json.dumps(json_schema(), indent=2))


@app.command("plot")
def plot_cmd(
    log: Annotated[Path, typer.Argument(help="run log (run.h5)")],
    out: Annotated[
        Path | None, typer.Option("--out", help="folder (default <log folder>/plots)")
    ] = None,
    formats: Annotated[
        str, typer.Option("--format", help="comma separated: png,pdf,svg")
    ] = "png,pdf",
) -> None:
    """The standard figures of a run, from its log alone (summary, momentum, joints, CoM, ...)."""
    from balancectl.cli.analysis import plot_and_report

    raise typer.Exit(plot_and_report(log, out, formats))


@app.command("compare")
def compare_cmd(
    inputs: Annotated[
        list[Path], typer.Argument(help="one scenario YAML with --vary, or run logs (.h5)")
    ],
    vary: Annotated[
        list[str] | None,
        typer.Option("--vary", help="KEY=v1,v2,...: one run per value (repeatable)"),
    ] = None,
    presets: Annotated[
        str | None,
        typer.Option(
            "--preset",
            help="NAME[,NAME...]: one run per preset of the studies (classical, corrected, "
            "ramv, ...); the same as --vary preset=NAME,...",
        ),
    ] = None,
    sets: SetOverrides = None,
    out: Annotated[
        Path | None, typer.Option("--out", help="output folder for logs, table, figures")
    ] = None,
    workers: Workers = None,
    force: Annotated[bool, typer.Option("--force", help="overwrite existing logs")] = False,
    reuse: Annotated[
        bool,
        typer.Option(
            "--reuse",
            help="keep a variant's log already at its path when it is the same run (same "
            "resolved scenario, git commit and diff, engine versions; completed, fell or "
            "diverged); run the others again",
        ),
    ] = False,
    formats: Annotated[str, typer.Option("--format", help="figure formats: png,pdf,svg")] = "png",
    ensemble: Annotated[
        int,
        typer.Option(
            "--ensemble",
            help="N seeded runs per variant (seeds 0..N-1, initial_state.perturbation > 0): "
            "each metric as median [min, max]",
        ),
    ] = 1,
    scheduler: DaskScheduler = None,
    log_y: Annotated[
        bool | None,
        typer.Option(
            "--log-y/--linear-y",
            help="error plots on a log (or linear) y axis; default: log where the curves' RMS"
            " differ by more than 100x",
            show_default=False,
        ),
    ] = None,
    replay: Annotated[
        bool,
        typer.Option(
            "--replay", help="also save each run's 3-D replay (run.viser beside its log), linked"
        ),
    ] = False,
    json_out: Annotated[
        bool, typer.Option("--json", help="the metric table as JSON on stdout (as compare.json)")
    ] = False,
) -> None:
    """Run variants of a scenario in parallel (or take finished logs); table of /metrics, overlays,
    report.html."""
    from balancectl.cli.analysis import compare_and_report

    raise typer.Exit(
        compare_and_report(
            inputs,
            _parse_sets(vary) + ([f"preset={presets}"] if presets else []),
            _parse_sets(sets),
            out,
            workers,
            force,
            formats,
            ensemble,
            scheduler=scheduler,
            log_y=log_y,
            replay=replay,
            json_out=json_out,
            reuse=reuse,
        )
    )


@app.command("render")
def render_cmd(
    log: Annotated[Path, typer.Argument(help="run log (run.h5)")],
    out: Annotated[Path, typer.Option("--out", help="video file: .gif, or .mp4 (extra 'video')")],
    fps: Annotated[float, typer.Option(help="video frames per second")] = 15.0,
    size: Annotated[str, typer.Option(help="WIDTHxHEIGHT in pixels")] = "320x240",
    speed: Annotated[float, typer.Option(help="simulated seconds per video second")] = 1.0,
    workers: Workers = None,
) -> None:
    """Replay a run from its log, rendered offscreen (MuJoCo's renderer where EGL/OSMesa allow it,
    else PyBullet's software renderer)."""
    from balancectl.cli.analysis import render_and_report

    raise typer.Exit(render_and_report(log, out, fps, size, speed, workers))


@app.command("replay")
def replay_cmd(
    logs: Annotated[
        list[Path] | None, typer.Argument(help="run log(s) (run.h5); two or more: compared")
    ] = None,
    compare: Annotated[
        bool,
        typer.Option(
            "--compare", help="show two or more logs together (as giving several does): --layout"
        ),
    ] = False,
    layout: Annotated[
        str, typer.Option(help="several logs: 'side' (shifted along y) or 'ghost' (overlaid)")
    ] = "side",
    port: Annotated[
        int, typer.Option(help="port on 127.0.0.1 (the next free one if taken)")
    ] = 8080,
    save: Annotated[
        Path | None,
        typer.Option("--save", help="write a .viser recording (viser's static client plays it)"),
    ] = None,
    fps: Annotated[float, typer.Option(help="--save: frames per second of the recording")] = 30.0,
    speed: Annotated[float, typer.Option(help="--save: simulated seconds per second")] = 1.0,
    play: Annotated[
        Path | None,
        typer.Option("--play", help="serve viser's static client playing this .viser recording"),
    ] = None,
) -> None:
    """The run in 3-D in the browser (viser, 127.0.0.1 only): the robot's meshes moving along its
    log, a time slider, play/pause, speed, and overlays (CoM and its reference, CoP, support
    rectangles, contact forces, pushes, sole frames)."""
    from balancectl.cli.replay import replay_and_report

    raise typer.Exit(replay_and_report(logs or [], port, layout, save, fps, speed, play, compare))


@app.command("sweep")
def sweep_cmd(
    scenario: Annotated[
        Path, typer.Argument(help="scenario YAML, or a sweep file (YAML with scenario and grid)")
    ],
    grid: Annotated[
        list[str] | None,
        typer.Option("--grid", help="KEY=v1,v2,... or KEY=start:stop:step (repeatable)"),
    ] = None,
    sets: SetOverrides = None,
    workers: DaskWorkers = None,
    scheduler: DaskScheduler = None,
    out: Annotated[
        Path | None, typer.Option("--out", help="folder (default results/<name>/sweep)")
    ] = None,
    force: Annotated[
        bool, typer.Option("--force", help="rerun points whose logs are complete")
    ] = False,
    plot: Annotated[
        list[str] | None, typer.Option("--plot", help="metric to plot over the grid (repeatable)")
    ] = None,
    x: Annotated[str | None, typer.Option("--x", help="grid key on the x axis")] = None,
    y: Annotated[str | None, typer.Option("--y", help="grid key on the y axis (heatmap)")] = None,
    formats: Annotated[str, typer.Option("--format", help="figure formats: png,pdf,svg")] = "png",
) -> None:
    """Run the Cartesian product of --grid values (local processes, or Dask), one log per point."""
    from balancectl.cli.analysis import sweep_and_report

    raise typer.Exit(
        sweep_and_report(
            scenario,
            _parse_sets(grid),
            _parse_sets(sets),
            workers,
            scheduler,
            out,
            force,
            _parse_sets(plot),
            x,
            y,
            formats,
        )
    )


@app.command("max-push")
def max_push_cmd(
    scenario: Annotated[Path, typer.Argument(help="scenario YAML (its pushes are replaced)")],
    link: Annotated[str, typer.Option("--link", help="link pushed (alias or URDF name)")],
    direction: Annotated[
        str, typer.Option("--direction", help="x, -y, ... or a,b,c (world axes)")
    ] = "x",
    duration: Annotated[float, typer.Option("--duration", help="push duration [s]")] = 0.1,
    t_start: Annotated[
        float | None, typer.Option("--t-start", help="push start [s] (default: the scenario's)")
    ] = None,
    variant: Annotated[
        list[str] | None,
        typer.Option(
            "--variant",
            help="a preset of the studies (classical, corrected, ramv, ...) or [LABEL:] "
            "KEY=VALUE[; ...], e.g. 'soft: controller.gains.kp_com=5' (repeatable)",
        ),
    ] = None,
    sets: SetOverrides = None,
    low: Annotated[float, typer.Option(help="lowest force tried [N]")] = 0.0,
    high: Annotated[float, typer.Option(help="first upper force tried [N]")] = 400.0,
    tol: Annotated[float, typer.Option(help="bracket width to stop at [N]")] = 2.0,
    max_force: Annotated[float, typer.Option(help="largest force tried [N]")] = 3200.0,
    workers: DaskWorkers = None,
    scheduler: DaskScheduler = None,
    out: Annotated[
        Path | None, typer.Option("--out", help="folder (default results/<name>/max-push)")
    ] = None,
    force: Annotated[bool, typer.Option("--force", help="rerun trials already run")] = False,
    verify: Annotated[
        int, typer.Option(help="trials 5%, 10%, ... above each failure (monotonicity check)")
    ] = 3,
) -> None:
    """Bisect the largest push (force and impulse) each controller variant survives."""
    from balancectl.cli.analysis import max_push_and_report

    raise typer.Exit(
        max_push_and_report(
            scenario,
            link,
            direction,
            duration,
            t_start,
            _parse_sets(variant),
            _parse_sets(sets),
            (low, high, tol, max_force),
            workers,
            scheduler,
            out,
            force,
            verify,
        )
    )


@app.command("scorecard")
def scorecard_cmd(
    suite: Annotated[Path, typer.Argument(help="suite file (e.g. scenarios/suites/balance.yaml)")],
    controller: Annotated[
        list[str] | None,
        typer.Option(
            "--controller",
            help="a preset of the suite or a registered controller type (repeatable)",
        ),
    ] = None,
    engine: Annotated[
        str, typer.Option("--engine", help="plant engine: pybullet, mujoco or both")
    ] = "pybullet",
    workers: DaskWorkers = None,
    out: Annotated[
        Path | None,
        typer.Option("--out", help="folder (default results/scorecard/<suite name>)"),
    ] = None,
    json_out: Annotated[
        bool, typer.Option("--json", help="scorecard.json on stdout (with --check: the plan)")
    ] = False,
    fresh: Annotated[
        bool, typer.Option("--fresh", help="rerun every run (no run cache, no trial reused)")
    ] = False,
    check: Annotated[
        bool,
        typer.Option(
            "--check",
            help="resolve and check every trial's scenario, count the runs, estimate the time;"
            " run nothing",
        ),
    ] = False,
) -> None:
    """Run a suite of balance trials for each controller (stand, CoM tracking, the largest push
    survived, foot rolls, one foot) and write scorecard.json, .csv, .md and .html."""
    from balancectl.cli.scorecard import scorecard_and_report

    raise typer.Exit(
        scorecard_and_report(
            suite, _parse_sets(controller), engine, workers, out, json_out, fresh, check
        )
    )


@app.command("export")
def export_cmd(
    log: Annotated[Path, typer.Argument(help="run log (run.h5)")],
    fmt: Annotated[
        str, typer.Option("--format", help="rlv (robot-log-visualizer .mat) or csv")
    ] = "rlv",
    out: Annotated[
        Path | None, typer.Option("--out", help="file (default: beside the log, .mat or .csv)")
    ] = None,
    signals: Annotated[
        str | None,
        typer.Option("--signals", help="csv: signals or globs, comma separated (or 'all')"),
    ] = None,
    robot_name: Annotated[
        str | None, typer.Option("--robot-name", help="rlv: yarp_robot_name (model folder)")
    ] = None,
) -> None:
    """Export a log for other tools: robot-log-visualizer's MAT v7.3 layout, or tidy CSV."""
    try:
        import balancectl.controllers  # noqa: F401  (the registry: controllers' element names)
        from balancectl.log.export import export_log

        chosen = [s for s in signals.split(",") if s.strip()] if signals else None
        result = export_log(log, fmt, out, signals=chosen, robot_name=robot_name)
    except BalancectlError as exc:
        _fail(exc)
        return
    for key, why in result.skipped.items():
        typer.echo(f"left out {key}: {why}", err=True)
    typer.echo(f"wrote {result.path} ({len(result.exported)} signal(s))")


def _print_version(value: bool) -> None:
    """``--version`` is eager: it prints and exits before Typer asks for a command."""
    if value:
        from balancectl import __version__

        typer.echo(__version__)
        raise typer.Exit(0)


@app.callback()
def _root(
    version: Annotated[
        bool,
        typer.Option(
            "--version", help="print the version and exit", is_eager=True, callback=_print_version
        ),
    ] = False,
) -> None:
    """Experiment runner for humanoid balance control: PyBullet or MuJoCo plant, Pinocchio model,
    HDF5 logs."""


def main() -> None:
    """The ``balancectl`` command: exit 130 on Ctrl-C and 143 on SIGTERM at every moment, each
    with one line (balancectl/cli/signals.py)."""
    signals.install()
    try:
        app()
    except SystemExit as exc:
        _settled()
        # typer turned an interrupt the command left to it into a silent Exit(130)
        interrupt = signals.interrupt_of(exc) if exc.code == EXIT_INTERRUPTED else None
        if interrupt is not None:
            sys.exit(signals.report(interrupt))
        late = signals.received()  # an interrupt Python dropped: the command went on
        if late is not None and exc.code not in (EXIT_INTERRUPTED, EXIT_TERMINATED):
            sys.exit(signals.report_signal(late))
        raise
    except KeyboardInterrupt as exc:  # (Terminated too)
        _settled()
        sys.exit(signals.report(exc))
    _settled()


def _settled() -> None:
    """The command has ended (its exit code decided): a Ctrl-C or SIGTERM from now on is ignored,
    so that it cannot reach Python's own shutdown, which would end the process by the signal with
    no message (a signal that came while the command ran was caught before this: one line, 130 or
    143)."""
    import signal as os_signal  # (``signals`` here is balancectl/cli/signals.py)

    os_signal.signal(os_signal.SIGINT, os_signal.SIG_IGN)
    os_signal.signal(os_signal.SIGTERM, os_signal.SIG_IGN)


__all__ = ["app", "main", "Path"]
