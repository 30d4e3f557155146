"""The settings of one cutting case and the checks that relate two of them: pure and cheap.

Every setting has a default (the paper's case: UD-GFRP, rake 5, fibres at 45, depth 0.2 mm), a
unit and an allowed range, declared on the field itself (`Field(ge=, gt=, le=, lt=)`, the unit in
`json_schema_extra`); the few with a command-line option are in `OPTION_NAMES`. Pydantic enforces
the ranges and `allow_inf_nan=False` rejects NaN and inf in every float, tuple items included, so
a new field with a declared range is checked without more code. Constructing a case reads nothing
of the host and builds nothing: whether it fits the machine is `check_resources`
(`efgcut.cutting.resources`), called once before a build. Settings left unset resolve in `derived`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated, Literal, get_origin

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from ...errors import ResourceError, SettingError
from ...material.library import MATERIALS
from .grid import finest_spacing
from .materials import DEFAULT_MATERIAL, resolve_material

_PAPER = MATERIALS["ud-gfrp"]

# Item types of the tuple settings: the range of each item is declared with the type.
Angle = Annotated[float, Field(ge=-180.0, le=180.0)]
Strength = Annotated[float, Field(gt=0.0, le=1e5)]
Fraction = Annotated[float, Field(gt=0.0, le=1.0)]


def _unit(unit: str) -> dict:
    return {"unit": unit}


#: Command-line option of the settings that have one (`efgcut run --rake 10`), in the order the
#: command lists them; every other setting is given as `--set KEY=VALUE`. Messages name both.
OPTION_NAMES = {
    "rake_deg": "rake",
    "fibre_angle_deg": "fibre-angle",
    "depth_mm": "depth",
    "clearance_deg": "clearance",
    "edge_radius_mm": "edge-radius",
    "friction": "friction",
    "d_max": "dmax",
    "weight": "weight",
    "nodes": "nodes",
    "chips": "chips",
    "cut_length_mm": "cut-length",
}


class CuttingCase(BaseModel):
    """All settings of one orthogonal-cutting simulation. Lengths mm, angles deg, stresses MPa."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    # tool and cut
    rake_deg: float = Field(
        5.0, ge=-30.0, le=45.0, json_schema_extra=_unit("deg"), description="rake angle gamma of the tool"
    )
    clearance_deg: float = Field(
        6.0,
        gt=0.0,
        lt=45.0,
        json_schema_extra=_unit("deg"),
        description="clearance angle alpha of the tool",
    )
    edge_radius_mm: float = Field(
        0.0,
        ge=0.0,
        le=1.0,
        json_schema_extra=_unit("mm"),
        description="cutting-edge radius, 0 = sharp; at most the depth of cut",
    )
    separation: Literal["edge-bottom", "stagnation-point"] = Field(
        "edge-bottom",
        json_schema_extra=_unit("-"),
        description="rounded edge: where the chip separates from the workpiece. edge-bottom: at the edge's "
        "lowest point, on the cutting plane; stagnation-point: at the stagnation point, stagnation_height_mm "
        "above it, the layer below passing under the edge and springing back against the clearance face "
        "(experimental; docs/model.md, sec. 1 and 5.6)",
    )
    stagnation_height_mm: float | None = Field(
        None,
        ge=0.0,
        le=1.0,
        json_schema_extra=_unit("mm"),
        description="separation = stagnation-point: the stagnation point's height above the edge's lowest "
        "point, at most the edge radius; unset = r (1 - cos(45 deg - atan(friction) / 2)), the minimum "
        "cutting thickness of Son, Lim and Ahn 2005",
    )
    depth_mm: float = Field(
        0.2,
        gt=0.0,
        le=100.0,
        json_schema_extra=_unit("mm"),
        description="depth of cut a; below the workpiece height",
    )
    friction: float = Field(
        0.5,
        ge=0.0,
        le=2.0,
        json_schema_extra=_unit("-"),
        description="Coulomb friction coefficient mu on the tool faces",
    )
    fibre_angle_deg: float = Field(
        45.0,
        ge=-180.0,
        le=180.0,
        json_schema_extra=_unit("deg"),
        description="fibre orientation theta from +x, counter-clockwise; inside the strength table's angles",
    )
    # workpiece
    length_mm: float = Field(10.0, gt=0.0, le=1000.0, json_schema_extra=_unit("mm"), description="workpiece length L")
    height_mm: float = Field(5.0, gt=0.0, le=1000.0, json_schema_extra=_unit("mm"), description="workpiece height H")
    tool_start_mm: float = Field(
        4.0,
        gt=0.0,
        le=1000.0,
        json_schema_extra=_unit("mm"),
        description="x of the tool tip at the start; leaves room for the fine zone on both sides",
    )
    step_face: Literal["rake", "vertical"] = Field(
        "rake",
        json_schema_extra=_unit("-"),
        description="the step left by the previous chip: along the rake face or vertical",
    )
    supports: Literal["clamped-bottom-rollers-sides", "clamped-bottom"] = Field(
        "clamped-bottom-rollers-sides",
        json_schema_extra=_unit("-"),
        description="bottom clamped; optionally the lateral edges below the cutting plane restrained in x",
    )
    # material (the paper's UD-GFRP: efgcut.material.library; docs/materials.md)
    material: str = Field(
        DEFAULT_MATERIAL,
        min_length=1,
        max_length=200,
        json_schema_extra=_unit("-"),
        description=f"named material ({', '.join(MATERIALS)}; `efgcut materials`), or the name of the user's "
        "material from material_file or a [material] table; fills E1 ... S12, the fracture energies and the "
        "cutting-plane strength table where they are not given (derived from the strengths if the material has no "
        "measured table)",
    )
    material_file: str | None = Field(
        None,
        min_length=1,
        json_schema_extra=_unit("-"),
        description="TOML file of the user's material (name, source, E1, E2, nu12, G12, XT, XC, YT, YC, S12; "
        "optionally G_ft ... G_s and the strength table), relative to the case file that names it; its content, "
        "not its path, enters the case's identity",
    )
    E1: float = Field(
        _PAPER.E1,
        gt=0.0,
        le=1e7,
        json_schema_extra=_unit("MPa"),
        description="Young's modulus along the fibres",
    )
    E2: float = Field(
        _PAPER.E2,
        gt=0.0,
        le=1e7,
        json_schema_extra=_unit("MPa"),
        description="Young's modulus across the fibres",
    )
    nu12: float = Field(_PAPER.nu12, gt=-1.0, lt=1.0, json_schema_extra=_unit("-"), description="major Poisson's ratio")
    G12: float = Field(_PAPER.G12, gt=0.0, le=1e7, json_schema_extra=_unit("MPa"), description="in-plane shear modulus")
    XT: float = Field(
        _PAPER.XT,
        gt=0.0,
        le=1e5,
        json_schema_extra=_unit("MPa"),
        description="tensile strength along the fibres",
    )
    XC: float = Field(
        _PAPER.XC,
        gt=0.0,
        le=1e5,
        json_schema_extra=_unit("MPa"),
        description="compressive strength along the fibres",
    )
    YT: float = Field(
        _PAPER.YT, gt=0.0, le=1e5, json_schema_extra=_unit("MPa"), description="tensile strength across the fibres"
    )
    YC: float = Field(
        _PAPER.YC,
        gt=0.0,
        le=1e5,
        json_schema_extra=_unit("MPa"),
        description="compressive strength across the fibres",
    )
    S12: float = Field(
        _PAPER.S12, gt=0.0, le=1e5, json_schema_extra=_unit("MPa"), description="in-plane shear strength"
    )
    strength_theta_deg: tuple[Angle, ...] = Field(
        _PAPER.strength_theta_deg,
        min_length=1,
        json_schema_extra=_unit("deg"),
        description="fibre angles of the cutting-plane strength table, increasing",
    )
    normal_strength: tuple[Strength, ...] = Field(
        _PAPER.normal_strength,
        min_length=1,
        json_schema_extra=_unit("MPa"),
        description="cutting-plane normal strength F_n at those angles",
    )
    shear_strength: tuple[Strength, ...] = Field(
        _PAPER.shear_strength,
        min_length=1,
        json_schema_extra=_unit("MPa"),
        description="cutting-plane shear strength F_s at those angles",
    )
    degradation_longitudinal: tuple[Fraction, Fraction, Fraction] = Field(
        _PAPER.degradation_longitudinal,
        json_schema_extra=_unit("-"),
        description="factors on (E1, E2, G12) of a point failed along the fibres",
    )
    degradation_transverse: tuple[Fraction, Fraction, Fraction] = Field(
        _PAPER.degradation_transverse,
        json_schema_extra=_unit("-"),
        description="factors on (E1, E2, G12) of a point failed across the fibres",
    )
    degradation_shear: tuple[Fraction, Fraction, Fraction] = Field(
        _PAPER.degradation_shear,
        json_schema_extra=_unit("-"),
        description="factors on (E1, E2, G12) of a point failed in shear",
    )
    # discretisation
    nodes: int = Field(
        9288,
        ge=200,
        le=10_000_000,
        json_schema_extra=_unit("-"),
        description="target number of nodes (the paper used 9,288)",
    )
    d_max: float = Field(
        1.5,
        ge=0.5,
        le=5.0,
        json_schema_extra=_unit("-"),
        description="support size factor: support radius over the local node spacing",
    )
    weight: Literal["cubic", "quartic"] = Field(
        "cubic", json_schema_extra=_unit("-"), description="MLS weight function"
    )
    support: Literal["rectangular", "circular"] = Field(
        "rectangular",
        json_schema_extra=_unit("-"),
        description="support shape; rectangular follows the graded cells' aspect ratio",
    )
    integration: Literal["consistent", "gauss", "smoothed", "vci"] = Field(
        "consistent", json_schema_extra=_unit("-"), description="integration rule of the stiffness"
    )
    quadrature_order: int = Field(
        2,
        ge=1,
        le=10,
        json_schema_extra=_unit("-"),
        description="Gauss points (or sub-cells) per cell direction",
    )
    fine_ahead_mm: float = Field(
        1.2,
        gt=0.0,
        le=1000.0,
        json_schema_extra=_unit("mm"),
        description="length of the finest zone ahead of the tool tip",
    )
    fine_behind_mm: float = Field(
        0.4,
        gt=0.0,
        le=1000.0,
        json_schema_extra=_unit("mm"),
        description="length of the finest zone behind the tool tip",
    )
    fine_below_mm: float = Field(
        0.3,
        gt=0.0,
        le=1000.0,
        json_schema_extra=_unit("mm"),
        description="depth of the finest zone below the cutting plane",
    )
    grading: float = Field(
        1.18,
        ge=1.01,
        le=2.0,
        json_schema_extra=_unit("-"),
        description="growth ratio of the cell size away from the finest zone",
    )
    plane_spacing_mm: float | None = Field(
        None,
        gt=0.0,
        json_schema_extra=_unit("mm"),
        description="spacing of the primary criterion's points on the cutting plane, "
        "at most the depth; unset = depth / 10",
    )
    failure_length_mm: float = Field(
        0.05,
        gt=0.0,
        json_schema_extra=_unit("mm"),
        description="nonlocal model: length over which the criteria average the effective stresses, at most the depth",
    )
    # failure model
    failure_model: Literal["seed", "nonlocal", "progressive"] = Field(
        "nonlocal",
        json_schema_extra=_unit("-"),
        description="seed: the paper's instant degradation at local stresses; nonlocal: the same scheme on "
        "effective stresses averaged over failure_length_mm; progressive: crack-band damage (experimental)",
    )
    degradation_law: Literal["symmetric", "unilateral"] = Field(
        "symmetric",
        json_schema_extra=_unit("-"),
        description="symmetric: a failed mode degrades in tension and compression alike (the paper); unilateral: "
        "a failed mode degrades only while its crack is open (tensile strain across it); closed, it leaves E1 and "
        "E2 intact and G12 at degradation_transverse's factor (nonlocal and progressive models; docs/model.md, "
        "sec. 5.3)",
    )
    closure_law: Literal["secant", "continuous"] = Field(
        "secant",
        json_schema_extra=_unit("-"),
        description="unilateral degradation: secant: a crack's stiffness acts on the whole strain, so a closing "
        "crack regains it against strains reached while open; continuous: a closure keeps the stress where it "
        "happens and the regained stiffness acts on the strain from there on, so closing releases no energy "
        "(experimental; docs/model.md, sec. 5.3)",
    )
    secondary_onset: Literal["plane", "start"] = Field(
        "plane",
        json_schema_extra=_unit("-"),
        description="plane: the secondary criterion checks the integration points once two consecutive "
        "cutting-plane points have failed (the paper); start: from the first increment on (nonlocal model; "
        "docs/model.md, sec. 5.4)",
    )
    event_ratio: float | None = Field(
        None,
        gt=0.0,
        le=1.0,
        json_schema_extra=_unit("-"),
        description="nonlocal model: of the points one failure check finds failing, only those whose failure "
        "index is at least this fraction of the largest fail before the workpiece is re-equilibrated "
        "(event-by-event); None: all at once (the paper; docs/model.md, sec. 5.4)",
    )
    failure_growth: Literal["free", "tracked"] = Field(
        "free",
        json_schema_extra=_unit("-"),
        description="free: the secondary criterion fails any point over its strength (the paper); tracked: only "
        "points next to the tool tip or to failure linked to it, so that a crack grows from the tool one ring "
        "of points per check (nonlocal model; docs/model.md, sec. 5.4)",
    )
    criterion: Literal["max-stress", "hashin", "larc03"] = Field(
        "max-stress",
        json_schema_extra=_unit("-"),
        description="failure criterion in material axes at the integration points (the paper: max-stress); "
        "larc03 takes G_Ic / G_IIc as G_mt / G_s",
    )
    G_ft: float = Field(
        12.5,
        gt=0.0,
        le=1e4,
        json_schema_extra=_unit("N/mm"),
        description="fibre-tension fracture energy (progressive model)",
    )
    G_fc: float = Field(
        12.5,
        gt=0.0,
        le=1e4,
        json_schema_extra=_unit("N/mm"),
        description="fibre-compression fracture energy (progressive model)",
    )
    G_mt: float = Field(
        1.0,
        gt=0.0,
        le=1e4,
        json_schema_extra=_unit("N/mm"),
        description="matrix-tension fracture energy (progressive model)",
    )
    G_mc: float = Field(
        1.0,
        gt=0.0,
        le=1e4,
        json_schema_extra=_unit("N/mm"),
        description="matrix-compression fracture energy (progressive model)",
    )
    G_s: float = Field(
        1.0,
        gt=0.0,
        le=1e4,
        json_schema_extra=_unit("N/mm"),
        description="in-plane shear fracture energy (progressive model)",
    )
    crack_band_factor: float = Field(
        1.0,
        gt=0.0,
        le=10.0,
        json_schema_extra=_unit("-"),
        description="crack-band length over the cell size (progressive model)",
    )
    damage_tolerance: float = Field(
        0.05,
        gt=0.0,
        le=0.5,
        json_schema_extra=_unit("-"),
        description="damage growth at a point that triggers a stiffness update (progressive model)",
    )
    # contact and constraints
    contact_penalty: float = Field(
        10.0, gt=0.0, le=1e6, json_schema_extra=_unit("-"), description="contact penalty alpha_n / E1"
    )
    tangential_penalty_ratio: float | None = Field(
        None,
        gt=0.0,
        le=1e3,
        json_schema_extra=_unit("-"),
        description="stick penalty alpha_t / alpha_n; unset = 1 for the seed model (as it was calibrated), "
        "0.1 for the others",
    )
    bc_penalty: float = Field(
        1e5, gt=0.0, le=1e12, json_schema_extra=_unit("-"), description="support penalty alpha_u * h / E1"
    )
    # solution
    increment_mm: float = Field(
        0.0005,
        gt=0.0,
        le=1.0,
        json_schema_extra=_unit("mm"),
        description="nominal tool-advance increment, below max_advance_mm",
    )
    max_advance_mm: float = Field(
        0.6,
        gt=0.0,
        le=100.0,
        json_schema_extra=_unit("mm"),
        description="stop if a chip has not completed within this advance (from the start or the last chip)",
    )
    chips: int | None = Field(
        None,
        ge=1,
        le=10_000,
        json_schema_extra=_unit("-"),
        description="chips to cut: after each the chip is removed and the tool cuts on; unset = 1, or as "
        "many as fit in cut_length_mm when that is set",
    )
    cut_length_mm: float | None = Field(
        None,
        gt=0.0,
        le=1000.0,
        json_schema_extra=_unit("mm"),
        description="stop once the tool has advanced this far; at most fine_ahead_mm - depth_mm, so that "
        "every chip forms in the fine zone; unset = stop after `chips` chips",
    )
    detached_chip: Literal["leaves", "wedged"] = Field(
        "leaves",
        json_schema_extra=_unit("-"),
        description="consecutive chips: what a completed chip does. leaves: it is removed; wedged: if the "
        "wedge it makes between the rake face and its crack face locks under friction (friction >= "
        "tan(beta / 2), beta measured), it stays on the rake face as a rigid extension of the tool, "
        "pushing the crack face, until the next chip completes (experimental; docs/model.md, sec. 5.8)",
    )
    machined_surface: Literal["midpoints", "separation"] = Field(
        "midpoints",
        json_schema_extra=_unit("-"),
        description="consecutive chips: where a removed chip's machined surface gets its contact points. "
        "midpoints: halfway between a removed and a remaining integration point, so that the surface, and the "
        "depth a rounded edge presses, follow the rows of the cloud; separation: where the line between them "
        "crosses the height the chip separates at (the cutting plane, or the stagnation point), a property of "
        "the model (experimental; docs/model.md, sec. 5.6)",
    )
    max_newton_iterations: int = Field(
        30,
        ge=1,
        le=1000,
        json_schema_extra=_unit("-"),
        description="Newton iterations per increment before a cutback",
    )
    newton_rtol: float = Field(
        1e-7,
        gt=0.0,
        lt=1.0,
        json_schema_extra=_unit("-"),
        description="residual tolerance relative to the contact force",
    )
    max_cutbacks: int = Field(
        8,
        ge=0,
        le=1000,
        json_schema_extra=_unit("-"),
        description="how many times an increment may be halved in a row",
    )
    min_increment_mm: float | None = Field(
        None,
        gt=0.0,
        json_schema_extra=_unit("mm"),
        description="smallest advance increment, at most increment_mm; unset = increment_mm / 1024",
    )
    growth_factor: float = Field(
        1.5,
        ge=1.0,
        le=10.0,
        json_schema_extra=_unit("-"),
        description="increment growth after a converged increment",
    )
    max_failure_loops: int = Field(
        200,
        ge=1,
        le=1_000_000,
        json_schema_extra=_unit("-"),
        description="re-equilibrations at one advance after stiffness changes",
    )
    linear_solver: Literal["auto", "pardiso", "cholmod", "superlu", "scipy"] = Field(
        "auto",
        json_schema_extra=_unit("-"),
        description="sparse direct solver; auto picks the fastest installed",
    )
    damage_update_rank: int = Field(
        300,
        ge=0,
        le=100_000,
        json_schema_extra=_unit("-"),
        description="damage terms (<= 3 per failed point) absorbed as a low-rank update of the last "
        "factorisation before refactorising; 0 = refactorise after every failure check",
    )
    output_every: int = Field(
        5,
        ge=1,
        le=1_000_000,
        json_schema_extra=_unit("-"),
        description="write a ParaView snapshot every this many increments",
    )
    # limits of the estimate made before anything is built (not part of a case's identity)
    max_memory_mb: float | None = Field(
        None,
        gt=0.0,
        json_schema_extra=_unit("MB"),
        description="refuse a case whose estimated peak memory is above this; "
        "unset = 80 % of the computer's physical memory",
    )
    max_hours: float = Field(
        24.0,
        gt=0.0,
        le=1e4,
        json_schema_extra=_unit("h"),
        description="refuse a case whose estimated run time is above this",
    )

    @field_validator("*", mode="before")
    @classmethod
    def _no_booleans(cls, value, info):
        """true/false is not a number: pydantic would read True as 1 (TOML `rake_deg = true` as a
        rake of 1 deg, `chips = true` as one chip), in a tuple item too. A choice setting keeps
        its own message (not one of its choices)."""
        name = info.field_name
        items = list(value) if isinstance(value, (list, tuple)) else [value]
        flags = [i for i, v in enumerate(items) if isinstance(v, (bool, np.bool_))]
        annotation = cls.model_fields[name].annotation
        if not flags or get_origin(annotation) is Literal:
            return value
        default = cls.model_fields[name].default
        kind = "whole number" if annotation is int or annotation == int | None else "number"
        what = f"item {flags[0] + 1} of {name}" if isinstance(value, (list, tuple)) else name
        example = "or leave it out (unset)" if default is None else f"e.g. {_plain(default)} (the default)"
        _bad(
            name, f"{what} = {_plain(items[flags[0]])} is a true/false value, not a {kind}", f"give a {kind}, {example}"
        )

    @field_validator("*", mode="after")
    @classmethod
    def _no_negative_zero(cls, value):
        """-0.0 is 0.0: one value, one case and one case id (a sweep over rake 0,-0 runs once)."""
        if isinstance(value, float):
            return value + 0.0
        if isinstance(value, tuple):
            return tuple(v + 0.0 if isinstance(v, float) else v for v in value)
        return value

    @model_validator(mode="before")
    @classmethod
    def _material_constants(cls, data):
        """The material's constants where not given (`config.materials`), before validation."""
        return resolve_material(data, cls.model_fields) if isinstance(data, dict) else data

    @model_validator(mode="after")
    def _check(self) -> CuttingCase:
        for check in (
            _check_material,
            _check_tool,
            _check_strength_table,
            _check_fine_zone,
            _check_cloud_size,
            _check_failure,  # before the increment: at a tiny depth its fix (a deeper cut) cures both
            _check_failure_length,
            _check_solution,
        ):
            check(self)
        return self

    @property
    def derived(self) -> DerivedSettings:
        """The values that follow from the settings, unset ones resolved, each with its reason."""
        return DerivedSettings.of(self)

    @property
    def tangential_ratio(self) -> float:
        return self.derived.tangential_ratio

    @property
    def chips_wanted(self) -> float:
        return self.derived.chips_wanted

    @property
    def cut_limit_mm(self) -> float:
        return self.derived.cut_limit_mm

    @property
    def multi_chip(self) -> bool:
        return self.derived.multi_chip

    @property
    def min_increment(self) -> float:
        return self.derived.min_increment

    @property
    def plane_spacing(self) -> float:
        return self.derived.plane_spacing

    @property
    def cutting_plane_y(self) -> float:
        """Height (mm) of the cutting plane, where the tool's lowest point runs."""
        return self.height_mm - self.depth_mm

    @property
    def separation_y(self) -> float:
        """Height (mm) at which the chip separates from the workpiece: with separation =
        "stagnation-point" a rounded edge's stagnation point, above the cutting plane; otherwise,
        and for a sharp tool, the cutting plane itself."""
        return self.cutting_plane_y + self.derived.stagnation_height

    def cutting_plane_strengths(self) -> tuple[float, float]:
        """(F_n, F_s) at this fibre angle, linear in theta between the table's angles (the paper's Table 1)."""
        t = self.fibre_angle_deg
        return (
            float(np.interp(t, self.strength_theta_deg, self.normal_strength)),
            float(np.interp(t, self.strength_theta_deg, self.shear_strength)),
        )


