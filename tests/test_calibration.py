"""`efgcut calibrate`: the checks made before any work, the fitted case file, the evaluations run
as resumable sweeps and found again in the cache, and (slow) the acceptance tests: forces efgcut
computes at a known failure length fitted back from another start, and noisy data with a non-zero
leave-one-out error."""

import json

import pytest
from conftest import cli

import efgcut
from efgcut.cutting.config import load_config, make_case
from efgcut.errors import EfgcutError
from efgcut.studies.calibration import (
    CALIBRATION_FILE,
    EVALUATIONS,
    FITTED_FILE,
    Parameter,
    PointSweep,
    calibrate,
    fitted_toml,
    parameter,
)
from efgcut.studies.grid import build_sweep
from efgcut.studies.measured import MeasuredPoint

TINY = {"nodes": 400, "rake_deg": 0.0}


def point(line=2, fc=30.0, **settings):
    return MeasuredPoint(settings=settings or {"fibre_angle_deg": 45.0}, fc=fc, ft=None, source="test", line=line)


def test_parameter_is_checked_before_any_work():
    pts = [point(fibre_angle_deg=45.0)]
    p = parameter("failure_length_mm", None, {"failure_length_mm": 0.06}, pts)
    assert (p.lo, p.hi, p.start) == pytest.approx((0.02, 0.18, 0.06))  # default: 1/3 to 3 x the start
    with pytest.raises(EfgcutError, match="weight is not a number"):
        parameter("weight", None, {}, pts)
    with pytest.raises(EfgcutError, match=r"gives fibre_angle_deg itself \(line 2\)"):
        parameter("theta", (10, 20), {}, pts)
    with pytest.raises(EfgcutError, match="the lower first"):
        parameter("failure_length_mm", (0.1, 0.02), {}, pts)
    with pytest.raises(EfgcutError, match=r"--bounds 0,0.1 .* at failure_length_mm = 0 .*measured line 2.*narrow"):
        parameter("failure_length_mm", (0.0, 0.1), {}, pts)
    with pytest.raises(EfgcutError, match="is not a setting"):
        parameter("no_such_setting", (1, 2), {}, pts)


def test_values_are_rounded_so_that_evaluations_repeat():
    p = Parameter("failure_length_mm", 0.01, 0.1, 0.05)
    assert p.value(0.381966011) == 0.04438 and p.value(-1.0) == 0.01 and p.value(2.0) == 0.1
    n = Parameter("nodes", 1000, 3000, 2000, whole=True)
    assert n.value(0.3333) == 1667 and isinstance(n.value(0.5), int)


def test_a_point_sweep_runs_its_list_of_cases_once_each():
    cases = ({"fibre_angle_deg": 45.0}, {"fibre_angle_deg": 90.0}, {"fibre_angle_deg": 45.0})
    s = PointSweep(base={"nodes": 400}, axes={}, points=cases)
    assert s.n_cases == 3 and [c["fibre_angle_deg"] for c in s.cases()] == [45.0, 90.0]
    assert s.definition()["points"][1] == {"fibre_angle_deg": 90.0} and s.merged() == []


def test_the_fitted_case_file_is_one_that_run_and_sweep_take(tmp_path):
    base = {"nodes": 2000, "weight": "quartic", "chips": 2}
    path = tmp_path / FITTED_FILE
    path.write_text(fitted_toml(base, {"failure_length_mm": 0.0375}, tmp_path))
    settings = load_config(path)
    assert settings == {"nodes": 2000, "weight": "quartic", "chips": 2, "failure_length_mm": 0.0375}
    assert make_case(**settings).failure_length_mm == 0.0375
    sweep = build_sweep(None, {"rake": "0,10"}, path)
    assert [c["failure_length_mm"] for c in sweep.cases()] == [0.0375, 0.0375]


def test_an_evaluation_is_a_resumable_sweep_and_its_cases_are_found_again(tmp_path, capsys):
    measured = tmp_path / "m.csv"
    measured.write_text("theta,Fc_N_per_mm,source\n45,25,test\n")
    out = tmp_path / "c"
    args = ["--measured", str(measured), "--parameter", "failure_length_mm", "--bounds", "0.04,0.06"]
    args += ["--nodes", "400", "--rake", "0", "--jobs", "1", "--max-evaluations", "2", "--out", str(out)]
    code, text, err = cli(capsys, "calibrate", *args)
    assert code == 0, err
    first = json.loads((out / CALIBRATION_FILE).read_text())
    assert first["status"] == "done" and "no leave-one-out errors" in text
    evaluations = sorted((out / EVALUATIONS).iterdir())
    assert len(evaluations) == first["fit"]["evaluations"] == 2
    for folder in evaluations:  # each a sweep store with its one case done
        assert (folder / "sweep.json").exists() and "done" in (folder / "results.csv").read_text()
    # the fitted value's forces are those of a run at that value
    fitted = first["fitted"]["failure_length_mm"]
    assert f"fitted failure_length_mm = {fitted:g}" in text
    direct = efgcut.simulate(**TINY, fibre_angle_deg=45.0, failure_length_mm=fitted)
    assert first["residuals"][0]["predicted_Fc"] == pytest.approx(direct.peak_cutting_force, rel=1e-9)
    assert first["residuals"][0]["error_Fc"] == pytest.approx((direct.peak_cutting_force - 25.0) / 25.0)
    assert load_config(out / FITTED_FILE) == {**TINY, "failure_length_mm": fitted}
    # repeated: every case is read from the cache, none runs again
    events = {f: (f / "events.log").read_text() for f in evaluations}
    code, again, err = cli(capsys, "calibrate", *args)
    assert code == 0 and json.loads((out / CALIBRATION_FILE).read_text())["fitted"] == first["fitted"]
    assert {f: (f / "events.log").read_text() for f in evaluations} == events
    # another calibration in the same folder is refused
    points = [point(line=2, fibre_angle_deg=45.0, fc=25.0)]
    other = parameter("failure_length_mm", (0.03, 0.06), TINY, points)
    with pytest.raises(EfgcutError, match="holds a different calibration"):
        calibrate(out, TINY, points, [other], jobs=1, max_evaluations=2, loo=False)


