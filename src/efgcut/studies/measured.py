"""Measured forces: the CSV format, its reader, and the prediction errors of a set of cases.

A measured-forces file is CSV (UTF-8, a header line, then one line per measurement; blank lines
and lines starting with `#` are skipped). Its columns:

    Fc_N_per_mm    the measured cutting force per unit width (N/mm), > 0 and at most 10,000
    Ft_N_per_mm    optional: the measured thrust force (N/mm), magnitude at most 10,000
    source         where the value comes from (author, year, figure or table), not empty
    any setting    by its name in CuttingCase or its command-line alias (rake, fibre-angle, theta,
                   depth, ...): the settings in which the measured case differs from the base
                   case; an empty cell means the base case's value

Every value is checked as a setting of the case it describes (range, combination with the other
settings), and a mistake is reported with the file, the line and the column.
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

from ..cutting.config import canonical_key, make_case, parse_setting
from ..cutting.config.toml_file import read_text
from ..errors import EfgcutError

FC_COLUMN = "Fc_N_per_mm"
FT_COLUMN = "Ft_N_per_mm"
SOURCE_COLUMN = "source"
#: The largest force magnitude (N/mm) a measured file may hold: beyond it the unit is wrong
#: (N instead of N/mm over a width of a few mm gives at most a few thousand).
MAX_FORCE = 10_000.0
#: The source the paper's stated forces are listed under.
PAPER_SOURCE = "Kahwash et al. 2017, stated in the text (paper's EFG)"


class MeasuredFileError(EfgcutError):
    """A measured-forces file cannot be used: names the file, the line, the column and the fix."""


@dataclass(frozen=True)
class MeasuredPoint:
    """One measurement: the settings in which its case differs from the base case (canonical
    names), the cutting force and, where measured, the thrust force (N/mm), its source, and the
    line of the file it comes from (0 for a point that comes from no file)."""

    settings: dict = field(hash=False)
    fc: float
    ft: float | None
    source: str
    line: int = 0

    def label(self) -> str:
        return ", ".join(f"{k}={_text(v)}" for k, v in self.settings.items())


def _text(value) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


def read_measured(path: Path, base: dict | None = None) -> list[MeasuredPoint]:
    """The points of a measured-forces file, each case validated on top of the base settings."""
    path = Path(path)
    lines = _lines(path)
    if not lines:
        raise MeasuredFileError(f"{path}: holds no header line. Fix: start it with e.g. rake,theta,{FC_COLUMN},source")
    (head_no, head), rows = lines[0], lines[1:]
    columns = _columns(path, head_no, head)
    points = [_point(path, number, columns, cells, base or {}) for number, cells in rows]
    if not points:
        raise MeasuredFileError(f"{path}: has a header but no measurement. Fix: add one line per measured case")
    return points


def _lines(path: Path) -> list[tuple[int, list[str]]]:
    """(line number, cells) of each line that is neither blank nor a comment."""
    text = read_text(path, "measured-forces file", "a CSV file", MeasuredFileError)
    out = []
    for number, line in enumerate(text.splitlines(), start=1):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        try:
            cells = next(csv.reader([line]))
        except csv.Error as err:
            raise MeasuredFileError(f"{path}, line {number}: does not parse as CSV ({err})") from None
        out.append((number, [c.strip() for c in cells]))
    return out


def _columns(path: Path, number: int, head: list[str]) -> list[str]:
    """The header's columns as canonical setting names or the force and source columns."""
    fixed = (FC_COLUMN, FT_COLUMN, SOURCE_COLUMN)
    out: list[str] = []
    for i, name in enumerate(head, start=1):
        where = f"{path}, line {number}, column {i} ({name!r})"
        if not name:
            raise MeasuredFileError(f"{where}: has no name. Fix: name every column, or remove the empty one")
        if name in fixed:
            key = name
        else:
            try:
                key = canonical_key(name)
            except EfgcutError:
                raise MeasuredFileError(
                    f"{where}: is not a setting of a case nor one of {', '.join(fixed)}. Fix: use the setting's "
                    "name as in docs/settings.md (e.g. rake_deg, fibre_angle_deg, depth_mm) or its option name "
                    "(rake, fibre-angle, depth)"
                ) from None
        if key in out:
            raise MeasuredFileError(
                f"{where}: names {key}, as column {out.index(key) + 1} does. Fix: keep one of the two columns"
            )
        out.append(key)
    for needed in (FC_COLUMN, SOURCE_COLUMN):
        if needed not in out:
            raise MeasuredFileError(
                f"{path}, line {number}: has no column {needed!r} (the header has {', '.join(head)}). "
                f"Fix: add it; the columns are the settings that differ, {FC_COLUMN}, optionally {FT_COLUMN}, "
                f"and {SOURCE_COLUMN}"
            )
    return out


