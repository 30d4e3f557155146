"""The report's prediction errors: each measured point against the finished cases that are its
case (every setting the point gives has the case's value), per point and per source (mean
absolute and worst relative error)."""

from __future__ import annotations

from ..measured import MeasuredPoint, error_summary, matches, relative_error
from .rows import NOT_SETTINGS, groups, order_key

#: The columns of the per-point table.
ERROR_HEAD = [
    "source",
    "measured case",
    "sweep case",
    "Fc measured",
    "peak Fc predicted",
    "error %",
    "Ft measured",
    "peak Ft predicted",
    "error %",
]
#: The columns of the per-source summary.
SUMMARY_HEAD = ["source", "sweep case", "points", "mean absolute error of Fc %", "worst error of Fc %"]


def row_settings(row: dict, base: dict | None) -> dict:
    """The settings of a results.csv row: the defaults, the sweep's base, then the row's swept values."""
    from ...cutting.config import CuttingCase

    settings = {name: f.default for name, f in CuttingCase.model_fields.items()}
    settings.update(base or {})
    settings.update({k: v for k, v in row.items() if k in CuttingCase.model_fields and v is not None})
    return settings


def point_settings(point: MeasuredPoint, base: dict | None) -> dict:
    """The complete settings of a point's case on the sweep's base."""
    from ...cutting.config import CuttingCase

    settings = {name: f.default for name, f in CuttingCase.model_fields.items()}
    return {**settings, **(base or {}), **point.settings}


def _pct(value) -> str:
    return "" if value is None else f"{100 * value:+.1f}"


def _num(value) -> str:
    return "" if value is None else f"{value:.2f}"


def _others(row: dict, swept: list[str], point: MeasuredPoint) -> str:
    """The sweep case's swept values that the point does not give (what tells two matches apart)."""
    keys = [k for k in swept if k not in point.settings and k not in NOT_SETTINGS]
    return " ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in ((k, row.get(k)) for k in keys))


def prediction_errors(
    done: list[dict], points: list[MeasuredPoint], swept: list[str], base: dict | None, extra=()
) -> dict:
    """{'lines': the per-point table (ERROR_HEAD), 'summary': per source and sweep case
    (SUMMARY_HEAD), 'records': one dict per match, 'unmatched': the points no case matches}; the
    extra points (the paper's) are there only where a case matches them."""
    settings = [(r, row_settings(r, base)) for r in done]
    records, unmatched = [], []
    for point in [*points, *extra]:
        found = [r for r, s in settings if matches(point, s)]
        if not found and point not in extra:
            unmatched.append(point)
        for r in found:
            records.append(
                {
                    "point": point,
                    "case": _others(r, swept, point),
                    "predicted_Fc": r.get("peak_cutting_force"),
                    "predicted_Ft": r.get("peak_thrust_force"),
                    "error_Fc": relative_error(r.get("peak_cutting_force"), point.fc),
                    "error_Ft": relative_error(r.get("peak_thrust_force"), point.ft),
                }
            )
    lines = [
        [
            rec["point"].source,
            rec["point"].label(),
            rec["case"],
            _num(rec["point"].fc),
            _num(rec["predicted_Fc"]),
            _pct(rec["error_Fc"]),
            _num(rec["point"].ft),
            _num(rec["predicted_Ft"]),
            _pct(rec["error_Ft"]),
        ]
        for rec in records
    ]
    lines += [
        [p.source, p.label(), "no finished case of the sweep", _num(p.fc), "", "", _num(p.ft), "", ""]
        for p in unmatched
    ]
    summary = []
    for (source, case), sel in groups(
        [{"source": rec["point"].source, "case": rec["case"], "rec": rec} for rec in records], ["source", "case"]
    ):
        s = error_summary([x["rec"]["error_Fc"] for x in sel])
        summary.append(
            [source, case, str(s["n"]), "" if s["mean_abs"] is None else f"{100 * s['mean_abs']:.1f}", _pct(s["worst"])]
        )
    summary.sort(key=lambda line: [order_key(line[0]), order_key(line[1])])
    return {"lines": lines, "summary": summary, "records": records, "unmatched": unmatched}
