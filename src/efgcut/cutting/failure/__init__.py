"""Failure models of the cutting simulation, behind one interface (`FailureModel`, base.py).

A failure model owns everything about material failure in a run: the initiation criteria, how its
state evolves from a converged displacement field, the degraded stiffness of each integration
point, and what "broken" means for chip completion. The stepper (`efgcut.cutting.simulation`)
only asks it for a new state, whether that state differs from the old one, the points whose
stiffness changed, and whether the chip is complete; it never looks inside the state.

- zone.py: the cutting zone (cutting-plane points, chip zone, connectivity graph);
- instant.py: the paper's dual scheme with instant degradation, on a local ("seed") or averaged
  ("nonlocal") stress sampler;
- progressive.py: crack-band damage ("progressive");
- state.py: a state per model, and the chip-removal masks both carry;
- closure.py: crack closure for unilateral degradation (the closure bits a state carries);
- factory.py: the model a case asks for (where a new model is added);
- stiffness.py: the stiffness change of degraded points; subsurface.py: damage below the cut.
"""

from .base import FailureModel
from .closure import CLOSURE_BAND, MAX_FLIPS, ClosureState, CrackClosure
from .factory import build_failure
from .instant import (
    AveragedStress,
    InstantFailure,
    LocalStress,
    StrainField,
    StressSampler,
    classified_modes,
    instant_failure,
)
from .progressive import FULLY_DAMAGED, ProgressiveFailure, build_progressive, mode_strength_modulus
from .state import (
    MODE_COLUMNS,
    ChipMasks,
    DamageState,
    InstantState,
    ProgressiveState,
    closings_only,
    closure_offsets,
    failure_counts,
)
from .stiffness import StiffnessChange, stiffness_change
from .subsurface import SUBSURFACE_MODES, subsurface_damage
from .zone import CuttingZone, build_cutting_zone

__all__ = [
    "closings_only",
    "closure_offsets",
    "CLOSURE_BAND",
    "FULLY_DAMAGED",
    "MAX_FLIPS",
    "MODE_COLUMNS",
    "SUBSURFACE_MODES",
    "AveragedStress",
    "ChipMasks",
    "ClosureState",
    "CrackClosure",
    "CuttingZone",
    "DamageState",
    "FailureModel",
    "InstantFailure",
    "InstantState",
    "LocalStress",
    "ProgressiveFailure",
    "ProgressiveState",
    "StiffnessChange",
    "StrainField",
    "StressSampler",
    "build_cutting_zone",
    "build_failure",
    "build_progressive",
    "classified_modes",
    "failure_counts",
    "instant_failure",
    "mode_strength_modulus",
    "stiffness_change",
    "subsurface_damage",
]
