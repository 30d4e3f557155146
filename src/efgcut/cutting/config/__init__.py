"""Settings of one cutting case, validated once, with messages that name the setting and the fix.

By job: `case` (the fields, their declared ranges and the pure checks that relate two settings;
the derived values), `metadata` (units, option names, allowed ranges, choices, the messages of
`make_case`), `text` (settings given as command-line text) and `toml_file` (`load_config`).
Every name is importable from here. The estimate of memory and time (`check_resources`, the one
part that reads the host) needs the workpiece's grid, so it lives above the geometry, in
`efgcut.cutting.resources`.
"""

from ...material.library import UD_GFRP_DATA as _PAPER
from .case import Angle, CuttingCase, DerivedSettings, Fraction, Strength
from .metadata import (
    IDENTITY_EXCLUDED,
    LIMIT_SETTINGS,
    OPTION_NAMES,
    allowed_range,
    choices,
    derived_table,
    make_case,
    unit,
)
from .text import ALIASES, canonical_key, one_place, parse_setting, parse_values
from .toml_file import load_config, read_text

#: The paper's Table 1: strengths on the cutting plane (MPa) against fibre angle (deg).
TABLE1_THETA = _PAPER.strength_theta_deg
TABLE1_NORMAL = _PAPER.normal_strength
TABLE1_SHEAR = _PAPER.shear_strength

__all__ = [
    "ALIASES",
    "canonical_key",
    "one_place",
    "parse_setting",
    "parse_values",
    "Angle",
    "CuttingCase",
    "DerivedSettings",
    "Fraction",
    "IDENTITY_EXCLUDED",
    "LIMIT_SETTINGS",
    "OPTION_NAMES",
    "Strength",
    "TABLE1_NORMAL",
    "TABLE1_SHEAR",
    "TABLE1_THETA",
    "allowed_range",
    "choices",
    "derived_table",
    "load_config",
    "make_case",
    "read_text",
    "unit",
]
