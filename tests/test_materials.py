"""The material library: named materials with a source for every value, a user's material from
a TOML file or table (validated key by key), the cutting-plane strengths derived from lamina
strengths, and a case identity that holds the material's content but not a file's path."""

from pathlib import Path

import numpy as np
import pytest
from conftest import cli

from efgcut.cutting.config import CuttingCase, load_config, make_case
from efgcut.errors import EfgcutError, SettingError
from efgcut.material import Strengths
from efgcut.material.cutting_plane import cutting_plane_strengths
from efgcut.material.library import FRACTURE, MATERIALS, PLANE_TABLE, REQUIRED
from efgcut.materials_doc import comparison_rows, markdown
from efgcut.studies import case_id

REPO = Path(__file__).resolve().parents[1]

CFRP = ("im7-8552", "as4-3501-6", "t300-5208")
OWN = dict(E1=130000.0, E2=8000.0, nu12=0.3, G12=4500.0, XT=2000.0, XC=1200.0, YT=50.0, YC=200.0, S12=80.0)


def _toml(values: dict, table: str | None = "material") -> str:
    def text(v):
        return f'"{v}"' if isinstance(v, str) else str(list(v)) if isinstance(v, tuple | list) else repr(v)

    body = "".join(f"{k} = {text(v)}\n" for k, v in values.items())
    return (f"[{table}]\n" if table else "") + body


def test_docs_materials_md_is_generated_from_the_library():
    assert (REPO / "docs" / "materials.md").read_text() == markdown(), (
        "docs/materials.md is stale: run `efgcut materials --write docs/materials.md`"
    )


def test_every_value_of_every_named_material_has_a_source():
    for key, m in MATERIALS.items():
        for name in (*REQUIRED, *FRACTURE, *PLANE_TABLE):
            assert m.source_of(name).strip(), f"{key}: {name} has no source"
    assert len([k for k in MATERIALS if k in CFRP]) >= 3


def test_the_default_material_is_the_papers_gfrp_and_leaves_the_default_case_as_it_was():
    assert CuttingCase() == make_case(material="ud-gfrp") == make_case(material="UD-GFRP")
    c = CuttingCase()
    assert (c.E1, c.YT, c.S12, c.normal_strength[3], c.shear_strength[-1]) == (48000.0, 59.0, 25.0, 379.5, 250.0)


@pytest.mark.parametrize("key", CFRP)
def test_a_named_cfrp_fills_the_lamina_constants_and_a_derived_table(key):
    m = MATERIALS[key]
    c = make_case(material=key)
    assert [getattr(c, k) for k in REQUIRED] == [getattr(m, k) for k in REQUIRED]
    normal, shear = cutting_plane_strengths(m.strengths(), c.strength_theta_deg)
    np.testing.assert_allclose(c.normal_strength, normal, atol=0.006)
    np.testing.assert_allclose(c.shear_strength, shear, atol=0.006)
    assert c.cutting_plane_strengths()[0] == pytest.approx(np.interp(45.0, c.strength_theta_deg, normal), abs=0.01)


def test_fracture_energies_of_a_material_that_has_them_and_defaults_otherwise():
    im7 = make_case(material="im7-8552")
    assert (im7.G_ft, im7.G_fc, im7.G_mt, im7.G_s) == (133.3, 47.5, 0.277, 0.788)
    t300 = make_case(material="t300-5208")
    assert (t300.G_ft, t300.G_mt) == (CuttingCase().G_ft, CuttingCase().G_mt)


def test_a_setting_given_beside_a_material_wins_and_the_table_follows_the_strengths():
    c = make_case(material="IM7/8552", E1=150000.0, YT=80.0)
    assert (c.material, c.E1, c.E2, c.YT) == ("im7-8552", 150000.0, 9080.0, 80.0)
    assert c.normal_strength[0] == pytest.approx(80.0)  # the derived table uses the strengths given


def test_the_tsai_hill_derivation_against_its_closed_form_and_its_end_points():
    s = Strengths(XT=1500.0, XC=1200.0, YT=40.0, YC=250.0, S12=70.0)
    theta = np.array([0.0, 10.0, 30.0, 45.0, 60.0, 80.0, 90.0])
    normal, shear = cutting_plane_strengths(s, theta)
    c, n = np.cos(np.deg2rad(theta)), np.sin(np.deg2rad(theta))
    # sigma_yy alone: s11 = n^2 sigma, s22 = c^2 sigma, t12 = n c sigma (all tensile)
    closed = 1 / np.sqrt(n**4 / s.XT**2 - n**2 * c**2 / s.XT**2 + c**4 / s.YT**2 + n**2 * c**2 / s.S12**2)
    np.testing.assert_allclose(normal, closed, rtol=1e-12)
    assert (normal[0], normal[-1], shear[0], shear[-1]) == pytest.approx((s.YT, s.XT, s.S12, s.S12))
    # tau_xy: s11 = 2nc tau, s22 = -2nc tau, t12 = (c^2 - n^2) tau; the weaker sense is s22 > 0
    t = theta == 45.0
    weaker = 1 / np.sqrt((1 / s.XC) ** 2 + 1 / (s.XC * s.XC) + (1 / s.YT) ** 2)
    assert shear[t][0] == pytest.approx(weaker, rel=1e-12)


