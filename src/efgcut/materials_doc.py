"""The materials reference (docs/materials.md), generated from `efgcut.material.library` so that
every constant and its source exist once: `efgcut materials --write docs/materials.md` or
`python -m efgcut.materials_doc`. It also holds the comparison of the derived cutting-plane
strengths with the paper's measured Table 1 for its UD-GFRP."""

from __future__ import annotations

import sys

from .cutting.config import unit
from .cutting.config.materials import TABLE_KEYS
from .material.cutting_plane import cutting_plane_strengths
from .material.library import FRACTURE, MATERIALS, REQUIRED, MaterialData, derived_plane_table

HEADER = """# Materials

The materials a case can name (`material = "im7-8552"`, `efgcut run --set material=t300-5208`,
`efgcut sweep --set material=im7-8552,as4-3501-6`), every value with its source. A named material
fills the lamina constants, the fracture energies it has and the cutting-plane strength table of
the case; a setting given beside it wins (`--set material=im7-8552 --set YT=80`). The stiffness
degradation factors are the paper's Table 2 for every material (a modelling choice). Where a source
gives no fracture energy, the progressive model's defaults apply
([settings.md](settings.md)); the instant models (`seed`, `nonlocal`) use none.

Generated from `efgcut.material.library` by `efgcut materials --write docs/materials.md`; a test
checks that this file is up to date.
"""

COMPARISON = """
## The derived cutting-plane strengths against the paper's Table 1

For a material without a measured table, F_n and F_s are derived from the lamina strengths by the
Tsai-Hill criterion ([model.md](model.md), sec. 5, states the derivation). Applied to the paper's
UD-GFRP, at the angles of its Table 1 (derived / measured - 1):

| theta (deg) | F_n Table 1 (MPa) | F_n derived | difference | F_s Table 1 (MPa) | F_s derived | difference |
|---|---|---|---|---|---|---|
"""

COMPARISON_NOTE = """
The derivation reproduces the table where the lamina strengths are the plane's strengths (F_n and
F_s at theta 0, F_n at 90) and is far below it in between: a lamina criterion of stresses finds
the load at which the lamina fails on its weakest plane, a crack along the fibres, while the
paper's table holds the strengths of the cutting plane itself, which for theta > 0 cuts fibres
(and F_s at 90 deg, 250 MPa, is the shear strength across fibres, which no in-plane lamina
constant holds). A derived table therefore makes the primary criterion fail earlier than a
measured one would; for a material of your own, give a measured table if you have one.
"""

OWN = """
## A material of your own

A TOML file named by `material_file = "my_cfrp.toml"` (relative to the case file that names it), or
a `[material]` table in the case file itself, with these keys (flat, or under `[material]` in the
material file): {keys}. The lamina constants {required} are required (MPa; nu12 without unit); the
fracture energies (N/mm) and the cutting-plane table (`strength_theta_deg`, `normal_strength`,
`shear_strength`, all three or none) are optional: a missing table is derived from the strengths.
Each value is checked against the range of its setting ([settings.md](settings.md)); an unknown or
missing key, a value out of range, and a Poisson's ratio that makes the stiffness indefinite
(1 - nu12 nu21 <= 0, nu21 = nu12 E2 / E1; E2 > E1 is allowed) are refused with a message naming
the key and the file. `name` (default: the file's name) becomes the case's `material`; it may not
be the name of a material above.

```toml
[material]
name = "my-cfrp"
source = "our own tests, 2026"
E1 = 135000.0
E2 = 9000.0
nu12 = 0.3
G12 = 5000.0
XT = 2100.0
XC = 1300.0
YT = 55.0
YC = 210.0
S12 = 85.0
G_mt = 0.3   # optional, N/mm
```
"""


def _num(v) -> str:
    return f"{v:,.0f}" if abs(v) >= 1e4 else f"{v:g}"


def _constants(m: MaterialData) -> list[tuple[str, ...]]:
    rows = [(f"`{k}`", _num(getattr(m, k)), unit(k), m.source_of(k)) for k in REQUIRED]
    for k in FRACTURE:
        value = getattr(m, k)
        shown = _num(value) if value is not None else "(default)"
        rows.append((f"`{k}`", shown, unit(k), m.source_of(k)))
    return rows


def _plane_rows(m: MaterialData) -> list[tuple[str, ...]]:
    theta, normal, shear = m.plane_table()
    return [(f"{t:g}", _num(n), _num(s)) for t, n, s in zip(theta, normal, shear)]


def _table(head: tuple[str, ...], rows: list[tuple[str, ...]]) -> str:
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(cell.replace("|", "\\|") for cell in row) + " |" for row in rows]
    return "\n".join(lines) + "\n"


def _section(key: str, m: MaterialData) -> str:
    kind = "measured" if m.measured_table else "derived"
    text = f"\n## `{key}`: {m.name}\n\n{m.description[0].upper() + m.description[1:]}. Source: {m.source}.\n\n"
    text += _table(("constant", "value", "unit", "source"), _constants(m))
    text += f"\nCutting-plane strengths, {kind}: {m.source_of('strength_theta_deg')}.\n\n"
    return text + _table(("theta (deg)", "F_n (MPa)", "F_s (MPa)"), _plane_rows(m))


def comparison_rows() -> list[tuple[str, ...]]:
    """theta, F_n measured / derived / difference, F_s the same: the paper's UD-GFRP, the angles of
    its Table 1."""
    m = MATERIALS["ud-gfrp"]
    normal, shear = cutting_plane_strengths(m.strengths(), m.strength_theta_deg)
    rows = []
    for t, fn, dn, fs, ds in zip(m.strength_theta_deg, m.normal_strength, normal, m.shear_strength, shear):
        rows.append(
            (f"{t:g}", _num(fn), f"{dn:.1f}", f"{dn / fn - 1:+.0%}", _num(fs), f"{ds:.1f}", f"{ds / fs - 1:+.0%}")
        )
    return rows


def listing() -> list[tuple[str, ...]]:
    """(key, name, E1, E2, nu12, G12, XT, XC, YT, YC, S12, table, source) of each material: what
    `efgcut materials` prints."""
    out = []
    for key, m in MATERIALS.items():
        values = [_num(getattr(m, k)) for k in REQUIRED]
        out.append((key, m.name, *values, "measured" if m.measured_table else "derived", m.source))
    return out


def markdown() -> str:
    text = HEADER
    for key, m in MATERIALS.items():
        text += _section(key, m)
    text += COMPARISON + "".join("| " + " | ".join(r) + " |\n" for r in comparison_rows()) + COMPARISON_NOTE
    keys = ", ".join(f"`{k}`" for k in TABLE_KEYS)
    return text + OWN.format(keys=keys, required=", ".join(f"`{k}`" for k in REQUIRED))


__all__ = ["comparison_rows", "derived_plane_table", "listing", "markdown"]

if __name__ == "__main__":
    sys.stdout.write(markdown())
