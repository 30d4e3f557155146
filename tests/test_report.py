"""`efgcut report` on synthetic sweeps (results.csv and sweep.json written here, nothing simulated):
one line per combination of the other swept settings, tables sorted by every axis, the paper's
stated forces marked."""

import csv
import itertools
import json
import math
import random

import matplotlib.pyplot as plt
import pytest

from efgcut.cutting.results import CSV_COLUMNS
from efgcut.studies.report import (
    build_report,
    convergence_plot,
    forces_plot,
    paper_reference,
    read_results,
    sensitivity_plot,
    steady_plot,
    swept_axes,
    tables,
)

RESULT_COLUMNS = ["status", *CSV_COLUMNS, "error"]
WEIGHT_OFFSET = {"cubic": 0.0, "quartic": 0.5}


def synthetic_fc(s: dict) -> float:
    """A made-up peak Fc (N/mm) that differs in every setting, so that a line mixing cases shows."""
    return (
        s.get("fibre_angle_deg", 45.0)
        + 0.01 * s.get("nodes", 9288)
        + 10.0 * s.get("d_max", 1.5)
        + 3.0 * s.get("rake_deg", 5.0)
        + WEIGHT_OFFSET[s.get("weight", "cubic")]
    )


def write_sweep(
    folder, axes: dict, base: dict | None = None, with_definition: bool = True, order_seed: int = 3, more=None
):
    """A finished sweep store with results.csv rows in shuffled order (as workers finish them);
    more(settings) gives further result columns of a case (e.g. mean forces)."""
    folder.mkdir(parents=True)
    keys = list(axes)
    cases = [dict(zip(keys, values)) for values in itertools.product(*axes.values())]
    random.Random(order_seed).shuffle(cases)
    rows = []
    for i, s in enumerate(cases):
        fc = synthetic_fc({**(base or {}), **s})
        rows.append(
            {
                "case_id": f"case{i:03d}",
                **s,
                "status": "done",
                "cutting_force": 0.9 * fc,
                "thrust_force": 0.1 * fc,
                "peak_cutting_force": fc,
                "peak_thrust_force": 0.2 * fc,
                "chip_complete": True,
                "tool_advance_at_chip": 0.01,
                "n_nodes": s.get("nodes", 9288) + 7,
                "n_increments": 12,
                "wall_time_s": 1.0,
                "error": "",
                **(more({**(base or {}), **s}) if more else {}),
            }
        )
    with open(folder / "results.csv", "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=["case_id", *keys, *RESULT_COLUMNS])
        writer.writeheader()
        writer.writerows(rows)
    if with_definition:
        (folder / "sweep.json").write_text(json.dumps({"definition": {"base": base or {}, "axes": axes}, "cases": []}))
    return folder


def data_lines(ax):
    return [line for line in ax.get_lines() if not line.get_label().startswith("paper's")]


@pytest.fixture(autouse=True)
def close_figures():
    yield
    plt.close("all")


NODE_DENSITY = {"fibre_angle_deg": [15.0, 45.0, 90.0], "nodes": [2000, 4000, 9288]}


def test_node_convergence_draws_one_line_per_fibre_angle(tmp_path):
    rows = read_results(write_sweep(tmp_path / "s", NODE_DENSITY))
    fig = convergence_plot(rows)
    lines = fig.axes[0].get_lines()
    assert [line.get_label() for line in lines] == ["θ 15°", "θ 45°", "θ 90°"]
    for line, theta in zip(lines, NODE_DENSITY["fibre_angle_deg"]):
        x, y = list(line.get_xdata()), list(line.get_ydata())
        assert x == [2007, 4007, 9295]
        assert y == pytest.approx([synthetic_fc({"fibre_angle_deg": theta, "nodes": n}) for n in (2000, 4000, 9288)])


def test_forces_against_theta_draw_one_line_pair_per_node_count(tmp_path):
    rows = read_results(write_sweep(tmp_path / "s", NODE_DENSITY))
    (ax,) = forces_plot(rows, paper_reference()).axes
    fc_lines = [line for line in data_lines(ax) if line.get_label().startswith("$F_c$")]
    assert [line.get_label() for line in fc_lines] == [
        "$F_c$ nodes=2000",
        "$F_c$ nodes=4000",
        "$F_c$ nodes=9288",
    ]
    assert len(data_lines(ax)) == 6  # Fc and Ft for each node count
    for line, nodes in zip(fc_lines, NODE_DENSITY["nodes"]):
        assert list(line.get_xdata()) == [15.0, 45.0, 90.0]
        assert list(line.get_ydata()) == pytest.approx(
            [synthetic_fc({"fibre_angle_deg": t, "nodes": nodes}) for t in (15.0, 45.0, 90.0)]
        )


def test_forces_keep_the_papers_markers_at_each_rake(tmp_path):
    rows = read_results(write_sweep(tmp_path / "s", {"rake_deg": [0.0, 10.0], "fibre_angle_deg": [15.0, 90.0]}))
    fig = forces_plot(rows, paper_reference())
    assert [ax.get_title() for ax in fig.axes] == ["rake 0°", "rake 10°"]
    stars = [[line for line in ax.get_lines() if line.get_label().startswith("paper's")][0] for ax in fig.axes]
    assert [list(zip(s.get_xdata(), s.get_ydata())) for s in stars] == [
        [(15.0, 21.0), (90.0, 95.0)],
        [(15.0, 14.0), (90.0, 66.0)],
    ]
    assert all(len(data_lines(ax)) == 2 for ax in fig.axes)  # one Fc and one Ft line: nothing else is swept


def test_sensitivity_lines_never_mix_the_other_swept_setting(tmp_path):
    axes = {"fibre_angle_deg": [15.0, 60.0, 90.0], "d_max": [1.0, 1.5, 2.0], "weight": ["cubic", "quartic"]}
    rows = read_results(write_sweep(tmp_path / "s", axes))
    fig = sensitivity_plot(rows, "d_max", "d_max")
    fc_ax = fig.axes[0]
    labels = [line.get_label() for line in fc_ax.get_lines()]
    assert labels == [f"d_max={d:g}, weight={w}" for d in (1.0, 1.5, 2.0) for w in ("cubic", "quartic")]
    for line in fc_ax.get_lines():
        d, w = line.get_label().replace("d_max=", "").split(", weight=")
        expected = [
            synthetic_fc({"fibre_angle_deg": t, "d_max": float(d), "weight": w}) for t in axes["fibre_angle_deg"]
        ]
        assert list(line.get_xdata()) == axes["fibre_angle_deg"]
        assert list(line.get_ydata()) == pytest.approx(expected)


def test_tables_are_sorted_by_every_axis(tmp_path):
    axes = {"fibre_angle_deg": [90.0, 15.0], "d_max": [2.0, 1.0], "weight": ["quartic", "cubic"]}
    rows = read_results(write_sweep(tmp_path / "s", axes))
    ((rake, lines),) = tables(rows, paper_reference(), swept_axes(rows, list(axes)))
    assert rake == 5.0  # not swept: the default
    assert [(line[0], line[1]) for line in lines] == [
        ("15", "d_max=1 weight=cubic"),
        ("15", "d_max=1 weight=quartic"),
        ("15", "d_max=2 weight=cubic"),
        ("15", "d_max=2 weight=quartic"),
        ("90", "d_max=1 weight=cubic"),
        ("90", "d_max=1 weight=quartic"),
        ("90", "d_max=2 weight=cubic"),
        ("90", "d_max=2 weight=quartic"),
    ]
    assert {line[6] for line in lines} == {"16", "64"}  # the paper's Fc at rake 5, theta 15 and 90
    first = lines[0]
    fc = synthetic_fc({"fibre_angle_deg": 15.0, "d_max": 1.0})
    assert first[2] == f"{fc:.2f}" and first[7] == f"{100 * (fc - 16) / 16:+.1f}"


def test_build_report_for_a_node_density_sweep_at_a_base_rake(tmp_path):
    folder = write_sweep(tmp_path / "s", NODE_DENSITY, base={"rake_deg": 10.0})
    info = build_report(folder)
    assert info["figures"] == ["forces.png", "convergence_nodes.png"]
    ((rake, lines),) = info["tables"]
    assert rake == 10.0  # from the sweep's base settings, not the default 5
    assert [line[0] for line in lines] == ["15"] * 3 + ["45"] * 3 + ["90"] * 3
    assert [line[1] for line in lines[:3]] == ["nodes=2000", "nodes=4000", "nodes=9288"]
    md = (folder / "report" / "report.md").read_text()
    assert "Swept settings: fibre_angle_deg, nodes" in md and "Kahwash, Shyha and Maheri" in md
    assert "seed" not in md.lower()
    html = (folder / "report" / "report.html").read_text()
    assert html.count("data:image/png;base64,") == 2


def test_build_report_without_sweep_json_infers_the_swept_settings(tmp_path):
    folder = write_sweep(
        tmp_path / "s",
        {"fibre_angle_deg": [30.0, 60.0], "weight": ["quartic", "cubic"]},
        with_definition=False,
    )
    info = build_report(folder)
    assert "sensitivity_weight.png" in info["figures"]
    ((_, lines),) = info["tables"]
    assert [(line[0], line[1]) for line in lines] == [
        ("30", "weight=cubic"),
        ("30", "weight=quartic"),
        ("60", "weight=cubic"),
        ("60", "weight=quartic"),
    ]


PAPER_GRID = {"rake_deg": [0.0, 10.0], "fibre_angle_deg": [15.0, 45.0, 90.0]}


def three_chips(s: dict) -> dict:
    """Made-up results of a case that cut three chips (the one at theta 45, rake 10 cut only one:
    no mean forces)."""
    if s["fibre_angle_deg"] == 45.0 and s["rake_deg"] == 10.0:
        return {"n_chips": 1, "stop_reason": "max_advance"}
    fc = synthetic_fc(s)
    return {
        "n_chips": 3,
        "mean_cutting_force": 0.7 * fc,
        "mean_thrust_force": 0.15 * fc,
        "rms_cutting_force": 0.05 * fc,
        "rms_thrust_force": 0.01 * fc,
        "stop_reason": "chips",
    }


def test_mean_forces_add_a_figure_beside_the_first_chip_peaks_and_the_papers_values(tmp_path):
    folder = write_sweep(tmp_path / "s", {**PAPER_GRID, "chips": [3]}, more=three_chips)
    rows = read_results(folder)
    fig = steady_plot(rows, paper_reference())
    assert [ax.get_title() for ax in fig.axes] == ["rake 0°", "rake 10°"]
    for ax, rake in zip(fig.axes, PAPER_GRID["rake_deg"]):
        lines = {line.get_label(): line for line in ax.get_lines()}
        assert set(lines) == {
            "mean $F_c$",
            "mean $F_t$",
            "first-chip peak $F_c$",
            "first-chip peak $F_t$",
            "paper's EFG $F_c$ (text)",
        }
        fc = [synthetic_fc({"rake_deg": rake, "fibre_angle_deg": t}) for t in PAPER_GRID["fibre_angle_deg"]]
        assert list(lines["first-chip peak $F_c$"].get_xdata()) == PAPER_GRID["fibre_angle_deg"]
        assert list(lines["first-chip peak $F_c$"].get_ydata()) == pytest.approx(fc)
        mean = list(lines["mean $F_c$"].get_ydata())
        if rake == 10.0:  # theta 45 cut one chip: a gap, not a zero
            assert math.isnan(mean[1])
            assert [mean[0], mean[2]] == pytest.approx([0.7 * fc[0], 0.7 * fc[2]])
        else:
            assert mean == pytest.approx([0.7 * f for f in fc])
        assert list(lines["mean $F_t$"].get_ydata())[0] == pytest.approx(0.15 * fc[0])
    info = build_report(folder)
    assert info["figures"] == ["forces.png", "steady_forces.png"]
    assert (folder / "report" / "steady_forces.png").stat().st_size > 0
    assert all(len(line) == 8 for _, lines in info["tables"] for line in lines)  # as `efgcut report` prints
    assert info["columns"][8:] == ["chips", "mean Fc", "mean Ft", "RMS Fc", "RMS Ft"]
    for (rake, lines), (_, narrow) in zip(info["report_tables"], info["tables"]):
        assert all(len(line) == 13 for line in lines) and [line[:8] for line in lines] == narrow
        by_theta = {line[0]: line for line in lines}
        fc = synthetic_fc({"rake_deg": rake, "fibre_angle_deg": 15.0})
        assert by_theta["15"][8:] == [
            "3",
            f"{0.7 * fc:.2f}",
            f"{0.15 * fc:.2f}",
            f"{0.05 * fc:.2f}",
            f"{0.01 * fc:.2f}",
        ]
        if rake == 10.0:
            assert by_theta["45"][8:] == ["1", "", "", "", ""]
    md = (folder / "report" / "report.md").read_text()
    assert "| mean Fc | mean Ft | RMS Fc | RMS Ft |" in md and "after the first chip" in md
    assert "![steady_forces.png](steady_forces.png)" in md
    html = (folder / "report" / "report.html").read_text()
    assert html.count("data:image/png;base64,") == 2 and "<th>mean Fc</th>" in html


def test_without_mean_forces_the_report_is_unchanged(tmp_path):
    single = write_sweep(tmp_path / "one", PAPER_GRID)
    one_chip = write_sweep(  # newer single-chip results: the columns are there but hold no mean
        tmp_path / "new", PAPER_GRID, more=lambda s: {"n_chips": 1, "stop_reason": "chips"}
    )
    for folder in (single, one_chip):
        info = build_report(folder)
        assert info["figures"] == ["forces.png"]
        assert all(len(line) == 8 for _, lines in info["tables"] for line in lines)
        assert info["report_tables"] == info["tables"] and len(info["columns"]) == 8
        md = (folder / "report" / "report.md").read_text()
        assert "mean Fc" not in md and "steady_forces" not in md and "after the first chip" not in md
    body = [(f / "report" / "report.md").read_text().split("\n", 1)[1] for f in (single, one_chip)]
    assert body[0] == body[1]  # all but the title, which names the folder