@dataclass(frozen=True)
class DerivedSettings:
    """The values a case's settings resolve to: the one place where an unset setting gets its
    value. `why` gives each value's rule in one line (shown by `efgcut settings`)."""

    tangential_ratio: float
    min_increment: float
    plane_spacing: float
    chips_wanted: float
    cut_limit_mm: float
    multi_chip: bool
    cutting_plane_y: float
    stagnation_height: float
    why: dict[str, str]

    #: the unit of each value
    UNITS = {
        "tangential_ratio": "-",
        "min_increment": "mm",
        "plane_spacing": "mm",
        "chips_wanted": "-",
        "cut_limit_mm": "mm",
        "multi_chip": "-",
        "cutting_plane_y": "mm",
        "stagnation_height": "mm",
    }

    @classmethod
    def of(cls, case: CuttingCase) -> DerivedSettings:
        why, values = {}, {}
        values["tangential_ratio"], why["tangential_ratio"] = _tangential_ratio(case)
        if case.min_increment_mm is not None:
            values["min_increment"], why["min_increment"] = case.min_increment_mm, "min_increment_mm"
        else:
            values["min_increment"], why["min_increment"] = case.increment_mm / 1024.0, "increment_mm / 1024"
        if case.plane_spacing_mm is not None:
            values["plane_spacing"], why["plane_spacing"] = case.plane_spacing_mm, "plane_spacing_mm"
        else:
            # a physical length, so that the primary criterion samples the tip's stress field at the
            # same distances on every node cloud
            values["plane_spacing"], why["plane_spacing"] = case.depth_mm / 10.0, "depth_mm / 10"
        values["chips_wanted"], why["chips_wanted"] = _chips_wanted(case)
        if case.cut_length_mm is not None:
            values["cut_limit_mm"], why["cut_limit_mm"] = case.cut_length_mm, "cut_length_mm"
        else:
            values["cut_limit_mm"] = case.fine_ahead_mm - case.depth_mm
            why["cut_limit_mm"] = "fine_ahead_mm - depth_mm: the chip ahead of the tool forms in the fine zone"
        values["multi_chip"] = values["chips_wanted"] > 1
        why["multi_chip"] = "more than one chip wanted: chips are removed and contact points follow them"
        values["cutting_plane_y"], why["cutting_plane_y"] = case.cutting_plane_y, "height_mm - depth_mm"
        values["stagnation_height"], why["stagnation_height"] = _stagnation_height(case)
        return cls(**values, why=why)


