"""Settings from a TOML file: any subset of the case's settings, unknown keys refused.

The layout of a file (`LAYOUT`): settings as `key = value` at the top level or under one `[case]`
table, and for `efgcut sweep` one `[sweep]` table of `key = [values]`. A setting is given once in
a file (at the top level and under `[case]` is refused, naming both lines); every value is a
number, a text or, for a table setting, a list of them, so that nothing in a file is read as
something it is not (a boolean as 1, a date, a table, lists inside lists).
"""

from __future__ import annotations

import datetime
import re
import tomllib
from pathlib import Path

from ...errors import EfgcutError
from .case import CuttingCase
from .metadata import choices
from .text import ALIASES, is_table_setting, number_kind

LAYOUT = (
    "settings as `key = value` at the top level or under one [case] table, and for `efgcut sweep` "
    "one [sweep] table of `key = [value, ...]`"
)
#: The tables a config file may hold (besides top-level settings).
TABLES = ("case", "sweep")


def read_text(path: Path, what: str, kind: str = "a TOML file", error: type[EfgcutError] = EfgcutError) -> str:
    """A text file's contents (a UTF-8 byte-order mark dropped), or an `error` naming `what` and
    the path with the fix (kind: what the path should name, for a folder given instead)."""
    try:
        return path.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError as err:
        raise error(f"{what} {path}: is not UTF-8 text (byte {err.start}). Fix: save it as UTF-8") from None
    except IsADirectoryError:
        raise error(f"{what} {path}: is a folder. Fix: give the path of {kind}") from None
    except OSError as err:
        raise error(f"{what} {path}: cannot be read ({err.strerror}). Fix: check the path") from None


def key_line(text: str, table: str | None, key: str) -> int | None:
    """The line (1-based) at which `key = ...` is written in [table] (None: at the top level), or
    None if it cannot be found (a dotted or quoted key written some other way)."""
    current = None
    pattern = re.compile(rf"""^\s*(?:{re.escape(key)}|"{re.escape(key)}"|'{re.escape(key)}')\s*=""")
    for number, line in enumerate(text.splitlines(), start=1):
        header = re.match(r"^\s*\[\s*([^\[\]]+?)\s*\]", line)
        if header:
            current = header.group(1).strip("\"'")
        elif current == table and pattern.match(line):
            return number
    return None


def line_text(text: str, table: str | None, key: str) -> str:
    """'line N' of a key, or 'somewhere' if it cannot be found."""
    line = key_line(text, table, key)
    return f"line {line}" if line else "somewhere"


def place(path: Path, text: str, table: str | None, key: str) -> str:
    """Where a key is given, in words: 'config file F, line 3 (under [case])'."""
    return f"config file {path}, {line_text(text, table, key)} ({f'under [{table}]' if table else 'at the top level'})"


def _parse(text: str, path: Path) -> dict:
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise EfgcutError(f"config file {path} does not parse: {err}. Fix the TOML syntax at that line.") from None
    except RecursionError:
        raise EfgcutError(
            f"config file {path}: lists or inline tables are nested too deeply to read. "
            "Fix: no setting takes more than a list (a sweep of a table setting: a list of lists)"
        ) from None


def _layout_error(path: Path, problem: str) -> EfgcutError:
    return EfgcutError(f"config file {path}: {problem}. The layout of a config file is: {LAYOUT}")


def _check_tables(data: dict, path: Path, extra_tables: tuple[str, ...]) -> None:
    for name in TABLES:
        if isinstance(data.get(name), list) and all(isinstance(v, dict) for v in data[name]):
            one = "one case (one [case] table)" if name == "case" else "one [sweep] table"
            raise _layout_error(path, f"[[{name}]] is an array of tables, where a file holds {one}")
        if name in data and not isinstance(data[name], dict):
            raise _layout_error(path, f"{name} = {data[name]!r} is a value, where [{name}] must be a table")
    if "sweep" in data and "sweep" not in extra_tables:
        raise EfgcutError(
            f"config file {path}: its [sweep] table is read by `efgcut sweep` only; this command runs one case. "
            f"Fix: run `efgcut sweep --config {path}`, or remove the [sweep] table"
        )
    other = sorted(k for k, v in data.items() if isinstance(v, dict) and k not in (*TABLES, *CuttingCase.model_fields))
    other += sorted(
        f"case.{k}"
        for k, v in data.get("case", {}).items()
        if isinstance(v, dict) and k not in CuttingCase.model_fields
    )
    if other:
        raise _layout_error(path, f"[{other[0]}] is not a table efgcut reads")


