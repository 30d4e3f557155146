"""`efgcut report DIR`: figures, a Markdown report and a self-contained HTML page from a sweep.

Works for any sweep: every line in a figure joins cases that differ only in the quantity on its
x-axis (one line per combination of the other swept settings, named in the legend), and the
tables are sorted by every swept setting. The cutting forces that Kahwash, Shyha and Maheri state
in their paper (efgcut.data/paper_reported.csv) are marked where a rake and fibre angle match.
"""

from __future__ import annotations

import base64
import csv
import html
import io
import json
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from ..errors import EfgcutError  # noqa: E402
from ..io.atomic import write_bytes_atomic, write_text_atomic  # noqa: E402
from .sweep import NESTED_RESULT_KEYS, RESULT_KEYS  # noqa: E402

if TYPE_CHECKING:
    from matplotlib.figure import Figure

SOURCE = (
    "Kahwash, Shyha and Maheri, Meshfree formulation for modelling of orthogonal cutting of composites, "
    "Composite Structures (2017), sec. 4.1: the cutting forces stated in the text"
)

#: Columns of results.csv that are results or bookkeeping, never swept settings.
NOT_SETTINGS = {"case_id", "status", "error", *RESULT_KEYS, *NESTED_RESULT_KEYS}
TEXT_SETTINGS = {
    "weight",
    "support",
    "integration",
    "step_face",
    "supports",
    "linear_solver",
    "failure_model",
    "criterion",
}
#: How a setting reads in legends and table cells.
SHORT_NAMES = {"rake_deg": "rake", "fibre_angle_deg": "θ", "d_max": "d_max"}


def paper_reference() -> dict[tuple[float, float], float]:
    """{(rake_deg, theta_deg): Fc in N/mm} for the cutting forces the paper states in its text."""
    text = resources.files("efgcut.data").joinpath("paper_reported.csv").read_text()
    out = {}
    for row in csv.DictReader(io.StringIO(text)):
        if row["quantity"] == "cutting_force" and row["theta_deg"]:
            out[(float(row["rake_deg"]), float(row["theta_deg"]))] = float(row["value"])
    return out


#: The earlier name of paper_reference, kept for scripts that import it.
seed_reference = paper_reference


def read_results(folder: Path) -> list[dict]:
    """The rows of FOLDER/results.csv, numbers as floats and empty cells as None."""
    path = Path(folder) / "results.csv"
    if not path.exists():
        raise EfgcutError(f"{folder} holds no results.csv: run `efgcut sweep --out {folder}` first")
    with open(path) as fh:
        rows = list(csv.DictReader(fh))
    for r in rows:
        for k, v in r.items():
            if k == "stop_reason":  # text, or None where there is none (an older run)
                r[k] = v if v not in ("", "None") else None
                continue
            if k in ("case_id", "status", "error") or k in TEXT_SETTINGS:
                continue
            try:
                r[k] = float(v) if v not in ("", "None") else None
            except ValueError:
                pass
    return rows


def _png(fig) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=120, bbox_inches="tight")
    plt.close(fig)
    return buf.getvalue()


def _done(rows):
    return [r for r in rows if r["status"] == "done" and r.get("cutting_force") is not None]


def _value(r, key, default):
    v = r.get(key)
    return default if v in (None, "") else v


def _order(value):
    """Sort key that orders numbers numerically, then text, then missing values, without comparing
    a number with a string."""
    if value is None:
        return (2, 0.0, "")
    if isinstance(value, (int, float)):
        return (0, float(value), "")
    return (1, 0.0, str(value))


def _cell(key, value) -> str:
    text = f"{value:g}" if isinstance(value, float) else str(value)
    return f"{key}={text}"


def _label(key, value) -> str:
    name = SHORT_NAMES.get(key, key)
    text = f"{value:g}" if isinstance(value, float) else str(value)
    return f"{name} {text}°" if key in ("rake_deg", "fibre_angle_deg") else f"{name}={text}"


