"""``scorecard.html``: the scorecard of ``balancectl scorecard`` as one self-contained page
(:mod:`balancectl.report.html`: inline style, figures embedded, no network, no JavaScript)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from balancectl.report.html import Cell, Figure, Page, Section, Table, write


def _css(row: Any) -> str:
    if row.error is not None:
        return "bad"
    return "good" if row.survived == 1.0 else ("warn" if row.survived > 0 else "bad")


def scorecard_page(card: Any) -> Page:
    """The page of a :class:`balancectl.experiments.scorecard.Scorecard`."""
    figures = [Figure(f"max-push search: {p.parent.name}", p) for p in card.figures]
    sections = [
        Section("Summary", tables=[_summary(card)]),
        Section("Metrics", text=[METRICS_TEXT], tables=[_details(card)]),
    ]
    if figures:
        sections.append(Section("Push searches", figures=figures))
    sections += [
        Section("Trials", tables=[_trials(card)]),
        Section(
            "Controllers",
            tables=[
                Table(
                    ["controller", "overrides"],
                    [[c.name, "; ".join(c.overrides)] for c in card.controllers],
                )
            ],
            facts=[
                ("suite", str(card.suite.path)),
                ("engines", ", ".join(card.engines)),
                ("runs", f"{card.runs} ({card.cached} from the cache)"),
                ("wall time", f"{card.wall_time:.1f} s"),
            ],
        ),
        Section(
            "Logs",
            tables=[
                Table(
                    ["trial", "controller", "engine", "logs"],
                    [
                        [r.trial, r.controller, r.engine, " ".join(str(p) for p in r.logs)]
                        for r in card.rows
                    ],
                )
            ],
        ),
    ]
    return Page(
        f"Scorecard: {card.suite.spec.name}",
        intro=[card.suite.spec.description] if card.suite.spec.description else [],
        sections=sections,
    )


METRICS_TEXT = (
    "From each run's `/metrics` (an ensemble: the median of its members that "
    "completed, of all when none did; a push trial: the run of the largest push "
    "survived). CoM RMS error: RMS of |x_com - x_com^d|; final posture error: "
    "|q_j - q_j^d| at the end; CoP margin: the smallest distance of a CoP inside its "
    "sole (negative: outside); time to settle: from the end of the last push until "
    "|x_com - x_com^d| stays within 5 mm (an ensemble: the median of all its members, "
    "one that did not settle ranking last, and how many settled)."
)


def _summary(card: Any) -> Table:
    """A row per trial, a column per controller (and engine): each cell the outcome."""
    cols = card.columns()
    return Table(
        ["trial", *(card.column_label(c, e) for c, e in cols)],
        [
            [t, *(Cell(card.row(t, c, e).outcome, _css(card.row(t, c, e))) for c, e in cols)]
            for t in card.suite.spec.trials
        ],
        caption="survived / fell / diverged per trial; a push trial: the largest push survived"
        " (force for its duration, and the impulse)",
    )


def _details(card: Any) -> Table:
    """The metrics table: a row per trial, controller and engine."""
    from balancectl.experiments.scorecard import DETAIL_HEADER, detail_cells

    return Table(
        DETAIL_HEADER,
        [
            [Cell(c, _css(r) if k == 3 else ("num" if k > 3 else "")) for k, c in enumerate(cells)]
            for r, cells in ((r, detail_cells(r)) for r in card.rows)
        ],
    )


def _trials(card: Any) -> Table:
    return Table(
        ["trial", "stance", "duration [s]", "runs", "what it tests"],
        [
            [
                name,
                t.stance,
                f"{t.duration:g}",
                "max-push search" if t.max_push else str(t.ensemble),
                t.description,
            ]
            for name, t in card.suite.spec.trials.items()
        ],
    )


def write_scorecard_page(card: Any, path: Path) -> Path:
    return write(scorecard_page(card), path)
