"""The report's figures: forces against fibre angle per rake (peak, and mean after the first chip),
their sensitivity to a setting, and node convergence. Every line joins cases that differ only in
the quantity on its x-axis."""

from __future__ import annotations

import io
from typing import TYPE_CHECKING

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from .rows import SOURCE, groups, number_or_nan, order_key, rake_of, swept_axes, theta_of, with_defaults  # noqa: E402

if TYPE_CHECKING:
    from matplotlib.figure import Figure

#: How a setting reads in legends.
SHORT_NAMES = {"rake_deg": "rake", "fibre_angle_deg": "θ", "d_max": "d_max"}


def legend_label(key, value) -> str:
    name = SHORT_NAMES.get(key, key)
    text = f"{value:g}" if isinstance(value, float) else str(value)
    return f"{name} {text}°" if key in ("rake_deg", "fibre_angle_deg") else f"{name}={text}"


def png(fig) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=120, bbox_inches="tight")
    plt.close(fig)
    return buf.getvalue()


#: Markers of the measured forces, one per source.
MEASURED_MARKERS = ("D", "^", "v", "P", "X", "h", "<", ">")


def _draw_measured(ax, rake: float, measured) -> None:
    """The measured cutting forces at this rake, a marker per source: measured holds
    (source, rake, theta, Fc) tuples."""
    sources = list(dict.fromkeys(m[0] for m in measured))
    for i, source in enumerate(sources):
        pts = sorted((t, fc) for src, rk, t, fc in measured if src == source and rk == rake)
        if pts:
            marker = MEASURED_MARKERS[i % len(MEASURED_MARKERS)]
            ax.plot(*zip(*pts), marker, color="0.2", mfc="none", ms=8, ls="none", label=f"measured $F_c$: {source}")


def _per_rake(rows, ref, others, draw, ylabel: str, title: str, measured=()) -> Figure:
    """One panel per rake angle with the paper's stated cutting forces as stars and the measured
    cutting forces (source, rake, theta, Fc) as open markers, one per source; in each,
    draw(ax, th, sel, tag, colour) once per combination of the other swept settings (others;
    inferred from rows when None), with its cases sorted by fibre angle."""
    rows = with_defaults(rows)
    if others is None:
        others = [k for k in swept_axes(rows) if k not in ("rake_deg", "fibre_angle_deg")]
    rakes = sorted({rake_of(r) for r in rows})
    fig, axes = plt.subplots(1, len(rakes), figsize=(4.2 * len(rakes), 3.6), squeeze=False, sharey=True)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for ax, rake in zip(axes[0], rakes):
        by_others = groups([r for r in rows if rake_of(r) == rake], others)
        for i, (values, sel) in enumerate(by_others):
            sel = sorted(sel, key=theta_of)
            tag = ", ".join(legend_label(k, v) for k, v in zip(others, values))
            draw(ax, [theta_of(r) for r in sel], sel, tag, colours[i % len(colours)])
        pts = sorted((t, v) for (rk, t), v in ref.items() if rk == rake)
        if pts:
            ax.plot(*zip(*pts), "k*", ms=11, label="paper's EFG $F_c$ (text)")
        _draw_measured(ax, rake, measured)
        ax.set_title(f"rake {rake:g}°")
        ax.set_xlabel("fibre angle θ (deg)")
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel(ylabel)
    # one legend for every panel's entries (a measured source may be drawn at one rake only)
    entries: dict = {}
    for ax in axes[0]:
        for handle, label in zip(*ax.get_legend_handles_labels()):
            entries.setdefault(label, handle)
    axes[0][-1].legend(list(entries.values()), list(entries), fontsize=7)
    fig.suptitle(title, fontsize=7)
    return fig


def forces_plot(rows, ref, others=None, measured=()) -> Figure:
    """Peak Fc and Ft against fibre angle, one panel per rake angle, one pair of lines per
    combination of the other swept settings (others; inferred from rows when None), with the
    paper's stated cutting forces as stars and measured ones ((source, rake, theta, Fc)) as open
    markers."""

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

    return _per_rake(rows, ref, others, draw, "peak force (N/mm)", f"Stars: {SOURCE}", measured)


def forces_figure(rows, ref, others=None, measured=()) -> bytes:
    """forces_plot as PNG bytes."""
    return png(forces_plot(rows, ref, others, measured))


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
            ax.plot(th, [number_or_nan(r, key) for r in sel], fmt, color=colour, label=f"{name}{tag}", **extra)

    return _per_rake(
        rows, ref, others, draw, "force (N/mm)", f"Mean over the cut after the first chip. Stars: {SOURCE}"
    )


def steady_figure(rows, ref, others=None) -> bytes:
    """steady_plot as PNG bytes."""
    return png(steady_plot(rows, ref, others))


def sensitivity_plot(rows, key, label, others=None) -> Figure:
    """Peak Fc (top) and Ft (bottom) against fibre angle per rake: a colour per value of key, and
    a line style per combination of the other swept settings (others; inferred when None), so
    that no line joins cases that differ in anything but the fibre angle."""
    rows = with_defaults(rows)
    if others is None:
        others = [k for k in swept_axes(rows) if k not in ("rake_deg", "fibre_angle_deg", key)]
    rakes = sorted({rake_of(r) for r in rows})
    values = sorted({r.get(key) for r in rows if r.get(key) is not None}, key=order_key)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    styles = ["-o", "--s", ":^", "-.v", "-D", "--x"]
    fig, axes = plt.subplots(2, len(rakes), figsize=(4.2 * len(rakes), 6.0), squeeze=False, sharex=True)
    for j, rake in enumerate(rakes):
        for i, v in enumerate(values):
            at_value = [r for r in rows if rake_of(r) == rake and r.get(key) == v]
            for s, (rest, sel) in enumerate(groups(at_value, others)):
                sel = sorted(sel, key=theta_of)
                th = [theta_of(r) for r in sel]
                tag = ", ".join([legend_label(label, v)] + [legend_label(k, x) for k, x in zip(others, rest)])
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
    return png(sensitivity_plot(rows, key, label, others))


def convergence_plot(rows, others=None) -> Figure:
    """Peak Fc against the number of nodes, one line per combination of the other swept settings
    (fibre angle, rake, ...; others, inferred when None)."""
    rows = with_defaults(rows)
    if others is None:
        others = [k for k in swept_axes(rows) if k not in ("nodes", "n_nodes")]
    fig, ax = plt.subplots(figsize=(5.5, 3.8))
    for values, sel in groups(rows, others):
        sel = sorted(sel, key=lambda r: r["n_nodes"])
        tag = ", ".join(legend_label(k, v) for k, v in zip(others, values))
        ax.plot([r["n_nodes"] for r in sel], [r["peak_cutting_force"] for r in sel], "-o", label=tag or "efgcut")
    ax.set_xscale("log")
    ax.set_xlabel("nodes")
    ax.set_ylabel("peak $F_c$ (N/mm)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    return fig


def convergence_figure(rows, others=None) -> bytes:
    """convergence_plot as PNG bytes."""
    return png(convergence_plot(rows, others))
