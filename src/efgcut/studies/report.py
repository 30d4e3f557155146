"""`efgcut report DIR`: figures, a Markdown report and a self-contained HTML page from a sweep."""

from __future__ import annotations

import base64
import csv
import html
import io
from importlib import resources
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..errors import EfgcutError  # noqa: E402
from ..io.atomic import write_bytes_atomic, write_text_atomic  # noqa: E402

SOURCE = "seed paper (Kahwash, Shyha, Maheri), sec. 4.1, values stated in the text"


def seed_reference() -> dict[tuple[float, float], float]:
    """{(rake, theta): Fc} for the cutting forces the seed states in its text."""
    text = resources.files("efgcut.data").joinpath("seed_reported.csv").read_text()
    out = {}
    for row in csv.DictReader(io.StringIO(text)):
        if row["quantity"] == "cutting_force" and row["theta_deg"]:
            out[(float(row["rake_deg"]), float(row["theta_deg"]))] = float(row["value"])
    return out


def read_results(folder: Path) -> list[dict]:
    path = Path(folder) / "results.csv"
    if not path.exists():
        raise EfgcutError(f"{folder} holds no results.csv: run `efgcut sweep --out {folder}` first")
    with open(path) as fh:
        rows = list(csv.DictReader(fh))
    for r in rows:
        for k, v in r.items():
            if k in ("case_id", "status", "error", "weight", "support", "integration", "step_face", "supports", "linear_solver"):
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


def forces_figure(rows, ref) -> bytes:
    rakes = sorted({_value(r, "rake_deg", 5.0) for r in rows})
    fig, axes = plt.subplots(1, len(rakes), figsize=(4.2 * len(rakes), 3.6), squeeze=False, sharey=True)
    for ax, rake in zip(axes[0], rakes):
        sel = sorted([r for r in rows if _value(r, "rake_deg", 5.0) == rake and r.get("fibre_angle_deg") is not None],
                     key=lambda r: r["fibre_angle_deg"])
        th = [r["fibre_angle_deg"] for r in sel]
        ax.plot(th, [r["peak_cutting_force"] for r in sel], "-o", label="efgcut $F_c$ (peak)")
        ax.plot(th, [r["peak_thrust_force"] for r in sel], "-s", label="efgcut $F_t$ (peak)")
        pts = [(t, v) for (rk, t), v in ref.items() if rk == rake]
        if pts:
            ax.plot(*zip(*pts), "k*", ms=11, label="seed EFG $F_c$ (text)")
        ax.set_title(f"rake {rake:g}°")
        ax.set_xlabel("fibre angle θ (deg)")
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("force (N/mm)")
    axes[0][-1].legend(fontsize=7)
    fig.suptitle(f"Reference markers: {SOURCE}", fontsize=8)
    return _png(fig)


def sensitivity_figure(rows, key, label) -> bytes:
    rakes = sorted({_value(r, "rake_deg", 5.0) for r in rows})
    values = sorted({r[key] for r in rows if r.get(key) is not None}, key=str)
    fig, axes = plt.subplots(2, len(rakes), figsize=(4.2 * len(rakes), 6.0), squeeze=False, sharex=True)
    for j, rake in enumerate(rakes):
        for v in values:
            sel = sorted([r for r in rows if _value(r, "rake_deg", 5.0) == rake and r.get(key) == v],
                         key=lambda r: _value(r, "fibre_angle_deg", 0.0))
            th = [_value(r, "fibre_angle_deg", 0.0) for r in sel]
            axes[0][j].plot(th, [r["peak_cutting_force"] for r in sel], "-o", label=f"{label} {v}")
            axes[1][j].plot(th, [r["peak_thrust_force"] for r in sel], "-s", label=f"{label} {v}")
        axes[0][j].set_title(f"rake {rake:g}°")
        axes[1][j].set_xlabel("fibre angle θ (deg)")
    axes[0][0].set_ylabel("$F_c$ (N/mm)")
    axes[1][0].set_ylabel("$F_t$ (N/mm)")
    for ax in axes.ravel():
        ax.grid(alpha=0.3)
    axes[0][-1].legend(fontsize=7)
    return _png(fig)