def swept_axes(rows, axes=None) -> list[str]:
    """The settings that vary over rows, in the sweep's own order when axes (from sweep.json) is
    given, else in column order. An axis with one value only does not split anything."""
    candidates = list(axes) if axes else [k for k in (rows[0] if rows else {}) if k not in NOT_SETTINGS]
    return [k for k in candidates if len({r.get(k) for r in rows}) > 1]


def _groups(rows, keys):
    """[(values, rows)] for each combination of the keys' values, combinations in sorted order."""
    out: dict[tuple, list] = {}
    for r in rows:
        out.setdefault(tuple(r.get(k) for k in keys), []).append(r)
    return sorted(out.items(), key=lambda item: [_order(v) for v in item[0]])


def _rake(r):
    return _value(r, "rake_deg", 5.0)


def _theta(r):
    return _value(r, "fibre_angle_deg", 45.0)


def _with_defaults(rows, base=None):
    """Rows with rake and fibre angle filled in where the sweep did not vary them: from the
    sweep's base settings, else the defaults of CuttingCase."""
    from ..cutting.config import CuttingCase

    base = base or {}
    fields = CuttingCase.model_fields
    filled = []
    for r in rows:
        r = dict(r)
        for key in ("rake_deg", "fibre_angle_deg"):
            if r.get(key) in (None, ""):
                r[key] = float(base.get(key, fields[key].default))
        filled.append(r)
    return filled


def _per_rake(rows, ref, others, draw, ylabel: str, title: str) -> Figure:
    """One panel per rake angle with the paper's stated cutting forces as stars; in each,
    draw(ax, th, sel, tag, colour) once per combination of the other swept settings (others;
    inferred from rows when None), with its cases sorted by fibre angle."""
    rows = _with_defaults(rows)
    if others is None:
        others = [k for k in swept_axes(rows) if k not in ("rake_deg", "fibre_angle_deg")]
    rakes = sorted({_rake(r) for r in rows})
    fig, axes = plt.subplots(1, len(rakes), figsize=(4.2 * len(rakes), 3.6), squeeze=False, sharey=True)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for ax, rake in zip(axes[0], rakes):
        groups = _groups([r for r in rows if _rake(r) == rake], others)
        for i, (values, sel) in enumerate(groups):
            sel = sorted(sel, key=_theta)
            tag = ", ".join(_label(k, v) for k, v in zip(others, values))
            draw(ax, [_theta(r) for r in sel], sel, tag, colours[i % len(colours)])
        pts = sorted((t, v) for (rk, t), v in ref.items() if rk == rake)
        if pts:
            ax.plot(*zip(*pts), "k*", ms=11, label="paper's EFG $F_c$ (text)")
        ax.set_title(f"rake {rake:g}°")
        ax.set_xlabel("fibre angle θ (deg)")
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel(ylabel)
    axes[0][-1].legend(fontsize=7)
    fig.suptitle(title, fontsize=7)
    return fig


def forces_plot(rows, ref, others=None) -> Figure:
    """Peak Fc and Ft against fibre angle, one panel per rake angle, one pair of lines per
    combination of the other swept settings (others; inferred from rows when None), with the
    paper's stated cutting forces as stars."""

    def draw(ax, th, sel, tag, colour):
        ax.plot(
            th,
            [r["peak_cutting_force"] for r in sel],
            "-o",
            color=colour,
            label=f"$F_c$ {tag}" if tag else "efgcut $F_c$ (peak)",
        )
        ax.plot(
            th,
            [r["peak_thrust_force"] for r in sel],
            "--s",
            color=colour,
            ms=4,
            label=f"$F_t$ {tag}" if tag else "efgcut $F_t$ (peak)",
        )

    return _per_rake(rows, ref, others, draw, "peak force (N/mm)", f"Stars: {SOURCE}")


def forces_figure(rows, ref, others=None) -> bytes:
    """forces_plot as PNG bytes."""
    return _png(forces_plot(rows, ref, others))


def has_mean_forces(rows) -> bool:
    """Whether any case cut on past its first chip: a mean cutting force after it (a single-chip
    sweep, or one from before consecutive chips, has none)."""
    return any(r.get("mean_cutting_force") is not None for r in rows)


