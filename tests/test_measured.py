"""Measured forces: the CSV reader and its messages (file, line, column), the prediction errors of
a report against measured points (synthetic sweeps, nothing simulated), and `efgcut report
--measured`."""

import json
from importlib import resources

import pytest
from conftest import cli
from test_report import synthetic_fc, write_sweep

from efgcut.studies.measured import (
    PAPER_SOURCE,
    MeasuredFileError,
    MeasuredPoint,
    error_summary,
    matches,
    paper_points,
    read_measured,
    relative_error,
)
from efgcut.studies.report import build_report, read_results
from efgcut.studies.report.errors import prediction_errors

HEAD = "rake,theta,Fc_N_per_mm,Ft_N_per_mm,source\n"


def write(tmp_path, text, name="m.csv"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def test_a_file_by_setting_names_and_aliases_reads_typed_points(tmp_path):
    text = (
        "# a comment line, then the header\n"
        "rake_deg,fibre-angle,depth,weight,Fc_N_per_mm,Ft_N_per_mm,source\n"
        "10,15,,,20,,Nayak 2005\n"
        "\n"
        "0,90,0.3,quartic,95.5,-3.2,my dynamometer\n"
    )
    points = read_measured(write(tmp_path, text))
    assert [p.line for p in points] == [3, 5]
    assert points[0].settings == {"rake_deg": 10.0, "fibre_angle_deg": 15.0}
    assert points[0].fc == 20.0 and points[0].ft is None and points[0].source == "Nayak 2005"
    assert points[1].settings == {"rake_deg": 0.0, "fibre_angle_deg": 90.0, "depth_mm": 0.3, "weight": "quartic"}
    assert points[1].ft == -3.2


def test_a_utf8_bom_is_read(tmp_path):
    path = tmp_path / "bom.csv"
    path.write_bytes(("\ufeff" + HEAD + "5,45,40,,s\n").encode("utf-8"))
    assert read_measured(path)[0].settings == {"rake_deg": 5.0, "fibre_angle_deg": 45.0}


@pytest.mark.parametrize(
    "text, where, what",
    [
        ("rake,theta,source\n5,45,s\n", "line 1", "no column 'Fc_N_per_mm'"),
        ("rake,theta,Fc_N_per_mm\n5,45,40\n", "line 1", "no column 'source'"),
        ("rake,tilt,Fc_N_per_mm,source\n5,45,40,s\n", "line 1, column 2 ('tilt')", "is not a setting"),
        ("rake,rake_deg,Fc_N_per_mm,source\n5,5,40,s\n", "line 1, column 2 ('rake_deg')", "as column 1 does"),
        (HEAD + "5,45,-4,,s\n", "line 2, column 3 (Fc_N_per_mm)", "cannot be a cutting force"),
        (HEAD + "5,45,0,,s\n", "line 2, column 3 (Fc_N_per_mm)", "cannot be a cutting force"),
        (HEAD + "5,45,40000,,s\n", "line 2, column 3 (Fc_N_per_mm)", "per mm of cutting width"),
        (HEAD + "5,45,40,-20000,s\n", "line 2, column 4 (Ft_N_per_mm)", "cannot be a thrust force"),
        (HEAD + "5,45,forty,,s\n", "line 2, column 3 (Fc_N_per_mm)", "is not a number"),
        (HEAD + "5,45,nan,,s\n", "line 2, column 3 (Fc_N_per_mm)", "not a finite number"),
        (HEAD + "5,45,,,s\n", "line 2, column 3 (Fc_N_per_mm)", "is empty"),
        (HEAD + "5,45,40,,\n", "line 2, column 5 (source)", "is empty"),
        (HEAD + "5,4x5,40,,s\n", "line 2, column 2 (fibre_angle_deg)", "not a valid value"),
        (HEAD + "60,45,40,,s\n", "line 2, column 1 (rake_deg)", "out of range"),
        (HEAD + "5,200,40,,s\n", "line 2, column 2 (fibre_angle_deg)", "out of range"),
        (HEAD + "5,45,40,s\n", "line 2", "has 4 fields, the header 5"),
        (HEAD, "", "no measurement"),
        ("", "", "no header line"),
    ],
)
def test_a_bad_file_names_the_line_and_the_column(tmp_path, text, where, what):
    path = write(tmp_path, text)
    with pytest.raises(MeasuredFileError) as err:
        read_measured(path)
    message = str(err.value)
    assert message.startswith(str(path)) and where in message and what in message and "Fix:" in message


def test_a_case_refused_in_combination_with_the_base_names_the_line(tmp_path):
    # a tool wedge under 20 deg: rake 40 is in range, but not with the base's clearance of 40
    path = write(tmp_path, HEAD + "5,45,40,,s\n40,45,40,,s\n")
    assert len(read_measured(path, base={"clearance_deg": 30.0})) == 2  # wedges of 55 and 20 deg
    with pytest.raises(MeasuredFileError, match=r"line 3 \(a setting of the base case.*'clearance_deg'.*wedge"):
        read_measured(path, base={"clearance_deg": 40.0})


def test_a_file_that_is_not_utf8_or_missing_gets_a_message(tmp_path):
    bad = tmp_path / "latin1.csv"
    bad.write_bytes(b"rake,theta,Fc_N_per_mm,source\n5,45,40,M\xfcller\n")
    with pytest.raises(MeasuredFileError, match="is not UTF-8"):
        read_measured(bad)
    with pytest.raises(MeasuredFileError, match="cannot be read"):
        read_measured(tmp_path / "missing.csv")


def test_relative_errors_and_their_summary():
    assert relative_error(110.0, 100.0) == pytest.approx(0.1)
    assert relative_error(None, 100.0) is None and relative_error(5.0, None) is None
    s = error_summary([0.1, -0.3, None, 0.2])
    assert s["n"] == 3 and s["mean_abs"] == pytest.approx(0.2) and s["worst"] == pytest.approx(-0.3)
    assert error_summary([None]) == {"n": 0, "mean_abs": None, "worst": None}


def test_a_point_matches_the_cases_that_have_every_setting_it_gives():
    p = MeasuredPoint(settings={"rake_deg": 10.0, "weight": "cubic"}, fc=1.0, ft=None, source="s")
    assert matches(p, {"rake_deg": 10, "weight": "cubic", "nodes": 2000})
    assert not matches(p, {"rake_deg": 10.0 + 1e-6, "weight": "cubic"})
    assert not matches(p, {"rake_deg": 10.0, "weight": "quartic"})


def test_the_shipped_paper_files_are_the_papers_stated_values(tmp_path):
    stated = read_measured(resources.files("efgcut.data").joinpath("paper_stated_forces.csv"))
    assert [(p.settings, p.fc) for p in stated] == [(p.settings, p.fc) for p in paper_points()]
    experiments = read_measured(resources.files("efgcut.data").joinpath("paper_experiments_rake10.csv"))
    assert [(p.settings["rake_deg"], p.settings["fibre_angle_deg"], p.fc) for p in experiments] == [
        (10.0, 15.0, 20.0),
        (10.0, 90.0, 67.0),
    ]
    assert all("assumed" in p.source for p in experiments)


AXES = {"rake_deg": [0.0, 10.0], "fibre_angle_deg": [15.0, 45.0, 90.0], "d_max": [1.5, 2.0]}


def test_prediction_errors_per_point_and_per_source(tmp_path):
    rows = read_results(write_sweep(tmp_path / "s", AXES))
    measured = [
        MeasuredPoint(settings={"rake_deg": 10.0, "fibre_angle_deg": 90.0}, fc=100.0, ft=10.0, source="lab", line=2),
        MeasuredPoint(
            settings={"rake_deg": 10.0, "fibre_angle_deg": 15.0, "d_max": 2.0}, fc=40.0, ft=None, source="lab"
        ),
        MeasuredPoint(settings={"rake_deg": 5.0, "fibre_angle_deg": 15.0}, fc=40.0, ft=None, source="lab", line=4),
    ]
    errors = prediction_errors(rows, measured, list(AXES), None)
    recs = errors["records"]
    # the first point is the case of two sweep cases (d_max 1.5 and 2), the second of one, the third of none
    assert [(r["point"].fc, r["case"]) for r in recs] == [(100.0, "d_max=1.5"), (100.0, "d_max=2"), (40.0, "")]
    for r in recs:
        settings = {**r["point"].settings, "d_max": float(r["case"].split("=")[1]) if r["case"] else 2.0}
        predicted = synthetic_fc(settings)  # write_sweep: peak Fc = synthetic_fc
        assert r["error_Fc"] == pytest.approx((predicted - r["point"].fc) / r["point"].fc)
    assert errors["unmatched"] == [measured[2]]
    by_source = {(line[0], line[1]): line for line in errors["summary"]}
    lab = by_source[("lab", "")]
    assert lab[2] == "1" and float(lab[3]) == pytest.approx(100 * abs(recs[2]["error_Fc"]), abs=0.05)


def test_report_with_measured_points_draws_them_and_adds_the_error_tables(tmp_path):
    folder = write_sweep(tmp_path / "s", {"rake_deg": [0.0, 10.0], "fibre_angle_deg": [15.0, 45.0, 90.0]})
    measured = read_measured(write(tmp_path, HEAD + "10,15,20,,Nayak 2005\n10,90,67,,Nayak 2005\n0,45,30,2,lab\n"))
    info = build_report(folder, measured, "m.csv")
    md = (folder / "report" / "report.md").read_text()
    assert "## Prediction errors" in md and "## Prediction errors by source" in md
    sources = {line[0] for line in info["errors"]["summary"]}
    assert sources == {"Nayak 2005", "lab", PAPER_SOURCE}  # the paper's stated values: one more source
    paper = [r for r in info["errors"]["records"] if r["point"].source == PAPER_SOURCE]
    assert len(paper) == 4  # rake 0 and 10, theta 15 and 90
    assert info["errors"]["unmatched"] == []  # the paper's rake-5 values, with no case here, are left out
    html = (folder / "report" / "report.html").read_text()
    assert "Prediction errors by source" in html
    from efgcut.studies.report import forces_plot, paper_reference

    drawn = [("Nayak 2005", 10.0, 15.0, 20.0), ("Nayak 2005", 10.0, 90.0, 67.0), ("lab", 0.0, 45.0, 30.0)]
    fig = forces_plot(read_results(folder), paper_reference(), measured=drawn)
    marks = {
        ax.get_title(): {line.get_label(): list(zip(line.get_xdata(), line.get_ydata())) for line in ax.get_lines()}
        for ax in fig.axes
    }
    assert marks["rake 10°"]["measured $F_c$: Nayak 2005"] == [(15.0, 20.0), (90.0, 67.0)]
    assert marks["rake 0°"]["measured $F_c$: lab"] == [(45.0, 30.0)]
    legend = [t.get_text() for t in fig.axes[-1].get_legend().get_texts()]
    assert "measured $F_c$: lab" in legend and "measured $F_c$: Nayak 2005" in legend  # every panel's sources


def test_report_without_measured_points_has_no_error_tables(tmp_path):
    folder = write_sweep(tmp_path / "s", {"rake_deg": [5.0], "fibre_angle_deg": [15.0, 90.0]})
    info = build_report(folder)
    assert info["errors"] is None and "Prediction errors" not in (folder / "report" / "report.md").read_text()


def test_cli_report_measured(tmp_path, capsys):
    # a results table without its sweep.json: the command reports it as it is (a sweep.json would
    # have it rebuilt from case folders, which this synthetic table has none of)
    folder = write_sweep(tmp_path / "s", {"rake_deg": [10.0], "fibre_angle_deg": [15.0, 90.0]}, with_definition=False)
    good = write(tmp_path, HEAD + "10,15,20,,Nayak 2005\n10,45,30,,lab\n")
    code, out, err = cli(capsys, "report", str(folder), "--measured", str(good))
    assert code == 0, err
    assert "prediction errors" in out and "Nayak 2005" in out
    assert "no finished case of the sweep is the case of 'lab'" in out.replace("\n", " ")
    bad = write(tmp_path, HEAD + "10,15,20,,Nayak\n10,15,20,,\n", "bad.csv")
    code, out, err = cli(capsys, "report", str(folder), "--measured", str(bad))
    assert code == 2 and "line 3, column 5 (source)" in err and "Traceback" not in err


def test_measured_points_of_a_report_use_the_sweeps_base(tmp_path):
    # a sweep at base rake 10 (not swept): a point that gives only theta is drawn on the rake-10 panel
    folder = write_sweep(tmp_path / "s", {"fibre_angle_deg": [15.0, 90.0]}, base={"rake_deg": 10.0})
    meta = json.loads((folder / "sweep.json").read_text())
    assert meta["definition"]["base"] == {"rake_deg": 10.0}
    measured = read_measured(write(tmp_path, "theta,Fc_N_per_mm,source\n90,67,Nayak\n"), meta["definition"]["base"])
    info = build_report(folder, measured, "m.csv")
    rec = [r for r in info["errors"]["records"] if r["point"].source == "Nayak"]
    assert len(rec) == 1 and rec[0]["predicted_Fc"] == pytest.approx(
        synthetic_fc({"rake_deg": 10.0, "fibre_angle_deg": 90.0})
    )
