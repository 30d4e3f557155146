"""Settings of one cutting case, validated once, with messages that name the setting and the fix.

Every setting has a default (the paper's case: UD-GFRP, rake 5, fibres at 45, depth 0.2 mm), a
unit and an allowed range, declared on the field itself (`Field(ge=, gt=, le=, lt=)`, units in
`json_schema_extra`). Pydantic enforces the ranges and `allow_inf_nan=False` rejects NaN and inf in
every float, tuple items included, so a new field with a declared range is checked without more
code; `_as_setting_error` turns any violation into one message. Checks that relate two settings,
and the estimate of memory and time (refused before anything is built), follow in `_check`.
`load_config` reads any subset from a TOML file and rejects unknown keys.
"""

from __future__ import annotations

import functools
import math
import os
import tomllib
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from ..errors import EfgcutError, ResourceError, SettingError

#: The paper's Table 1: strengths on the cutting plane (MPa) against fibre angle (deg).
TABLE1_THETA = (0.0, 15.0, 30.0, 45.0, 60.0, 75.0, 90.0)
TABLE1_NORMAL = (59.0, 87.1302, 127.75, 379.5, 598.25, 998.547, 1200.0)
TABLE1_SHEAR = (25.0, 39.822, 59.89, 96.958, 150.0, 180.62, 250.0)

# Item types of the tuple settings: the range of each item is declared with the type.
Angle = Annotated[float, Field(ge=-180.0, le=180.0)]
Strength = Annotated[float, Field(gt=0.0, le=1e5)]
Fraction = Annotated[float, Field(gt=0.0, le=1.0)]


def _unit(unit: str) -> dict:
    return {"unit": unit}


