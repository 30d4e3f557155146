"""Sweep definitions: a base case, axes (setting -> list of values), full factorial, stable case ids."""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import get_origin

from ..cutting.config import LIMIT_SETTINGS, OPTION_NAMES, CuttingCase, make_case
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

#: Short option names accepted on the command line and in [sweep] tables: the CLI's option names.
ALIASES = {**{option: name for name, option in OPTION_NAMES.items()}, "theta": "fibre_angle_deg"}


def canonical_key(key: str) -> str:
    key = ALIASES.get(key, key).replace("-", "_")
    if key not in CuttingCase.model_fields:
        raise EfgcutError(f"{key!r} is not a setting. Valid settings: {', '.join(sorted(CuttingCase.model_fields))}")
    return key


def _items(key: str, text: str, what: str) -> list[str]:
    items = [t.strip() for t in str(text).split(",")]
    if any(not t for t in items):
        raise EfgcutError(f"{what} for {key!r} is empty or has an empty item: {text!r}. Fix: give values like 0,5,10")
    return items


def _typed(key: str, t: str, text: str, what: str):
    kind = CuttingCase.model_fields[key].annotation
    whole = kind is int or kind == int | None  # an optional count such as chips is a count too
    try:
        if whole:
            return int(t)
        if kind is float or "float" in str(kind):
            return float(t)
        return t
    except ValueError:
        raise EfgcutError(
            f"{what} for {key!r}: {t!r} is not a valid value (in {text!r}). "
            f"Fix: give {'whole numbers' if whole else 'numbers'}"
        ) from None


def _is_table(key: str) -> bool:
    return get_origin(CuttingCase.model_fields[key].annotation) is tuple


def parse_values(key: str, text: str) -> list:
    """'0,5,10' -> [0.0, 5.0, 10.0] typed by the setting, duplicates dropped (a repeated value
    would run the same case twice); refuses empty items."""
    key = canonical_key(key)
    if _is_table(key):
        raise EfgcutError(
            f"sweep list for {key!r}: {key} is a table of values, which a comma list cannot sweep. "
            "Fix: give its values as a list of lists in the [sweep] table of --config"
        )
    values = [_typed(key, t, text, "sweep list") for t in _items(key, text, "sweep list")]
    return _unique(values)


def parse_setting(key: str, text: str) -> tuple[str, object]:
    """One `--set KEY=VALUE` of a run: the setting's name and its typed value (a table setting
    such as normal_strength takes V1,V2,...)."""
    key = canonical_key(key)
    items = _items(key, text, "--set value")
    if _is_table(key):
        return key, tuple(float(_typed("E1", t, text, "--set value")) for t in items)
    if len(items) != 1:
        raise EfgcutError(f"--set {key}={text}: a run takes one value. Fix: use `efgcut sweep` to run several")
    return key, _typed(key, items[0], text, "--set value")


def _unique(values: list) -> list:
    seen, out = set(), []
    for v in values:
        marker = json.dumps(v, sort_keys=True)
        if marker not in seen:
            seen.add(marker)
            out.append(v)
    return out


@dataclass(frozen=True)
class Sweep:
    base: dict
    axes: dict
    max_cases: int = MAX_CASES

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

    def definition(self) -> dict:
        return {"base": self.base, "axes": self.axes}


def case_id(settings: dict) -> str:
    """A stable folder name: readable swept values plus a hash of every setting."""
    c = make_case(**settings)
    # the resource limits bound a run but do not change its result: not part of its identity
    digest = hashlib.sha1(
        json.dumps(c.model_dump(mode="json", exclude=set(LIMIT_SETTINGS)), sort_keys=True).encode()
    ).hexdigest()[:10]
    return f"rake{c.rake_deg:g}-theta{c.fibre_angle_deg:g}-{digest}"


def build_sweep(study: str | None, axes_text: dict[str, str], config: Path | None, max_cases: int = MAX_CASES) -> Sweep:
    base: dict = {}
    axes: dict = {}
    if config:
        base, axes = _from_toml(config)
    if study:
        if study not in STUDIES:
            raise EfgcutError(f"unknown study {study!r}. Known studies: {', '.join(STUDIES)}")
        axes = {**STUDIES[study], **axes}
    for key, text in axes_text.items():
        axes[canonical_key(key)] = parse_values(key, text)
    if not axes:
        axes = dict(STUDIES["paper-forces"])
    for key, values in axes.items():
        if not isinstance(values, list) or not values:
            raise EfgcutError(f"sweep axis {key!r} needs a non-empty list of values")
    axes = {key: _unique(values) for key, values in axes.items()}
    sweep = Sweep(base=base, axes=axes, max_cases=max_cases)
    sweep.check_size()
    for settings in sweep.cases():  # an oversized case is refused before any case starts
        check_resources(make_case(**settings))
    return sweep


def _from_toml(path: Path) -> tuple[dict, dict]:
    """Base settings and the [sweep] table's axes of a sweep config file."""
    from ..cutting.config import load_config

    base = load_config(path, extra_tables=("sweep",))
    sweep = base.pop("sweep", {}) or {}
    if not isinstance(sweep, dict):
        raise EfgcutError(f"config file {path}: [sweep] must be a table of setting = [values]")
    axes = {}
    for key, values in sweep.items():
        k = canonical_key(key)
        if not isinstance(values, list) or not values:
            raise EfgcutError(f"config file {path}: sweep axis {key!r} must be a non-empty list, got {values!r}")
        axes[k] = [tuple(v) if isinstance(v, list) else v for v in values] if _is_table(k) else values
    return base, axes
