"""The materials efgcut knows by name, each value with its source.

One entry per material: elastic constants and lamina strengths (the inputs of the maximum-stress
criterion), the strengths on the cutting plane against fibre angle (the primary criterion:
measured for the paper's UD-GFRP, derived from the lamina strengths for the others,
`cutting_plane`), the fracture energies of the energy-regularised model where the source gives
them, and the stiffness degradation factors per failure mode (the paper's Table 2 for every
material: a modelling choice, not a property). The case's defaults (`CuttingCase`) and the
`UD_GFRP` constants read them from here, so a number of a source exists once; docs/materials.md
is generated from this data (`efgcut materials --write docs/materials.md`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from .cutting_plane import DERIVED_THETA_DEG, cutting_plane_strengths
from .orthotropic import OrthotropicMaterial, Strengths

PAPER = "Kahwash, Shyha and Maheri, Composite Structures 2017"

#: The lamina constants every material needs (MPa, except nu12), in the order they are listed.
ELASTIC = ("E1", "E2", "nu12", "G12")
STRENGTHS = ("XT", "XC", "YT", "YC", "S12")
REQUIRED = ELASTIC + STRENGTHS
#: Fracture energies (N/mm) of the progressive model (and G_mt / G_s of LaRC03); optional.
FRACTURE = ("G_ft", "G_fc", "G_mt", "G_mc", "G_s")
#: The cutting-plane strength table (the paper's Table 1); optional, derived when absent.
PLANE_TABLE = ("strength_theta_deg", "normal_strength", "shear_strength")

#: The paper's Table 2: factors on (E1, E2, G12) of a point failed along, across the fibres, in shear.
TABLE2_LONGITUDINAL = (0.01, 0.01, 0.01)
TABLE2_TRANSVERSE = (1.0, 0.01, 0.2)
TABLE2_SHEAR = (1.0, 0.01, 0.01)


@dataclass(frozen=True)
class MaterialData:
    """A named material: MPa for moduli and strengths, N/mm for fracture energies, degrees for
    the table's fibre angles. `sources` names the source of each value by its key."""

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
    #: cutting-plane strengths F_n, F_s (MPa) at fibre angles theta (deg), increasing; None: derived
    strength_theta_deg: tuple[float, ...] | None = None
    normal_strength: tuple[float, ...] | None = None
    shear_strength: tuple[float, ...] | None = None
    #: fracture energies, N/mm; None: not given by the source (the case's defaults apply)
    G_ft: float | None = None
    G_fc: float | None = None
    G_mt: float | None = None
    G_mc: float | None = None
    G_s: float | None = None
    #: factors on (E1, E2, G12) of a point failed along the fibres, across them, in shear
    degradation_longitudinal: tuple[float, float, float] = TABLE2_LONGITUDINAL
    degradation_transverse: tuple[float, float, float] = TABLE2_TRANSVERSE
    degradation_shear: tuple[float, float, float] = TABLE2_SHEAR
    #: the source of each value, by key (E1, ..., G_s, strength_theta_deg)
    sources: dict[str, str] = field(default_factory=dict, compare=False)
    #: what the material is, in a few words
    description: str = ""

    def elastic(self) -> OrthotropicMaterial:
        return OrthotropicMaterial(E1=self.E1, E2=self.E2, nu12=self.nu12, G12=self.G12, name=self.name)

    def strengths(self) -> Strengths:
        return Strengths(XT=self.XT, XC=self.XC, YT=self.YT, YC=self.YC, S12=self.S12)

    @property
    def measured_table(self) -> bool:
        """Whether the cutting-plane strengths are given (measured) rather than derived."""
        return self.strength_theta_deg is not None

    def plane_table(self) -> tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...]]:
        """(theta, F_n, F_s): the given table, or the one derived from the lamina strengths."""
        if self.measured_table:
            return self.strength_theta_deg, self.normal_strength, self.shear_strength
        return derived_plane_table(self.strengths())

    def source_of(self, key: str) -> str:
        return self.sources.get(key, "")


def derived_plane_table(s: Strengths) -> tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...]]:
    """(theta, F_n, F_s) derived from lamina strengths s (`cutting_plane`), rounded to 0.01 MPa
    so that the table reads as it is written in settings and docs."""
    normal, shear = cutting_plane_strengths(s, DERIVED_THETA_DEG)
    return DERIVED_THETA_DEG, tuple(round(float(v), 2) for v in normal), tuple(round(float(v), 2) for v in shear)


def _each(keys: tuple[str, ...], source: str) -> dict[str, str]:
    return dict.fromkeys(keys, source)


_PAPER_TABLES = f"{PAPER}, Table 1"
UD_GFRP_DATA = MaterialData(
    name="UD-GFRP",
    source=f"{PAPER}: Table 3 (elastic constants and strengths, after Bhatnagar et al., 1995), "
    "Table 1 (cutting-plane strengths), Table 2 (degradation factors)",
    description="the paper's unidirectional glass/epoxy",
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
    sources={
        **_each(
            REQUIRED,
            f"{PAPER}, Table 3 (after Bhatnagar, Ramakrishnan, Naik and Komanduri, Int. J. Mach. Tools Manuf. 1995)",
        ),
        **_each(PLANE_TABLE, _PAPER_TABLES),
        **_each(
            FRACTURE,
            "not in the source: the progressive model's defaults (Lapczyk and Hurtado's carbon/epoxy "
            "set; docs/model.md, sec. 5.1)",
        ),
    },
)