def _stagnation_height(case: CuttingCase) -> tuple[float, str]:
    """Where on a rounded edge the material divides (mm above the edge's lowest point). Unset, the
    minimum cutting thickness that Son, Lim and Ahn (2005) derive from the friction angle beta =
    atan(mu) between tool and material, r (1 - cos(pi/4 - beta/2)): 0.149 r at mu = 0.5."""
    if case.edge_radius_mm <= 0:
        return 0.0, "a sharp tool divides the material at its tip"
    if case.separation == "edge-bottom":
        return 0.0, "separation = edge-bottom: the chip separates at the edge's lowest point"
    if case.stagnation_height_mm is not None:
        return case.stagnation_height_mm, "stagnation_height_mm"
    beta = np.arctan(case.friction)
    return (
        float(case.edge_radius_mm * (1.0 - np.cos(0.25 * np.pi - 0.5 * beta))),
        "edge_radius_mm * (1 - cos(45 deg - atan(friction) / 2)) (Son, Lim and Ahn 2005)",
    )


def _tangential_ratio(case: CuttingCase) -> tuple[float, str]:
    """alpha_t / alpha_n. The regularised models cut on to where the chip starts to slide up the
    rake face; with a stick as stiff as the normal penalty, contact points carrying almost no
    normal force switch between stick and slip from one Newton iteration to the next there and no
    cutback gets past it on fine clouds. A stick ten times softer lets them converge (its effect
    on the forces: docs/benchmarks.md); the seed model keeps alpha_t = alpha_n, with which its
    results were measured."""
    if case.tangential_penalty_ratio is not None:
        return case.tangential_penalty_ratio, "tangential_penalty_ratio"
    if case.failure_model == "seed":
        return 1.0, "unset: 1 for the seed model, as it was calibrated"
    return 0.1, f"unset: 0.1 for the {case.failure_model} model, whose stick-slip converges with a softer stick"


