"""What the settings are called and how they are described: units, option names, allowed ranges,
choices, the derived values' table, and the messages that name a setting and its fix."""

from __future__ import annotations

from typing import Literal, get_origin

from pydantic import ValidationError

from ...errors import EfgcutError, SettingError
from .case import OPTION_NAMES, CuttingCase, DerivedSettings

__all__ = [
    "IDENTITY_EXCLUDED",
    "LIMIT_SETTINGS",
    "OPTION_NAMES",
    "allowed_range",
    "choices",
    "derived_table",
    "make_case",
    "unit",
]

#: Settings that bound the estimate but do not change the result: left out of a case's identity.
LIMIT_SETTINGS = ("max_memory_mb", "max_hours")
#: Settings left out of a case's identity (sweep case ids, run folder names): the limits, and the
#: path of a material file, whose content enters through the constants it fills in.
IDENTITY_EXCLUDED = (*LIMIT_SETTINGS, "material_file")


def unit(name: str) -> str:
    """The unit of a setting ('-' for a number without one)."""
    return (CuttingCase.model_fields[name].json_schema_extra or {}).get("unit", "-")


def choices(name: str) -> list[str]:
    """The values a choice setting takes (e.g. weight: cubic, quartic); [] for any other setting."""
    annotation = CuttingCase.model_fields[name].annotation
    return [str(a) for a in annotation.__args__] if get_origin(annotation) is Literal else []


def _bounds(name: str) -> list:
    field = CuttingCase.model_fields[name]
    metadata = list(field.metadata)
    for arg in getattr(field.annotation, "__args__", ()):  # tuple[Annotated[float, Field(...)], ...]
        metadata += list(getattr(arg, "__metadata__", ()))
        for inner in getattr(arg, "__metadata__", ()):
            metadata += list(getattr(inner, "metadata", ()))
    return metadata


def allowed_range(name: str) -> str:
    """The declared range of a setting as text, e.g. '-30 .. 45' or '> 0 and <= 100' (items of a
    tuple setting: their range), '' if unbounded."""
    lo = hi = None
    for m in _bounds(name):
        for attr, text in (("ge", ">="), ("gt", ">")):
            if getattr(m, attr, None) is not None:
                lo = (text, getattr(m, attr))
        for attr, text in (("le", "<="), ("lt", "<")):
            if getattr(m, attr, None) is not None:
                hi = (text, getattr(m, attr))
    if lo and hi and lo[0] == ">=" and hi[0] == "<=":
        return f"{_num(lo[1])} .. {_num(hi[1])}"
    return " and ".join(f"{bound[0]} {_num(bound[1])}" for bound in (lo, hi) if bound)


def _num(v: float) -> str:
    return f"{int(v):,}" if float(v).is_integer() and abs(v) >= 1e4 else f"{v:g}"


def derived_table(case: CuttingCase) -> list[tuple[str, object, str, str]]:
    """(name, value, unit, why) of each derived value of a case (`CuttingCase.derived`)."""
    d = case.derived
    return [(name, getattr(d, name), DerivedSettings.UNITS[name], d.why[name]) for name in DerivedSettings.UNITS]


def make_case(**settings) -> CuttingCase:
    """CuttingCase from keyword settings, turning validation errors into SettingError messages."""
    try:
        return CuttingCase(**settings)
    except ValidationError as err:
        raise _as_setting_error(err) from None


def _as_setting_error(err: ValidationError) -> EfgcutError:
    first = err.errors()[0]
    ctx = first.get("ctx", {})
    inner = ctx.get("error") if isinstance(ctx, dict) else None
    if isinstance(inner, EfgcutError):
        return inner
    loc = [p for p in first["loc"]]
    key = str(loc[0]) if loc else "config"
    if first["type"] == "extra_forbidden":
        valid = ", ".join(sorted(CuttingCase.model_fields))
        return SettingError(key, "is not a known setting", f"use one of: {valid}")
    if key not in CuttingCase.model_fields:
        return SettingError(
            key, f"{first['msg']} (got {first.get('input')!r})", "see docs/settings.md for valid values"
        )
    field = CuttingCase.model_fields[key]
    shown = "" if unit(key) == "-" else f" {unit(key)}"
    problem, allowed, fixes = _problem(first, key, loc, shown)
    if allowed:
        problem += f"; allowed: {allowed}{shown}"
    default = field.default if not isinstance(field.default, tuple) else list(field.default)
    return SettingError(
        key,
        f"{problem} ({field.description})",
        f"{_fix(allowed, fixes, shown)} (default {default})",
        option=OPTION_NAMES.get(key),
    )


def _problem(first: dict, key: str, loc: list, shown: str) -> tuple[str, str, list[str]]:
    """(what is wrong, the allowed range to name, the choices to offer) of one pydantic error."""
    what = f"item {loc[1] + 1} of {key}" if len(loc) > 1 and isinstance(loc[1], int) else key
    got, kind = first.get("input"), first["type"]
    allowed, offered = allowed_range(key), choices(key)
    if kind == "finite_number":
        return f"{what} = {got!r} is not a finite number", allowed, offered
    if offered and kind == "literal_error":
        return f"{got!r} is not one of {', '.join(offered)}", allowed, offered
    if kind in ("too_short", "too_long") or (kind == "missing" and len(loc) > 1):
        args = getattr(CuttingCase.model_fields[key].annotation, "__args__", ())
        size = "at least 1" if Ellipsis in args else str(len(args))
        count = len(got) if hasattr(got, "__len__") else "?"
        # the count is wrong, not the items' range
        return f"{key} = {got!r} has {count} items; it needs {size}", "", [f"{size} values"]
    if kind in ("greater_than", "greater_than_equal", "less_than", "less_than_equal"):
        return f"{what} = {got!r}{shown} is out of range", allowed, offered
    return f"{what} = {got!r}: {first['msg'].lower()}", allowed, offered


def _fix(allowed: str, offered: list[str], shown: str) -> str:
    if offered and offered[0].endswith(" values"):
        return f"give {offered[0]}"
    if offered:
        return f"use one of {', '.join(offered)}"
    if allowed:
        return f"use a value {allowed}{shown}" if allowed[0] in "<>" else f"use a value in {allowed}{shown}"
    return "give a valid value"
