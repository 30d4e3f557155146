import csv
import time

import pytest

from efgcut.errors import EfgcutError
from efgcut.studies import build_report, build_sweep, run_sweep
from efgcut.studies.grid import parse_values

FAST = {"nodes": 1200, "max_advance_mm": 0.03}


def small_sweep(**axes):
    sweep = build_sweep(None, axes, None)
    return type(sweep)(base={**FAST, **sweep.base}, axes=sweep.axes)


def read_csv(path):
    with open(path) as fh:
        return list(csv.DictReader(fh))


def test_process_pool_sweep_records_a_failing_case_and_goes_on(tmp_path):
    sweep = small_sweep(**{"fibre-angle": "45,90", "max_newton_iterations": "1,30"})
    rows = run_sweep(tmp_path / "s", sweep, jobs=2)
    assert len(rows) == 4
    status = {(r["fibre_angle_deg"], r["max_newton_iterations"]): r["status"] for r in rows}
    assert status[(45.0, 1)] == "failed" and status[(45.0, 30)] == "done" and status[(90.0, 30)] == "done"
    failed = [r for r in rows if r["status"] == "failed"]
    assert "did not converge" in failed[0]["error"] and "max_newton_iterations" in failed[0]["error"]
    csv_rows = read_csv(tmp_path / "s" / "results.csv")
    assert len(csv_rows) == 4 and {r["status"] for r in csv_rows} == {"done", "failed"}
    # a rerun skips everything that finished (done or failed): nothing is recomputed
    stamp = {p: p.stat().st_mtime_ns for p in (tmp_path / "s" / "cases").rglob("summary.json")}
    run_sweep(tmp_path / "s", sweep, jobs=2)
    assert stamp == {p: p.stat().st_mtime_ns for p in (tmp_path / "s" / "cases").rglob("summary.json")}


def test_dask_local_cluster_sweep(tmp_path):
    from distributed import LocalCluster

    sweep = small_sweep(**{"fibre-angle": "45,90"})
    with LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None
    ) as cluster:
        rows = run_sweep(tmp_path / "d", sweep, scheduler=cluster.scheduler_address)
    assert [r["status"] for r in rows] == ["done", "done"]
    assert all(float(r["cutting_force"]) > 0 for r in read_csv(tmp_path / "d" / "results.csv"))


def test_unreachable_scheduler_fails_fast(tmp_path):
    t0 = time.perf_counter()
    with pytest.raises(EfgcutError, match="127.0.0.1:9"):
        run_sweep(tmp_path / "x", small_sweep(**{"fibre-angle": "90"}), scheduler="tcp://127.0.0.1:9")
    assert time.perf_counter() - t0 < 15
    assert not (tmp_path / "x").exists()  # a set-up error leaves no folder


def test_folder_with_a_different_sweep_is_refused(tmp_path):
    run_sweep(tmp_path / "s", small_sweep(**{"fibre-angle": "90"}), jobs=1)
    with pytest.raises(EfgcutError, match="different sweep"):
        run_sweep(tmp_path / "s", small_sweep(**{"fibre-angle": "45"}), jobs=1)


@pytest.mark.parametrize("text", ["", "0,,5", "abc"])
def test_malformed_lists(text):
    with pytest.raises(EfgcutError):
        parse_values("rake", text)


def test_unknown_study_and_axis():
    with pytest.raises(EfgcutError, match="unknown study"):
        build_sweep("magic", {}, None)
    with pytest.raises(EfgcutError, match="not a setting"):
        build_sweep(None, {"rakee": "1,2"}, None)


def test_studies_presets_expand():
    assert len(build_sweep("paper-forces", {}, None).cases()) == 21
    assert len(build_sweep(None, {}, None).cases()) == 21  # the default is the paper's grid
    assert len(build_sweep("dmax-weight", {"rake": "5"}, None).cases()) == 7 * 3 * 2


def test_expected_cost_starts_the_long_cases_first():
    from efgcut.studies.sweep import expected_cost

    cases = build_sweep("paper-forces", {}, None).cases()
    order = sorted(cases, key=lambda c: -expected_cost(c))
    assert [c["fibre_angle_deg"] for c in order[:3]] == [0.0, 0.0, 0.0]
    assert [c["fibre_angle_deg"] for c in order[3:6]] == [15.0, 15.0, 15.0]
    assert expected_cost({"nodes": 40000, "fibre_angle_deg": 45}) > expected_cost(
        {"nodes": 9288, "fibre_angle_deg": 45}
    )
    assert expected_cost({}) > 0


def test_config_sweep_table(tmp_path):
    cfg = tmp_path / "s.toml"
    cfg.write_text("nodes = 1200\n[sweep]\nfibre_angle_deg = [15, 90]\nd_max = [1.5, 2.0]\n")
    sweep = build_sweep(None, {}, cfg)
    assert sweep.base == {"nodes": 1200} and len(sweep.cases()) == 4