def _chips_wanted(case: CuttingCase) -> tuple[float, str]:
    if case.chips is not None:
        return float(case.chips), "chips"
    if case.cut_length_mm is not None:
        return np.inf, "unset: as many as fit in cut_length_mm"
    return 1.0, "unset: one chip"


# --- checks that relate two settings (the ranges of one are declared on its field) -----------


#: The thinnest tool wedge (90 - rake - clearance, deg) a case may have: cutting tools have 40 deg
#: and more; below this the wedge is a blade that penalty contact at discrete points cannot hold.
MIN_WEDGE_DEG = 20.0
#: Increments the tool takes at least over one depth of cut (the chip forms within a fraction of it).
MIN_INCREMENTS_PER_DEPTH = 10
#: The finest cell may be at most this many failure lengths (below, the average is local).
MAX_CELLS_PER_FAILURE_LENGTH = 20


def _plain(value) -> str:
    """A value as a config file spells it: true/false, numbers with %g, lists in brackets."""
    if isinstance(value, (bool, np.bool_)):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_plain(v) for v in value) + "]"
    return f"{value:g}" if isinstance(value, float) else str(value)


def _bad(setting: str, problem: str, fix: str) -> None:
    raise SettingError(setting, problem, fix, option=OPTION_NAMES.get(setting))


