"""The failure model a case asks for (case.failure_model), built on a run's region and zone.

A new failure model is a class beside `InstantFailure` and `ProgressiveFailure` that meets
`FailureModel` (base.py), its state type (state.py), and one branch here; a new stress for the
instant model is a `StressSampler` (instant.py) and one branch in `_sampler`.
"""

from __future__ import annotations

import numpy as np

from ...assembly import Region
from ...material import Degradation, RotatedMaterial, Strengths
from ...material.damage import Criterion
from .base import FailureModel
from .closure import CrackClosure
from .instant import AveragedStress, LocalStress, StressSampler, instant_failure
from .progressive import build_progressive
from .zone import CuttingZone


def _sampler(case, region: Region, zone: CuttingZone, D_intact: np.ndarray) -> StressSampler:
    if case.failure_model == "nonlocal":
        return AveragedStress.build(region, zone, D_intact, case.failure_length_mm)
    return LocalStress(region, zone, D_intact)


def build_failure(
    case,
    region: Region,
    material: RotatedMaterial,
    D_intact: np.ndarray,
    zone: CuttingZone,
    cell_size: np.ndarray,
) -> FailureModel:
    """case.failure_model: "seed" (the paper) and "nonlocal" are the instant model with a local or
    an averaged stress; "progressive" the crack-band model (cell_size: (n_ip,) square root of the
    area of each point's background cell, mm, which sets its band)."""
    strengths = Strengths(case.XT, case.XC, case.YT, case.YC, case.S12)
    criterion = Criterion(case.criterion, g=case.G_mt / case.G_s, moduli=(case.E1, case.E2, case.nu12, case.G12))
    degradation = Degradation(case.degradation_longitudinal, case.degradation_transverse, case.degradation_shear)
    closure = None
    if case.degradation_law == "unilateral":
        # a closed crack keeps the shear the paper's Table 2 leaves across a matrix crack
        closure = CrackClosure.build(material, strengths, degradation.transverse[2], case.closure_law)
    if case.failure_model == "progressive":
        return build_progressive(
            region,
            material,
            D_intact,
            strengths,
            degradation,
            zone,
            criterion,
            (case.G_ft, case.G_fc, case.G_mt, case.G_mc, case.G_s),
            cell_size,
            case.crack_band_factor,
            case.damage_tolerance,
            closure,
        )
    return instant_failure(
        region,
        material,
        strengths,
        degradation,
        case.cutting_plane_strengths(),
        zone,
        _sampler(case, region, zone, D_intact),
        criterion,
        closure,
        secondary_from_start=case.secondary_onset == "start",
        event_ratio=case.event_ratio,
        tracked=case.failure_growth == "tracked",
    )
