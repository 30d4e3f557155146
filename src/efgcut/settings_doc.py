"""The settings reference (docs/settings.md), generated from CuttingCase itself so that it cannot
drift from the code: `efgcut settings --write docs/settings.md` or `python -m efgcut.settings_doc`.
"""

from __future__ import annotations

import sys
from typing import get_origin

from .cutting.config import (
    LIMIT_SETTINGS,
    OPTION_NAMES,
    CuttingCase,
    allowed_range,
    choices,
    derived_table,
    make_case,
    unit,
)

HEADER = """# Settings

Every setting of a cutting case: its TOML key (also `efgcut run --set KEY=VALUE`, and `efgcut sweep
--set KEY=V1,V2` to sweep it), unit, default, allowed range and meaning. A value outside its range,
NaN or inf is refused with a message naming the setting. The limits ({limits}) bound the estimate of
memory and time made before a case is built; they do not change its result.

Where a setting comes from, in `efgcut run`, `sweep` and `settings` alike: within one place (the
command line, or one TOML file) a setting is given once, so the same setting at the top level and
under `[case]`, twice in `[sweep]` (by its name and an alias such as `rake`), both fixed and in
`[sweep]`, or as `--rake` and `--set rake_deg`, is an error that names both; between places the
later one wins, with a note: the command line over the `--config` file over a `--study`, over the
defaults. A TOML value must be a number or a name (a list of them for a table setting): true/false,
dates and inline tables are refused naming the file, line and key.

Generated from `efgcut.cutting.config.CuttingCase` by `efgcut settings --write docs/settings.md`;
a test checks that this file is up to date.

| setting | option | unit | default | allowed | meaning |
|---|---|---|---|---|---|
"""

DERIVED_HEADER = """
## Derived values

What the settings resolve to, unset ones included (`CuttingCase.derived`, and
`efgcut.cutting.config.derived_table(case)`): here for the default case, with the rule of each.

| value | default case | unit | rule |
|---|---|---|---|
"""


def _default(value) -> str:
    if value is None:
        return "unset"
    if isinstance(value, tuple):
        return ", ".join(f"{v:g}" for v in value)
    return f"{value:g}" if isinstance(value, float) else str(value)


def rows() -> list[tuple[str, str, str, str, str, str]]:
    """(setting, option, unit, default, allowed, meaning) of every field, in declaration order."""
    out = []
    for name, field in CuttingCase.model_fields.items():
        if choices(name):
            allowed = " or ".join(f"`{a}`" for a in choices(name))
        else:
            allowed = allowed_range(name) or "any"
            if get_origin(field.annotation) is tuple:
                allowed = f"each {allowed}"
        option = f"`--{OPTION_NAMES[name]}`" if name in OPTION_NAMES else ""
        out.append((f"`{name}`", option, unit(name), _default(field.default), allowed, field.description or ""))
    return out


def derived_rows(case: CuttingCase | None = None) -> list[tuple[str, str, str, str]]:
    """(value, resolved value, unit, rule) of each derived value of a case (default: the default case)."""
    case = case if case is not None else make_case()
    return [(f"`{name}`", _default(value), u, why) for name, value, u, why in derived_table(case)]


def _table(lines: list[tuple[str, ...]]) -> str:
    return "".join("| " + " | ".join(cell.replace("|", "\\|") for cell in row) + " |\n" for row in lines)


def markdown() -> str:
    head = HEADER.format(limits=", ".join(f"`{k}`" for k in LIMIT_SETTINGS))
    return head + _table(rows()) + DERIVED_HEADER + _table(derived_rows())


if __name__ == "__main__":
    sys.stdout.write(markdown())
