"""`efgcut calibrate`: one or two settings fitted to measured cutting forces.

The fit minimises the sum of the squared relative errors of the predicted peak cutting force (the
first chip's, as `efgcut report` compares with the paper) over the measured points, with a bounded
scipy optimiser: `minimize_scalar(method="bounded")` (Brent's method) for one parameter, Powell's
method with bounds for two. The parameters are optimised scaled to [0, 1] over their bounds, and
every value the optimiser asks for is rounded to 4 significant digits (a whole number for a count),
so that evaluations repeat exactly and are found again in the cache.

Each evaluation runs the cases it needs at one parameter value as a sweep (`efgcut.studies.sweep`:
parallel, resumable) in a sub-folder of the calibration folder, `evaluations/<values>-<hash>/`.
A case already finished in any evaluation folder (found by its case id, which hashes every
setting) is read from there, not run again: a calibration that is repeated resumes where it
stopped, and the leave-one-out fits (each point predicted by a fit to all the others) reuse the
evaluations of the full fit and of one another.

The calibration folder holds `calibration.json` (its definition, then its results), `fitted.toml`
(the base case with the fitted values, which `efgcut run --config` and `efgcut sweep --config`
take), the evaluation folders and a `.lock` held while it runs.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from ..cutting.config import CuttingCase, canonical_key, make_case
from ..cutting.resources import check_resources
from ..cutting.results import csv_values
from ..errors import EfgcutError, FolderError
from ..io.atomic import is_temporary, write_json_atomic, write_text_atomic
from ..io.folder import LOCK_FILE, exclusive_lock
from .grid import Sweep, case_id
from .measured import MeasuredPoint, error_summary, relative_error
from .sweep import run_sweep

CALIBRATION_FILE = "calibration.json"
FITTED_FILE = "fitted.toml"
EVALUATIONS = "evaluations"
#: Significant digits of the parameter values evaluated (the cache's resolution).
DIGITS = 4
#: The optimiser stops when the parameters, scaled to [0, 1] over their bounds, are known to within
#: this (`--tolerance`): on bounds 0.01-0.1 mm, 0.00045 mm. On coarse clouds the peak force is a
#: ragged function of the failure length at the level of a few per cent (docs/calibration.md), so a
#: finer tolerance buys evaluations, not accuracy.
TOLERANCE = 5e-3
#: Evaluations one fit may use unless told otherwise (`--max-evaluations`).
MAX_EVALUATIONS = 40
#: Default bounds, as factors of the starting value, where --bounds is not given.
DEFAULT_SPAN = (1 / 3, 3.0)


@dataclass(frozen=True)
class PointSweep(Sweep):
    """A sweep over a list of cases (the measured points' settings on the base), not a factorial:
    the same store, pool and resume as any sweep. axes lists the settings the cases vary, for the
    columns of results.csv."""

    points: tuple = ()

    @property
    def n_cases(self) -> int:
        return len(self.points)

    def cases(self) -> list[dict]:
        self.check_size()
        out, seen = [], set()
        for point in self.points:
            settings = {**self.base, **point}
            cid = case_id(settings)
            if cid not in seen:
                seen.add(cid)
                out.append(settings)
        return out

    def merged(self) -> list[tuple[dict, dict]]:
        return []

    def definition(self) -> dict:
        return {"base": self.base, "axes": self.axes, "points": [dict(p) for p in self.points]}


@dataclass(frozen=True)
class Parameter:
    """A setting fitted between its bounds, from its value in the base case (or its default)."""

    name: str
    lo: float
    hi: float
    start: float
    whole: bool = False

    def value(self, scaled: float) -> float | int:
        """The setting's value at a scaled position in [0, 1], rounded for the cache."""
        x = self.lo + min(1.0, max(0.0, float(scaled))) * (self.hi - self.lo)
        return int(round(x)) if self.whole else float(f"{x:.{DIGITS}g}")

    def scaled(self, value: float) -> float:
        return (value - self.lo) / (self.hi - self.lo)


def parameter(name: str, bounds: tuple[float, float] | None, base: dict, points: list[MeasuredPoint]) -> Parameter:
    """A fitted setting checked before any work: numeric, not given per measured point, bounds in
    order and both a valid value of every measured case."""
    key = canonical_key(name)
    annotation = CuttingCase.model_fields[key].annotation
    kind = str(annotation)
    if annotation not in (int, float) and "float" not in kind and "int" not in kind or "tuple" in kind:
        raise EfgcutError(
            f"--parameter {name}: {key} is not a number, so it cannot be fitted. Fix: name a numeric "
            "setting, e.g. --parameter failure_length_mm"
        )
    given = sorted({p.line for p in points if key in p.settings})
    if given:
        raise EfgcutError(
            f"--parameter {name}: the measured file gives {key} itself (line {given[0]}), so it cannot be fitted. "
            "Fix: remove that column, or fit another setting"
        )
    start = base.get(key, CuttingCase.model_fields[key].default)
    if bounds is None:
        if not isinstance(start, int | float) or start <= 0:
            raise EfgcutError(f"--parameter {name}: {key} has no positive starting value. Fix: give --bounds A,B")
        bounds = (start * DEFAULT_SPAN[0], start * DEFAULT_SPAN[1])
    lo, hi = (float(b) for b in bounds)
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise EfgcutError(f"--bounds {lo:g},{hi:g} for {key}: need two finite numbers, the lower first")
    whole = annotation is int or "int" in kind and "float" not in kind
    p = Parameter(key, lo, hi, start if isinstance(start, int | float) else lo, whole)
    for bound in (lo, hi):
        for point in points:
            try:
                check_resources(make_case(**{**base, **point.settings, key: p.value(p.scaled(bound))}))
            except EfgcutError as err:
                raise EfgcutError(
                    f"--bounds {lo:g},{hi:g} for {key}: at {key} = {bound:g} the case of measured line {point.line} "
                    f"is refused: {err} Fix: narrow --bounds (or give them, if they were the default "
                    f"{DEFAULT_SPAN[0]:.3g}-{DEFAULT_SPAN[1]:g} x the starting value {start})"
                ) from None
    return p


# --- evaluations: the measured cases at one parameter value, cached on disk ---------------


@dataclass
class Evaluator:
    """Predicted forces of measured points at parameter values, each value's missing cases run as
    a sweep in a sub-folder of folder, finished cases read from any evaluation folder."""

    folder: Path
    base: dict
    points: list[MeasuredPoint]
    params: list[Parameter]
    jobs: int | None = None
    scheduler: str | None = None
    on_progress: Callable[[dict], None] | None = None
    on_evaluation: Callable[[dict], None] | None = None
    log: list[dict] = field(default_factory=list)

    def settings(self, i: int, values: dict) -> dict:
        return {**self.base, **self.points[i].settings, **values}

    def forces(self, indices: list[int], values: dict) -> dict[int, dict]:
        """{point index: its case's csv values} for the points at these parameter values."""
        wanted = {i: self.settings(i, values) for i in indices}
        ids = {i: case_id(s) for i, s in wanted.items()}
        found = self._cached()
        pending = {cid: wanted[i] for i, cid in ids.items() if cid not in found}
        if pending:
            self._run(values, pending)
            found = self._cached()
        out = {}
        for i, cid in ids.items():
            record = found.get(cid)
            if record is None or record["status"] != "done":
                self._failed(i, values, cid, record)
            out[i] = record
        return out

    def _cached(self) -> dict[str, dict]:
        """{case id: its record} for every case finished (done or failed) in an evaluation folder."""
        root = self.folder / EVALUATIONS
        out = {}
        for path in sorted(root.glob("*/cases/*/summary.json")) + sorted(root.glob("*/cases/*/error.json")):
            if path.parent.name in out:
                continue
            try:
                data = json.loads(path.read_text(encoding="utf-8"))
            except (OSError, UnicodeDecodeError, json.JSONDecodeError):
                continue  # damaged: no result, the case runs again
            if isinstance(data, dict):
                status = "done" if path.name == "summary.json" else "failed"
                out[path.parent.name] = {"status": status, "error": data.get("error", ""), **csv_values(data)}
        return out

    def _run(self, values: dict, pending: dict[str, dict]) -> None:
        name = ",".join(f"{k}={v:g}" for k, v in values.items())
        digest = hashlib.sha1(json.dumps(sorted(pending)).encode()).hexdigest()[:8]
        keys = sorted(set(values) | {k for p in self.points for k in p.settings})
        axes = {k: _unique([s.get(k) for s in pending.values()]) for k in keys}
        sweep = PointSweep(base={}, axes=axes, points=tuple(pending.values()))
        run_sweep(
            self.folder / EVALUATIONS / f"{name}-{digest}",
            sweep,
            jobs=self.jobs,
            scheduler=self.scheduler,
            on_progress=self.on_progress,
        )

    def _failed(self, i: int, values: dict, cid: str, record: dict | None) -> None:
        at = ", ".join(f"{k} = {v:g}" for k, v in values.items())
        why = record.get("error") if record else "it did not run"
        raise EfgcutError(
            f"the case of measured line {self.points[i].line} ({self.points[i].label() or 'the base case'}) failed "
            f"at {at}: {why}. Its folder is {cid} under {self.folder / EVALUATIONS}. Fix: narrow --bounds to "
            "values at which the cases run, or change the settings the message names"
        )

    def cost(self, indices: list[int], values: dict) -> float:
        """The sum of squared relative errors of the peak cutting force over the points."""
        predicted = self.forces(indices, values)
        errors = [relative_error(predicted[i]["peak_cutting_force"], self.points[i].fc) for i in indices]
        cost = float(sum(e * e for e in errors))
        entry = {"values": values, "points": len(indices), "cost": cost, "rms": math.sqrt(cost / len(indices))}
        self.log.append(entry)
        if self.on_evaluation:
            self.on_evaluation(entry)
        return cost


def _unique(values: list) -> list:
    out = []
    for v in values:
        if v not in out:
            out.append(v)
    return out


# --- the fit ------------------------------------------------------------------------------


def fit(
    evaluator: Evaluator, indices: list[int], max_evaluations: int = MAX_EVALUATIONS, tolerance: float = TOLERANCE
) -> dict:
    """The parameter values that minimise the cost over the points `indices`, with the bounded
    optimiser: {'values', 'cost', 'evaluations', 'converged', 'message'}."""
    from scipy.optimize import minimize, minimize_scalar

    params = evaluator.params
    memo: dict[tuple, float] = {}

    def values_at(u) -> dict:
        return {p.name: p.value(x) for p, x in zip(params, u)}

    def f(u) -> float:
        values = values_at(u)
        key = tuple(values.values())
        if key not in memo:
            memo[key] = evaluator.cost(indices, values)
        return memo[key]

    if len(params) == 1:
        res = minimize_scalar(
            lambda x: f([x]),
            bounds=(0.0, 1.0),
            method="bounded",
            options={"xatol": tolerance, "maxiter": max_evaluations},
        )
        best = [res.x]
    else:
        res = minimize(
            f,
            x0=[min(1.0, max(0.0, p.scaled(p.start))) for p in params],
            method="Powell",
            bounds=[(0.0, 1.0)] * len(params),
            options={"xtol": tolerance, "ftol": 1e-6, "maxfev": max_evaluations},
        )
        best = list(res.x)
    values = values_at(best)
    # the optimiser's last point need not be the best one it saw: take the best evaluated
    key = min(memo, key=memo.get)
    if memo[key] < f(best):
        values = dict(zip([p.name for p in params], key))
    return {
        "values": values,
        "cost": memo[tuple(values.values())],
        "evaluations": len(memo),
        "converged": bool(res.success),
        "message": str(getattr(res, "message", "")),
    }


def point_rows(evaluator: Evaluator, indices: list[int], values: dict) -> list[dict]:
    """Per point: the measured and predicted forces and the relative errors at values."""
    predicted = evaluator.forces(indices, values)
    rows = []
    for i in indices:
        p, r = evaluator.points[i], predicted[i]
        rows.append(
            {
                "line": p.line,
                "source": p.source,
                "settings": p.settings,
                "measured_Fc": p.fc,
                "predicted_Fc": r["peak_cutting_force"],
                "error_Fc": relative_error(r["peak_cutting_force"], p.fc),
                "measured_Ft": p.ft,
                "predicted_Ft": r["peak_thrust_force"],
                "error_Ft": relative_error(r["peak_thrust_force"], p.ft),
            }
        )
    return rows


def leave_one_out(
    evaluator: Evaluator, max_evaluations: int = MAX_EVALUATIONS, tolerance: float = TOLERANCE, on_held_out=None
) -> list[dict]:
    """Each point predicted by the fit to all the others: its row at those values, with them;
    on_held_out(row) hears of each as it is known."""
    n = len(evaluator.points)
    out = []
    for i in range(n):
        others = [j for j in range(n) if j != i]
        result = fit(evaluator, others, max_evaluations, tolerance)
        row = point_rows(evaluator, [i], result["values"])[0]
        out.append({**row, "fitted": result["values"], "fit_evaluations": result["evaluations"]})
        if on_held_out:
            on_held_out(out[-1])
    return out


# --- the calibration folder ---------------------------------------------------------------


def definition(base: dict, params: list[Parameter], points: list[MeasuredPoint], tolerance: float = TOLERANCE) -> dict:
    """What a calibration is: a folder holds one (a rerun of the same resumes it, another is refused)."""
    return json.loads(
        json.dumps(
            {
                "base": base,
                "tolerance": tolerance,
                "parameters": [{"name": p.name, "bounds": [p.lo, p.hi]} for p in params],
                "points": [
                    {"line": p.line, "settings": p.settings, "Fc": p.fc, "Ft": p.ft, "source": p.source} for p in points
                ],
            },
            sort_keys=True,
        )
    )


def default_folder(defn: dict, root: Path = Path("calibrations")) -> Path:
    digest = hashlib.sha1(json.dumps(defn, sort_keys=True).encode()).hexdigest()[:8]
    return root / f"{'-'.join(p['name'] for p in defn['parameters'])}-{digest}"


def _prepare(folder: Path, defn: dict) -> None:
    """Create or check the calibration folder (the caller holds its lock)."""
    path = folder / CALIBRATION_FILE
    if path.exists():
        try:
            old = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
            raise FolderError(f"{path}: is unreadable ({err}). Fix: use another --out folder") from None
        if not isinstance(old, dict) or old.get("definition") != defn:
            raise FolderError(
                f"--out {folder} holds a different calibration (other measured points, parameters, bounds or base "
                "settings); evaluations are not mixed. Fix: use another --out folder, or repeat that "
                "calibration's command to resume it"
            )
        return
    foreign = [p.name for p in folder.iterdir() if p.name != LOCK_FILE and not is_temporary(p)]
    if foreign:
        raise FolderError(
            f"--out {folder} is not empty and holds no calibration ({', '.join(sorted(foreign)[:5])}). "
            "Fix: use a new or empty folder"
        )
    write_json_atomic(path, {"definition": defn, "status": "running"})


def calibrate(
    folder: Path,
    base: dict,
    points: list[MeasuredPoint],
    params: list[Parameter],
    jobs: int | None = None,
    scheduler: str | None = None,
    max_evaluations: int = MAX_EVALUATIONS,
    tolerance: float = TOLERANCE,
    loo: bool = True,
    on_progress=None,
    on_evaluation=None,
    on_held_out=None,
) -> dict:
    """Fit params to the points (see the module's docstring); writes calibration.json and
    fitted.toml in folder and returns what calibration.json holds."""
    folder = Path(folder)
    defn = definition(base, params, points, tolerance)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise FolderError(
            f"--out {folder}: cannot be created ({err.strerror}). Fix: name a folder you can write to"
        ) from None

    def busy(holder: str) -> FolderError:
        return FolderError(f"--out {folder} is in use by a running calibration ({holder}). Fix: wait for it to finish")

    with exclusive_lock(folder, busy):
        _prepare(folder, defn)
        ev = Evaluator(folder, base, points, params, jobs, scheduler, on_progress, on_evaluation)
        everything = list(range(len(points)))
        best = fit(ev, everything, max_evaluations, tolerance)
        rows = point_rows(ev, everything, best["values"])
        out = {
            "definition": defn,
            "status": "done",
            "fitted": best["values"],
            "fit": {k: best[k] for k in ("cost", "evaluations", "converged", "message")},
            "residuals": rows,
            "residual_summary": error_summary([r["error_Fc"] for r in rows]),
        }
        if loo and len(points) > 1:
            held_out = leave_one_out(ev, max_evaluations, tolerance, on_held_out)
            out["leave_one_out"] = held_out
            out["leave_one_out_summary"] = error_summary([r["error_Fc"] for r in held_out])
        out["evaluations"] = ev.log
        write_text_atomic(folder / FITTED_FILE, fitted_toml(base, best["values"], folder))
        write_json_atomic(folder / CALIBRATION_FILE, out)
    return out


# --- the fitted case as TOML --------------------------------------------------------------


def _toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    return json.dumps(str(value), ensure_ascii=False)


def fitted_toml(base: dict, values: dict, folder: Path) -> str:
    """The base case with the fitted values, as a flat TOML file of settings."""
    settings = {**base, **values}
    lines = [
        "# efgcut case with the calibrated value(s) of `efgcut calibrate` (calibration.json beside it).",
        "# Use it with `efgcut run --config` or `efgcut sweep --config`; the measured points' own settings",
        "# (rake, fibre angle, ...) are given there as options.",
    ]
    tables = {k: v for k, v in settings.items() if isinstance(v, dict)}
    lines += [f"{k} = {_toml_value(v)}" for k, v in sorted(settings.items()) if k not in tables]
    for name, table in sorted(tables.items()):
        lines += ["", f"[{name}]"] + [f"{k} = {_toml_value(v)}" for k, v in sorted(table.items())]
    return "\n".join(lines) + "\n"
