import numpy as np
import pytest

from efgcut.errors import SettingError
from efgcut.material import UD_GFRP, OrthotropicMaterial, isotropic, strain_rotation, stress_rotation
from efgcut.verification import checks


def test_material_checks():
    # run when the test runs, not when pytest collects the module
    results = checks.check_material()
    assert results
    failed = {c.name: c.metrics for c in results if not c.passed}
    assert not failed, failed


def test_rotations_are_mutually_inverse_transposes():
    for t in (0.0, 17.0, 45.0, 90.0):
        assert np.allclose(np.linalg.inv(strain_rotation(t)).T, stress_rotation(t), atol=1e-14)


def test_fibre_direction_stress_maps_to_sigma11():
    # A uniaxial stress along fibres at 30 deg is pure sigma_11 in material axes.
    t = np.deg2rad(30.0)
    s = 100.0
    c, si = np.cos(t), np.sin(t)
    sxy = np.array([s * c * c, s * si * si, s * c * si])
    assert np.allclose(UD_GFRP.rotated(30.0).to_material_axes(sxy), [s, 0.0, 0.0], atol=1e-12)


def test_degradation_only_softens():
    D0 = UD_GFRP.stiffness(45.0)
    for f in ([0.01, 0.01, 0.01], [1, 0.01, 0.2], [1, 0.01, 0.01]):
        D = UD_GFRP.stiffness(45.0, np.array(f, float))
        assert np.linalg.eigvalsh(D0 - D).min() > -1e-9 * np.abs(D0).max()


def test_invalid_constants_are_named():
    with pytest.raises(SettingError, match="E2"):
        OrthotropicMaterial(E1=1.0, E2=-1.0, nu12=0.3, G12=1.0)
    with pytest.raises(SettingError, match="nu"):
        isotropic(1.0, 0.6)


def test_the_papers_material_is_one_entry_that_the_defaults_read():
    from efgcut.cutting.config import CuttingCase
    from efgcut.material import MATERIALS, UD_GFRP_STRENGTHS, MaterialData

    paper = MATERIALS["ud-gfrp"]
    assert isinstance(paper, MaterialData) and "Kahwash" in paper.source and "Table 1" in paper.source
    assert UD_GFRP == paper.elastic() and UD_GFRP_STRENGTHS == paper.strengths()
    case = CuttingCase()
    for name in ("E1", "E2", "nu12", "G12", "XT", "XC", "YT", "YC", "S12", "strength_theta_deg"):
        assert getattr(case, name) == getattr(paper, name), name
    for name in ("normal_strength", "shear_strength", "degradation_transverse"):
        assert getattr(case, name) == getattr(paper, name), name
    # the paper's Table 1 ends in the lamina strengths: F_n(0) = YT, F_s(0) = S12, F_n(90) = XT
    assert paper.normal_strength[0] == paper.YT and paper.shear_strength[0] == paper.S12
    assert paper.normal_strength[-1] == paper.XT


def test_the_model_document_quotes_the_library():
    from pathlib import Path

    from efgcut.material import MATERIALS

    paper = MATERIALS["ud-gfrp"]
    text = (Path(__file__).resolve().parents[1] / "docs" / "model.md").read_text()
    rows = {
        line.split("|")[1].strip(): line.split("|")[2:-1]
        for line in text.splitlines()
        if line.strip().startswith("| F_")
    }
    assert tuple(float(v) for v in rows["F_n (MPa)"]) == paper.normal_strength
    assert tuple(float(v) for v in rows["F_s (MPa)"]) == paper.shear_strength
    for name, value in (("X_T", paper.XT), ("X_C", paper.XC), ("Y_T", paper.YT), ("Y_C", paper.YC), ("S12", paper.S12)):
        assert f"{name} = {value:g}" in text, name
    assert f"E1 = {paper.E1 / 1000:g} GPa" in text and f"nu12 = {paper.nu12:g}" in text
