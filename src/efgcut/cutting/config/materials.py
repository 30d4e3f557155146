"""Where a case's material constants come from: a named material (`material = "im7-8552"`), a
user's material from a TOML file (`material_file = "my_cfrp.toml"`) or a `[material]` table in the
case file. Each fills the settings E1 ... S12 (and the fracture energies and the cutting-plane
strength table where it has them) that are not given explicitly, before the settings are
validated; a setting given beside it (`--set material=im7-8552 --set E1=165000`) wins.

A material's cutting-plane strength table is its own (measured: the paper's UD-GFRP, or a file's
table) or derived from the lamina strengths the case ends up with (`efgcut.material.cutting_plane`).

The constants land in the case's own fields, so a case's identity (sweep case ids, run folder
names) holds the material's content; the path of a material file does not enter it. A file is
read only while some lamina constant is missing: a case written out (`model_dump`) holds them all
and is rebuilt without the file.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

from ...errors import SettingError
from ...material.library import FRACTURE, MATERIALS, PLANE_TABLE, REQUIRED, derived_plane_table, material_key
from ...material.orthotropic import Strengths

#: The keys of a user's material table: a name and a source (text), then the constants.
TABLE_KEYS = ("name", "source", *REQUIRED, *FRACTURE, *PLANE_TABLE)
DEFAULT_MATERIAL = "ud-gfrp"


def _bad(setting: str, problem: str, fix: str) -> None:
    raise SettingError(setting, problem, fix)


def resolve_material(data: dict, fields: dict) -> dict:
    """The raw settings `data` with the material's constants filled in where not given; fields:
    CuttingCase.model_fields (the ranges a table's values are checked against)."""
    data = dict(data)
    table, path = data.get("material"), data.get("material_file")
    path = path if isinstance(path, str) and path.strip() else None  # anything else: the field's own check
    if isinstance(table, dict):
        if data.get("material_file") is not None:
            _bad(
                "material",
                "a [material] table and material_file are both given",
                "give the material once: the table or the file",
            )
        values = _from_table(table, "the [material] table", "material", fields)
        data["material"] = values.pop("material", "custom")
    elif path is not None and not all(k in data for k in REQUIRED):
        values = _from_table(read_material_file(Path(path)), f"material file {path}", "material_file", fields)
        given = data.get("material")
        label = given if isinstance(given, str) and material_key(given) is None else Path(path).stem
        data["material"] = values.pop("material", label)
    else:
        values = _named(data)
        data["material"] = values.pop("material", data.get("material"))
    for key, value in values.items():
        data.setdefault(key, value)
    if not any(k in data for k in PLANE_TABLE):
        data.update(_derived_table(data))
    return data


def _named(data: dict) -> dict:
    """The constants of the named material data['material'] (default ud-gfrp); {} for a label of
    constants that are all given (a case written out with its user's material)."""
    name = data.get("material", DEFAULT_MATERIAL)
    key = material_key(name) if isinstance(name, str) else None
    if key is None:
        missing = [k for k in REQUIRED if k not in data]
        if not missing:
            return {}
        _bad(
            "material",
            f"{name!r} is not a named material (and {', '.join(missing)} are not given)",
            f"use one of {', '.join(MATERIALS)} (`efgcut materials` lists them), or give your own with "
            "material_file = 'FILE.toml' or a [material] table",
        )
    m = MATERIALS[key]
    values = {"material": key, **{k: getattr(m, k) for k in REQUIRED}}
    values.update({k: getattr(m, k) for k in FRACTURE if getattr(m, k) is not None})
    if m.measured_table:
        values.update({k: getattr(m, k) for k in PLANE_TABLE})
    return values


def read_material_file(path: Path) -> dict:
    """A user's material file: its constants flat or under a [material] table."""
    from .toml_file import read_text

    text = read_text(path, "material file")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise SettingError(
            "material_file", f"material file {path} does not parse: {err}", "fix the TOML syntax at that line"
        ) from None
    if isinstance(data.get("material"), dict):
        data = {**{k: v for k, v in data.items() if k != "material"}, **data["material"]}
    return data


def _from_table(table: dict, origin: str, setting: str, fields: dict) -> dict:
    """Settings from a user's material table, every key known and in range, the required given."""
    unknown = sorted(set(table) - set(TABLE_KEYS))
    if unknown:
        _bad(setting, f"{origin}: unknown key(s) {', '.join(unknown)}", f"use only the keys {', '.join(TABLE_KEYS)}")
    missing = [k for k in REQUIRED if k not in table]
    if missing:
        _bad(
            setting,
            f"{origin}: {', '.join(missing)} {'is' if len(missing) == 1 else 'are'} missing",
            f"give every lamina constant: {', '.join(REQUIRED)} (MPa; nu12 without unit)",
        )
    values = {}
    for key in TABLE_KEYS[2:]:
        if key in table:
            values[key] = _checked(key, table[key], origin, setting, fields[key])
    name = table.get("name")
    if name is not None:
        if not isinstance(name, str) or not name.strip():
            _bad(setting, f"{origin}: name = {name!r} is not a text", 'give a name such as name = "my-cfrp"')
        if material_key(name) is not None:
            _bad(
                setting,
                f"{origin}: name = {name!r} is the name of efgcut's own material",
                "give your material another name",
            )
        values["material"] = name.strip()
    if any(k in values for k in PLANE_TABLE) and not all(k in values for k in PLANE_TABLE):
        _bad(
            setting,
            f"{origin}: the cutting-plane table needs all of {', '.join(PLANE_TABLE)}",
            "give all three, or none (then it is derived from the lamina strengths)",
        )
    return values


def _checked(key: str, value, origin: str, setting: str, field) -> object:
    """value as the case's setting `key` takes it (a number, or a list of numbers for a table),
    refused with a message naming the file, the key and its range if it is not valid."""
    from .metadata import allowed_range, unit

    table = key in PLANE_TABLE
    if isinstance(value, list) == table and _in_range(value, key):
        return tuple(float(v) for v in value) if table else float(value)
    shown = "" if unit(key) == "-" else f" {unit(key)}"
    allowed = allowed_range(key)
    what = "a list of numbers, each" if table else "a number"
    _bad(
        setting,
        f"{origin}: {key} = {value!r} is not valid ({field.description}); it needs {what} {allowed}{shown}",
        f"give {key} {what} {allowed}{shown}",
    )


def _in_range(value, key: str) -> bool:
    """Whether value (a number, or each item of a list) is finite and inside the declared range of
    the case's setting `key`."""
    from .case import CuttingCase
    from .metadata import _bounds

    items = value if isinstance(value, list) else [value]
    if not items or any(isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) for v in items):
        return False
    ops = {"gt": float.__gt__, "ge": float.__ge__, "lt": float.__lt__, "le": float.__le__}
    for bound in _bounds(key) if key in CuttingCase.model_fields else []:
        for attr, op in ops.items():
            limit = getattr(bound, attr, None)
            if limit is not None and not all(op(float(v), float(limit)) for v in items):
                return False
    return True


def _derived_table(data: dict) -> dict:
    """The cutting-plane table derived from the strengths in data, if they are all positive
    numbers (otherwise the strengths' own check refuses them, and nothing is derived)."""
    values = [data.get(k, getattr(MATERIALS[DEFAULT_MATERIAL], k)) for k in ("XT", "XC", "YT", "YC", "S12")]
    if not all(isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) and v > 0 for v in values):
        return {}
    if material_key(str(data.get("material", DEFAULT_MATERIAL))) == DEFAULT_MATERIAL:
        return {}  # the paper's own, measured table: the fields' defaults
    return dict(zip(PLANE_TABLE, derived_plane_table(Strengths(*map(float, values)))))
