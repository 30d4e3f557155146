"""Settings given as text on the command line or in a sweep's lists: `--set KEY=VALUE`,
`--rake 0,5,10`. Names may be the CLI's option names (`rake`, `fibre-angle`) or `theta`; values are
typed by the setting's declared type, and every mistake gets a message that names the setting."""

from __future__ import annotations

import json
from typing import get_origin

from ...errors import EfgcutError
from .case import OPTION_NAMES, CuttingCase
from .metadata import choices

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
        values = ",".join(choices(key)[:2]) or "0,5,10"
        example = (
            f"give values like --{OPTION_NAMES[key]} {values}"
            if what == "sweep list" and key in OPTION_NAMES
            else f"give values like --set {key}={values}"
            if what == "sweep list"
            else f"give one value, e.g. --set {key}={_example(key)}"
        )
        raise EfgcutError(f"{what} for {key!r} is empty or has an empty item: {text!r}. Fix: {example}")
    return items


def _example(key: str) -> str:
    """The setting's default as text (an example value that is valid), or 'VALUE'."""
    default = CuttingCase.model_fields[key].default
    if isinstance(default, tuple):
        return ",".join(f"{v:g}" for v in default)
    return "VALUE" if default is None else f"{default:g}" if isinstance(default, float) else str(default)


def number_kind(key: str) -> str | None:
    """What number a setting takes: "whole" (a count, an optional one such as chips too),
    "number" (a real, alone, optional or in a table), or None (a text or a choice)."""
    kind = CuttingCase.model_fields[key].annotation
    if kind is int or kind == int | None:
        return "whole"
    if kind is float or "float" in str(kind):
        return "number"
    return None


def _typed(key: str, t: str, text: str, what: str):
    kind = number_kind(key)
    whole = kind == "whole"
    try:
        if whole:
            return int(t)
        if kind == "number":
            return float(t)
        return t
    except ValueError:
        example = f", e.g. --set {key}={_example(key)}" if is_table_setting(key) else ""
        raise EfgcutError(
            f"{what} for {key!r}: {t!r} is not a valid value (in {text!r}). "
            f"Fix: give {'whole numbers' if whole else 'numbers'}{example}"
        ) from None


def is_table_setting(key: str) -> bool:
    return get_origin(CuttingCase.model_fields[key].annotation) is tuple


def parse_values(key: str, text: str) -> list:
    """'0,5,10' -> [0.0, 5.0, 10.0] typed by the setting, duplicates dropped (a repeated value
    would run the same case twice); refuses empty items."""
    key = canonical_key(key)
    if is_table_setting(key):
        raise EfgcutError(
            f"sweep list for {key!r}: {key} is a table of values, which a comma list cannot sweep. "
            "Fix: give its values as a list of lists in the [sweep] table of --config"
        )
    values = [_typed(key, t, text, "sweep list") for t in _items(key, text, "sweep list")]
    return unique_values(values)


def parse_setting(key: str, text: str) -> tuple[str, object]:
    """One `--set KEY=VALUE` of a run: the setting's name and its typed value (a table setting
    such as normal_strength takes V1,V2,...)."""
    key = canonical_key(key)
    items = _items(key, text, "--set value")
    if is_table_setting(key):
        return key, tuple(float(_typed(key, t, text, "--set value")) for t in items)
    if len(items) != 1:
        raise EfgcutError(f"--set {key}={text}: a run takes one value. Fix: use `efgcut sweep` to run several")
    return key, _typed(key, items[0], text, "--set value")


def unique_values(values: list) -> list:
    """values in order, each once; -0.0 is 0.0 (a float that is 0 is one value)."""
    seen, out = set(), []
    for v in values:
        if isinstance(v, float):
            v += 0.0
        marker = json.dumps(v, sort_keys=True)
        if marker not in seen:
            seen.add(marker)
            out.append(v)
    return out


def one_place(given: list[tuple[str, object, str]]) -> dict:
    """{setting: value} of the settings given in one place (one command line, one table of a
    file), each named by its key or an alias and given there once: (key, value, how it was given)
    for each. A setting given twice in one place (`--rake 5 --set rake_deg=10`, `rake` and
    `rake_deg` in one [sweep] table) is refused naming both, since neither is more deliberate."""
    out: dict = {}
    where: dict[str, str] = {}
    for key, value, how in given:
        name = canonical_key(key)
        if name in where:
            raise EfgcutError(
                f"setting {name!r} is given twice, as {where[name]} and as {how}. Fix: give it once "
                "(a command line overrides a config file; within one of them each setting goes once)"
            )
        out[name], where[name] = value, how
    return out