class CuttingCase(BaseModel):
    """All settings of one orthogonal-cutting simulation. Lengths mm, angles deg, stresses MPa."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    # tool and cut
    rake_deg: float = Field(
        5.0, ge=-30.0, le=45.0, json_schema_extra=_unit("deg"), description="rake angle gamma of the tool"
    )
    clearance_deg: float = Field(
        6.0, gt=0.0, lt=45.0, json_schema_extra=_unit("deg"), description="clearance angle alpha of the tool"
    )
    edge_radius_mm: float = Field(
        0.0,
        ge=0.0,
        le=1.0,
        json_schema_extra=_unit("mm"),
        description="cutting-edge radius, 0 = sharp; at most the depth of cut",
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
    # material (UD-GFRP, the paper's Tables 1 and 3)
    E1: float = Field(
        48_000.0,
        gt=0.0,
        le=1e7,
        json_schema_extra=_unit("MPa"),
        description="Young's modulus along the fibres",
    )
    E2: float = Field(
        12_000.0,
        gt=0.0,
        le=1e7,
        json_schema_extra=_unit("MPa"),
        description="Young's modulus across the fibres",
    )
    nu12: float = Field(0.19, gt=-1.0, lt=1.0, json_schema_extra=_unit("-"), description="major Poisson's ratio")
    G12: float = Field(6_000.0, gt=0.0, le=1e7, json_schema_extra=_unit("MPa"), description="in-plane shear modulus")
    XT: float = Field(
        1200.0,
        gt=0.0,
        le=1e5,
        json_schema_extra=_unit("MPa"),
        description="tensile strength along the fibres",
    )
    XC: float = Field(
        800.0,
        gt=0.0,
        le=1e5,
        json_schema_extra=_unit("MPa"),
        description="compressive strength along the fibres",
    )
    YT: float = Field(
        59.0, gt=0.0, le=1e5, json_schema_extra=_unit("MPa"), description="tensile strength across the fibres"
    )
    YC: float = Field(
        128.0,
        gt=0.0,
        le=1e5,
        json_schema_extra=_unit("MPa"),
        description="compressive strength across the fibres",
    )
    S12: float = Field(25.0, gt=0.0, le=1e5, json_schema_extra=_unit("MPa"), description="in-plane shear strength")
    strength_theta_deg: tuple[Angle, ...] = Field(
        TABLE1_THETA,
        min_length=1,
        json_schema_extra=_unit("deg"),
        description="fibre angles of the cutting-plane strength table, increasing",
    )
    normal_strength: tuple[Strength, ...] = Field(
        TABLE1_NORMAL,
        min_length=1,
        json_schema_extra=_unit("MPa"),
        description="cutting-plane normal strength F_n at those angles",
    )
    shear_strength: tuple[Strength, ...] = Field(
        TABLE1_SHEAR,
        min_length=1,
        json_schema_extra=_unit("MPa"),
        description="cutting-plane shear strength F_s at those angles",
    )
    degradation_longitudinal: tuple[Fraction, Fraction, Fraction] = Field(
        (0.01, 0.01, 0.01),
        json_schema_extra=_unit("-"),
        description="factors on (E1, E2, G12) of a point failed along the fibres",
    )
    degradation_transverse: tuple[Fraction, Fraction, Fraction] = Field(
        (1.0, 0.01, 0.2),
        json_schema_extra=_unit("-"),
        description="factors on (E1, E2, G12) of a point failed across the fibres",
    )
    degradation_shear: tuple[Fraction, Fraction, Fraction] = Field(
        (1.0, 0.01, 0.01),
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

    @model_validator(mode="after")
    def _check(self) -> CuttingCase:
        def bad(setting, problem, fix):
            raise SettingError(setting, problem, fix, option=OPTION_NAMES.get(setting))

        if not self.depth_mm < self.height_mm:
            bad(
                "depth_mm",
                f"depth of cut {self.depth_mm:g} mm must be below the workpiece height {self.height_mm:g} mm",
                "use a smaller depth or a taller workpiece (height_mm)",
            )
        if self.edge_radius_mm > self.depth_mm:
            bad(
                "edge_radius_mm",
                f"edge radius {self.edge_radius_mm:g} mm must be between 0 and the depth of cut {self.depth_mm:g} mm",
                "use a smaller radius (0 = sharp)",
            )
        n = len(self.strength_theta_deg)
        if len(self.normal_strength) != n or len(self.shear_strength) != n:
            bad(
                "strength_theta_deg",
                "strength_theta_deg, normal_strength and shear_strength need the same length",
                "give one normal and one shear strength per angle",
            )
        if np.any(np.diff(self.strength_theta_deg) <= 0):
            bad("strength_theta_deg", "angles must be increasing", "sort the strength table by angle")
        lo, hi = min(self.strength_theta_deg), max(self.strength_theta_deg)
        if not lo <= self.fibre_angle_deg <= hi:
            default = tuple(self.strength_theta_deg) == TABLE1_THETA
            bad(
                "fibre_angle_deg",
                f"fibre angle {self.fibre_angle_deg:g} deg is outside the strength table's {lo:g} .. {hi:g} deg",
                "use 0 .. 90 deg"
                if default
                else "extend strength_theta_deg / normal_strength / shear_strength to that angle",
            )
        if not self.fine_behind_mm < self.tool_start_mm < self.length_mm - self.fine_ahead_mm:
            bad(
                "tool_start_mm",
                f"tool start {self.tool_start_mm:g} mm leaves no room for the fine zone "
                f"({self.fine_behind_mm:g} mm behind, {self.fine_ahead_mm:g} mm ahead) inside the workpiece "
                f"(length_mm {self.length_mm:g})",
                "move the tool start, shrink the fine zone or lengthen the workpiece",
            )
        # the finest cell is at most the depth of cut (cutting/geometry.py): a fine zone shorter than
        # a fifth of it would be one sliver cell, which the grid refuses (and would blame on nodes)
        for name in ("fine_ahead_mm", "fine_behind_mm", "fine_below_mm"):
            if getattr(self, name) < 0.2 * self.depth_mm * (1 - 1e-9):
                bad(
                    name,
                    f"{getattr(self, name):g} mm is shorter than a fifth of the depth of cut {self.depth_mm:g} mm "
                    "(the finest cell can be as large as the depth)",
                    f"use at least {0.2 * self.depth_mm:g} mm, or a smaller depth_mm",
                )
        if not self.fine_below_mm < self.cutting_plane_y:
            bad(
                "fine_below_mm",
                f"the fine zone {self.fine_below_mm:g} mm below the cutting plane reaches out of the "
                f"workpiece ({self.cutting_plane_y:g} mm of material below the plane)",
                "use a smaller fine_below_mm",
            )
        if self.plane_spacing_mm is not None and not self.plane_spacing_mm <= self.depth_mm:
            bad(
                "plane_spacing_mm",
                f"{self.plane_spacing_mm:g} mm must be <= the depth of cut {self.depth_mm:g} mm",
                "use e.g. depth / 10, or leave it unset",
            )
        if not self.max_advance_mm > self.increment_mm:
            bad(
                "increment_mm",
                f"the increment {self.increment_mm:g} mm must be below max_advance_mm {self.max_advance_mm:g} mm",
                "use e.g. 0.0005 and 0.6",
            )
        if self.cut_length_mm is not None and not self.cut_length_mm <= self.fine_ahead_mm - self.depth_mm + 1e-12:
            bad(
                "cut_length_mm",
                f"a cut of {self.cut_length_mm:g} mm leaves the fine zone (fine_ahead_mm {self.fine_ahead_mm:g} mm "
                f"less one depth of cut {self.depth_mm:g} mm for the chip ahead of the tool)",
                f"use at most {max(self.fine_ahead_mm - self.depth_mm, 0.0):g} mm, or raise fine_ahead_mm to "
                f"{self.cut_length_mm + self.depth_mm:g}",
            )
        if self.min_increment_mm is not None and not self.min_increment_mm <= self.increment_mm:
            bad(
                "min_increment_mm",
                f"{self.min_increment_mm:g} mm must be <= increment_mm {self.increment_mm:g} mm",
                "leave it unset (increment_mm / 1024)",
            )
        check_resources(self)
        # after the size checks, so that a depth too small to mesh is blamed on the depth
        if self.failure_model == "nonlocal" and not self.failure_length_mm <= self.depth_mm:
            bad(
                "failure_length_mm",
                f"{self.failure_length_mm:g} mm must be <= the depth of cut {self.depth_mm:g} mm",
                "use a shorter failure_length_mm, a deeper cut, or failure_model = 'seed'",
            )
        return self

    @property
    def tangential_ratio(self) -> float:
        """alpha_t / alpha_n in use. The regularised models cut on to where the chip starts to
        slide up the rake face (theta 90: 24 um); with a stick as stiff as the normal penalty,
        contact points carrying almost no normal force switch between stick and slip from one
        Newton iteration to the next there and no cutback gets past it on fine clouds. A stick
        ten times softer lets them converge and moves the peak forces by 0.1-1.2 % where both
        converge; the seed model keeps alpha_t = alpha_n, with which its results were measured."""
        if self.tangential_penalty_ratio is not None:
            return self.tangential_penalty_ratio
        return 1.0 if self.failure_model == "seed" else 0.1

    @property
    def chips_wanted(self) -> float:
        """How many chips the run cuts (inf: until cut_length_mm)."""
        if self.chips is not None:
            return float(self.chips)
        return np.inf if self.cut_length_mm is not None else 1.0

    @property
    def cut_limit_mm(self) -> float:
        """The tool advance at which the cut ends: cut_length_mm, or the end of the fine zone less
        one depth of cut (the chip ahead of the tool must form in the fine zone)."""
        if self.cut_length_mm is not None:
            return self.cut_length_mm
        return self.fine_ahead_mm - self.depth_mm

    @property
    def multi_chip(self) -> bool:
        return self.chips_wanted > 1

    @property
    def min_increment(self) -> float:
        return self.min_increment_mm if self.min_increment_mm is not None else self.increment_mm / 1024.0

    @property
    def plane_spacing(self) -> float:
        """Spacing of the cutting-plane points (mm): a physical length, so that the primary
        criterion samples the tip's stress field at the same distances on every node cloud."""
        return self.plane_spacing_mm if self.plane_spacing_mm is not None else self.depth_mm / 10.0

    @property
    def cutting_plane_y(self) -> float:
        return self.height_mm - self.depth_mm

    def cutting_plane_strengths(self) -> tuple[float, float]:
        """(F_n, F_s) at this fibre angle, linear in theta between the table's angles (the paper's Table 1)."""
        t = self.fibre_angle_deg
        return (
            float(np.interp(t, self.strength_theta_deg, self.normal_strength)),
            float(np.interp(t, self.strength_theta_deg, self.shear_strength)),
        )


