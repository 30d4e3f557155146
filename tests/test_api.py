"""The Python interface: efgcut.simulate and its result, save / load_run, load_sweep."""

import json

import pandas as pd
import pytest

import efgcut
from efgcut.cutting.config import make_case
from efgcut.cutting.model import build_model
from efgcut.cutting.simulation import simulate as simulate_model
from efgcut.io.folder import BOOKKEEPING

SMALL = dict(nodes=1200, fibre_angle_deg=60.0)


@pytest.fixture(scope="module")
def result():
    return efgcut.simulate(efgcut.CuttingCase(**SMALL))


def test_the_public_names():
    assert set(efgcut.__all__) >= {"CuttingCase", "simulate", "load_run", "load_sweep", "__version__"}
    assert all(hasattr(efgcut, name) for name in efgcut.__all__)


# Repeated runs agree to round-off, not bit for bit: the threaded sparse factorisation may sum in
# another order.
SAME = dict(rel=1e-9)


def test_simulate_gives_the_forces_of_the_simulation_module(result):
    direct = simulate_model(build_model(make_case(**SMALL)))
    assert result.chip_complete and direct.chip_complete
    assert result.cutting_force == pytest.approx(direct.cutting_force, **SAME)
    assert result.thrust_force == pytest.approx(direct.thrust_force, **SAME)
    assert result.peak_cutting_force == pytest.approx(direct.peak_cutting_force, **SAME)
    assert result.peak_thrust_force == pytest.approx(direct.peak_thrust_force, **SAME)
    assert result.advance_at_chip == direct.advance_at_chip
    assert result.wall_time_s > result.raw.wall_time_s > 0


def test_history_is_a_dataframe_of_the_increments(result):
    history = result.history
    assert isinstance(history, pd.DataFrame)
    assert len(history) == len(result.raw.history) == result.raw.counters.increments
    assert list(history.columns) == list(result.raw.history[0])
    assert history["Fc_N_per_mm"].iloc[-1] == result.cutting_force
    assert history["Fc_N_per_mm"].max() == result.peak_cutting_force


def test_settings_as_keywords_a_dict_or_a_built_model(result):
    from_keywords = efgcut.simulate(**SMALL)
    from_dict = efgcut.simulate({"nodes": 1200}, fibre_angle_deg=60.0)
    from_model = efgcut.simulate(result.model)
    assert from_keywords.case == from_dict.case == result.case
    for other in (from_keywords, from_dict, from_model):
        assert other.cutting_force == pytest.approx(result.cutting_force, **SAME)
    assert from_model.model is result.model


def test_keywords_override_a_case():
    case = efgcut.CuttingCase(**SMALL)
    assert efgcut.simulate(case, fibre_angle_deg=90.0).case.fibre_angle_deg == 90.0


def test_settings_cannot_change_a_built_model(result):
    with pytest.raises(efgcut.EfgcutError, match="already built model"):
        efgcut.simulate(result.model, nodes=2000)


def test_an_invalid_setting_names_itself():
    with pytest.raises(efgcut.SettingError, match="rake"):
        efgcut.simulate(rake_deg=60.0, nodes=1200)


def test_save_writes_the_files_of_efgcut_run_and_load_run_reads_them_back(result, tmp_path):
    folder = result.save(tmp_path / "run")
    names = {p.name for p in folder.iterdir()} - set(BOOKKEEPING)  # the lock and the record of efgcut's files
    assert names == {
        "summary.json",
        "history.csv",
        "run.log",
        "results.pvd",
        "vtk",
        "forces.png",
        "damage.png",
    }
    log = (folder / "run.log").read_text()
    assert log.startswith("# efgcut run, settings:") and "# chip complete: True" in log
    run = efgcut.load_run(folder)
    assert run.case == result.case
    assert run.cutting_force == result.cutting_force and run.peak_thrust_force == result.peak_thrust_force
    assert run.chip_complete and run.advance_at_chip == result.advance_at_chip
    pd.testing.assert_frame_equal(run.history, result.history, check_exact=False, rtol=1e-5)