def _number(r, key) -> float:
    v = r.get(key)
    return float("nan") if v in (None, "") else float(v)


def steady_plot(rows, ref, others=None) -> Figure:
    """Mean Fc and Ft after the first chip against fibre angle, one panel per rake angle, beside
    the first chip's peak Fc and Ft (fainter) and the paper's stated cutting forces as stars; one
    colour per combination of the other swept settings (others; inferred from rows when None). A
    case that cut a single chip has no mean: a gap in its line."""

    def draw(ax, th, sel, tag, colour):
        tag = f" {tag}" if tag else ""
        for key, fmt, name, extra in (
            ("mean_cutting_force", "-o", "mean $F_c$", {}),
            ("mean_thrust_force", "--s", "mean $F_t$", {"ms": 4}),
            ("peak_cutting_force", ":o", "first-chip peak $F_c$", {"alpha": 0.45, "mfc": "none"}),
            ("peak_thrust_force", ":s", "first-chip peak $F_t$", {"alpha": 0.45, "mfc": "none", "ms": 4}),
        ):
            ax.plot(th, [_number(r, key) for r in sel], fmt, color=colour, label=f"{name}{tag}", **extra)

    return _per_rake(
        rows, ref, others, draw, "force (N/mm)", f"Mean over the cut after the first chip. Stars: {SOURCE}"
    )


def steady_figure(rows, ref, others=None) -> bytes:
    """steady_plot as PNG bytes."""
    return _png(steady_plot(rows, ref, others))


def sensitivity_plot(rows, key, label, others=None) -> Figure:
    """Peak Fc (top) and Ft (bottom) against fibre angle per rake: a colour per value of key, and
    a line style per combination of the other swept settings (others; inferred when None), so
    that no line joins cases that differ in anything but the fibre angle."""
    rows = _with_defaults(rows)
    if others is None:
        others = [k for k in swept_axes(rows) if k not in ("rake_deg", "fibre_angle_deg", key)]
    rakes = sorted({_rake(r) for r in rows})
    values = sorted({r.get(key) for r in rows if r.get(key) is not None}, key=_order)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    styles = ["-o", "--s", ":^", "-.v", "-D", "--x"]
    fig, axes = plt.subplots(2, len(rakes), figsize=(4.2 * len(rakes), 6.0), squeeze=False, sharex=True)
    for j, rake in enumerate(rakes):
        for i, v in enumerate(values):
            at_value = [r for r in rows if _rake(r) == rake and r.get(key) == v]
            for s, (rest, sel) in enumerate(_groups(at_value, others)):
                sel = sorted(sel, key=_theta)
                th = [_theta(r) for r in sel]
                tag = ", ".join([_label(label, v)] + [_label(k, x) for k, x in zip(others, rest)])
                style = dict(color=colours[i % len(colours)])
                fmt = styles[s % len(styles)]
                axes[0][j].plot(th, [r["peak_cutting_force"] for r in sel], fmt, label=tag, **style)
                axes[1][j].plot(th, [r["peak_thrust_force"] for r in sel], fmt, label=tag, **style)
        axes[0][j].set_title(f"rake {rake:g}°")
        axes[1][j].set_xlabel("fibre angle θ (deg)")
    axes[0][0].set_ylabel("peak $F_c$ (N/mm)")
    axes[1][0].set_ylabel("peak $F_t$ (N/mm)")
    for ax in axes.ravel():
        ax.grid(alpha=0.3)
    axes[0][-1].legend(fontsize=7)
    return fig


def sensitivity_figure(rows, key, label, others=None) -> bytes:
    """sensitivity_plot as PNG bytes."""
    return _png(sensitivity_plot(rows, key, label, others))


