"""Sweep definitions: a base case, axes (setting -> list of values), full factorial, stable case ids."""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

from ..cutting.config import IDENTITY_EXCLUDED, canonical_key, make_case, parse_values
from ..cutting.config.grid import finest_spacing
from ..cutting.config.text import is_table_setting, unique_values
from ..cutting.resources import check_resources
from ..errors import EfgcutError

#: Most cases a sweep may have unless told otherwise (`--max-cases`): a factorial is counted before
#: it is enumerated, so that a typo that multiplies it to 10^6 cases is refused at once.
MAX_CASES = 10_000

#: The paper's studies (Kahwash, Shyha and Maheri 2017, sec. 4): forces against fibre angle at
#: three rakes and the d_max x weight factorial; and node convergence at rake 5 for both the
#: paper's failure model and the default nonlocal one (the paper's five clouds were 2,000-25,000
#: nodes; these reach 40,000). steady-forces is the paper's grid cut on over consecutive chips,
#: which the paper does not do: its forces are those of the first chip.
PAPER_THETAS = [0.0, 15.0, 30.0, 45.0, 60.0, 75.0, 90.0]
#: Chips cut per case by the steady-forces study: the first chip and two more to average over.
STEADY_CHIPS = 3
STUDIES: dict[str, dict[str, list]] = {
    "paper-forces": {"rake_deg": [0.0, 5.0, 10.0], "fibre_angle_deg": PAPER_THETAS},
    # the paper's grid cut on past the first chip: mean and RMS forces after it besides the peaks.
    # chips is an axis of one value, so that it is part of the sweep's definition and of every
    # case id (a rerun of the study resumes it; it never mixes with the single-chip grid)
    "steady-forces": {"rake_deg": [0.0, 5.0, 10.0], "fibre_angle_deg": PAPER_THETAS, "chips": [STEADY_CHIPS]},
    "dmax-weight": {
        "rake_deg": [0.0, 5.0, 10.0],
        "fibre_angle_deg": PAPER_THETAS,
        "d_max": [1.0, 1.5, 2.0],
        "weight": ["cubic", "quartic"],
    },
    "node-density": {
        "rake_deg": [5.0],
        "fibre_angle_deg": [15.0, 45.0, 90.0],
        "nodes": [4000, 9288, 16000, 40000],
        "failure_model": ["seed", "nonlocal"],
    },
}


@dataclass(frozen=True)
class Sweep:
    base: dict
    axes: dict
    max_cases: int = MAX_CASES
    #: what one source of the sweep's settings replaced of another (`build_sweep`), for the user
    notes: tuple[str, ...] = field(default=(), compare=False)

    @property
    def n_cases(self) -> int:
        return math.prod(len(v) for v in self.axes.values())

    def check_size(self) -> None:
        n = self.n_cases
        if n > self.max_cases:
            sizes = " x ".join(f"{len(v)} {k}" for k, v in self.axes.items())
            raise EfgcutError(
                f"the sweep has {n:,} cases ({sizes}), more than the limit of {self.max_cases:,}. "
                "Fix: sweep fewer values, or raise the limit with --max-cases"
            )

    def cases(self) -> list[dict]:
        """Every combination of the axes on top of the base settings, validated, each once."""
        self.check_size()
        keys = list(self.axes)
        out, seen = [], set()
        for values in itertools.product(*(self.axes[k] for k in keys)):
            settings = {**self.base, **dict(zip(keys, values))}
            cid = case_id(settings)  # validates: a bad value stops the sweep before it starts
            if cid not in seen:  # two spellings of one case (5 and 5.0) run once
                seen.add(cid)
                out.append(settings)
        return out

    def merged(self) -> list[tuple[dict, dict]]:
        """(settings, the settings of the case they duplicate) for each combination of the axes
        that is a case already listed (e.g. two node targets that build the same cloud): run once."""
        keys = list(self.axes)
        first: dict[str, dict] = {}
        out = []
        for values in itertools.product(*(self.axes[k] for k in keys)):
            swept = dict(zip(keys, values))
            kept = first.setdefault(case_id({**self.base, **swept}), swept)
            if kept is not swept:
                out.append((swept, kept))
        return out

    def definition(self) -> dict:
        return {"base": self.base, "axes": self.axes}