_CAMANHO_2007 = "Camanho, Maimí and Dávila, Compos. Sci. Technol. 67 (2007) 2715-2727"
_CAMANHO_2013 = "Camanho, Bessa, Catalanotti, Vogler and Rolfes, Mech. Mater. 59 (2013) 36-49"
_CATALANOTTI_2010 = "Catalanotti, Camanho, Xavier, Dávila and Marques, Compos. Sci. Technol. 70 (2010) 1986-1993"
_COMPDAM = "as collected in NASA's CompDam_DGD test file tests/IM7-8552.props"
IM7_8552_DATA = MaterialData(
    name="IM7/8552",
    source=f"{_CAMANHO_2007}; {_CAMANHO_2013}; {_CATALANOTTI_2010} ({_COMPDAM})",
    description="intermediate-modulus carbon/toughened epoxy, 190 g/m^2 tape; Y_T and S12 are in-situ values",
    E1=171_420.0,
    E2=9_080.0,
    nu12=0.32,
    G12=5_290.0,
    XT=2326.2,
    XC=1200.1,
    YT=62.3,
    YC=199.8,
    S12=92.3,
    G_ft=133.3,
    G_fc=47.5,
    G_mt=0.277,
    G_mc=0.788,
    G_s=0.788,
    sources={
        **_each(("E1", "E2", "nu12", "G12", "XT", "YC"), f"{_CAMANHO_2007} ({_COMPDAM})"),
        "YT": f"{_CAMANHO_2007}, in-situ ({_COMPDAM})",
        "S12": f"{_CAMANHO_2007}, in-situ ({_COMPDAM})",
        "XC": f"{_CAMANHO_2013} ({_COMPDAM})",
        "G_ft": f"{_CATALANOTTI_2010} ({_COMPDAM}: GXT)",
        "G_fc": f"{_CAMANHO_2013} ({_COMPDAM}: GXC)",
        "G_mt": f"{_CAMANHO_2013} ({_COMPDAM}: GYT, mode I)",
        "G_s": f"{_CAMANHO_2013} ({_COMPDAM}: GSL, mode II)",
        "G_mc": f"{_CAMANHO_2013} ({_COMPDAM}: GSL, mode II; the file gives no matrix-compression toughness, "
        "and matrix compression fails in shear: efgcut's choice)",
    },
)

_SODEN_1998 = (
    "Soden, Hinton and Kaddour, Compos. Sci. Technol. 58 (1998) 1011-1022 (World-Wide Failure Exercise lamina data)"
)
_DEFAULT_G = (
    "not in the source: the progressive model's defaults (Lapczyk and Hurtado's carbon/epoxy set; docs/model.md, "
    "sec. 5.1)"
)
AS4_3501_6_DATA = MaterialData(
    name="AS4/3501-6",
    source=_SODEN_1998,
    description="standard-modulus carbon/epoxy prepreg, a lamina of the World-Wide Failure Exercise",
    E1=126_000.0,
    E2=11_000.0,
    nu12=0.28,
    G12=6_600.0,
    XT=1950.0,
    XC=1480.0,
    YT=48.0,
    YC=200.0,
    S12=79.0,
    sources={**_each(REQUIRED, _SODEN_1998), **_each(FRACTURE, _DEFAULT_G)},
)

_TSAI_HAHN = "Tsai and Hahn, Introduction to Composite Materials, Technomic, 1980 (typical unidirectional T300/5208)"
T300_5208_DATA = MaterialData(
    name="T300/5208",
    source=_TSAI_HAHN,
    description="standard-modulus carbon/epoxy, the textbook graphite/epoxy",
    E1=181_000.0,
    E2=10_300.0,
    nu12=0.28,
    G12=7_170.0,
    XT=1500.0,
    XC=1500.0,
    YT=40.0,
    YC=246.0,
    S12=68.0,
    sources={**_each(REQUIRED, _TSAI_HAHN), **_each(FRACTURE, _DEFAULT_G)},
)

for _data in (IM7_8552_DATA, AS4_3501_6_DATA, T300_5208_DATA):
    _data.sources.update(
        _each(PLANE_TABLE, "derived from the lamina strengths by the Tsai-Hill criterion (docs/model.md, sec. 5)")
    )

#: Materials by the name a user gives (`material = "..."`); the default case is "ud-gfrp".
MATERIALS: dict[str, MaterialData] = {
    "ud-gfrp": UD_GFRP_DATA,
    "im7-8552": IM7_8552_DATA,
    "as4-3501-6": AS4_3501_6_DATA,
    "t300-5208": T300_5208_DATA,
}


def material_key(name: str) -> str | None:
    """The MATERIALS key of a name as a user may write it ("IM7/8552", "im7-8552"), or None."""
    text = str(name).strip().lower().replace("/", "-").replace("_", "-").replace(" ", "-")
    return text if text in MATERIALS else None


UD_GFRP = UD_GFRP_DATA.elastic()
UD_GFRP_STRENGTHS = UD_GFRP_DATA.strengths()