def convergence_plot(rows, others=None) -> Figure:
    """Peak Fc against the number of nodes, one line per combination of the other swept settings
    (fibre angle, rake, ...; others, inferred when None)."""
    rows = _with_defaults(rows)
    if others is None:
        others = [k for k in swept_axes(rows) if k not in ("nodes", "n_nodes")]
    fig, ax = plt.subplots(figsize=(5.5, 3.8))
    for values, sel in _groups(rows, others):
        sel = sorted(sel, key=lambda r: r["n_nodes"])
        tag = ", ".join(_label(k, v) for k, v in zip(others, values))
        ax.plot([r["n_nodes"] for r in sel], [r["peak_cutting_force"] for r in sel], "-o", label=tag or "efgcut")
    ax.set_xscale("log")
    ax.set_xlabel("nodes")
    ax.set_ylabel("peak $F_c$ (N/mm)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    return fig


def convergence_figure(rows, others=None) -> bytes:
    """convergence_plot as PNG bytes."""
    return _png(convergence_plot(rows, others))


def _fixed(value, digits=2) -> str:
    return "" if value is None else f"{value:.{digits}f}"


def tables(rows, ref, axes=("d_max", "weight", "nodes"), steady=False) -> list[tuple[float, list[list[str]]]]:
    """Per rake (ascending): one line per case, sorted by fibre angle and then by every other axis
    in the sweep's order; 'case' lists the values of those other axes.

    Columns: theta, case, peak Fc, peak Ft, Fc at chip, Ft at chip (N/mm), the paper's stated Fc
    where it gives one, and the peak Fc's difference from it in %. With steady, five more
    (STEADY_HEAD): chips cut, mean Fc, mean Ft, RMS Fc and RMS Ft after the first chip (empty for
    a case that cut one chip)."""
    rows = _with_defaults(rows)
    axes = [a for a in axes if a not in ("rake_deg", "fibre_angle_deg")]
    out = []
    for rake in sorted({_rake(r) for r in rows}):
        lines = []
        sel = sorted(
            [r for r in rows if _rake(r) == rake],
            key=lambda r: [_order(_theta(r))] + [_order(r.get(k)) for k in axes] + [_order(r["case_id"])],
        )
        for r in sel:
            t = _theta(r)
            fc = r["peak_cutting_force"]
            reference = ref.get((rake, t))
            diff = f"{100.0 * (fc - reference) / reference:+.1f}" if reference else ""
            extra = " ".join(_cell(k, r[k]) for k in axes if k in r and r[k] is not None)
            lines.append(
                [
                    f"{t:g}",
                    extra,
                    f"{fc:.2f}",
                    f"{r['peak_thrust_force']:.2f}",
                    f"{r['cutting_force']:.2f}",
                    f"{r['thrust_force']:.2f}",
                    f"{reference:g}" if reference else "",
                    diff,
                ]
            )
            if steady:
                chips = r.get("n_chips")
                lines[-1] += [f"{chips:g}" if chips is not None else ""] + [_fixed(r.get(k)) for k in STEADY_KEYS]
        out.append((rake, lines))
    return out


HEAD = ["theta (deg)", "case", "peak Fc", "peak Ft", "Fc at chip", "Ft at chip", "paper's Fc", "diff %"]
#: The columns tables adds for a sweep with mean forces, and the results they show.
STEADY_HEAD = ["chips", "mean Fc", "mean Ft", "RMS Fc", "RMS Ft"]
STEADY_KEYS = ("mean_cutting_force", "mean_thrust_force", "rms_cutting_force", "rms_thrust_force")


def build_report(folder: Path) -> dict:
    """Write FOLDER/report/: forces.png, steady_forces.png when the cases cut consecutive chips
    (has_mean_forces), sensitivity and node-convergence figures for whichever of d_max, weight and
    nodes the sweep varies, report.md and a self-contained report.html.
    Returns {'figures': names, 'tables': tables(...) in HEAD's columns, 'report_tables' and
    'columns': the tables of report.md (with STEADY_HEAD's columns when there are mean forces) and
    their head, 'folder': the report folder}."""
    folder = Path(folder)
    rows = read_results(folder)
    meta_path = folder / "sweep.json"
    definition = json.loads(meta_path.read_text())["definition"] if meta_path.exists() else {}
    done = _with_defaults(_done(rows), definition.get("base"))
    if not done:
        raise EfgcutError(f"{folder}: no finished case to report on ({len(rows)} cases, none done)")
    ref = paper_reference()
    swept = swept_axes(done, list(definition.get("axes", [])) or None)
    beside_theta = [k for k in swept if k not in ("rake_deg", "fibre_angle_deg")]
    figures = {"forces.png": forces_figure(done, ref, beside_theta)}
    steady = has_mean_forces(done)
    if steady:
        figures["steady_forces.png"] = steady_figure(done, ref, beside_theta)
    for key, name in (("d_max", "sensitivity_dmax.png"), ("weight", "sensitivity_weight.png")):
        if key in swept:
            figures[name] = sensitivity_figure(done, key, key, [k for k in beside_theta if k != key])
    if "nodes" in swept:
        figures["convergence_nodes.png"] = convergence_figure(done, [k for k in swept if k != "nodes"])
    report_dir = folder / "report"
    for name, data in figures.items():
        write_bytes_atomic(report_dir / name, data)
    tabs = tables(done, ref, swept)
    # report.md and report.html show the mean forces too; "tables" stays in HEAD's columns
    wide, head = (tables(done, ref, swept, steady=True), HEAD + STEADY_HEAD) if steady else (tabs, HEAD)
    failed = [r for r in rows if r["status"] == "failed"]
    md = [
        f"# efgcut sweep report: {folder.name}",
        "",
        f"{len(done)} cases done, {len(failed)} failed, {len(rows) - len(done) - len(failed)} pending. "
        "Forces in N/mm per unit width; Fc along +x and Ft along -y on the workpiece; 'peak' is the maximum "
        "over the run, 'at chip' the value when the first chip completed."
        + (
            " The cases cut consecutive chips: 'peak' is the first chip's (up to its completion), 'mean' and "
            "'RMS' are over the cut after the first chip, weighted by the advance (none for a case that cut one)."
            if steady
            else ""
        ),
        "",
        f"Reference values: {SOURCE}.",
        "",
        f"Swept settings: {', '.join(swept) if swept else 'none'}. Each line in a figure joins cases that differ "
        "only in the quantity on its x-axis; the tables are sorted by every swept setting.",
        "",
    ]
    for name in figures:
        md += [f"![{name}]({name})", ""]
    for rake, lines in wide:
        md += [f"## Rake {rake:g} deg", "", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        md += ["| " + " | ".join(line) + " |" for line in lines]
        md.append("")
    if failed:
        md += ["## Failed cases", ""] + [f"- `{r['case_id']}`: {r['error']}" for r in failed] + [""]
    write_text_atomic(report_dir / "report.md", "\n".join(md))
    page = [
        "<!doctype html><html><head><meta charset='utf-8'><title>efgcut report</title>",
        "<style>body{font-family:sans-serif;max-width:1100px;margin:auto}table{border-collapse:collapse}"
        "td,th{border:1px solid #bbb;padding:3px 8px;text-align:right}</style></head><body>",
        f"<h1>efgcut sweep report: {html.escape(folder.name)}</h1>",
        f"<p>{html.escape(md[2])}</p>",
        f"<p>Reference values: {html.escape(SOURCE)}.</p>",
        f"<p>{html.escape(md[6])}</p>",
    ]
    for name, data in figures.items():
        page.append(f"<p><img alt='{name}' src='data:image/png;base64,{base64.b64encode(data).decode()}'></p>")
    for rake, lines in wide:
        page.append(f"<h2>Rake {rake:g} deg</h2><table><tr>" + "".join(f"<th>{h}</th>" for h in head) + "</tr>")
        page += ["<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in line) + "</tr>" for line in lines]
        page.append("</table>")
    if failed:
        items = "".join(f"<li>{html.escape(r['case_id'])}: {html.escape(r['error'])}</li>" for r in failed)
        page.append(f"<h2>Failed cases</h2><ul>{items}</ul>")
    page.append("</body></html>")
    write_text_atomic(report_dir / "report.html", "\n".join(page))
    return {
        "figures": list(figures),
        "tables": tabs,
        "report_tables": wide,
        "columns": head,
        "folder": str(report_dir),
    }