def case_id(settings: dict) -> str:
    """A stable folder name: readable swept values plus a hash of every setting that changes the
    result. The resource limits bound a run but do not change its result; a material file enters
    by the constants it gives, not by its path; `nodes` is a target, so it enters as the cloud it
    builds (two targets that build the same cloud are one case)."""
    c = make_case(**settings)
    identity = c.model_dump(mode="json", exclude={*IDENTITY_EXCLUDED, "nodes"})
    identity["cloud_finest_cell_mm"] = f"{finest_spacing(c):.12g}"
    digest = hashlib.sha1(json.dumps(identity, sort_keys=True).encode()).hexdigest()[:10]
    return f"rake{c.rake_deg:g}-theta{c.fibre_angle_deg:g}-{digest}"


def build_sweep(study: str | None, axes_text: dict[str, str], config: Path | None, max_cases: int = MAX_CASES) -> Sweep:
    """The sweep of a --study, a --config file (base settings and [sweep] axes) and the command
    line's lists (axes_text: setting -> "V1,V2"), in that order of precedence: a setting named by
    a later one replaces the earlier one's value or axis, with a note saying so (`Sweep.notes`)."""
    layers: list[tuple[str, dict, dict]] = []
    if study:
        if study not in STUDIES:
            raise EfgcutError(f"unknown study {study!r}. Known studies: {', '.join(STUDIES)}")
        layers.append((f"--study {study}", {}, dict(STUDIES[study])))
    if config:
        layers.append((f"the config file {config}", *_from_toml(config)))
    command_line = {canonical_key(key): parse_values(key, text) for key, text in axes_text.items()}
    layers.append(("the command line", {}, command_line))
    base, axes, notes = _layered(layers)
    if not axes:
        axes = dict(STUDIES["paper-forces"])
    for key, values in axes.items():
        if not isinstance(values, list) or not values:
            raise EfgcutError(f"sweep axis {key!r} needs a non-empty list of values")
    axes = {key: unique_values(values) for key, values in axes.items()}
    sweep = Sweep(base=base, axes=axes, max_cases=max_cases, notes=tuple(notes))
    sweep.check_size()
    for settings in sweep.cases():  # an oversized case is refused before any case starts
        check_resources(make_case(**settings))
    return sweep


def _layered(layers: list[tuple[str, dict, dict]]) -> tuple[dict, dict, list[str]]:
    """(base, axes, notes) of layers [(where, base, axes)] from the lowest precedence up: each
    setting keeps the value or axis of the last layer that names it."""
    base: dict = {}
    axes: dict = {}
    origin: dict[str, str] = {}
    notes = []
    for where, layer_base, layer_axes in layers:
        for key, value, is_axis in [(k, v, False) for k, v in layer_base.items()] + [
            (k, v, True) for k, v in layer_axes.items()
        ]:
            if key in origin:
                old = axes.get(key, base.get(key))
                if old != value:
                    notes.append(f"note: {key} = {value!r} of {where} replaces {key} = {old!r} of {origin[key]}")
            base.pop(key, None)
            axes.pop(key, None)
            (axes if is_axis else base)[key] = value
            origin[key] = where
    return base, axes, notes


def _from_toml(path: Path) -> tuple[dict, dict]:
    """Base settings and the [sweep] table's axes of a sweep config file. A setting is given once
    in the file: twice in [sweep] (by its name and an alias), or both fixed and in [sweep], is
    refused naming both lines."""
    from ..cutting.config import load_config, one_place
    from ..cutting.config.toml_file import expected, key_line, line_text, place, read_text, value_problem

    base = load_config(path, extra_tables=("sweep",))
    sweep = base.pop("sweep", {}) or {}
    text = read_text(Path(path), "config file")
    given = one_place([(key, values, place(path, text, "sweep", key)) for key, values in sweep.items()])
    raw_key = {canonical_key(key): key for key in sweep}
    axes = {}
    for k, values in given.items():
        if k in base:
            table = "case" if key_line(text, "case", k) else None
            raise EfgcutError(
                f"config file {path}: {k} is given twice, as a fixed value "
                f"({'under [case]' if table else 'at the top level'}, {line_text(text, table, k)}) and as an axis "
                f"of [sweep] ({line_text(text, 'sweep', raw_key[k])}). Fix: give it once: in [sweep] to sweep it"
            )
        if not isinstance(values, list) or not values:
            raise EfgcutError(
                f"{place(path, text, 'sweep', raw_key[k])}: sweep axis {raw_key[k]!r} must be a non-empty list, "
                f"got {values!r}"
            )
        for v in values:
            problem = value_problem(v, 1 if is_table_setting(k) else 0)
            if problem:
                raise EfgcutError(
                    f"{place(path, text, 'sweep', raw_key[k])}: an item of {raw_key[k]}: {problem}. "
                    f"Fix: give a list of values, each {expected(k)}"
                )
        axes[k] = [tuple(v) if isinstance(v, list) else v for v in values] if is_table_setting(k) else values
    return base, axes
