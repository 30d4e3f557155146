"""Figures of one run: forces against tool advance, and the damaged workpiece near the tool."""

from __future__ import annotations

import io
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..assembly.region import vector_operator  # noqa: E402
from .atomic import write_bytes_atomic  # noqa: E402
from .vtk import mode_code  # noqa: E402

MODE_LABELS = ["intact", "transverse", "in-plane shear", "longitudinal", "cutting-plane separation"]
MODE_COLOURS = ["#d9d9d9", "#fdae61", "#d7191c", "#2c7bb6", "#000000"]


def _save(fig, path: Path) -> None:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=130, bbox_inches="tight")
    plt.close(fig)
    write_bytes_atomic(path, buf.getvalue())


def forces_figure(result, path: Path) -> None:
    adv = [0.0] + [r["advance_mm"] for r in result.history]
    fc = [0.0] + [r["Fc_N_per_mm"] for r in result.history]
    ft = [0.0] + [r["Ft_N_per_mm"] for r in result.history]
    c = result.model.case
    fig, (ax, parts) = plt.subplots(2, 1, figsize=(6.4, 6.8), sharex=True, height_ratios=(3, 2))
    ax.plot(adv, fc, "-o", ms=2.5, label="cutting force $F_c$")
    ax.plot(adv, ft, "-s", ms=2.5, label="thrust force $F_t$")
    for k, chip in enumerate(result.chips):
        ax.axvline(chip.advance_mm, color="0.5", ls="--", lw=1, label="chip complete" if k == 0 else None)
    if result.steady:
        s = result.steady
        for key, colour in (("cutting", "C0"), ("thrust", "C1")):
            ax.hlines(s[f"mean_{key}_force"], s["from_mm"], s["to_mm"], colors=colour, linestyles=":", lw=1.5)
        ax.plot([], [], "k:", label="mean after the first chip")
    ax.set_ylabel("force per unit width (N/mm)")
    ax.set_title(f"rake {c.rake_deg:g}°, fibres {c.fibre_angle_deg:g}°, depth {c.depth_mm:g} mm")
    ax.grid(alpha=0.3)
    ax.legend()
    _parts_panel(parts, adv, result.history)
    _save(fig, path)


#: Colours of the tool parts in forces.png.
PART_COLOURS = {"rake": "C2", "edge": "C3", "flank": "C4"}


def _parts_panel(ax, adv: list[float], history: list[dict]) -> None:
    """Fc (solid) and Ft (dashed) by the part of the tool that carries them; a part that never
    touched the workpiece is left out."""
    for name, colour in PART_COLOURS.items():
        if not any(r.get(f"contacts_{name}", 0) for r in history):
            continue
        for symbol, style in (("Fc", "-"), ("Ft", "--")):
            values = [0.0] + [r[f"{symbol}_{name}_N_per_mm"] for r in history]
            ax.plot(adv, values, style, color=colour, lw=1, label=f"${symbol[0]}_{symbol[1]}$ {name}")
    ax.axhline(0.0, color="0.6", lw=0.8)
    ax.set_xlabel("tool advance (mm)")
    ax.set_ylabel("by tool part (N/mm)")
    ax.grid(alpha=0.3)
    if ax.lines[:-1]:
        ax.legend(ncols=3, fontsize="small")


def damage_figure(result, path: Path, magnify: float = 1.0) -> None:
    m, state = result.model, result.final
    region = m.region
    tip = np.array([m.workpiece.x_tip + state.advance, m.workpiece.y_cut])
    a = m.case.depth_mm
    box = (tip[0] - 3 * a, tip[0] + 6 * a, tip[1] - 2 * a, m.case.height_mm + a)
    sel = (region.points[:, 0] > box[0]) & (region.points[:, 0] < box[1]) & (region.points[:, 1] > box[2])
    if state.damage.removed is not None:
        sel &= ~state.damage.removed  # removed chips are gone
    u = (vector_operator(region.phi[sel]) @ state.u).reshape(-1, 2)
    p = region.points[sel] + magnify * u
    code = mode_code(state.modes[sel])
    fig, ax = plt.subplots(figsize=(7.0, 4.6))
    size = max(1.0, 4000.0 / max(1, sel.sum()))
    for k, (label, colour) in enumerate(zip(MODE_LABELS, MODE_COLOURS)):
        hit = code == k
        if hit.any():
            ax.scatter(p[hit, 0], p[hit, 1], s=size, c=colour, label=f"{label} ({int(hit.sum())})", linewidths=0)
    outline = m.tool.outline(state.advance, length=2.5 * a)
    ax.fill(np.r_[outline[:, 0], outline[0, 0]], np.r_[outline[:, 1], outline[0, 1]], color="#7f7f7f", alpha=0.5)
    ax.plot(outline[:, 0], outline[:, 1], "k-", lw=1.5, label="tool")
    ax.set_xlim(box[0], box[1])
    ax.set_ylim(box[2], box[3])
    ax.set_aspect("equal")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    status = "chip complete" if result.chip_complete else "no chip yet"
    if len(result.chips) > 1:
        status = f"{len(result.chips)} chips"
    ax.set_title(f"failure modes at advance {state.advance * 1000:.1f} µm ({status}), displacements x{magnify:g}")
    ax.legend(loc="lower right", fontsize=7, markerscale=3)
    _save(fig, path)