def _check_material(c: CuttingCase) -> None:
    # plane stress: the stiffness is positive definite iff 1 - nu12 nu21 > 0 (E2 > E1 is allowed)
    stability = 1.0 - c.nu12 * c.nu12 * c.E2 / c.E1
    if not stability > 0.0:
        _bad(
            "nu12",
            f"nu12 = {c.nu12:g} with E1 = {c.E1:g} MPa and E2 = {c.E2:g} MPa (material {c.material!r}) gives "
            f"1 - nu12 nu21 = {stability:.3g}, so the stiffness is not positive definite",
            f"use |nu12| < {(c.E1 / c.E2) ** 0.5:.3g} (sqrt(E1 / E2)), or check E1 and E2",
        )


def _check_tool(c: CuttingCase) -> None:
    if not c.depth_mm < c.height_mm:
        _bad(
            "depth_mm",
            f"depth of cut {c.depth_mm:g} mm must be below the workpiece height {c.height_mm:g} mm",
            "use a smaller depth or a taller workpiece (height_mm)",
        )
    wedge = 90.0 - c.rake_deg - c.clearance_deg
    if wedge < MIN_WEDGE_DEG:
        _bad(
            "clearance_deg",
            f"rake {c.rake_deg:g} deg and clearance {c.clearance_deg:g} deg leave a tool wedge of {wedge:g} deg "
            f"(90 - rake - clearance), less than {MIN_WEDGE_DEG:g} deg: a blade that thin passes between the "
            "workpiece's contact points instead of cutting",
            f"use a clearance of at most {90.0 - MIN_WEDGE_DEG - c.rake_deg:g} deg at this rake, or a smaller rake",
        )
    if c.edge_radius_mm > c.depth_mm:
        _bad(
            "edge_radius_mm",
            f"edge radius {c.edge_radius_mm:g} mm must be between 0 and the depth of cut {c.depth_mm:g} mm",
            "use a smaller radius (0 = sharp)",
        )
    if c.stagnation_height_mm is not None and c.separation != "stagnation-point":
        _bad(
            "stagnation_height_mm",
            "a stagnation height is used only where the chip separates at the stagnation point",
            "add separation = 'stagnation-point' (or drop stagnation_height_mm)",
        )
    if c.stagnation_height_mm is not None and c.stagnation_height_mm > c.edge_radius_mm:
        where = (
            "a sharp tool has no rounded edge to divide the material on"
            if c.edge_radius_mm <= 0
            else f"it lies above the rounded edge (edge radius {c.edge_radius_mm:g} mm): the stagnation point "
            "is a point of the edge"
        )
        _bad(
            "stagnation_height_mm",
            f"stagnation height {c.stagnation_height_mm:g} mm: {where}",
            "use a height between 0 and the edge radius, or leave it unset (the friction's estimate)",
        )