#: Command-line option of the settings that have one (`efgcut run --rake 10`); every other
#: setting is given as `--set KEY=VALUE`. Messages name both.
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
#: Settings that bound the estimate but do not change the result: left out of a case's identity.
LIMIT_SETTINGS = ("max_memory_mb", "max_hours")


# ---------------------------------------------------------------------------------------------
# Estimate of memory and time from the settings alone, so that a case that cannot fit is refused
# before a cloud is built (a huge cloud otherwise fails minutes later with a MemoryError).
# Fitted to peak RSS and wall time measured at 1,193 / 3,917 / 9,356 / 29,929 nodes (quadrature
# order 2) and 9,356 nodes at order 4, d_max 1.5, on 2 cores: ~100 MB for the interpreter and
# libraries, 15 kB per node and 3.3 kB per integration point; 2.4 s at the default case, growing
# as nodes^1.2; fibres near the cutting direction fail in long shear cascades (~20 x at theta 0).
BASE_MB, MB_PER_NODE, MB_PER_POINT = 100.0, 0.0152, 0.0033
SECONDS_AT_DEFAULT, DEFAULT_NODES = 2.4, 9356
# Beyond this many cells in the finest zone the exact grid is not even built to count nodes.
_COUNT_EXACTLY_BELOW = 2e7