def test_save_without_paraview_or_figures(result, tmp_path):
    folder = result.save(tmp_path / "lean", vtk=False, figures=False)
    assert {p.name for p in folder.iterdir()} - set(BOOKKEEPING) == {"summary.json", "history.csv", "run.log"}


def test_load_run_of_an_unfinished_folder(tmp_path):
    (tmp_path / "history.csv").write_text("advance_mm\n")
    with pytest.raises(efgcut.EfgcutError, match="no finished run"):
        efgcut.load_run(tmp_path)


def test_load_sweep_sorts_by_the_swept_settings(tmp_path):
    (tmp_path / "sweep.json").write_text(
        json.dumps(
            {
                "definition": {"base": {}, "axes": {"rake_deg": [0.0, 5.0], "fibre_angle_deg": [15.0, 90.0]}},
                "cases": [],
            }
        )
    )
    (tmp_path / "results.csv").write_text(
        "case_id,rake_deg,fibre_angle_deg,status,cutting_force,error\n"
        "c,5.0,15.0,done,7.5,\n"
        "b,0.0,90.0,failed,,the solution did not converge\n"
        "a,0.0,15.0,done,8.0,\n"
    )
    frame = efgcut.load_sweep(tmp_path)
    assert list(frame["case_id"]) == ["a", "b", "c"]
    assert frame["cutting_force"].isna().tolist() == [False, True, False]
    assert frame.loc[1, "error"] == "the solution did not converge"


def test_load_sweep_of_a_folder_without_results(tmp_path):
    with pytest.raises(efgcut.EfgcutError, match="efgcut sweep --out"):
        efgcut.load_sweep(tmp_path)


def test_the_results_reference_is_up_to_date():
    from pathlib import Path

    from efgcut.cutting.results import markdown

    path = Path(__file__).resolve().parents[1] / "docs" / "results.md"
    assert path.read_text() == markdown(), (
        "docs/results.md is stale: run `python -m efgcut.results_doc > docs/results.md`"
    )


def test_every_result_field_is_in_summary_json_results_csv_the_api_and_the_docs(result, tmp_path):
    from efgcut.cutting.results import CSV_COLUMNS, RESULT_FIELDS, markdown

    folder = result.save(tmp_path / "run", vtk=False, figures=False)
    summary = json.loads((folder / "summary.json").read_text())
    run = efgcut.load_run(folder)
    docs = markdown()
    for f in RESULT_FIELDS:
        assert f"`{f.name}`" in docs
        if f.in_summary:
            assert f.name in summary
        if f.attr:
            assert getattr(run, f.attr) == f.from_summary(summary), f.name
            assert getattr(efgcut.SavedRun, f.attr).__doc__.startswith(f.meaning), f.name
    assert "contact_share" in CSV_COLUMNS and result.contact_share is None  # a single chip


def test_contact_share_of_consecutive_chips_reaches_every_output(tmp_path):
    """The quantity added through the schema alone: summary.json, results.csv, the API, the docs."""
    from efgcut.cutting.results import markdown
    from efgcut.studies import Sweep
    from efgcut.studies.sweep import prepare_store, sweep_lock, write_results

    settings = {"nodes": 1200, "fibre_angle_deg": 45.0, "chips": 2}
    result = efgcut.simulate(**settings)
    assert result.n_chips == 2 and 0.0 < result.contact_share <= 1.0
    out = tmp_path / "sweep"
    with sweep_lock(out):
        (case,) = prepare_store(out, Sweep(base={"nodes": 1200, "chips": 2}, axes={"fibre_angle_deg": [45.0]}))
    # the sweep's own way into its case folder (save() refuses a sweep's folders)
    from efgcut.runner import run_case

    folder = run_case(efgcut.make_case(**settings), out / "cases" / case["id"], False, vtk=False, figures=False).folder
    assert json.loads((folder / "summary.json").read_text())["contact_share"] == result.contact_share
    assert efgcut.load_run(folder).contact_share == result.contact_share
    write_results(out)
    assert efgcut.load_sweep(out)["contact_share"].tolist() == [pytest.approx(result.contact_share)]
    assert "| `contact_share` |" in markdown()
