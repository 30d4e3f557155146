"""`efgcut calibrate`: settings fitted to measured forces, with residuals and leave-one-out errors."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.markup import escape
from rich.table import Table

from ..errors import EfgcutError
from .options import check_jobs, out_path, with_case_options
from .output import console, on_interrupt, say


@with_case_options(as_list=False)
def calibrate(
    case_options: dict,
    measured: Path = typer.Option(..., "--measured", help="CSV of measured forces (format: docs/calibration.md)."),
    parameter: list[str] = typer.Option(
        ..., "--parameter", help="The numeric setting to fit, e.g. failure_length_mm (repeat once to fit two)."
    ),
    bounds: list[str] | None = typer.Option(
        None, "--bounds", help="A,B: the range to search, one per --parameter (default 1/3 to 3 x the case's value)."
    ),
    set_: list[str] | None = typer.Option(None, "--set", help="Any setting of the base case as KEY=VALUE."),
    config: Path | None = typer.Option(None, "--config", help="TOML file with the base case's settings."),
    out: str | None = typer.Option(
        None, "--out", help="Calibration folder (default ./calibrations/<parameter>-<hash>; the same command resumes)."
    ),
    jobs: int | None = typer.Option(None, "--jobs", help="Local worker processes (default: the number of cores)."),
    scheduler: str | None = typer.Option(None, "--scheduler", help="Run the cases on a Dask cluster."),
    max_evaluations: int = typer.Option(40, "--max-evaluations", help="Most evaluations one fit may use."),
    tolerance: float = typer.Option(
        0.005, "--tolerance", help="Stop when the parameter is known to within this fraction of its bounds' width."
    ),
    loo: bool = typer.Option(True, "--loo/--no-loo", help="Also the leave-one-out prediction errors."),
) -> None:
    """Fit one or two settings to measured cutting forces (least squares on relative errors); print
    the fitted value, the residuals and the leave-one-out errors; write a case TOML with the fit."""
    from ..studies.calibration import calibrate as run_calibration
    from ..studies.calibration import default_folder, definition
    from ..studies.calibration import parameter as make_parameter
    from ..studies.measured import read_measured
    from .run import run_settings
    from .sweep import progress_bar

    check_jobs(jobs, "use e.g. --jobs 2, or leave it out")
    if not 0 < tolerance < 0.5:
        raise EfgcutError(f"option --tolerance {tolerance:g}: must be above 0 and below 0.5, e.g. 0.005")
    if max_evaluations < 2:
        raise EfgcutError(f"option --max-evaluations {max_evaluations}: must be at least 2")
    if len(parameter) > 2:
        raise EfgcutError(f"--parameter given {len(parameter)} times: efgcut fits one or two settings at once")
    if bounds and len(bounds) != len(parameter):
        raise EfgcutError(
            f"--bounds given {len(bounds)} times for {len(parameter)} --parameter: give one per parameter"
        )
    base, notes = run_settings(config, set_ or [], case_options)
    for note in notes:
        say(note)
    points = read_measured(measured, base)
    params = [
        make_parameter(p, _bounds(b) if bounds else None, base, points)
        for p, b in zip(parameter, bounds or [None] * len(parameter))
    ]
    if len({p.name for p in params}) != len(params):
        raise EfgcutError("--parameter names the same setting twice")
    folder = out_path(out) or default_folder(definition(base, params, points, tolerance))
    on_interrupt(f"The finished cases are kept in {folder}; repeat the same command to resume the calibration")
    with progress_bar("calibrate") as show:
        result = run_calibration(
            folder,
            base,
            points,
            params,
            jobs=jobs,
            scheduler=scheduler,
            max_evaluations=max_evaluations,
            tolerance=tolerance,
            loo=loo,
            on_progress=show,
            on_evaluation=_heard,
            on_held_out=_held_out,
        )
    _print(result, folder, loo)


def _heard(entry: dict) -> None:
    """One line per evaluation: the value and the RMS relative error of Fc."""
    values = ", ".join(f"{k} = {v:g}" for k, v in entry["values"].items())
    say(f"  {values}: RMS relative error of Fc {100 * entry['rms']:.2f} % over {entry['points']} point(s)")


def _held_out(row: dict) -> None:
    """One line per held-out point of the leave-one-out phase, as it is known."""
    values = ", ".join(f"{k} = {v:g}" for k, v in row["fitted"].items())
    say(
        f"  left out line {row['line']} ({_case(row['settings'])}): fitted to the others {values}; "
        f"predicted Fc {row['predicted_Fc']:.2f} against {row['measured_Fc']:g} N/mm ({_pct(row['error_Fc'])} %)"
    )


def _bounds(text: str) -> tuple[float, float]:
    parts = [t.strip() for t in str(text).split(",")]
    try:
        lo, hi = (float(t) for t in parts)
    except ValueError:
        raise EfgcutError(f"--bounds {text!r}: expected two numbers A,B, e.g. --bounds 0.02,0.1") from None
    return lo, hi


def _pct(value) -> str:
    return "" if value is None else f"{100 * value:+.1f}"


def _num(value) -> str:
    return "" if value is None else f"{value:.2f}"


def _case(settings: dict) -> str:
    return ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in settings.items())


def _table(title: str, rows: list[dict], fitted: bool) -> Table:
    t = Table(title=title)
    for col in (
        "line",
        "case",
        "Fc measured",
        "Fc predicted",
        "error %",
        "Ft measured",
        "Ft predicted",
        "error %",
    ):
        t.add_column(col, justify="right")
    if fitted:
        t.add_column("fitted on the others")
    for r in rows:
        cells = [
            str(r["line"]),
            _case(r["settings"]),
            _num(r["measured_Fc"]),
            _num(r["predicted_Fc"]),
            _pct(r["error_Fc"]),
        ]
        cells += [_num(r["measured_Ft"]), _num(r["predicted_Ft"]), _pct(r["error_Ft"])]
        if fitted:
            cells.append(", ".join(f"{k} = {v:g}" for k, v in r["fitted"].items()))
        t.add_row(*(escape(c) for c in cells))
    return t


def _print(result: dict, folder: Path, loo: bool) -> None:
    fitted = ", ".join(f"{k} = {v:g}" for k, v in result["fitted"].items())
    fit = result["fit"]
    console.print(_table("residuals at the fitted value (N/mm)", result["residuals"], False))
    s = result["residual_summary"]
    say(
        f"fitted {fitted} ({fit['evaluations']} evaluations; {fit['message']}); residuals of Fc: mean absolute "
        f"{100 * s['mean_abs']:.1f} %, worst {100 * s['worst']:+.1f} %"
    )
    if "leave_one_out" in result:
        console.print(
            _table("leave-one-out: each point predicted by the fit to the others (N/mm)", result["leave_one_out"], True)
        )
        s = result["leave_one_out_summary"]
        say(
            f"leave-one-out prediction error of Fc: mean absolute {100 * s['mean_abs']:.1f} %, "
            f"worst {100 * s['worst']:+.1f} %"
        )
    elif loo:
        say("no leave-one-out errors: they need two measured points or more")
    say(
        f"wrote {folder / 'fitted.toml'} (efgcut run --config / efgcut sweep --config) and "
        f"{folder / 'calibration.json'}"
    )