@functools.lru_cache(maxsize=1)
def machine_memory_mb() -> float:
    """Memory this process may use: physical memory, or less under a cgroup or ulimit cap."""
    import resource

    limits = [os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")]
    soft = resource.getrlimit(resource.RLIMIT_AS)[0]
    if soft not in (resource.RLIM_INFINITY, -1) and soft > 0:
        limits.append(soft)
    for path in ("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory/memory.limit_in_bytes"):
        try:
            text = Path(path).read_text().strip()
        except OSError:
            continue
        if text.isdigit() and int(text) < 1 << 60:
            limits.append(int(text))
    return min(limits) / 2**20


def _fine_cells_at(case: CuttingCase, h: float) -> float:
    """Cells of the finest zone alone at spacing h (a lower bound of the node count), in floats so
    that absurd sizes give inf rather than an overflow."""
    across = (case.fine_behind_mm + case.fine_ahead_mm) / h
    down = case.fine_below_mm / h + max(2.0, case.depth_mm / h)
    return across * down


def estimated_nodes(case: CuttingCase) -> tuple[float, float]:
    """(nodes the cloud will have, most nodes this depth allows). The cloud's finest spacing is
    searched between depth / 200 and depth (cutting/geometry.py), so the depth bounds the count
    from both sides whatever nodes asks for."""
    geometry = {k: getattr(case, k) for k in _GEOMETRY}
    fewest, most = _node_bounds(tuple(geometry.items()))
    return min(max(float(case.nodes), fewest), most), most


# the settings that fix the grid lines (cutting/geometry.py _grid_lines)
_GEOMETRY = (
    "depth_mm",
    "length_mm",
    "height_mm",
    "tool_start_mm",
    "fine_behind_mm",
    "fine_ahead_mm",
    "fine_below_mm",
    "grading",
    "rake_deg",
    "step_face",
)


@functools.lru_cache(maxsize=256)
def _node_bounds(geometry: tuple) -> tuple[float, float]:
    from .geometry import _grid_lines, _node_count

    case = CuttingCase.model_construct(**dict(geometry))

    fewest = _fine_cells_at(case, case.depth_mm)
    if fewest > _COUNT_EXACTLY_BELOW:
        return fewest, math.inf
    fewest = float(_node_count(*_grid_lines(case, case.depth_mm)))
    finest = case.depth_mm / 200.0
    if _fine_cells_at(case, finest) > _COUNT_EXACTLY_BELOW:
        most = _fine_cells_at(case, finest)
    else:
        most = float(_node_count(*_grid_lines(case, finest)))
    return fewest, most


def estimate(case: CuttingCase) -> dict:
    """Nodes, integration points, peak memory (MB) and run time (h) expected of a case."""
    nodes, most = estimated_nodes(case)
    points = 0.95 * nodes * case.quadrature_order**2
    support = (case.d_max / 1.5) ** 2
    memory = BASE_MB + support * (MB_PER_NODE * nodes + MB_PER_POINT * points)
    theta = abs(case.fibre_angle_deg) % 180.0
    theta = min(theta, 180.0 - theta)
    cascade = 20.0 if theta < 7.5 else 2.0 if theta < 22.5 else 1.0
    seconds = (
        SECONDS_AT_DEFAULT
        * cascade
        * support
        * (nodes / DEFAULT_NODES) ** 1.2
        * (case.quadrature_order**2 / 4.0) ** 0.7
    )
    return {
        "nodes": nodes,
        "most_nodes": most,
        "integration_points": points,
        "memory_mb": memory,
        "hours": seconds / 3600.0,
        "memory_limit_mb": case.max_memory_mb or 0.8 * machine_memory_mb(),
    }


def _big(x: float) -> str:
    return f"about {x:,.0f}" if x < 1e12 else "more than 10^12"


def check_resources(case: CuttingCase) -> None:
    e = estimate(case)
    if case.nodes > 1.05 * e["most_nodes"]:
        raise ResourceError(
            "nodes",
            f"{case.nodes:,} nodes cannot be reached at depth_mm {case.depth_mm:g}: the finest "
            f"cell is depth / 200, which gives at most {_big(e['most_nodes'])} nodes",
            f"ask for at most {e['most_nodes']:,.0f} nodes, or a larger depth_mm",
            option="nodes",
        )
    if e["memory_mb"] > e["memory_limit_mb"]:
        culprit = "nodes" if e["nodes"] <= case.nodes * 1.05 else "depth_mm"
        why = (
            f"{_big(e['nodes'])} nodes"
            if culprit == "nodes"
            else f"depth_mm {case.depth_mm:g} needs {_big(e['nodes'])} nodes (the finest cell is at most the depth)"
        )
        raise ResourceError(
            culprit,
            f"the case would need {_big(e['memory_mb'])} MB of memory ({why}, "
            f"quadrature_order {case.quadrature_order}, d_max {case.d_max:g}); the limit is "
            f"{e['memory_limit_mb']:,.0f} MB",
            "use fewer nodes, a larger depth_mm or a lower quadrature_order, or raise the limit "
            "with max_memory_mb (--set max_memory_mb=...)",
            option=OPTION_NAMES.get(culprit),
        )
    if e["hours"] > case.max_hours:
        raise ResourceError(
            "nodes",
            f"the case would run for about {e['hours']:,.3g} h ({_big(e['nodes'])} nodes, "
            f"quadrature_order {case.quadrature_order}); the limit max_hours is {case.max_hours:g} h",
            "use fewer nodes or a lower quadrature_order, or raise max_hours (--set max_hours=...)",
            option="nodes",
        )


def allowed_range(name: str) -> str:
    """The declared range of a setting as text, e.g. '-30 .. 45' or '> 0 and <= 100' (items of a
    tuple setting: their range), '' if unbounded."""
    field = CuttingCase.model_fields[name]
    metadata = list(field.metadata)
    args = getattr(field.annotation, "__args__", ())
    for arg in args:  # tuple[Annotated[float, Field(...)], ...]: the items' bounds
        metadata += list(getattr(arg, "__metadata__", ()))
        for inner in getattr(arg, "__metadata__", ()):
            metadata += list(getattr(inner, "metadata", ()))
    lo = hi = None
    for m in metadata:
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


def _choices(name: str) -> list[str]:
    annotation = CuttingCase.model_fields[name].annotation
    return (
        [str(a) for a in getattr(annotation, "__args__", ())]
        if getattr(annotation, "__origin__", None) is Literal
        else []
    )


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
    unit = (field.json_schema_extra or {}).get("unit", "")
    unit = "" if unit in ("", "-") else f" {unit}"
    what = f"item {loc[1] + 1} of {key}" if len(loc) > 1 and isinstance(loc[1], int) else key
    got = first.get("input")
    allowed = allowed_range(key)
    choices = _choices(key)
    default = field.default if not isinstance(field.default, tuple) else list(field.default)
    if first["type"] == "finite_number":
        problem = f"{what} = {got!r} is not a finite number"
    elif choices and first["type"] == "literal_error":
        problem = f"{got!r} is not one of {', '.join(choices)}"
    elif first["type"] in ("too_short", "too_long") or (first["type"] == "missing" and len(loc) > 1):
        args = getattr(field.annotation, "__args__", ())
        size = "at least 1" if Ellipsis in args else str(len(args))
        problem = f"{key} = {got!r} has {len(got) if hasattr(got, '__len__') else '?'} items; it needs {size}"
        allowed, choices = "", [f"{size} values"]  # the count is wrong, not the items' range
    elif first["type"] in ("greater_than", "greater_than_equal", "less_than", "less_than_equal"):
        problem = f"{what} = {got!r}{unit} is out of range"
    else:
        problem = f"{what} = {got!r}: {first['msg'].lower()}"
    if allowed:
        problem += f"; allowed: {allowed}{unit}"
    fix = (
        f"give {choices[0]}"
        if choices and choices[0].endswith(" values")
        else f"use one of {', '.join(choices)}"
        if choices
        else f"use a value {allowed}{unit}"
        if allowed[:1] in "<>"
        else f"use a value in {allowed}{unit}"
        if allowed
        else "give a valid value"
    )
    return SettingError(
        key, f"{problem} ({field.description})", f"{fix} (default {default})", option=OPTION_NAMES.get(key)
    )


def _read_text(path: Path, what: str) -> str:
    try:
        return path.read_text(encoding="utf-8")
    except UnicodeDecodeError as err:
        raise EfgcutError(f"{what} {path}: is not UTF-8 text (byte {err.start}). Fix: save it as UTF-8") from None
    except IsADirectoryError:
        raise EfgcutError(f"{what} {path}: is a folder. Fix: give the path of a TOML file") from None
    except OSError as err:
        raise EfgcutError(f"{what} {path}: cannot be read ({err.strerror}). Fix: check the path") from None


def load_config(path: Path, extra_tables: tuple[str, ...] = ()) -> dict:
    """Read settings from a TOML file (flat keys as in CuttingCase, or under a [case] table).

    Tables named in extra_tables (e.g. 'sweep') are not settings: they are returned under their
    own key, unchecked, for the caller to interpret.
    """
    path = Path(path)
    text = _read_text(path, "config file")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise EfgcutError(f"config file {path} does not parse: {err}. Fix the TOML syntax at that line.") from None
    extras = {name: data.pop(name) for name in extra_tables if name in data}
    if "case" in data and isinstance(data["case"], dict):
        data = {**{k: v for k, v in data.items() if k != "case"}, **data["case"]}
    unknown = sorted(set(data) - set(CuttingCase.model_fields))
    if unknown:
        raise EfgcutError(
            f"config file {path}: unknown key(s) {', '.join(unknown)}. "
            f"Valid keys: {', '.join(sorted(CuttingCase.model_fields))}."
        )
    return {**data, **extras}
