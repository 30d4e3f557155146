"""Settings of one cutting case, validated once, with messages that name the setting and the fix.

By job: `case` (the fields, their declared ranges and the pure checks that relate two settings;
the derived values), `metadata` (units, option names, allowed ranges, choices, the messages of
`make_case`), `resources` (the estimate of memory and time and `check_resources`, the one part
that reads the host) and `toml_file` (`load_config`). Every name is importable from here.
"""

from ...material.library import UD_GFRP_DATA as _PAPER
from .case import Angle, CuttingCase, DerivedSettings, Fraction, Strength
from .metadata import LIMIT_SETTINGS, OPTION_NAMES, allowed_range, choices, derived_table, make_case, unit
from .resources import (
    BASE_MB,
    DEFAULT_NODES,
    MB_PER_NODE,
    MB_PER_POINT,
    SECONDS_AT_DEFAULT,
    check_resources,
    estimate,
    estimated_nodes,
    machine_memory_mb,
    theta_cost_factor,
)
from .toml_file import load_config, read_text

#: The paper's Table 1: strengths on the cutting plane (MPa) against fibre angle (deg).
TABLE1_THETA = _PAPER.strength_theta_deg
TABLE1_NORMAL = _PAPER.normal_strength
TABLE1_SHEAR = _PAPER.shear_strength

__all__ = [
    "Angle",
    "BASE_MB",
    "CuttingCase",
    "DEFAULT_NODES",
    "DerivedSettings",
    "Fraction",
    "LIMIT_SETTINGS",
    "MB_PER_NODE",
    "MB_PER_POINT",
    "OPTION_NAMES",
    "SECONDS_AT_DEFAULT",
    "Strength",
    "TABLE1_NORMAL",
    "TABLE1_SHEAR",
    "TABLE1_THETA",
    "allowed_range",
    "check_resources",
    "choices",
    "derived_table",
    "estimate",
    "estimated_nodes",
    "load_config",
    "machine_memory_mb",
    "make_case",
    "read_text",
    "theta_cost_factor",
    "unit",
]
