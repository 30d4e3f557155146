"""One schema of a run's results: every quantity a run reports, with its unit and meaning.

From `RESULT_FIELDS` alone come summary.json's result keys (`summary`), the columns of a sweep's
results.csv (`CSV_COLUMNS`, and which of them are numbers: `NUMBER_COLUMNS`), the attributes of
`efgcut.CuttingResult` and `efgcut.SavedRun` (`add_result_attributes`) and docs/results.md
(`markdown`; `python -m efgcut.results_doc > docs/results.md`). A new output is one entry here.

A field's `get` is either a function of the `SimulationResult` (the value is then a key of
summary.json) or a dotted path into summary.json (a value the summary holds elsewhere: in its run
block, or nested), which results.csv and the API read from there.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum
from typing import TYPE_CHECKING, Any

import numpy as np

from .._version import __version__
from .tool import TOOL_PARTS

if TYPE_CHECKING:
    from .simulation import SimulationResult

#: Mean and RMS forces after the first chip (N/mm), in summary.json, results.csv and the report.
STEADY_KEYS = ("mean_cutting_force", "mean_thrust_force", "rms_cutting_force", "rms_thrust_force")

FORCE_UNITS = "N/mm (per unit cutting width); Fc along +x, Ft along -y, on the workpiece"


@dataclass(frozen=True)
class ResultField:
    """One quantity of a run's results.

    name: its key in summary.json (or the results.csv column of a value read through a path);
    get: SimulationResult -> value, or a dotted path into summary.json; csv: a results.csv column;
    number: a column that must read as a number where it is filled in; attribute: its name on
    CuttingResult and SavedRun ("" for none; default the name); label: its heading in a report's
    table."""

    name: str
    unit: str
    meaning: str
    get: Callable[[SimulationResult], Any] | str
    csv: bool = False
    number: bool = False
    attribute: str | None = None
    label: str = ""

    @property
    def in_summary(self) -> bool:
        """Whether the value is a key of summary.json computed from the result."""
        return callable(self.get)

    @property
    def attr(self) -> str:
        return self.name if self.attribute is None else self.attribute

    def from_summary(self, data: dict):
        """The value in a summary.json (None where it is absent, e.g. a failed case's record)."""
        value: Any = data
        for key in (self.name,) if self.in_summary else str(self.get).split("."):
            value = value.get(key) if isinstance(value, dict) else None
        return value

    def doc(self) -> str:
        unit = f" ({self.unit})" if self.unit and self.unit != "-" else ""
        return f"{self.meaning}{unit}."


def _text(value):
    """An enum (a stop reason) as its string value, anything else as it is."""
    return value.value if isinstance(value, Enum) else value


def _steady(key: str) -> Callable[[SimulationResult], Any]:
    return lambda r: r.steady[key] if r.steady else None


def contact_share(result: SimulationResult) -> float | None:
    """The fraction of the advance after the first chip during which any contact point is active:
    over the advance the mean forces cover (steady_advance_mm), each increment counted by its
    length when its converged state has contact. None for a single chip."""
    from .simulation import steady_rows  # deferred, as in tool_parts

    rows = steady_rows(result.history, result.chips)
    return _touching_share(rows, "active_contacts") if rows else None


# --- forces by tool part (rake face, edge, clearance face) ----------------------------------

#: What summary.json's `tool_parts` holds per part (the results.csv columns add `_<part>`).
PART_KEYS = ("peak_cutting_force", "peak_thrust_force", "mean_cutting_force", "mean_thrust_force", "contact_share")


def _first_chip_rows(history: list[dict]) -> list[dict]:
    """The history rows until the first chip completed (its row included), or all of them."""
    for i, row in enumerate(history):
        if row["chips"] >= 1:
            return history[: i + 1]
    return history


def _extreme(values: list[float]) -> float | None:
    """The value of largest magnitude, with its sign (None for none)."""
    return max(values, key=abs) if values else None


def tool_parts(result: SimulationResult) -> dict:
    """Per tool part: the first chip's peak Fc and Ft (the values of largest magnitude until the
    first chip completed, with their signs), the mean Fc and Ft after the first chip (over the
    advance the mean forces cover) and the share of that advance during which the part touches
    the workpiece; the means and shares None for a single chip."""
    from .simulation import advance_mean, steady_rows  # deferred: `import efgcut` need not pay for scipy

    first = _first_chip_rows(result.history)
    rows = steady_rows(result.history, result.chips)
    out = {}
    for name in TOOL_PARTS:
        fc, ft, contacts = f"Fc_{name}_N_per_mm", f"Ft_{name}_N_per_mm", f"contacts_{name}"
        out[name] = {
            "peak_cutting_force": _extreme([r[fc] for r in first]),
            "peak_thrust_force": _extreme([r[ft] for r in first]),
            "mean_cutting_force": advance_mean(rows, fc) if rows else None,
            "mean_thrust_force": advance_mean(rows, ft) if rows else None,
            "contact_share": _touching_share(rows, contacts) if rows else None,
        }
    return out


def edge_flank_thrust_share(result: SimulationResult) -> float | None:
    """The share of the mean thrust after the first chip carried by the edge and the clearance
    face: (mean Ft_edge + mean Ft_flank) / mean Ft. None for a single chip or a zero mean thrust."""
    parts = tool_parts(result)
    total = result.steady["mean_thrust_force"] if result.steady else None
    if not total:
        return None
    return (parts["edge"]["mean_thrust_force"] + parts["flank"]["mean_thrust_force"]) / total


def _touching_share(rows: list[dict], column: str) -> float:
    """The share of the advance the rows span during which the count `column` is non-zero: each
    increment counted by its length when its converged end state has the count above zero."""
    a = np.array([r["advance_mm"] for r in rows])
    touching = np.array([r[column] > 0 for r in rows[1:]], bool)
    return float(np.diff(a)[touching].sum() / (a[-1] - a[0]))


def _part_fields() -> tuple[ResultField, ...]:
    """The results.csv columns (and API attributes) of tool_parts, read from summary.json."""
    words = {"cutting": "Fc", "thrust": "Ft"}
    where = {
        "rake": "the rake face",
        "edge": "the rounded edge",
        "flank": "the clearance face",
        "segment": "a detached chip wedged on the rake face (detached_chip = wedged)",
    }
    fields = []
    for stat, when, label in (
        (
            "peak",
            "until the first chip completed (the whole cut if none did): the value of largest magnitude, signed",
            "peak",
        ),
        ("mean", "averaged over the advance after the first chip; None for a single chip", "mean"),
    ):
        for force, symbol in words.items():
            for name in TOOL_PARTS:
                fields.append(
                    ResultField(
                        f"{stat}_{force}_force_{name}",
                        "N/mm",
                        f"{symbol} on {where[name]} {when}",
                        f"tool_parts.{name}.{stat}_{force}_force",
                        csv=True,
                        number=True,
                        label=f"{label} {symbol} {name}",
                    )
                )
    return tuple(fields)


PART_FIELDS: tuple[ResultField, ...] = (
    ResultField(
        "tool_parts",
        "-",
        "the forces by the part of the tool that carries them (rake, edge: the rounded edge, zero "
        "for a sharp tool; flank: the clearance face; segment: a detached chip wedged on the rake face, "
        "zero unless detached_chip = wedged), each part's forces summing to Fc and Ft: "
        "per part peak_cutting_force and peak_thrust_force (N/mm; until the first chip completed, "
        "the value of largest magnitude with its sign), mean_cutting_force and mean_thrust_force "
        "(N/mm, after the first chip, over steady_advance_mm) and contact_share (the share of that "
        "advance during which the part touches the workpiece, counted as contact_share is); the "
        "means and shares None for a single chip",
        tool_parts,
    ),
    *_part_fields(),
    ResultField(
        "edge_flank_thrust_share",
        "-",
        "share of the mean thrust after the first chip carried by the edge and the clearance face, "
        "(mean Ft edge + mean Ft flank) / mean Ft; None for a single chip or a zero mean thrust",
        edge_flank_thrust_share,
        csv=True,
        number=True,
        label="Ft share edge + flank",
    ),
)

# --- end of the forces by tool part ---------------------------------------------------------


def _subsurface(result: SimulationResult) -> dict:
    from .failure import subsurface_damage  # deferred: `import efgcut` need not pay for scipy

    m = result.model
    return subsurface_damage(m.region.points, result.final.modes, m.workpiece.y_cut, m.case.plane_spacing)


# --- the energy balance of the cut (efgcut.cutting.energy; docs/model.md, sec. 6.1) ---

ENERGY_UNITS = "N mm/mm (= N: per mm of cutting width)"


def _energy(result: SimulationResult) -> dict:
    from .energy import energy_summary

    return energy_summary(result.history, result.chips, result.model.case.depth_mm, result.steady)


#: The balance's fields: a contiguous block of RESULT_FIELDS.
ENERGY_FIELDS: tuple[ResultField, ...] = (
    ResultField(
        "energy_balance",
        ENERGY_UNITS,
        "the energy balance at the end of the cut, cumulative: tool_work (the integral of Fc over the "
        "advance), elastic_energy (1/2 u^T K u, supports included), contact_energy (stored in the "
        "contact penalty springs), friction_dissipation, chip_energy (left with the removed chips), "
        "released_energy (released from the remaining workpiece by the removals), closure_energy (released "
        "by crack closure changes at fixed displacement under the unilateral law, negative where closing "
        "cracks regain stiffness; 0 under the symmetric law), failure_dissipation (the "
        "remainder: released by failure), and new_surface_mm (the machined "
        "surface the chips leave, mm per mm of width: their areas / depth); per_chip: each chip's "
        "failure_dissipation (from the previous chip's completion to its own), new_surface_mm and their ratio "
        "per_surface (N/mm)",
        lambda r: {k: v for k, v in _energy(r).items() if k not in _ENERGY_TOP},
    ),
    ResultField(
        "tool_work",
        ENERGY_UNITS,
        "work of the tool on the workpiece over the whole cut",
        "energy_balance.tool_work",
        csv=True,
        number=True,
        label="W tool",
    ),
    ResultField(
        "failure_dissipation",
        ENERGY_UNITS,
        "energy dissipated by failure over the whole cut: the tool's work less the stored, friction, chip, "
        "removal and closure terms",
        "energy_balance.failure_dissipation",
        csv=True,
        number=True,
        label="D failure",
    ),
    ResultField(
        "friction_dissipation",
        ENERGY_UNITS,
        "energy dissipated by friction at the tool over the whole cut",
        "energy_balance.friction_dissipation",
        csv=True,
        number=True,
        label="D friction",
    ),
    ResultField(
        "specific_cutting_energy",
        "N/mm^2 (= MJ/m^3)",
        "mean Fc after the first chip / depth of cut: the tool's work per volume cut; None for a single chip",
        lambda r: _energy(r).get("specific_cutting_energy"),
        csv=True,
        number=True,
        label="specific energy",
    ),
    ResultField(
        "dissipated_energy_per_surface",
        "N/mm (= kJ/m^2)",
        "energy dissipated by failure until the last chip completed, over the machined surface the "
        "chips leave (new_surface_mm, times unit width): to hold against a fracture toughness G_c; "
        "None without a chip",
        lambda r: _energy(r).get("dissipated_energy_per_surface"),
        csv=True,
        number=True,
        label="D per surface",
    ),
)
_ENERGY_TOP = ("specific_cutting_energy", "dissipated_energy_per_surface")

#: The schema, in the order of results.csv's columns (fields that are no column sit where they read best).
RESULT_FIELDS: tuple[ResultField, ...] = (
    ResultField(
        "cutting_force",
        "N/mm",
        "Fc when the first chip completed (at the last state if none did)",
        lambda r: r.cutting_force,
        csv=True,
        number=True,
        label="Fc at chip",
    ),
    ResultField(
        "thrust_force",
        "N/mm",
        "Ft when the first chip completed (at the last state if none did)",
        lambda r: r.thrust_force,
        csv=True,
        number=True,
        label="Ft at chip",
    ),
    ResultField(
        "peak_cutting_force",
        "N/mm",
        "largest Fc until the first chip completed",
        lambda r: r.peak_cutting_force,
        csv=True,
        number=True,
        label="peak Fc",
    ),
    ResultField(
        "peak_thrust_force",
        "N/mm",
        "largest Ft until the first chip completed",
        lambda r: r.peak_thrust_force,
        csv=True,
        number=True,
        label="peak Ft",
    ),
    ResultField("force_units", "-", "the unit and sign convention of every force", lambda r: FORCE_UNITS, attribute=""),
    ResultField(
        "chip_complete",
        "-",
        "whether the first chip completed before max_advance_mm",
        lambda r: r.chip_complete,
        csv=True,
    ),
    ResultField(
        "tool_advance_at_chip",
        "mm",
        "tool advance at which the first chip completed; None if it did not",
        lambda r: r.advance_at_chip,
        csv=True,
        attribute="advance_at_chip",
    ),
    ResultField("n_nodes", "-", "nodes of the cloud", "n_nodes", csv=True),
    ResultField("n_increments", "-", "converged increments", "n_increments", csv=True),
    ResultField("wall_time_s", "s", "set-up, solution and output time of the run", "wall_time_s", csv=True),
    ResultField("n_chips", "-", "chips cut", lambda r: len(r.chips), csv=True, label="chips"),
    ResultField(
        "chips",
        "-",
        "the chips cut, in order: advance at completion (mm), area removed "
        "(mm^2 per mm of width), integration points removed, forces at completion and peak "
        "forces while it formed (N/mm), and whether small strain still held in its material when "
        "it completed: the 95th percentile and the largest rotation (rad) and the 95th percentile "
        "of the Green-Lagrange strain's quadratic part over the linear strain, over its points; "
        "with detached_chip = wedged, wedge_angle_deg (deg, between the rake face and its crack face; "
        "None if not measured) and wedged (whether it locked and stayed on the rake face until the next)",
        lambda r: [chip.as_dict() for chip in r.chips],
    ),
    ResultField(
        "mean_cutting_force",
        "N/mm",
        "Fc averaged over the advance after the first chip; None for a single chip",
        _steady("mean_cutting_force"),
        csv=True,
        number=True,
        label="mean Fc",
    ),
    ResultField(
        "mean_thrust_force",
        "N/mm",
        "Ft averaged over the advance after the first chip; None for a single chip",
        _steady("mean_thrust_force"),
        csv=True,
        number=True,
        label="mean Ft",
    ),
    ResultField(
        "rms_cutting_force",
        "N/mm",
        "RMS of Fc over the advance after the first chip; None for a single chip",
        _steady("rms_cutting_force"),
        csv=True,
        number=True,
        label="RMS Fc",
    ),
    ResultField(
        "rms_thrust_force",
        "N/mm",
        "RMS of Ft over the advance after the first chip; None for a single chip",
        _steady("rms_thrust_force"),
        csv=True,
        number=True,
        label="RMS Ft",
    ),
    ResultField(
        "steady_advance_mm",
        "mm",
        "the advance [from, to] the mean forces cover; None for a single chip",
        lambda r: [r.steady["from_mm"], r.steady["to_mm"]] if r.steady else None,
    ),
    ResultField(
        "stop_reason",
        "-",
        'why the cut ended: "chips", "max_advance", "cut_length", "fine_zone" or '
        '"no_convergence" (after the first chip; stop_message says why)',
        lambda r: _text(r.stop_reason),
        csv=True,
    ),
    ResultField(
        "stop_message",
        "-",
        "what stopped a cut that did not converge after the first chip, else None",
        lambda r: r.stop_message,
    ),
    ResultField(
        "subsurface_damage_depth_mm",
        "mm",
        "damage below the cutting plane in the final state, per "
        "failure mode and for any mode: the deepest failed point (max_mm) and the mean over columns "
        "along the cut of each column's deepest failed point (mean_mm)",
        _subsurface,
    ),
    ResultField(
        "subsurface_damage_max_mm",
        "mm",
        "deepest failed point below the cutting plane, any mode",
        "subsurface_damage_depth_mm.any.max_mm",
        csv=True,
        number=True,
    ),
    ResultField(
        "contact_share",
        "-",
        "fraction of the advance after the first chip (steady_advance_mm) during which the tool touches the "
        "workpiece: each increment counted by its length when its converged end state has an active contact "
        "point; None for a single chip",
        contact_share,
        csv=True,
        number=True,
    ),
    *PART_FIELDS,
    *ENERGY_FIELDS,
)

#: The fields by name.
FIELDS = {f.name: f for f in RESULT_FIELDS}
#: results.csv's result columns, in order (a sweep adds case_id, the swept settings, status, error).
CSV_COLUMNS = tuple(f.name for f in RESULT_FIELDS if f.csv)
#: The results.csv columns that must read as numbers where they are filled in.
NUMBER_COLUMNS = tuple(f.name for f in RESULT_FIELDS if f.csv and f.number)

#: summary.json's run block beside the results: version, settings, the model's size, the work done.
RUN_BLOCK: tuple[tuple[str, str, str], ...] = (
    ("efgcut_version", "-", "the efgcut version that ran the case"),
    ("inputs", "-", "every setting of the case (docs/settings.md)"),
    ("derived", "-", "the values unset settings resolved to, by rule (docs/settings.md, derived values)"),
    ("n_nodes", "-", "nodes of the cloud"),
    ("n_integration_points", "-", "integration points"),
    ("finest_cell_mm", "mm", "edge of the finest background cell"),
    ("n_increments", "-", "converged increments"),
    ("n_newton_iterations", "-", "Newton iterations, all solves"),
    ("n_cutbacks", "-", "increments retried at half the advance"),
    ("n_stick_continuations", "-", "Newton solves that failed and converged through a softer stick"),
    (
        "n_extrapolated_starts",
        "-",
        "converged increments whose Newton solve started from the last converged displacement extrapolated "
        "along the last increment (its residual the lower); the others started from the last converged "
        "displacement",
    ),
    (
        "n_directional_line_searches",
        "-",
        "Newton steps where no step length lowered the residual's norm, taken to where du . r vanishes "
        "(in the retries of n_directional_rescues only)",
    ),
    (
        "n_directional_rescues",
        "-",
        "increments that failed down to the smallest step (max_cutbacks, min_increment_mm), and "
        "re-equilibrations after a chip's removal that failed, which converged when retried with the "
        "directional line search",
    ),
    ("n_factorizations", "-", "numeric factorisations of the tangent"),
    ("n_back_substitutions", "-", "solves with a factorisation"),
    ("n_failure_loops", "-", "re-equilibrations after a change of the damage state"),
    ("n_damage_updates", "-", "damage changes absorbed as low-rank updates"),
    ("phase_times_s", "s", "time per phase: set-up steps, factorisation, solve, contact, failure, assembly, output"),
    ("wall_time_s", "s", "set-up, solution and output time of the run"),
)


def _finite(value):
    """A derived value for JSON: an unbounded count (chips until the cut length) is None."""
    return None if isinstance(value, float) and not math.isfinite(value) else value


def summary(result: SimulationResult, wall_time_s: float) -> dict:
    """summary.json of a run: the results of RESULT_FIELDS between the inputs and the run block."""
    m = result.model
    c = result.counters
    return {
        "efgcut_version": __version__,
        "inputs": m.case.model_dump(mode="json"),
        "derived": {name: _finite(getattr(m.case.derived, name)) for name in type(m.case.derived).UNITS},
        **{f.name: f.get(result) for f in RESULT_FIELDS if f.in_summary},
        "n_nodes": m.region.n_nodes,
        "n_integration_points": m.region.n_points,
        "finest_cell_mm": m.workpiece.h_fine,
        "n_increments": c.increments,
        "n_newton_iterations": c.newton_iterations,
        "n_cutbacks": c.cutbacks,
        "n_stick_continuations": c.stick_continuations,
        "n_extrapolated_starts": c.extrapolated_starts,
        "n_directional_line_searches": c.directional_line_searches,
        "n_directional_rescues": c.directional_rescues,
        "n_factorizations": c.factorizations,
        "n_back_substitutions": c.back_substitutions,
        "n_failure_loops": c.failure_loops,
        "n_damage_updates": c.damage_updates,
        "phase_times_s": {**{f"setup_{k}": v for k, v in m.timings.items()}, **c.times},
        "wall_time_s": wall_time_s,
    }


def csv_values(data: dict) -> dict:
    """The results.csv columns of a case's summary.json (None where a failed case has none)."""
    return {name: FIELDS[name].from_summary(data) for name in CSV_COLUMNS}


#: results.csv columns that are not numbers: a flag and a text; every other column is a number or
#: None (a whole number where the run counts something).
_FLAG_COLUMNS = ("chip_complete",)
_TEXT_COLUMNS = ("stop_reason",)
_COUNT_COLUMNS = ("n_nodes", "n_increments", "n_chips")
#: Keys every summary.json has had since its first version: a record without them is no result.
REQUIRED_KEYS = ("inputs", "cutting_force", "thrust_force", "peak_cutting_force", "chip_complete")


def summary_problem(data) -> str | None:
    """What makes data (a summary.json read back) no finished run's summary, or None: not a JSON
    object, without its settings or first-chip forces, or a results.csv value of the wrong type
    (a text where a force belongs). A summary with a problem is damaged: not a result."""
    if not isinstance(data, dict):
        return f"it is not a JSON object but {type(data).__name__}"
    missing = [k for k in REQUIRED_KEYS if k not in data]
    if missing:
        return f"it lacks {', '.join(missing)}"
    if not isinstance(data["inputs"], dict):
        return "its 'inputs' is not a table of settings"
    for name in CSV_COLUMNS:
        value = FIELDS[name].from_summary(data)
        if value is None:
            continue
        if name in _FLAG_COLUMNS:
            ok, kind = isinstance(value, bool), "true or false"
        elif name in _TEXT_COLUMNS:
            ok, kind = isinstance(value, str), "a text"
        elif name in _COUNT_COLUMNS:
            ok, kind = isinstance(value, int) and not isinstance(value, bool), "a whole number"
        else:
            ok, kind = isinstance(value, (int, float)) and not isinstance(value, bool), "a number"
        if not ok:
            return f"its {name} is {value!r}, not {kind}"
    return None


def add_result_attributes(cls: type, read: Callable[[Any, ResultField], Any]) -> type:
    """Give cls a read-only property per field (its `attr`), documented from the field's meaning
    and unit: read(instance, field) gives the value. Names cls defines itself are left alone."""
    for f in RESULT_FIELDS:
        if not f.attr or f.attr in cls.__dict__:
            continue
        prop = property(lambda self, f=f: read(self, f), doc=f.doc())
        setattr(cls, f.attr, prop)
    return cls


HEADER = """# Results

Every quantity a run reports: its key in summary.json (and column of a sweep's results.csv), unit
and meaning. Forces are {force_units}.

Generated from `efgcut.cutting.results.RESULT_FIELDS` by `python -m efgcut.results_doc >
docs/results.md`; a test checks that this file is up to date.

## Results

The attribute is the name on `efgcut.CuttingResult` and `efgcut.SavedRun`.

| key | unit | results.csv | attribute | meaning |
|---|---|---|---|---|
"""

RUN_HEADER = """
## Run block of summary.json

| key | unit | meaning |
|---|---|---|
"""


def markdown() -> str:
    """docs/results.md."""
    lines = [HEADER.format(force_units=FORCE_UNITS)]
    for f in RESULT_FIELDS:
        where = "column" if f.csv else ""
        source = "" if f.in_summary else f" (summary.json: `{f.get}`)"
        attr = f"`{f.attr}`" if f.attr else ""
        lines.append(f"| `{f.name}` | {f.unit} | {where} | {attr} | {f.meaning}{source} |\n")
    lines.append(RUN_HEADER)
    for name, unit, meaning in RUN_BLOCK:
        lines.append(f"| `{name}` | {unit} | {meaning} |\n")
    return "".join(lines)