def test_the_comparison_with_the_papers_table_1_is_point_by_point():
    rows = comparison_rows()
    assert [r[0] for r in rows] == ["0", "15", "30", "45", "60", "75", "90"]
    assert rows[0][3] == rows[0][6] == "+0%" and rows[-1][3] == "+0%"  # theta 0 and F_n at 90: the lamina's


def test_a_material_file_gives_the_constants_and_its_name(tmp_path):
    (tmp_path / "mine.toml").write_text(_toml({"name": "my-cfrp", "source": "our tests", **OWN, "G_mt": 0.3}))
    (tmp_path / "case.toml").write_text('material_file = "mine.toml"\nrake_deg = 10\n')
    c = make_case(**load_config(tmp_path / "case.toml"))  # found next to the case file
    assert (c.material, c.E1, c.S12, c.G_mt, c.rake_deg) == ("my-cfrp", 130000.0, 80.0, 0.3, 10.0)
    assert c.normal_strength[0] == pytest.approx(50.0) and c.normal_strength[-1] == pytest.approx(2000.0)
    again = make_case(**c.model_dump())  # a written-out case holds the constants: the file is not needed
    assert again == c


def test_a_material_table_in_the_case_file(tmp_path):
    (tmp_path / "case.toml").write_text("rake_deg = 0\n" + _toml({"name": "inline", **OWN}))
    c = make_case(**load_config(tmp_path / "case.toml"))
    assert (c.material, c.E2, c.rake_deg) == ("inline", 8000.0, 0.0)


@pytest.mark.parametrize(
    "change, named",
    [
        ({"S12": None}, "S12 is missing"),
        ({"E2": -5.0}, "E2 = -5.0 is not valid"),
        ({"XT": "strong"}, "XT = 'strong' is not valid"),
        ({"Xt": 1.0}, "unknown key(s) Xt"),
        ({"name": "im7-8552"}, "is the name of efgcut's own material"),
        ({"normal_strength": [50.0, 60.0]}, "needs all of strength_theta_deg"),
    ],
)
def test_a_bad_material_file_is_refused_naming_the_key_and_the_file(tmp_path, change, named):
    values = {**OWN, **change}
    values = {k: v for k, v in values.items() if v is not None}
    path = tmp_path / "bad.toml"
    path.write_text(_toml(values, table=None))
    with pytest.raises(SettingError) as err:
        make_case(material_file=str(path))
    assert named in str(err.value) and str(path) in str(err.value) and "material_file" in str(err.value)


def test_poissons_ratio_must_keep_the_stiffness_positive_definite_but_e2_above_e1_is_allowed():
    with pytest.raises(SettingError, match="1 - nu12 nu21") as err:
        make_case(material="t300-5208", nu12=0.9, E1=10000.0, E2=20000.0)
    assert "nu12" in str(err.value) and "t300-5208" in str(err.value)
    assert make_case(material="t300-5208", nu12=0.3, E1=10000.0, E2=20000.0).E2 == 20000.0


def test_an_unknown_material_or_missing_file_gets_a_message():
    with pytest.raises(SettingError, match="is not a named material") as err:
        make_case(material="kevlar")
    assert "im7-8552" in str(err.value)
    with pytest.raises(EfgcutError, match="material file .* cannot be read"):
        make_case(material_file="/nonexistent/mine.toml")
    for bad in ("", 5):
        with pytest.raises(SettingError, match="setting 'material_file'"):
            make_case(material_file=bad)


def test_the_case_identity_holds_the_material_content_not_the_file_path(tmp_path):
    for folder in ("a", "b"):
        (tmp_path / folder).mkdir()
        (tmp_path / folder / "m.toml").write_text(_toml(OWN))
    (tmp_path / "c.toml").write_text(_toml({**OWN, "YT": 51.0}))
    ids = [case_id({"material_file": str(tmp_path / p)}) for p in ("a/m.toml", "b/m.toml", "c.toml")]
    assert ids[0] == ids[1] != ids[2]
    assert case_id({"material": "im7-8552"}) != case_id({}) != case_id({"material": "t300-5208"})


def test_efgcut_materials_lists_them_and_a_bad_material_stops_a_run_without_traceback(capsys):
    code, out, _ = cli(capsys, "materials")
    assert code == 0 and all(key in out for key in MATERIALS) and "Soden" in out
    code, _, err = cli(capsys, "run", "--set", "material=kevlar", "--quiet")
    assert code == 2 and "material" in err and "Traceback" not in err
