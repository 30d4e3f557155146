"""The materials efgcut knows by name, each with the source of its numbers.

One entry per material: elastic constants and lamina strengths (the inputs of the maximum-stress
criterion), the strengths on the cutting plane against fibre angle (the primary criterion) and
the stiffness degradation factors per failure mode. The case's defaults (`CuttingCase`) and the
`UD_GFRP` constants read them from here, so a number of the paper exists once.
"""

from __future__ import annotations

from dataclasses import dataclass

from .orthotropic import OrthotropicMaterial, Strengths

PAPER = "Kahwash, Shyha and Maheri, Composite Structures 2017"


@dataclass(frozen=True)
class MaterialData:
    """A named material: MPa for moduli and strengths, degrees for the table's fibre angles."""

    name: str
    source: str
    E1: float
    E2: float
    nu12: float
    G12: float
    XT: float
    XC: float
    YT: float
    YC: float
    S12: float
    #: cutting-plane strengths F_n, F_s (MPa) at fibre angles theta (deg), increasing
    strength_theta_deg: tuple[float, ...]
    normal_strength: tuple[float, ...]
    shear_strength: tuple[float, ...]
    #: factors on (E1, E2, G12) of a point failed along the fibres, across them, in shear
    degradation_longitudinal: tuple[float, float, float]
    degradation_transverse: tuple[float, float, float]
    degradation_shear: tuple[float, float, float]

    def elastic(self) -> OrthotropicMaterial:
        return OrthotropicMaterial(E1=self.E1, E2=self.E2, nu12=self.nu12, G12=self.G12, name=self.name)

    def strengths(self) -> Strengths:
        return Strengths(XT=self.XT, XC=self.XC, YT=self.YT, YC=self.YC, S12=self.S12)


UD_GFRP_DATA = MaterialData(
    name="UD-GFRP",
    source=f"{PAPER}: Table 3 (elastic constants and strengths, after Bhatnagar et al., 1995), "
    "Table 1 (cutting-plane strengths), Table 2 (degradation factors)",
    E1=48_000.0,
    E2=12_000.0,
    nu12=0.19,
    G12=6_000.0,
    XT=1200.0,
    XC=800.0,
    YT=59.0,
    YC=128.0,
    S12=25.0,
    strength_theta_deg=(0.0, 15.0, 30.0, 45.0, 60.0, 75.0, 90.0),
    normal_strength=(59.0, 87.1302, 127.75, 379.5, 598.25, 998.547, 1200.0),
    shear_strength=(25.0, 39.822, 59.89, 96.958, 150.0, 180.62, 250.0),
    degradation_longitudinal=(0.01, 0.01, 0.01),
    degradation_transverse=(1.0, 0.01, 0.2),
    degradation_shear=(1.0, 0.01, 0.01),
)

#: Materials by the name a user gives; the default case is "ud-gfrp".
MATERIALS: dict[str, MaterialData] = {"ud-gfrp": UD_GFRP_DATA}

UD_GFRP = UD_GFRP_DATA.elastic()
UD_GFRP_STRENGTHS = UD_GFRP_DATA.strengths()