def _check_strength_table(c: CuttingCase) -> None:
    n = len(c.strength_theta_deg)
    if len(c.normal_strength) != n or len(c.shear_strength) != n:
        _bad(
            "strength_theta_deg",
            "strength_theta_deg, normal_strength and shear_strength need the same length",
            "give one normal and one shear strength per angle",
        )
    if np.any(np.diff(c.strength_theta_deg) <= 0):
        _bad("strength_theta_deg", "angles must be increasing", "sort the strength table by angle")
    lo, hi = min(c.strength_theta_deg), max(c.strength_theta_deg)
    if not lo <= c.fibre_angle_deg <= hi:
        default = (lo, hi) == (0.0, 90.0)
        _bad(
            "fibre_angle_deg",
            f"fibre angle {c.fibre_angle_deg:g} deg is outside the strength table's {lo:g} .. {hi:g} deg",
            "use 0 .. 90 deg"
            if default
            else "extend strength_theta_deg / normal_strength / shear_strength to that angle",
        )


def _check_fine_zone(c: CuttingCase) -> None:
    if not c.fine_behind_mm < c.tool_start_mm < c.length_mm - c.fine_ahead_mm:
        _bad(
            "tool_start_mm",
            f"tool start {c.tool_start_mm:g} mm leaves no room for the fine zone "
            f"({c.fine_behind_mm:g} mm behind, {c.fine_ahead_mm:g} mm ahead) inside the workpiece "
            f"(length_mm {c.length_mm:g})",
            "move the tool start, shrink the fine zone or lengthen the workpiece",
        )
    # the finest cell is at most the depth of cut (cutting/geometry.py): a fine zone shorter than
    # a fifth of it would be one sliver cell, which the grid refuses (and would blame on nodes)
    for name in ("fine_ahead_mm", "fine_behind_mm", "fine_below_mm"):
        if getattr(c, name) < 0.2 * c.depth_mm * (1 - 1e-9):
            _bad(
                name,
                f"{getattr(c, name):g} mm is shorter than a fifth of the depth of cut {c.depth_mm:g} mm "
                "(the finest cell can be as large as the depth)",
                f"use at least {0.2 * c.depth_mm:g} mm, or a smaller depth_mm",
            )
    if not c.fine_below_mm < c.cutting_plane_y:
        _bad(
            "fine_below_mm",
            f"the fine zone {c.fine_below_mm:g} mm below the cutting plane reaches out of the "
            f"workpiece ({c.cutting_plane_y:g} mm of material below the plane)",
            "use a smaller fine_below_mm",
        )
    if c.plane_spacing_mm is not None and not c.plane_spacing_mm <= c.depth_mm:
        _bad(
            "plane_spacing_mm",
            f"{c.plane_spacing_mm:g} mm must be <= the depth of cut {c.depth_mm:g} mm",
            "use e.g. depth / 10, or leave it unset",
        )


