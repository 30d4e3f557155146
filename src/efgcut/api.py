"""The Python interface: define a case, simulate it, save it, read runs and sweeps back.

    import efgcut
    case = efgcut.CuttingCase(rake_deg=5, fibre_angle_deg=45)
    result = efgcut.simulate(case)
    result.cutting_force, result.thrust_force      # N/mm of cutting width
    result.history                                 # pandas DataFrame, one row per increment
    result.save("runs/my-case")                    # the files `efgcut run` writes
    efgcut.load_run("runs/my-case").history
    efgcut.load_sweep("sweeps/paper-forces")       # results.csv of `efgcut sweep` as a DataFrame

This layer only wraps `cutting.model.build_model`, `runner.simulate_case` and
`io.results.write_run`; it adds no physics, so a script and `efgcut run` give the same forces.
Forces follow one sign convention throughout: Fc is the force of the tool on the workpiece along
+x (the cutting direction), Ft the force along -y (into the workpiece), both in N per mm of width.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .cutting.config import CuttingCase, make_case
from .cutting.results import ResultField, add_result_attributes
from .cutting.results import summary as results_summary
from .errors import EfgcutError

if TYPE_CHECKING:
    import pandas as pd

    from .cutting.model import CuttingModel
    from .cutting.simulation import SimulationResult

__all__ = ["CuttingCase", "CuttingResult", "SavedRun", "load_run", "load_sweep", "make_case", "simulate"]


def _frame(rows: list[dict]) -> pd.DataFrame:
    import pandas as pd  # deferred: the CLI's start-up need not pay for pandas

    return pd.DataFrame.from_records(rows)


def _from_raw(result: CuttingResult, f: ResultField):
    return f.get(result.raw) if f.in_summary else f.from_summary(result.summary)


@dataclass
class CuttingResult:
    """One simulated cut, from `efgcut.simulate`.

    Every quantity of `efgcut.cutting.results.RESULT_FIELDS` is an attribute (docs/results.md
    lists them with units): forces in N/mm (per unit cutting width), `cutting_force` /
    `thrust_force` when the first chip completed (or at the last converged state if none did),
    `peak_*` the maxima until then, `mean_*` / `rms_*` after the first chip. `summary` is what
    summary.json would hold. `raw` is the underlying `efgcut.cutting.simulation.SimulationResult`
    (states, snapshots, counters).
    """

    raw: SimulationResult
    setup_time_s: float = 0.0
    log_lines: list[str] = field(default_factory=list, repr=False)

    @property
    def case(self) -> CuttingCase:
        """The validated settings the run used."""
        return self.raw.model.case

    @property
    def model(self) -> CuttingModel:
        """The built model: workpiece, node cloud, tool, contact points, stiffness."""
        return self.raw.model

    @property
    def wall_time_s(self) -> float:
        """Set-up plus solution time, s (the output files are not included)."""
        return self.setup_time_s + self.raw.wall_time_s

    @cached_property
    def summary(self) -> dict:
        """summary.json of this result as `save` would write it (without the output's time)."""
        return results_summary(self.raw, self.wall_time_s)

    @property
    def history(self) -> pd.DataFrame:
        """One row per converged increment, the columns of `history.csv` (advance_mm, Newton
        iterations, contact and failure counts, Fc_N_per_mm, Ft_N_per_mm)."""
        return _frame(self.raw.history)

    def save(self, folder: str | Path, vtk: bool = True, figures: bool = True) -> Path:
        """Write the files `efgcut run` writes into folder (created if needed) and return it:
        run.log, history.csv, results.pvd with vtk/ (unless vtk=False), forces.png and damage.png
        (unless figures=False), and summary.json last, whose presence marks a complete run.
        The rules of `efgcut run` hold: a finished run, a folder of other files, one in use by
        another run, or one inside a sweep's folder is refused (`efgcut.errors.FolderError`)."""
        from .io.atomic import write_text_atomic
        from .io.results import log_footer, log_header, write_run
        from .runner import check_own_run_folder, owned_run_folder

        folder = Path(folder)
        check_own_run_folder(folder, "save()")
        with owned_run_folder(folder, "save()") as owned:
            lines = [*log_header(self.raw.model), *self.log_lines, *log_footer(self.raw)]
            write_text_atomic(owned.record("run.log"), "\n".join(lines) + "\n")
            write_run(self.raw, folder, self.wall_time_s, vtk=vtk, figures=figures, record=owned.record)
        return folder

    def __repr__(self) -> str:
        c = self.case
        return (
            f"CuttingResult(rake {c.rake_deg:g} deg, theta {c.fibre_angle_deg:g} deg: Fc {self.cutting_force:.3f}, "
            f"Ft {self.thrust_force:.3f} N/mm, chip_complete={self.chip_complete})"
        )


add_result_attributes(CuttingResult, _from_raw)


def simulate(
    case: CuttingCase | CuttingModel | dict | None = None,
    *,
    progress: Callable[[Any, dict], None] | None = None,
    log: Callable[[str], None] | None = None,
    **settings,
) -> CuttingResult:
    """Simulate one cut until the first chip is complete (or `max_advance_mm`), or with
    `chips` / `cut_length_mm` on through consecutive chips (`result.chips`,
    `result.mean_cutting_force`).

    case: a `CuttingCase`, a dict of its settings, an already built `CuttingModel` (reused as is,
    e.g. to rerun without rebuilding), or nothing for the defaults. Keyword settings override the
    case's: `efgcut.simulate(fibre_angle_deg=60, nodes=2000)`; they cannot be combined with a model.
    progress(state, history_row) is called with each history row (each converged increment, and
    the workpiece after each chip's removal); log(line) receives the
    per-increment table that `efgcut run` writes to run.log.
    Invalid settings raise `efgcut.errors.SettingError`, a run that cannot converge
    `efgcut.cutting.simulation.ConvergenceError` (both `EfgcutError`).
    """
    from .cutting.model import CuttingModel, build_model
    from .runner import simulate_case

    t0 = time.perf_counter()
    if isinstance(case, CuttingModel):
        if settings:
            raise EfgcutError(
                f"settings {', '.join(sorted(settings))} cannot change an already built model: "
                "pass a CuttingCase (or its settings) instead"
            )
        model = case
    else:
        model = build_model(_case_from(case, settings))
    setup_s = time.perf_counter() - t0
    lines: list[str] = []

    def keep(line: str) -> None:
        lines.append(line)
        if log:
            log(line)

    raw = simulate_case(model, progress=progress, log=keep)
    return CuttingResult(raw=raw, setup_time_s=setup_s, log_lines=lines)


def _case_from(case: CuttingCase | dict | None, overrides: dict) -> CuttingCase:
    if case is None:
        base: dict = {}
    elif isinstance(case, CuttingCase):
        if not overrides:
            return case
        base = case.model_dump()
    elif isinstance(case, dict):
        base = dict(case)
    else:
        raise EfgcutError(
            f"simulate() takes a CuttingCase, a dict of settings or a CuttingModel, not {type(case).__name__}"
        )
    return make_case(**{**base, **overrides})


@dataclass(frozen=True)
class SavedRun:
    """A run read back from its folder (`efgcut run`, `CuttingResult.save` or one case of a sweep).

    summary: summary.json as a dict (inputs, results, counters, phase times); history: history.csv
    as a DataFrame. Every quantity of `efgcut.cutting.results.RESULT_FIELDS` is an attribute, as
    on `CuttingResult` (docs/results.md). Forces in N/mm, advance in mm.
    """

    folder: Path
    summary: dict
    history: pd.DataFrame

    @property
    def case(self) -> CuttingCase:
        """The settings the run used, validated again."""
        return make_case(**self.summary["inputs"])


add_result_attributes(SavedRun, lambda run, f: f.from_summary(run.summary))


def load_run(folder: str | Path) -> SavedRun:
    """Read a finished run's summary.json and history.csv. A folder without summary.json holds no
    finished run (summary.json is written last); a damaged summary.json or history.csv (torn, not
    UTF-8, not JSON or CSV, not of the shape efgcut writes) is named: both raise EfgcutError."""
    from .cutting.results import summary_problem

    folder = Path(folder)
    path = folder / "summary.json"
    if not path.exists():
        raise EfgcutError(
            f"{folder} holds no finished run (no summary.json): run `efgcut run --out {folder}` "
            "or result.save(folder) first"
        )
    try:
        summary = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as err:
        raise _damaged(path, _reason(err)) from None
    problem = summary_problem(summary)
    if problem:
        raise _damaged(path, problem)
    return SavedRun(folder=folder, summary=summary, history=_read_history(folder / "history.csv"))


#: The columns of history.csv that every run writes and a reader relies on.
HISTORY_KEY_COLUMNS = ("advance_mm", "Fc_N_per_mm", "Ft_N_per_mm")


def _read_history(path: Path) -> pd.DataFrame:
    import pandas as pd

    # a finished run writes its history before summary.json, header and all: none beside a
    # summary, or an empty file, is a damaged run, not one without increments
    if not path.exists():
        raise _damaged(path, "it is missing")
    if not path.stat().st_size:
        raise _damaged(path, "it is empty")
    try:
        history = pd.read_csv(path, encoding="utf-8")
    except (OSError, UnicodeDecodeError, ValueError, pd.errors.ParserError, pd.errors.EmptyDataError) as err:
        raise _damaged(path, _reason(err)) from None
    missing = [c for c in HISTORY_KEY_COLUMNS if c not in history.columns]
    if missing:
        raise _damaged(path, f"it has no column {', '.join(missing)}")
    wrong = [c for c in HISTORY_KEY_COLUMNS if len(history) and not pd.api.types.is_numeric_dtype(history[c])]
    if wrong:
        raise _damaged(path, f"its column {wrong[0]} holds values that are not numbers")
    return history


def _reason(err: Exception) -> str:
    if isinstance(err, UnicodeDecodeError):
        return f"it is not UTF-8 text (byte {err.start})"
    if isinstance(err, json.JSONDecodeError):
        return f"it is not complete JSON ({err.msg} at line {err.lineno})"
    if isinstance(err, OSError):
        return f"it cannot be read ({err.strerror or err})"
    return f"it does not parse ({str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__})"


def _damaged(path: Path, problem: str) -> EfgcutError:
    return EfgcutError(
        f"{path}: {problem}, so it is no run's result. Fix: run the case again into a new folder "
        "(or restore the file from a copy)"
    )


def load_sweep(folder: str | Path) -> pd.DataFrame:
    """A sweep's results.csv (`efgcut sweep --out FOLDER`) as a DataFrame: one row per case, with its
    case_id, the swept settings, status ('done', 'failed' or 'pending'), forces in N/mm
    (cutting_force, thrust_force, peak_cutting_force, peak_thrust_force), chip_complete,
    tool_advance_at_chip (mm), n_nodes, n_increments, wall_time_s, the chips cut (n_chips), the mean
    and RMS forces after the first chip (mean_cutting_force, mean_thrust_force, rms_cutting_force,
    rms_thrust_force: NaN when fewer than two chips were cut), stop_reason and any error message:
    the result columns of docs/results.md. Rows are sorted by the swept settings. A damaged
    results.csv or sweep.json raises EfgcutError naming it (`efgcut report FOLDER` rebuilds a
    damaged results.csv from the case folders)."""
    import pandas as pd

    from .studies.sweep import check_results_table, read_sweep_file

    folder = Path(folder)
    path = folder / "results.csv"
    if not path.exists():
        raise EfgcutError(f"{folder} holds no results.csv: run `efgcut sweep --out {folder}` first")
    problem = check_results_table(path, every_column=False)
    if problem:
        raise EfgcutError(
            f"{path}: {problem}. Fix: `efgcut report {folder}` rebuilds it from the case folders, or rerun the "
            "sweep's command"
        )
    frame = pd.read_csv(path, keep_default_na=False, na_values=[""], encoding="utf-8")
    axes = list(read_sweep_file(folder)["definition"]["axes"]) if (folder / "sweep.json").exists() else []
    by = [a for a in axes if a in frame.columns]
    if by:
        frame = frame.sort_values(by, kind="stable", ignore_index=True)
    return frame