def convergence_figure(rows) -> bytes:
    thetas = sorted({_value(r, "fibre_angle_deg", 45.0) for r in rows})
    fig, ax = plt.subplots(figsize=(5.5, 3.8))
    for t in thetas:
        sel = sorted([r for r in rows if _value(r, "fibre_angle_deg", 45.0) == t], key=lambda r: r["n_nodes"])
        ax.plot([r["n_nodes"] for r in sel], [r["peak_cutting_force"] for r in sel], "-o", label=f"θ {t:g}°")
    ax.set_xscale("log")
    ax.set_xlabel("nodes")
    ax.set_ylabel("peak $F_c$ (N/mm)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    return _png(fig)


def tables(rows, ref, axes=("d_max", "weight", "nodes")) -> list[tuple[float, list[list[str]]]]:
    """Per rake: one line per case; 'case' lists the swept settings other than rake and theta."""
    axes = [a for a in axes if a not in ("rake_deg", "fibre_angle_deg")]
    out = []
    for rake in sorted({_value(r, "rake_deg", 5.0) for r in rows}):
        lines = []
        sel = sorted([r for r in rows if _value(r, "rake_deg", 5.0) == rake], key=lambda r: (_value(r, "fibre_angle_deg", 0.0), r["case_id"]))
        for r in sel:
            t = _value(r, "fibre_angle_deg", 45.0)
            fc = r["peak_cutting_force"]
            reference = ref.get((rake, t))
            diff = f"{100.0 * (fc - reference) / reference:+.1f}" if reference else ""
            extra = " ".join(f"{k}={r[k]:g}" if isinstance(r[k], float) else f"{k}={r[k]}"
                             for k in axes if k in r and r[k] is not None)
            lines.append([f"{t:g}", extra, f"{fc:.2f}", f"{r['peak_thrust_force']:.2f}",
                          f"{r['cutting_force']:.2f}", f"{r['thrust_force']:.2f}",
                          f"{reference:g}" if reference else "", diff])
        out.append((rake, lines))
    return out


HEAD = ["theta (deg)", "case", "peak Fc", "peak Ft", "Fc at chip", "Ft at chip", "seed Fc", "diff %"]


def build_report(folder: Path) -> dict:
    folder = Path(folder)
    rows = read_results(folder)
    done = _done(rows)
    if not done:
        raise EfgcutError(f"{folder}: no finished case to report on ({len(rows)} cases, none done)")
    ref = seed_reference()
    figures = {"forces.png": forces_figure(done, ref)}
    keys = set(done[0])
    if "d_max" in keys and len({r["d_max"] for r in done}) > 1:
        figures["sensitivity_dmax.png"] = sensitivity_figure(done, "d_max", "d_max")
    if "weight" in keys and len({r["weight"] for r in done}) > 1:
        figures["sensitivity_weight.png"] = sensitivity_figure(done, "weight", "weight")
    if "nodes" in keys and len({r["nodes"] for r in done}) > 1:
        figures["convergence_nodes.png"] = convergence_figure(done)
    report_dir = folder / "report"
    for name, data in figures.items():
        write_bytes_atomic(report_dir / name, data)
    import json

    axes = list(json.loads((folder / "sweep.json").read_text())["definition"]["axes"]) if (folder / "sweep.json").exists() else []
    tabs = tables(done, ref, axes)
    failed = [r for r in rows if r["status"] == "failed"]
    md = [f"# efgcut sweep report: {folder.name}", "",
          f"{len(done)} cases done, {len(failed)} failed, {len(rows) - len(done) - len(failed)} pending. "
          "Forces in N/mm per unit width; Fc along +x and Ft along -y on the workpiece; 'peak' is the maximum "
          "over the run, 'at chip' the value when the first chip completed.", "",
          f"Reference values: {SOURCE}.", ""]
    for name in figures:
        md += [f"![{name}]({name})", ""]
    for rake, lines in tabs:
        md += [f"## Rake {rake:g} deg", "", "| " + " | ".join(HEAD) + " |", "|" + "---|" * len(HEAD)]
        md += ["| " + " | ".join(line) + " |" for line in lines]
        md.append("")
    if failed:
        md += ["## Failed cases", ""] + [f"- `{r['case_id']}`: {r['error']}" for r in failed] + [""]
    write_text_atomic(report_dir / "report.md", "\n".join(md))
    page = ["<!doctype html><html><head><meta charset='utf-8'><title>efgcut report</title>",
            "<style>body{font-family:sans-serif;max-width:1100px;margin:auto}table{border-collapse:collapse}"
            "td,th{border:1px solid #bbb;padding:3px 8px;text-align:right}</style></head><body>",
            f"<h1>efgcut sweep report: {html.escape(folder.name)}</h1>", f"<p>{html.escape(md[2])}</p>",
            f"<p>Reference values: {html.escape(SOURCE)}.</p>"]
    for name, data in figures.items():
        page.append(f"<p><img alt='{name}' src='data:image/png;base64,{base64.b64encode(data).decode()}'></p>")
    for rake, lines in tabs:
        page.append(f"<h2>Rake {rake:g} deg</h2><table><tr>" + "".join(f"<th>{h}</th>" for h in HEAD) + "</tr>")
        page += ["<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in line) + "</tr>" for line in lines]
        page.append("</table>")
    if failed:
        page.append("<h2>Failed cases</h2><ul>" + "".join(f"<li>{html.escape(r['case_id'])}: {html.escape(r['error'])}</li>" for r in failed) + "</ul>")
    page.append("</body></html>")
    write_text_atomic(report_dir / "report.html", "\n".join(page))
    return {"figures": list(figures), "tables": tabs, "folder": str(report_dir)}