def _check_unknown(keys, path: Path) -> None:
    unknown = sorted(set(keys) - set(CuttingCase.model_fields))
    if not unknown:
        return
    aliases = {k: ALIASES.get(k) or ALIASES.get(k.replace("_", "-")) for k in unknown}
    hints = [f"{k} is {alias}" for k, alias in aliases.items() if alias]
    hint = f" The short names are for the command line and [sweep]: {', '.join(hints)} here." if hints else ""
    raise EfgcutError(
        f"config file {path}: unknown key(s) {', '.join(unknown)}.{hint} "
        f"Valid keys: {', '.join(sorted(CuttingCase.model_fields))}."
    )


def value_problem(value, depth_allowed: int) -> str | None:
    """Why value cannot be a setting's value in a file (None if it can): numbers and text, in
    lists at most depth_allowed deep. Walks the value without recursion (any depth)."""
    stack = [(value, 0)]
    while stack:
        v, depth = stack.pop()
        if isinstance(v, bool):
            return f"{'true' if v else 'false'} is a true/false value, and no setting is one"
        if isinstance(v, (datetime.date, datetime.time)):  # datetime is a date
            return f"{v.isoformat()} is a date or time, and no setting is one"
        if isinstance(v, dict):
            return "an inline table {...} is not a setting's value"
        if isinstance(v, list):
            if depth >= depth_allowed:
                kind = ["one value", "a list of values", "a list of lists"][min(depth_allowed, 2)]
                return f"lists are nested {_depth(v) + depth} deep where this key takes {kind}"
            stack.extend((item, depth + 1) for item in v)
    return None


def _depth(value) -> int:
    """How deep lists are nested in value (a list of numbers: 1), without recursion."""
    deepest, stack = 0, [(value, 0)]
    while stack:
        v, depth = stack.pop()
        if isinstance(v, list):
            deepest = max(deepest, depth + 1)
            stack.extend((item, depth + 1) for item in v)
    return deepest


def expected(key: str) -> str:
    """What a setting takes, in words, with its default: 'a number (default 5)'."""
    field = CuttingCase.model_fields[key]
    offered = choices(key)
    if offered:
        kind = f"one of {', '.join(offered)}"
    elif is_table_setting(key):
        kind = "a list of numbers"
    else:
        kind = "a whole number" if number_kind(key) == "whole" else "a number"
    default = field.default
    shown = (
        "unset"
        if default is None
        else "[" + ", ".join(f"{v:g}" for v in default) + "]"
        if isinstance(default, tuple)
        else f"{default:g}"
        if isinstance(default, float)
        else str(default)
    )
    return f"{kind} (default {shown})"


def _quoted_number(key: str, value) -> str | None:
    """Why value is not what a number setting takes in a file: a text, even one that reads as a
    number (TOML says what is a number; "300" in quotes is a text, perhaps a slip)."""
    texts = [v for v in (value if isinstance(value, list) else [value]) if isinstance(v, str)]
    if texts and number_kind(key) is not None:
        return f"{texts[0]!r} is a text in quotes, where {key} takes a number (write it without quotes)"
    return None


def _check_values(settings: dict, where: dict, path: Path, text: str) -> None:
    for key, value in settings.items():
        problem = value_problem(value, 1 if is_table_setting(key) else 0) or _quoted_number(key, value)
        if problem:
            raise EfgcutError(f"{place(path, text, where[key], key)}: {key}: {problem}. Fix: give {expected(key)}")


def load_config(path: Path, extra_tables: tuple[str, ...] = ()) -> dict:
    """Read settings from a TOML file (flat keys as in CuttingCase, or under a [case] table; a
    [material] table is the user's material, a relative material_file is relative to this file).

    Tables named in extra_tables (e.g. 'sweep') are not settings: they are returned under their
    own key, their values unchecked, for the caller to interpret (`efgcut.studies.grid`).
    """
    path = Path(path)
    text = read_text(path, "config file")
    data = _parse(text, path)
    _check_tables(data, path, extra_tables)
    extras = {name: data.pop(name) for name in extra_tables if name in data}
    case = data.pop("case", {})
    twice = sorted(set(data) & set(case))
    if twice:
        key = twice[0]
        raise EfgcutError(
            f"config file {path}: {key} is given twice, at the top level ({line_text(text, None, key)}) and "
            f"under [case] ({line_text(text, 'case', key)}). Fix: give it once (a file's settings go at the top "
            "level or under [case])"
        )
    settings = {**data, **case}
    if isinstance(settings.get("material_file"), str) and not Path(settings["material_file"]).is_absolute():
        # a material file named in a case file is found next to it, wherever efgcut runs
        settings["material_file"] = str(path.parent / settings["material_file"])
    _check_unknown(settings, path)
    # a [material] table is the user's material, checked constant by constant with the case
    values = {k: v for k, v in settings.items() if not (k == "material" and isinstance(v, dict))}
    _check_values(values, {**dict.fromkeys(data), **dict.fromkeys(case, "case")}, path, text)
    return {**settings, **extras}
