"""`efgcut sweep` (many cases, in parallel, resumably) and `efgcut report` (its figures and tables)."""

from __future__ import annotations

import json
from contextlib import contextmanager
from pathlib import Path

import typer
from rich.markup import escape
from rich.table import Table

from ..errors import EfgcutError
from ..studies.grid import STUDIES
from .options import check_jobs, key_value, out_path, with_case_options
from .output import console, error, on_interrupt, say


@with_case_options(as_list=True)
def sweep(
    case_options: dict,
    set_: list[str] | None = typer.Option(None, "--set", help="Any other setting as KEY=V1,V2 (repeatable)."),
    study: str | None = typer.Option(None, "--study", help=f"A built-in study: {', '.join(STUDIES)}."),
    config: Path | None = typer.Option(
        None, "--config", help="TOML: base settings ([case] or flat) and a [sweep] table of lists."
    ),
    out: str | None = typer.Option(
        None, "--out", help="Results folder (default ./sweeps/<study>-<hash>; the same command resumes)."
    ),
    jobs: int | None = typer.Option(
        None, "--jobs", help="Local worker processes (default: the number of cores; at most 1024)."
    ),
    scheduler: str | None = typer.Option(None, "--scheduler", help="Run on a Dask cluster, e.g. tcp://HOST:8786."),
    max_cases: int = typer.Option(
        10_000, "--max-cases", help="Refuse a sweep of more cases than this (default 10000)."
    ),
    vtk: bool = typer.Option(False, "--vtk/--no-vtk", help="Write each case's ParaView collection (off: saves disk)."),
    retry_failed: bool = typer.Option(False, "--retry-failed", help="Run failed cases again."),
) -> None:
    """Run many cases (full factorial over the given lists), in parallel, resumably."""
    import hashlib

    from ..cutting.config import OPTION_NAMES, one_place
    from ..studies import build_sweep, run_sweep
    from ..studies.sweep import check_scheduler_address
    from ..studies.sweep.cluster import quiet_client_logs

    folder = out_path(out)
    given = [(name, text, f"--{OPTION_NAMES[name]} {text}") for name, text in case_options.items()]
    for item in set_ or []:
        given.append((*key_value(item, "KEY=V1,V2"), f"--set {item}"))
    axes_text = one_place(given)
    check_jobs(jobs, "use e.g. --jobs 2, or leave it out")
    if max_cases < 1:
        raise EfgcutError(f"option --max-cases {max_cases}: must be at least 1")
    if scheduler is not None:
        check_scheduler_address(scheduler)
        quiet_client_logs()
    definition = build_sweep(study, axes_text, config, max_cases=max_cases)
    for note in definition.notes:
        say(note)
    for swept, kept in definition.merged():
        say(f"note: {_settings_text(swept)} is the same case as {_settings_text(kept)}: it runs once")
    if folder is None:
        digest = hashlib.sha1(json.dumps(definition.definition(), sort_keys=True).encode()).hexdigest()[:8]
        folder = Path("sweeps") / f"{study or 'sweep'}-{digest}"
    with progress_bar() as show:
        rows = run_sweep(
            folder,
            definition,
            jobs=jobs,
            scheduler=scheduler,
            vtk=vtk,
            retry_failed=retry_failed,
            on_progress=show,
            on_note=say,
        )
    _print_outcome(rows, folder)


def _settings_text(settings: dict) -> str:
    return ", ".join(f"{k}={v}" for k, v in settings.items())


@contextmanager
def progress_bar(label: str = "sweep"):
    """The sweep's progress bar, as the on_progress callback of run_sweep (label: its name)."""
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    columns = [
        TextColumn(f"[bold]{label}"),
        BarColumn(),
        TextColumn("{task.fields[counts]}", markup=False),
        TimeElapsedColumn(),
        TextColumn("ETA"),
        TimeRemainingColumn(),
    ]
    with Progress(*columns) as bar:
        task = bar.add_task("sweep", total=None, counts="starting ...")

        def show(c: dict) -> None:
            bar.update(
                task,
                total=c["total"] - c["skipped"],
                completed=c["done"] + c["failed"] - c["skipped"],
                counts=f"{c['done']}/{c['total']} done, {c['running']} running, {c['failed']} failed",
            )

        yield show


def _print_outcome(rows: list[dict], folder: Path) -> None:
    n_done = sum(r["status"] == "done" for r in rows)
    n_failed = sum(r["status"] == "failed" for r in rows)
    say(f"{n_done} of {len(rows)} cases done, {n_failed} failed; results in {folder / 'results.csv'}")
    for r in rows:
        if r["status"] == "failed":
            console.print("  [red]failed[/] ", end="")
            say(f"{r['case_id']}: {r['error']}")
    if rows and n_failed == len(rows):
        error(
            "every case of the sweep failed (see the messages above). Fix the settings they name; "
            "--retry-failed runs them again"
        )
        raise typer.Exit(1)


def report(
    folder: Path = typer.Argument(..., help="A sweep's results folder."),
    measured: Path | None = typer.Option(
        None, "--measured", help="CSV of measured forces to draw and compare (format: docs/calibration.md)."
    ),
) -> None:
    """Figures, a Markdown report and a self-contained HTML page from a sweep folder; with
    --measured, the measured forces beside the predicted ones and a table of prediction errors."""
    from ..studies import build_report
    from ..studies.measured import read_measured
    from ..studies.sweep import check_results_file, read_sweep_file, rebuild_results

    on_interrupt(
        "The sweep's results are kept; its report/ folder may hold some of the new figures beside the old "
        "report (each file whole). Repeat the same command to write the report whole"
    )
    note = check_results_file(folder)
    points = None
    if measured is not None:
        base = read_sweep_file(folder)["definition"].get("base", {}) if (folder / "sweep.json").exists() else {}
        points = read_measured(measured, base)
    if note:
        say(note)
    # the cases as their folders hold them (a sweep killed after a case finished has no row of it
    # yet); a sweep running there now is reported as far as its rows go
    if not rebuild_results(folder) and (folder / "sweep.json").is_file():
        say(f"note: a sweep is running in {folder}: the report shows the cases it has finished so far")
    out = build_report(folder, points, measured.name if measured else "")
    say(f"wrote {len(out['figures'])} figure(s), report.md and report.html in {out['folder']}")
    for rake, lines in out["tables"]:
        t = Table(title=f"rake {rake:g} deg (N/mm)")
        for h in ("theta", "case", "peak Fc", "peak Ft", "Fc at chip", "Ft at chip", "paper's Fc", "diff %"):
            t.add_column(h, justify="right")
        for line in lines:
            t.add_row(*(escape(str(x)) for x in line))
        console.print(t)
    if out["errors"]:
        _print_errors(out["errors"])


def _print_errors(errors: dict) -> None:
    from ..studies.report import SUMMARY_HEAD

    t = Table(title="prediction errors of the peak cutting force by source (report.md has every point)")
    for h in SUMMARY_HEAD:
        t.add_column(h, justify="right")
    for line in errors["summary"]:
        t.add_row(*(escape(str(x)) for x in line))
    console.print(t)
    for p in errors["unmatched"]:
        say(f"note: no finished case of the sweep is the case of {p.source!r} {p.label()} (line {p.line})")