def test_cli_calibrate_refuses_bad_input_before_any_work(tmp_path, capsys):
    bad = tmp_path / "bad.csv"
    bad.write_text("rake,theta,Fc_N_per_mm,source\n5,45,-3,lab\n")
    code, out, err = cli(capsys, "calibrate", "--measured", str(bad), "--parameter", "failure_length_mm")
    assert code == 2 and "line 2, column 3 (Fc_N_per_mm)" in err and "Traceback" not in err
    good = tmp_path / "good.csv"
    good.write_text("rake,theta,Fc_N_per_mm,source\n5,45,30,lab\n")
    for args, message in (
        (["--parameter", "weight"], "weight is not a number"),
        (["--parameter", "failure_length_mm", "--bounds", "0.1"], "expected two numbers"),
        (["--parameter", "failure_length_mm", "--bounds", "0.01,0.1", "--bounds", "1,2"], "one per parameter"),
        (["--parameter", "failure_length_mm", "--tolerance", "0"], "--tolerance 0"),
    ):
        code, out, err = cli(capsys, "calibrate", "--measured", str(good), *args, "--out", str(tmp_path / "x"))
        assert code == 2 and message in err, err
    assert not (tmp_path / "x").exists()


def synthetic_points(truth: float, thetas, base: dict, noise=None) -> list[MeasuredPoint]:
    """The peak cutting forces efgcut computes at failure_length_mm = truth, times noise factors."""
    noise = noise or [1.0] * len(thetas)
    out = []
    for i, (theta, factor) in enumerate(zip(thetas, noise)):
        r = efgcut.simulate(**{**base, "failure_length_mm": truth}, fibre_angle_deg=theta)
        out.append(
            MeasuredPoint(
                settings={"fibre_angle_deg": theta},
                fc=factor * r.peak_cutting_force,
                ft=None,
                source="efgcut",
                line=i + 2,
            )
        )
    return out


BASE = {"nodes": 600, "rake_deg": 0.0, "failure_length_mm": 0.035}  # the start: 30 % below the truth
# The peak force moves in steps of one increment's force rise (docs/calibration.md): at the default
# 0.5 um a failure length anywhere in 0.043-0.05 mm gives the same forces on this cloud, so a fit
# can only be asked to find the truth back where the increment is fine enough to tell them apart.
FINE = {**BASE, "increment_mm": 0.00002}


@pytest.mark.slow
def test_forces_computed_at_a_known_failure_length_are_fitted_back_from_another_start(tmp_path):
    truth = 0.05
    points = synthetic_points(truth, [15.0, 45.0, 90.0], FINE)
    p = parameter("failure_length_mm", None, FINE, points)  # default bounds around the start 0.035
    assert p.lo < truth < p.hi and abs(p.start / truth - 1) > 0.25
    result = calibrate(tmp_path / "c", FINE, points, [p], jobs=1, tolerance=1e-3, loo=False)
    fitted = result["fitted"]["failure_length_mm"]
    assert fitted == pytest.approx(truth, rel=0.03)
    assert result["residual_summary"]["mean_abs"] < 0.01


@pytest.mark.slow
def test_noisy_data_gives_a_non_zero_leave_one_out_error(tmp_path):
    points = synthetic_points(0.05, [15.0, 45.0, 90.0], BASE, noise=[1.15, 0.9, 1.05])
    p = parameter("failure_length_mm", (0.03, 0.08), BASE, points)
    heard = []
    result = calibrate(tmp_path / "c", BASE, points, [p], jobs=1, tolerance=0.01, on_held_out=heard.append)
    loo = result["leave_one_out"]
    assert heard == loo  # each held-out point told as it is known
    assert [r["line"] for r in loo] == [2, 3, 4]
    assert result["leave_one_out_summary"]["mean_abs"] > 0.02
    # a held-out point is predicted at the value fitted to the other two: a run at that value
    r = loo[0]
    direct = efgcut.simulate(**{**BASE, **r["fitted"]}, fibre_angle_deg=15.0)
    assert r["predicted_Fc"] == pytest.approx(direct.peak_cutting_force, rel=1e-9)
    assert r["error_Fc"] == pytest.approx((direct.peak_cutting_force - points[0].fc) / points[0].fc)


def test_two_parameters_are_fitted_together_within_their_bounds(tmp_path):
    points = [point(line=2, fibre_angle_deg=45.0, fc=25.0)]
    params = [
        parameter("failure_length_mm", (0.04, 0.06), TINY, points),
        parameter("friction", (0.3, 0.7), TINY, points),
    ]
    result = calibrate(tmp_path / "c", TINY, points, params, jobs=1, max_evaluations=3, loo=False)
    fitted = result["fitted"]
    assert set(fitted) == {"failure_length_mm", "friction"}
    assert 0.04 <= fitted["failure_length_mm"] <= 0.06 and 0.3 <= fitted["friction"] <= 0.7
    values = [tuple(e["values"].values()) for e in result["evaluations"]]
    assert len(values) == len(set(values)) == result["fit"]["evaluations"] >= 2  # each value evaluated once
    assert (0.05, 0.5) in values  # Powell starts from the base case's values
    assert load_config(tmp_path / "c" / FITTED_FILE) == {**TINY, **fitted}