def test_report_from_a_small_results_folder(tmp_path):
    out = tmp_path / "r"
    run_sweep(out, small_sweep(**{"fibre-angle": "15,90", "dmax": "1.5,2"}), jobs=2)
    info = build_report(out)
    rep = out / "report"
    for name in ("forces.png", "sensitivity_dmax.png", "report.md", "report.html"):
        assert (rep / name).stat().st_size > 0
    assert "data:image/png;base64," in (rep / "report.html").read_text()
    rows = {(float(r["fibre_angle_deg"]), float(r["d_max"])): r for r in read_csv(out / "results.csv")}
    ((rake, lines),) = info["tables"]
    assert rake == 5.0 and len(lines) == 4
    for line in lines:
        theta, dmax = float(line[0]), float(line[1].split("d_max=")[1])
        row = rows[(theta, dmax)]
        assert (
            line[2] == f"{float(row['peak_cutting_force']):.2f}" and line[3] == f"{float(row['peak_thrust_force']):.2f}"
        )
        if theta == 90.0:
            assert line[6] == "64"
            assert line[7] == f"{100 * (float(row['peak_cutting_force']) - 64) / 64:+.1f}"
    md = (rep / "report.md").read_text()
    assert "| 90 |" in md and "Kahwash, Shyha and Maheri" in md


CHIP_SUMMARY = {
    "inputs": {},  # a summary.json always has its settings: one without them is no result
    "cutting_force": 80.0,
    "thrust_force": 9.0,
    "peak_cutting_force": 85.0,
    "peak_thrust_force": 10.0,
    "chip_complete": True,
    "tool_advance_at_chip": 0.02,
    "n_nodes": 400,
    "n_increments": 30,
    "wall_time_s": 1.0,
}


def test_results_csv_has_the_chip_columns(tmp_path):
    import json

    from efgcut.api import load_sweep
    from efgcut.studies.report import read_results
    from efgcut.studies.sweep import prepare_store, write_results

    out = tmp_path / "s"
    out.mkdir()
    cases = prepare_store(out, small_sweep(**{"fibre-angle": "45,90", "chips": "3"}))
    three = {
        **CHIP_SUMMARY,
        "n_chips": 3,
        "chips": [{"chip": i, "advance_mm": 0.02 * i} for i in (1, 2, 3)],
        "mean_cutting_force": 70.5,
        "mean_thrust_force": 8.5,
        "rms_cutting_force": 3.25,
        "rms_thrust_force": 0.75,
        "stop_reason": "chips",
    }
    one = {**CHIP_SUMMARY, "n_chips": 1, "mean_cutting_force": None, "stop_reason": "max_advance"}
    for case, data in zip(cases, (three, one)):
        (out / "cases" / case["id"]).mkdir(parents=True)
        (out / "cases" / case["id"] / "summary.json").write_text(json.dumps(data))
    write_results(out)
    header = (out / "results.csv").read_text().splitlines()[0].split(",")
    for column in ("n_chips", "mean_cutting_force", "mean_thrust_force", "rms_cutting_force", "rms_thrust_force"):
        assert column in header
    assert "stop_reason" in header and "chips" in header  # the swept setting, beside the results
    assert "advance_mm" not in (out / "results.csv").read_text()  # the per-chip list stays in summary.json
    rows = {r["case_id"]: r for r in read_results(out)}
    new, single = rows[cases[0]["id"]], rows[cases[1]["id"]]
    assert new["n_chips"] == 3 and new["mean_cutting_force"] == 70.5 and new["rms_thrust_force"] == 0.75
    assert new["stop_reason"] == "chips"
    assert single["n_chips"] == 1 and single["mean_cutting_force"] is None and single["stop_reason"] == "max_advance"
    frame = load_sweep(out)
    assert frame["mean_cutting_force"].isna().sum() == 1 and frame["stop_reason"].isna().sum() == 0


def test_a_results_csv_lacking_a_result_column_is_rebuilt_from_the_cases(tmp_path):
    import json

    from efgcut.cutting.results import CSV_COLUMNS
    from efgcut.studies.sweep import check_results_file, prepare_store, write_results

    out = tmp_path / "s"
    out.mkdir()
    (case,) = prepare_store(out, small_sweep(**{"fibre-angle": "90"}))
    (out / "cases" / case["id"]).mkdir(parents=True)
    (out / "cases" / case["id"] / "summary.json").write_text(json.dumps(CHIP_SUMMARY))
    write_results(out)
    assert check_results_file(out) == ""
    lines = (out / "results.csv").read_text().splitlines()
    cut = lines[0].split(",").index("contact_share")
    (out / "results.csv").write_text(
        "\n".join(",".join(f for i, f in enumerate(line.split(",")) if i != cut) for line in lines) + "\n"
    )
    assert "contact_share" in check_results_file(out)
    assert set(CSV_COLUMNS) <= set((out / "results.csv").read_text().splitlines()[0].split(","))


def test_steady_forces_preset_is_the_papers_grid_at_three_chips():
    from efgcut.studies.grid import STUDIES, case_id

    sweep = build_sweep("steady-forces", {}, None)
    cases = sweep.cases()
    assert len(cases) == 21 and {c["chips"] for c in cases} == {3}
    grid = {(c["rake_deg"], c["fibre_angle_deg"]) for c in build_sweep("paper-forces", {}, None).cases()}
    assert {(c["rake_deg"], c["fibre_angle_deg"]) for c in cases} == grid
    assert sweep.definition()["axes"]["chips"] == [3]  # part of the definition a resume checks
    ids = [case_id(c) for c in cases]
    assert len(set(ids)) == 21 and not set(ids) & {case_id(c) for c in build_sweep("paper-forces", {}, None).cases()}
    assert "steady-forces" in STUDIES
    # a chip count given on the command line is a whole number, as in the preset
    assert build_sweep("steady-forces", {"chips": "2"}, None).axes["chips"] == [2]
    assert parse_values("chips", "2,3") == [2, 3]