def fine_zone_cells(case: CuttingCase, h: float) -> float:
    """Cells of the finest zone alone at spacing h (a lower bound of the node count), in floats so
    that absurd sizes give inf rather than an overflow."""
    across = (case.fine_behind_mm + case.fine_ahead_mm) / h
    down = case.fine_below_mm / h + max(2.0, case.depth_mm / h)
    return across * down


def _check_cloud_size(c: CuttingCase) -> None:
    # arithmetic on the settings, the same on every machine: a depth whose coarsest cloud (finest
    # cell = the depth) exceeds the largest node count a case may ask for is blamed on the depth
    # here, before the checks that compare other lengths with it
    most = next(m.le for m in CuttingCase.model_fields["nodes"].metadata if getattr(m, "le", None) is not None)
    fewest = fine_zone_cells(c, c.depth_mm)
    if fewest > most:
        size = f"about {fewest:,.0f}" if fewest < 1e12 else "more than 10^12"
        raise ResourceError(
            "depth_mm",
            f"depth of cut {c.depth_mm:g} mm needs {size} nodes even on the coarsest cloud (whose finest "
            f"cell is at most the depth), more than the {most:,} a case may have",
            "use a larger depth_mm",
            option=OPTION_NAMES["depth_mm"],
        )


def _check_solution(c: CuttingCase) -> None:
    if c.increment_mm > c.depth_mm / MIN_INCREMENTS_PER_DEPTH:
        _bad(
            "increment_mm",
            f"the increment {c.increment_mm:g} mm is more than a {MIN_INCREMENTS_PER_DEPTH}th of the depth of cut "
            f"{c.depth_mm:g} mm: the chip forms within a fraction of one depth of advance, so one increment would "
            "skip its formation and report the force of a tool pushed into the material at once",
            f"use at most {c.depth_mm / MIN_INCREMENTS_PER_DEPTH:g} mm (default 0.0005)",
        )
    if not c.max_advance_mm > c.increment_mm:
        _bad(
            "increment_mm",
            f"the increment {c.increment_mm:g} mm must be below max_advance_mm {c.max_advance_mm:g} mm",
            "use e.g. 0.0005 and 0.6",
        )
    if c.cut_length_mm is not None and not c.cut_length_mm <= c.fine_ahead_mm - c.depth_mm + 1e-12:
        _bad(
            "cut_length_mm",
            f"a cut of {c.cut_length_mm:g} mm leaves the fine zone (fine_ahead_mm {c.fine_ahead_mm:g} mm "
            f"less one depth of cut {c.depth_mm:g} mm for the chip ahead of the tool)",
            f"use at most {max(c.fine_ahead_mm - c.depth_mm, 0.0):g} mm, or raise fine_ahead_mm to "
            f"{c.cut_length_mm + c.depth_mm:g}",
        )
    if c.min_increment_mm is not None and not c.min_increment_mm <= c.increment_mm:
        _bad(
            "min_increment_mm",
            f"{c.min_increment_mm:g} mm must be <= increment_mm {c.increment_mm:g} mm",
            "leave it unset (increment_mm / 1024)",
        )


