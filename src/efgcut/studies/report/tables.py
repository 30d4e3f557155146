"""The report's tables: one per rake angle, a line per case."""

from __future__ import annotations

from ...cutting.results import FIELDS, STEADY_KEYS
from .rows import order_key, rake_of, theta_of, with_defaults

#: The forces a table shows per case, in its columns' order (N/mm).
FORCE_KEYS = ("peak_cutting_force", "peak_thrust_force", "cutting_force", "thrust_force")
#: The columns of `tables`.
HEAD = ["theta (deg)", "case", *(FIELDS[k].label for k in FORCE_KEYS), "paper's Fc", "diff %"]


#: The columns `tables` adds for a sweep with mean forces (the results of STEADY_KEYS after the chips).
STEADY_HEAD = [FIELDS[k].label for k in ("n_chips", *STEADY_KEYS)]


def _cell(key, value) -> str:
    text = f"{value:g}" if isinstance(value, float) else str(value)
    return f"{key}={text}"


def _fixed(value, digits=2) -> str:
    return "" if value is None else f"{value:.{digits}f}"


def tables(rows, ref, axes=("d_max", "weight", "nodes"), steady=False) -> list[tuple[float, list[list[str]]]]:
    """Per rake (ascending): one line per case, sorted by fibre angle and then by every other axis
    in the sweep's order; 'case' lists the values of those other axes.

    Columns: theta, case, peak Fc, peak Ft, Fc at chip, Ft at chip (N/mm), the paper's stated Fc
    where it gives one, and the peak Fc's difference from it in %. With steady, five more
    (STEADY_HEAD): chips cut, mean Fc, mean Ft, RMS Fc and RMS Ft after the first chip (empty for
    a case that cut one chip)."""
    rows = with_defaults(rows)
    axes = [a for a in axes if a not in ("rake_deg", "fibre_angle_deg")]
    out = []
    for rake in sorted({rake_of(r) for r in rows}):
        lines = []
        sel = sorted(
            [r for r in rows if rake_of(r) == rake],
            key=lambda r: [order_key(theta_of(r))] + [order_key(r.get(k)) for k in axes] + [order_key(r["case_id"])],
        )
        for r in sel:
            t = theta_of(r)
            fc = r["peak_cutting_force"]
            reference = ref.get((rake, t))
            diff = f"{100.0 * (fc - reference) / reference:+.1f}" if reference else ""
            extra = " ".join(_cell(k, r[k]) for k in axes if k in r and r[k] is not None)
            lines.append(
                [
                    f"{t:g}",
                    extra,
                    *(f"{r[k]:.2f}" for k in FORCE_KEYS),
                    f"{reference:g}" if reference else "",
                    diff,
                ]
            )
            if steady:
                chips = r.get("n_chips")
                lines[-1] += [f"{chips:g}" if chips is not None else ""] + [_fixed(r.get(k)) for k in STEADY_KEYS]
        out.append((rake, lines))
    return out
