"""Settings from a TOML file: any subset of the case's settings, unknown keys refused."""

from __future__ import annotations

import tomllib
from pathlib import Path

from ...errors import EfgcutError
from .case import CuttingCase


def read_text(path: Path, what: str) -> str:
    """A text file's contents, or an EfgcutError naming `what` and the path with the fix."""
    try:
        return path.read_text(encoding="utf-8")
    except UnicodeDecodeError as err:
        raise EfgcutError(f"{what} {path}: is not UTF-8 text (byte {err.start}). Fix: save it as UTF-8") from None
    except IsADirectoryError:
        raise EfgcutError(f"{what} {path}: is a folder. Fix: give the path of a TOML file") from None
    except OSError as err:
        raise EfgcutError(f"{what} {path}: cannot be read ({err.strerror}). Fix: check the path") from None


def load_config(path: Path, extra_tables: tuple[str, ...] = ()) -> dict:
    """Read settings from a TOML file (flat keys as in CuttingCase, or under a [case] table; a
    [material] table is the user's material, a relative material_file is relative to this file).

    Tables named in extra_tables (e.g. 'sweep') are not settings: they are returned under their
    own key, unchecked, for the caller to interpret.
    """
    path = Path(path)
    text = read_text(path, "config file")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise EfgcutError(f"config file {path} does not parse: {err}. Fix the TOML syntax at that line.") from None
    extras = {name: data.pop(name) for name in extra_tables if name in data}
    if "case" in data and isinstance(data["case"], dict):
        data = {**{k: v for k, v in data.items() if k != "case"}, **data["case"]}
    if isinstance(data.get("material_file"), str) and not Path(data["material_file"]).is_absolute():
        # a material file named in a case file is found next to it, wherever efgcut runs
        data["material_file"] = str(path.parent / data["material_file"])
    unknown = sorted(set(data) - set(CuttingCase.model_fields))
    if unknown:
        raise EfgcutError(
            f"config file {path}: unknown key(s) {', '.join(unknown)}. "
            f"Valid keys: {', '.join(sorted(CuttingCase.model_fields))}."
        )
    return {**data, **extras}