def _force(where: str, text: str, column: str, required: bool) -> float | None:
    if not text:
        if required:
            raise MeasuredFileError(f"{where}: is empty. Fix: give the measured force in N/mm")
        return None
    try:
        value = float(text)
    except ValueError:
        raise MeasuredFileError(f"{where}: {text!r} is not a number. Fix: give the force in N/mm, e.g. 42.5") from None
    if not math.isfinite(value):
        raise MeasuredFileError(f"{where}: {text!r} is not a finite number. Fix: give the force in N/mm")
    low_ok = value > 0 if column == FC_COLUMN else True
    if not low_ok or abs(value) > MAX_FORCE:
        wanted = (
            f"> 0 and at most {MAX_FORCE:,.0f}" if column == FC_COLUMN else f"at most {MAX_FORCE:,.0f} in magnitude"
        )
        raise MeasuredFileError(
            f"{where}: {value:g} N/mm cannot be a {'cutting' if column == FC_COLUMN else 'thrust'} force per unit "
            f"width (it must be {wanted}). Fix: give the force in N/mm, per mm of cutting width"
        )
    return value


def _point(path: Path, number: int, columns: list[str], cells: list[str], base: dict) -> MeasuredPoint:
    if len(cells) != len(columns):
        raise MeasuredFileError(
            f"{path}, line {number}: has {len(cells)} fields, the header {len(columns)}. Fix: give one value per "
            "column (an empty cell keeps the base case's value of a setting)"
        )
    settings, values = {}, dict(zip(columns, cells))
    for i, (key, text) in enumerate(zip(columns, cells), start=1):
        if key in (FC_COLUMN, FT_COLUMN, SOURCE_COLUMN) or not text:
            continue
        try:
            settings[key] = parse_setting(key, text)[1]
        except EfgcutError as err:
            raise MeasuredFileError(f"{path}, line {number}, column {i} ({key}): {err}") from None
    where = f"{path}, line {number}, column {{}} ({{}})"
    fc = _force(where.format(columns.index(FC_COLUMN) + 1, FC_COLUMN), values[FC_COLUMN], FC_COLUMN, True)
    ft = None
    if FT_COLUMN in values:
        ft = _force(where.format(columns.index(FT_COLUMN) + 1, FT_COLUMN), values[FT_COLUMN], FT_COLUMN, False)
    if not values[SOURCE_COLUMN]:
        raise MeasuredFileError(
            f"{where.format(columns.index(SOURCE_COLUMN) + 1, SOURCE_COLUMN)}: is empty. Fix: say where the value "
            "comes from (author, year, figure or table)"
        )
    _check_case(path, number, columns, base, settings)
    return MeasuredPoint(settings=settings, fc=fc, ft=ft, source=values[SOURCE_COLUMN], line=number)


def _check_case(path: Path, number: int, columns: list[str], base: dict, settings: dict) -> None:
    """The case of one line, as a whole: every range and every combination of settings."""
    try:
        make_case(**{**base, **settings})
    except EfgcutError as err:
        key = getattr(err, "setting", None)
        column = f", column {columns.index(key) + 1} ({key})" if key in columns else ""
        note = "" if column else " (a setting of the base case, with this line's settings)"
        raise MeasuredFileError(f"{path}, line {number}{column}{note}: {err}") from None


def paper_points() -> list[MeasuredPoint]:
    """The cutting forces that Kahwash, Shyha and Maheri (2017) state in their text, as points."""
    text = resources.files("efgcut.data").joinpath("paper_reported.csv").read_text(encoding="utf-8")
    out = []
    for row in csv.DictReader(io.StringIO(text)):
        if row["quantity"] == "cutting_force" and row["theta_deg"]:
            settings = {"rake_deg": float(row["rake_deg"]), "fibre_angle_deg": float(row["theta_deg"])}
            out.append(MeasuredPoint(settings=settings, fc=float(row["value"]), ft=None, source=PAPER_SOURCE))
    return out


# --- prediction errors --------------------------------------------------------------------


def relative_error(predicted: float | None, measured: float | None) -> float | None:
    """(predicted - measured) / |measured|, None where either is missing or measured is 0."""
    if predicted is None or measured is None or measured == 0:
        return None
    return (predicted - measured) / abs(measured)


def matches(point: MeasuredPoint, settings: dict, tol: float = 1e-9) -> bool:
    """Whether a case with these (complete) settings is the point's case: every setting the point
    gives has the case's value."""
    for key, value in point.settings.items():
        other = settings.get(key)
        if isinstance(value, float) and isinstance(other, int | float):
            if abs(value - float(other)) > tol * max(1.0, abs(value)):
                return False
        elif _normal(value) != _normal(other):
            return False
    return True


def _normal(value):
    return list(value) if isinstance(value, tuple) else value


def error_summary(errors: list[float | None]) -> dict:
    """{'n', 'mean_abs', 'worst'} of relative errors (None ignored; worst keeps its sign)."""
    known = [e for e in errors if e is not None]
    if not known:
        return {"n": 0, "mean_abs": None, "worst": None}
    return {"n": len(known), "mean_abs": sum(abs(e) for e in known) / len(known), "worst": max(known, key=abs)}
