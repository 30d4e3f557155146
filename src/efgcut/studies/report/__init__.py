"""`efgcut report DIR`: figures, a Markdown report and a self-contained HTML page from a sweep.

Works for any sweep: every line in a figure joins cases that differ only in the quantity on its
x-axis (one line per combination of the other swept settings, named in the legend), and the
tables are sorted by every swept setting. The cutting forces that Kahwash, Shyha and Maheri state
in their paper (efgcut.data/paper_reported.csv) are marked where a rake and fibre angle match.

    rows      reading results.csv and the paper's forces; sorting and grouping the cases
    figures   the figures (matplotlib Figures, or PNG bytes)
    tables    the tables per rake
    errors    the prediction errors against measured forces (`efgcut report DIR --measured FILE`)
    render    report.md and report.html from the report's parts
"""

from __future__ import annotations

from pathlib import Path

from ...errors import EfgcutError
from ...io.atomic import write_bytes_atomic, write_text_atomic
from ..measured import MeasuredPoint, paper_points
from ..sweep.store import SWEEP_FILE, read_sweep_file
from .errors import ERROR_HEAD, SUMMARY_HEAD, point_settings, prediction_errors
from .figures import (
    convergence_figure,
    convergence_plot,
    forces_figure,
    forces_plot,
    sensitivity_figure,
    sensitivity_plot,
    steady_figure,
    steady_plot,
)
from .render import Report, Section, html_page, markdown
from .rows import SOURCE, done_rows, has_mean_forces, paper_reference, read_results, swept_axes, with_defaults
from .tables import HEAD, STEADY_HEAD, tables

__all__ = [
    "ERROR_HEAD",
    "SUMMARY_HEAD",
    "HEAD",
    "SOURCE",
    "STEADY_HEAD",
    "Report",
    "build_report",
    "convergence_figure",
    "convergence_plot",
    "forces_figure",
    "forces_plot",
    "has_mean_forces",
    "paper_reference",
    "prediction_errors",
    "read_results",
    "sensitivity_figure",
    "sensitivity_plot",
    "steady_figure",
    "steady_plot",
    "swept_axes",
    "tables",
]


def _figures(done: list[dict], ref: dict, swept: list[str], measured=()) -> dict[str, bytes]:
    """forces.png (with the measured forces, (source, rake, theta, Fc), where given),
    steady_forces.png when the cases cut consecutive chips, and sensitivity and node-convergence
    figures for whichever of d_max, weight and nodes the sweep varies."""
    beside_theta = [k for k in swept if k not in ("rake_deg", "fibre_angle_deg")]
    figures = {"forces.png": forces_figure(done, ref, beside_theta, measured)}
    if has_mean_forces(done):
        figures["steady_forces.png"] = steady_figure(done, ref, beside_theta)
    for key, name in (("d_max", "sensitivity_dmax.png"), ("weight", "sensitivity_weight.png")):
        if key in swept:
            figures[name] = sensitivity_figure(done, key, key, [k for k in beside_theta if k != key])
    if "nodes" in swept:
        figures["convergence_nodes.png"] = convergence_figure(done, [k for k in swept if k != "nodes"])
    return figures


def _paragraphs(rows: list[dict], done: list[dict], failed: list[dict], swept: list[str], steady: bool) -> list[str]:
    counts = (
        f"{len(done)} cases done, {len(failed)} failed, {len(rows) - len(done) - len(failed)} pending. "
        "Forces in N/mm per unit width; Fc along +x and Ft along -y on the workpiece; 'peak' is the maximum "
        "over the run, 'at chip' the value when the first chip completed."
    )
    if steady:
        counts += (
            " The cases cut consecutive chips: 'peak' is the first chip's (up to its completion), 'mean' and "
            "'RMS' are over the cut after the first chip, weighted by the advance (none for a case that cut one)."
        )
    return [
        counts,
        f"Reference values: {SOURCE}.",
        f"Swept settings: {', '.join(swept) if swept else 'none'}. Each line in a figure joins cases that differ "
        "only in the quantity on its x-axis; the tables are sorted by every swept setting.",
    ]


def _error_sections(errors: dict, file_name: str) -> list[Section]:
    text = (
        f"Each measured point ({file_name}, and the paper's stated forces as one more source) against the "
        "finished cases that are its case (every setting the point gives has the case's value; 'sweep case' "
        "names the case's other swept settings). Error = (predicted - measured) / measured, of the first "
        "chip's peak force."
    )
    return [
        Section("Prediction errors", text, ERROR_HEAD, errors["lines"]),
        Section(
            "Prediction errors by source",
            "Mean absolute and worst (largest in magnitude, with its sign) relative error of the cutting force.",
            SUMMARY_HEAD,
            errors["summary"],
        ),
    ]


def build_report(folder: Path, measured: list[MeasuredPoint] | None = None, measured_name: str = "") -> dict:
    """Write FOLDER/report/: the figures (see _figures), report.md and a self-contained report.html;
    with measured points, these drawn in forces.png and the prediction errors (with the paper's
    stated forces as one more source) as two more tables. Returns {'figures': names, 'tables':
    tables(...) in HEAD's columns, 'report_tables' and 'columns': the tables of report.md (with
    STEADY_HEAD's columns when there are mean forces) and their head, 'errors': prediction_errors(...)
    or None, 'folder': the report folder}."""
    folder = Path(folder)
    rows = read_results(folder)
    # a sweep's own folder: its definition, read as a resume reads it (a damaged one is named)
    definition = read_sweep_file(folder)["definition"] if (folder / SWEEP_FILE).exists() else {}
    done = with_defaults(done_rows(rows), definition.get("base"))
    if not done:
        raise EfgcutError(f"{folder}: no finished case to report on ({len(rows)} cases, none done)")
    ref = paper_reference()
    swept = swept_axes(done, list(definition.get("axes", [])) or None)
    base = definition.get("base")
    errors, drawn = None, ()
    if measured is not None:
        errors = prediction_errors(done, list(measured), swept, base, extra=paper_points())
        drawn = [(p.source, *_rake_theta(p, base), p.fc) for p in measured]
    figures = _figures(done, ref, swept, drawn)
    report_dir = folder / "report"
    for name, data in figures.items():
        write_bytes_atomic(report_dir / name, data)
    steady = has_mean_forces(done)
    tabs = tables(done, ref, swept)
    # report.md and report.html show the mean forces too; "tables" stays in HEAD's columns
    wide, head = (tables(done, ref, swept, steady=True), HEAD + STEADY_HEAD) if steady else (tabs, HEAD)
    failed = [r for r in rows if r["status"] == "failed"]
    report = Report(
        title=f"efgcut sweep report: {folder.name}",
        paragraphs=_paragraphs(rows, done, failed, swept, steady),
        figures=figures,
        tables=wide,
        columns=head,
        failed=[(r["case_id"], r["error"]) for r in failed],
        sections=_error_sections(errors, measured_name) if errors else [],
    )
    write_text_atomic(report_dir / "report.md", markdown(report))
    write_text_atomic(report_dir / "report.html", html_page(report))
    return {
        "figures": list(figures),
        "tables": tabs,
        "report_tables": wide,
        "columns": head,
        "errors": errors,
        "folder": str(report_dir),
    }


def _rake_theta(point: MeasuredPoint, base: dict | None) -> tuple[float, float]:
    s = point_settings(point, base)
    return float(s["rake_deg"]), float(s["fibre_angle_deg"])