def _check_failure_length(c: CuttingCase) -> None:
    """Lengths below the cloud's resolution, refused against the finest cell the cloud will have
    (pure arithmetic on the settings: `config.grid.finest_spacing` counts grid lines, it builds no
    cloud): a failure length averages nothing there (and its auxiliary grid would not fit in
    memory); cutting-plane points closer than the field resolves repeat one value (a million of
    them for 1 nm)."""
    if c.plane_spacing_mm is not None:
        _above_resolution(
            c,
            "plane_spacing_mm",
            "the cutting plane's points would repeat the same stresses",
            "or leave it unset (depth / 10)",
        )
    if c.failure_model == "nonlocal":
        _above_resolution(
            c,
            "failure_length_mm",
            "an average over it is the local stress",
            "or failure_model = 'seed' for local stresses",
        )


def _above_resolution(c: CuttingCase, setting: str, why: str, otherwise: str) -> None:
    h, value = finest_spacing(c), getattr(c, setting)
    if value < h / MAX_CELLS_PER_FAILURE_LENGTH:
        _bad(
            setting,
            f"{value:g} mm is below a {MAX_CELLS_PER_FAILURE_LENGTH}th of the cloud's finest cell "
            f"({h:.3g} mm at nodes {c.nodes:,}): {why}",
            f"use at least {h / MAX_CELLS_PER_FAILURE_LENGTH:.3g} mm, {otherwise}",
        )


def _check_failure(c: CuttingCase) -> None:
    if c.detached_chip == "wedged" and _chips_wanted(c)[0] <= 1:
        _bad(
            "detached_chip",
            "'wedged' acts on a chip once it is complete and the tool cuts on; this case stops at the first chip",
            "set chips to 2 or more, or cut_length_mm, or use detached_chip = 'leaves'",
        )
    if c.closure_law != "secant" and c.degradation_law != "unilateral":
        _bad(
            "closure_law",
            f"{c.closure_law!r} acts on crack closure, which degradation_law = {c.degradation_law!r} does not have",
            "set degradation_law = 'unilateral', or leave closure_law = 'secant'",
        )
    if c.failure_model == "seed" and c.degradation_law != "symmetric":
        _bad(
            "degradation_law",
            f"{c.degradation_law!r} is not available with failure_model = 'seed', the paper's scheme, which "
            "degrades symmetrically",
            "use failure_model = 'nonlocal' or 'progressive', or degradation_law = 'symmetric'",
        )
    if c.failure_model != "nonlocal" and c.event_ratio is not None:
        _bad(
            "event_ratio",
            f"{c.event_ratio:g} is available with failure_model = 'nonlocal' only (the paper's scheme fails every "
            "point over its strength at once; the progressive model's damage grows gradually anyway)",
            "use failure_model = 'nonlocal', or leave event_ratio unset",
        )
    if c.failure_model != "nonlocal" and c.failure_growth != "free":
        _bad(
            "failure_growth",
            f"{c.failure_growth!r} is available with failure_model = 'nonlocal' only (the paper's scheme fails "
            "every point over its strength; the progressive model's damage is not tracked)",
            "use failure_model = 'nonlocal', or failure_growth = 'free'",
        )
    if c.failure_model != "nonlocal" and c.secondary_onset != "plane":
        _bad(
            "secondary_onset",
            f"{c.secondary_onset!r} is available with failure_model = 'nonlocal' only: the paper's scheme "
            "(seed) keeps its criterion dormant until the cutting plane fails, and the progressive model checks "
            "every point from the start anyway",
            "use failure_model = 'nonlocal', or secondary_onset = 'plane'",
        )
    # a depth small enough to fail this but not _check_cloud_size is refused here for the default
    # model (check_resources, which blames the depth alone, comes later): the fix names the depth
    if c.failure_model == "nonlocal" and not c.failure_length_mm <= c.depth_mm:
        _bad(
            "failure_length_mm",
            f"{c.failure_length_mm:g} mm must be <= the depth of cut {c.depth_mm:g} mm",
            "use a shorter failure_length_mm, a deeper cut, or failure_model = 'seed'",
        )
