"""Sweep definitions: a base case, axes (setting -> list of values), full factorial, stable case ids."""

from __future__ import annotations

import hashlib
import itertools
import json
from dataclasses import dataclass
from pathlib import Path

from ..cutting.config import CuttingCase, make_case
from ..errors import EfgcutError

#: The seed's studies (sec. 4): forces against fibre angle at three rakes, the d_max x weight
#: factorial, and the node-density study at rake 5.
SEED_THETAS = [0.0, 15.0, 30.0, 45.0, 60.0, 75.0, 90.0]
STUDIES: dict[str, dict[str, list]] = {
    "paper-forces": {"rake_deg": [0.0, 5.0, 10.0], "fibre_angle_deg": SEED_THETAS},
    "dmax-weight": {"rake_deg": [0.0, 5.0, 10.0], "fibre_angle_deg": SEED_THETAS, "d_max": [1.0, 1.5, 2.0],
                    "weight": ["cubic", "quartic"]},
    "node-density": {"rake_deg": [5.0], "fibre_angle_deg": SEED_THETAS, "nodes": [2000, 4000, 9288, 16000, 25000]},
}

#: Short option names accepted on the command line and in [sweep] tables.
ALIASES = {"rake": "rake_deg", "fibre-angle": "fibre_angle_deg", "theta": "fibre_angle_deg", "depth": "depth_mm",
           "clearance": "clearance_deg", "edge-radius": "edge_radius_mm", "dmax": "d_max"}


def canonical_key(key: str) -> str:
    key = ALIASES.get(key, key).replace("-", "_")
    if key not in CuttingCase.model_fields:
        raise EfgcutError(f"sweep axis {key!r} is not a setting. Valid settings: {', '.join(sorted(CuttingCase.model_fields))}")
    return key


def parse_values(key: str, text: str) -> list:
    """'0,5,10' -> [0.0, 5.0, 10.0] typed by the setting; refuses empty items."""
    key = canonical_key(key)
    items = [t.strip() for t in str(text).split(",")]
    if not items or any(not t for t in items):
        raise EfgcutError(f"sweep list for {key!r} is empty or has an empty item: {text!r}. Give values like 0,5,10")
    field = CuttingCase.model_fields[key]
    kind = field.annotation
    out = []
    for t in items:
        try:
            if kind is int or (kind is not None and getattr(kind, "__name__", "") == "int"):
                out.append(int(t))
            elif kind is float or "float" in str(kind):
                out.append(float(t))
            else:
                out.append(t)
        except ValueError:
            raise EfgcutError(f"sweep list for {key!r}: {t!r} is not a valid value (in {text!r})") from None
    return out


@dataclass(frozen=True)
class Sweep:
    base: dict
    axes: dict

    def cases(self) -> list[dict]:
        """Every combination of the axes on top of the base settings, validated."""
        keys = list(self.axes)
        out = []
        for values in itertools.product(*(self.axes[k] for k in keys)):
            settings = {**self.base, **dict(zip(keys, values))}
            make_case(**settings)  # validate now: a bad value stops the sweep before it starts
            out.append(settings)
        return out

    def definition(self) -> dict:
        return {"base": self.base, "axes": self.axes}


def case_id(settings: dict) -> str:
    """A stable folder name: readable swept values plus a hash of every setting."""
    c = make_case(**settings)
    digest = hashlib.sha1(json.dumps(c.model_dump(mode="json"), sort_keys=True).encode()).hexdigest()[:10]
    return f"rake{c.rake_deg:g}-theta{c.fibre_angle_deg:g}-{digest}"


def build_sweep(study: str | None, axes_text: dict[str, str], config: Path | None) -> Sweep:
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
    return Sweep(base=base, axes=axes)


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
        axes[k] = values
    return base, axes
