"""The rows of a sweep's results.csv and the paper's stated forces, with the helpers that sort and
group them for the figures and tables."""

from __future__ import annotations

import csv
import io
from importlib import resources
from pathlib import Path

from ...cutting.results import CSV_COLUMNS
from ...errors import EfgcutError

SOURCE = (
    "Kahwash, Shyha and Maheri, Meshfree formulation for modelling of orthogonal cutting of composites, "
    "Composite Structures (2017), sec. 4.1: the cutting forces stated in the text"
)


#: Columns of results.csv that are results or bookkeeping, never swept settings.
NOT_SETTINGS = {"case_id", "status", "error", *CSV_COLUMNS}


TEXT_SETTINGS = {
    "material",
    "material_file",
    "weight",
    "support",
    "integration",
    "step_face",
    "supports",
    "linear_solver",
    "failure_model",
    "criterion",
}


def paper_reference() -> dict[tuple[float, float], float]:
    """{(rake_deg, theta_deg): Fc in N/mm} for the cutting forces the paper states in its text."""
    text = resources.files("efgcut.data").joinpath("paper_reported.csv").read_text()
    out = {}
    for row in csv.DictReader(io.StringIO(text)):
        if row["quantity"] == "cutting_force" and row["theta_deg"]:
            out[(float(row["rake_deg"]), float(row["theta_deg"]))] = float(row["value"])
    return out


def read_results(folder: Path) -> list[dict]:
    """The rows of FOLDER/results.csv, numbers as floats and empty cells as None."""
    path = Path(folder) / "results.csv"
    if not path.exists():
        raise EfgcutError(f"{folder} holds no results.csv: run `efgcut sweep --out {folder}` first")
    with open(path) as fh:
        rows = list(csv.DictReader(fh))
    for r in rows:
        for k, v in r.items():
            if k == "stop_reason":  # text, not a number
                r[k] = v if v not in ("", "None") else None
                continue
            if k in ("case_id", "status", "error") or k in TEXT_SETTINGS:
                continue
            try:
                r[k] = float(v) if v not in ("", "None") else None
            except ValueError:
                pass
    return rows


def done_rows(rows):
    return [r for r in rows if r["status"] == "done" and r.get("cutting_force") is not None]


def value_or(r, key, default):
    v = r.get(key)
    return default if v in (None, "") else v


def order_key(value):
    """Sort key that orders numbers numerically, then text, then missing values, without comparing
    a number with a string."""
    if value is None:
        return (2, 0.0, "")
    if isinstance(value, (int, float)):
        return (0, float(value), "")
    return (1, 0.0, str(value))


def swept_axes(rows, axes=None) -> list[str]:
    """The settings that vary over rows, in the sweep's own order when axes (from sweep.json) is
    given, else in column order. An axis with one value only does not split anything."""
    candidates = list(axes) if axes else [k for k in (rows[0] if rows else {}) if k not in NOT_SETTINGS]
    return [k for k in candidates if len({r.get(k) for r in rows}) > 1]


def groups(rows, keys):
    """[(values, rows)] for each combination of the keys' values, combinations in sorted order."""
    out: dict[tuple, list] = {}
    for r in rows:
        out.setdefault(tuple(r.get(k) for k in keys), []).append(r)
    return sorted(out.items(), key=lambda item: [order_key(v) for v in item[0]])


def rake_of(r):
    return value_or(r, "rake_deg", 5.0)


def theta_of(r):
    return value_or(r, "fibre_angle_deg", 45.0)


def with_defaults(rows, base=None):
    """Rows with rake and fibre angle filled in where the sweep did not vary them: from the
    sweep's base settings, else the defaults of CuttingCase."""
    from ...cutting.config import CuttingCase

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


def has_mean_forces(rows) -> bool:
    """Whether any case cut on past its first chip: a mean cutting force after it (a single-chip
    sweep has none)."""
    return any(r.get("mean_cutting_force") is not None for r in rows)


def number_or_nan(r, key) -> float:
    v = r.get(key)
    return float("nan") if v in (None, "") else float(v)
