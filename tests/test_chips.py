"""Consecutive chips: what a chip consists of, its removal, and the forces after the first chip."""

from dataclasses import replace

import numpy as np
import pytest
from scipy.spatial import cKDTree

from efgcut.assembly import assemble_stiffness
from efgcut.cutting import chips as chips_module
from efgcut.cutting.chips import (
    CONTACT_NODE_SHARE,
    active_nodes,
    chip_points,
    held_by_nothing,
    node_share,
    remove_chip,
    split_band,
    supported_nodes,
)
from efgcut.cutting.config import make_case
from efgcut.cutting.failure import stiffness_change
from efgcut.cutting.model import ContactPointKind, build_model
from efgcut.cutting.simulation import simulate, steady_forces
from efgcut.errors import SettingError
from efgcut.solver import factorize


@pytest.fixture(scope="module")
def first_chip():
    """A coarse theta 45 cut to its first chip, and that chip's removal."""
    model = build_model(make_case(nodes=1200, fibre_angle_deg=45.0))
    result = simulate(model)
    assert result.chip_complete
    state = result.final
    chip = chip_points(model, state.damage, state.advance)
    removal = remove_chip(model, state.u, state.damage, model.stiffness_intact, chip, state.advance)
    return model, state, chip, removal


def test_the_chip_is_layer_material_on_the_tool(first_chip):
    model, state, chip, removal = first_chip
    ip = model.region.points
    assert chip.sum() > 10
    assert np.all(ip[chip, 1] > model.zone.y_cut), "nothing below the cutting plane leaves with a chip"
    assert np.any(chip & model.zone.top_points)
    # it reaches the tool: the points next to the rake face leave with it, but for the intact
    # ones round the tip (the crack's root, below it), which stay
    gap = model.tool.query(ip, state.advance).gap
    broken = model.failure.broken(state.damage)
    at_face = (gap < 0.01) & (ip[:, 1] > model.zone.y_cut) & model.zone.chip_zone
    assert at_face.sum() >= 3
    assert np.all(chip[at_face & (broken | ~model.zone.near_tip(ip, state.advance))])
    # under the symmetric law the broken points the chip test linked leave whole
    labels = model.zone.graph.components(broken & (ip[:, 1] > model.zone.y_cut))
    linked = np.unique(labels[chip & broken])
    assert np.all(chip[np.isin(labels, linked[linked >= 0])])


def test_under_the_unilateral_law_the_band_splits_along_its_middle():
    """Broken material that still carries compression stays on the far side of the band's middle,
    settled: the next chip's test does not count it."""
    model = build_model(make_case(nodes=1200, fibre_angle_deg=45.0, degradation_law="unilateral"))
    state = simulate(model).final
    chip = chip_points(model, state.damage, state.advance)
    removal = remove_chip(model, state.u, state.damage, model.stiffness_intact, chip, state.advance)
    ip = model.region.points
    broken = model.failure.broken(state.damage) & (ip[:, 1] > model.zone.y_cut)
    stays = broken & ~chip
    assert (chip & broken).any() and stays.any()
    assert np.all(removal.damage.settled[stays])
    # the half that stays is the one farther from the tool
    gap = model.tool.query(ip, state.advance).gap
    assert np.median(gap[stays]) > np.median(gap[chip & broken])


def test_a_band_splits_along_its_middle():
    """split_band on a strip of points: the half of the band nearer the material beyond it stays,
    whether the tool's side is material behind the band or the tool itself."""
    x, y = np.meshgrid(np.linspace(0.0, 1.0, 41), np.linspace(0.0, 0.2, 9))
    p = np.column_stack([x.ravel(), y.ravel()])
    band = (p[:, 0] > 0.41) & (p[:, 0] < 0.81)  # 0.425 ... 0.8, its middle at 0.6125
    beyond = p[:, 0] > 0.81
    behind = p[:, 0] < 0.41
    far = split_band(p, band, beyond, behind, np.full(len(p), np.inf))
    assert np.array_equal(far, band & (p[:, 0] > 0.6125))
    # no material behind: the tool face at x = 0.4 is the band's other side
    far = split_band(p, band, beyond, np.zeros(len(p), bool), p[:, 0] - 0.4)
    assert np.array_equal(far, band & (p[:, 0] > 0.6125))
    # nothing beyond it: the whole band is on the tool's side
    assert not split_band(p, band, np.zeros(len(p), bool), behind, np.full(len(p), np.inf)).any()


def test_removal_leaves_every_degree_of_freedom_supported_and_the_stiffness_regular(first_chip):
    model, _, chip, removal = first_chip
    K = removal.stiffness
    assert np.all(K.diagonal() > 0)
    # the remaining stiffness is that of the remaining points alone: positive definite
    factor = factorize(K.tocsc(), "superlu", symmetric=False)
    x = np.asarray(factor.solve(np.ones(K.shape[0]))).ravel()
    assert np.all(np.isfinite(x))
    assert np.linalg.norm(K @ x - 1.0) < 1e-8 * np.sqrt(K.shape[0])
    # pinned nodes are exactly those that hold no remaining material
    assert np.array_equal(removal.pinned_nodes, ~active_nodes(model.region, removal.damage.removed))
    pinned = np.repeat(removal.pinned_nodes, 2)
    assert pinned.any()
    off = K[pinned][:, ~pinned]
    assert off.nnz == 0 or np.abs(off.data).max() == 0.0


def test_a_piece_that_a_chip_leaves_held_by_nothing_goes_with_it(first_chip, monkeypatch):
    model = first_chip[0]
    region, zone, case = model.region, model.zone, model.case
    p = region.points
    # a removal that is a ring round a small piece of material at the free surface, wider than
    # two supports (on this coarse cloud the ring reaches below the cutting plane)
    centre = np.array([zone.x_tip + 0.6, case.height_mm - 0.02])
    r = np.linalg.norm(p - centre, axis=1)
    island, ring = r < 0.06, (r >= 0.06) & (r < 0.5)
    assert island.sum() >= 4
    supported = supported_nodes(model.supports_stiffness)
    assert np.array_equal(held_by_nothing(region, ring, supported), island)
    assert not held_by_nothing(region, first_chip[3].damage.removed, supported).any()  # a real chip leaves none

    damage, u = model.failure.initial_state(), np.zeros(region.n_dof)

    def removal_of_ring():
        return remove_chip(model, u, damage, model.stiffness_intact, ring, 0.0)

    removal = removal_of_ring()
    assert np.array_equal(removal.damage.removed, ring | island)
    assert removal.points == int((ring | island).sum()) and removal.loose_points == int(island.sum())
    assert removal.area_mm2 == pytest.approx(region.weights[ring | island].sum())
    # without the guard the piece is nearly a rigid body, held only through the nodes of small
    # share pinned beside it: a translation of its nodes costs under 1 % of their diagonal
    # stiffness (0.0017 and 0.0008 measured); with it those nodes are pinned and fully held
    monkeypatch.setattr(chips_module, "held_by_nothing", lambda *a: np.zeros(region.n_points, bool))
    loose = removal_of_ring()
    piece = (np.abs(region.phi[np.flatnonzero(island)]).max(axis=0).toarray().ravel() > 0) & ~loose.pinned_nodes
    assert piece.sum() >= 4
    for component in (0, 1):
        shift = np.zeros(region.n_dof)
        shift[component::2][piece] = 1.0
        for K, held in ((loose.stiffness, False), (removal.stiffness, True)):
            quotient = shift @ K @ shift / (shift @ (K.diagonal() * shift))
            assert quotient == pytest.approx(1.0) if held else quotient < 0.01


def test_a_removed_chip_carries_no_load_and_no_contact(first_chip):
    model, state, chip, removal = first_chip
    new = removal.model
    # no stiffness at the chip's points: their weights are zero in the region every later
    # assembly, failure check and average uses
    assert np.all(new.region.weights[chip] == 0.0)
    assert np.all(new.region.weights[~chip] == model.region.weights[~chip])
    D = new.failure.point_stiffness(removal.damage)
    only_chip = assemble_stiffness(new.region, np.where(chip[:, None, None], D, 0.0))
    assert abs(only_chip).max() == 0.0
    # no contact point lies in the chip; new ones sit on the surfaces it leaves
    fresh = new.slave_kind == ContactPointKind.NEW_SURFACE
    assert fresh.sum() > 10
    owner = cKDTree(model.region.points).query(new.slave_points[~fresh])[1]
    assert not chip[owner].any()
    # every contact point belongs to a remaining integration point; a new one lies halfway to the
    # removed point it faces (graph neighbours are at most 1.6 local spacings apart)
    assert not chip[new.slave_owner].any()
    ip = model.region.points
    half = np.linalg.norm(new.slave_points[fresh] - ip[new.slave_owner[fresh]], axis=1)
    assert np.all(half <= 0.8 * model.ip_spacing[new.slave_owner[fresh]] * (1 + 1e-9))
    # no contact point leans on a pinned node, nor on one the chip cut almost off (soft)
    rows = new.slave_rows[:, np.repeat(removal.pinned_nodes, 2)]
    assert rows.nnz == 0 or np.abs(rows.data).max() == 0.0
    weak = node_share(model.region, removal.damage.removed) < CONTACT_NODE_SHARE
    rows = new.slave_rows[:, np.repeat(weak, 2)]
    assert rows.nnz == 0 or np.abs(rows.data).max() == 0.0
    # the chip's failure modes are frozen: a later check cannot change them
    later = new.failure.evaluate(removal.u * 3.0, state.advance, removal.damage)
    assert np.array_equal(later.modes[chip], removal.damage.modes[chip])


def test_the_machined_surface_can_lie_where_the_chip_separates(first_chip):
    # the first chip's removal again, with the new surface's points placed where the chip
    # separates (machined_surface = "separation"; here the cutting plane of the sharp tool)
    model, state, chip, removal = first_chip
    case = model.case.model_copy(update={"machined_surface": "separation"})
    new = remove_chip(
        replace(model, case=case), state.u, state.damage, model.stiffness_intact, chip, state.advance
    ).model
    fresh = new.slave_kind == ContactPointKind.NEW_SURFACE
    ip = model.region.points
    owner, points = ip[new.slave_owner[fresh]], new.slave_points[fresh]
    y_sep = model.zone.y_cut
    under = owner[:, 1] <= y_sep
    assert under.sum() >= 3
    np.testing.assert_allclose(points[under, 1], y_sep, rtol=0, atol=1e-12)
    # each on the graph edge from its owner up to a removed point (at most 1.6 spacings long)
    reach = np.linalg.norm(points - owner, axis=1)
    assert np.all(reach <= 1.6 * model.ip_spacing[new.slave_owner[fresh]] * (1 + 1e-9))
    # midpoints (the default) put them half a row off, wherever the rows fall
    old = removal.model.slave_points[removal.model.slave_kind == ContactPointKind.NEW_SURFACE]
    assert np.abs(old[:, 1] - model.zone.y_cut).max() > 1e-4


def test_the_next_chip_does_not_count_the_failure_the_last_one_left(first_chip):
    model, state, _, removal = first_chip
    # right after the removal, at the same advance, the chip test starts afresh
    assert not removal.model.failure.chip_complete(removal.damage, state.advance)
    assert removal.damage.settled.any()


@pytest.fixture(scope="module")
def two_chips():
    return simulate(build_model(make_case(nodes=1200, fibre_angle_deg=45.0, chips=2)))


def test_a_multi_chip_cut_forms_its_chips_and_reports_forces_after_the_first(two_chips):
    result = two_chips
    assert len(result.chips) == 2 and result.stop_reason == "chips"
    first, second = result.chips
    assert first.advance_mm < second.advance_mm
    assert first.area_mm2 > 0 and second.area_mm2 > 0
    assert result.peak_cutting_force == pytest.approx(first.peak_cutting_force)
    assert result.steady is not None
    assert result.steady["from_mm"] == pytest.approx(first.advance_mm)
    assert result.steady["to_mm"] == pytest.approx(second.advance_mm)
    assert np.isfinite(result.steady["mean_cutting_force"])
    assert result.history[-1]["chips"] == 2
    # the removed chip's points have left the final state and the model
    assert result.final.damage.removed.sum() >= first.points


def test_a_sharp_tool_books_no_force_to_an_edge_and_its_parts_sum_to_the_totals(two_chips):
    """The forces by tool part (history.csv, summary.json's tool_parts) on a sharp tool."""
    from efgcut.cutting.results import summary
    from efgcut.cutting.tool import TOOL_PARTS

    rows = two_chips.history
    for row in rows:
        for symbol in ("Fc", "Ft"):
            split = sum(row[f"{symbol}_{p}_N_per_mm"] for p in TOOL_PARTS)
            assert split == pytest.approx(row[f"{symbol}_N_per_mm"], rel=1e-12, abs=1e-12)
        assert row["Fc_edge_N_per_mm"] == row["Ft_edge_N_per_mm"] == row["contacts_edge"] == 0
        assert sum(row[f"contacts_{p}"] for p in TOOL_PARTS) == row["active_contacts"]
    parts = summary(two_chips, 0.0)["tool_parts"]
    assert all(v == 0.0 for v in parts["edge"].values())
    for force in ("cutting", "thrust"):
        total = sum(parts[p][f"mean_{force}_force"] for p in TOOL_PARTS)
        assert total == pytest.approx(two_chips.steady[f"mean_{force}_force"], abs=1e-12)


def test_steady_forces_are_advance_weighted():
    rows = [
        {"advance_mm": 0.0, "Fc_N_per_mm": 0.0, "Ft_N_per_mm": 0.0},
        {"advance_mm": 1.0, "Fc_N_per_mm": 10.0, "Ft_N_per_mm": 1.0},  # first chip completes
        {"advance_mm": 1.0, "Fc_N_per_mm": 0.0, "Ft_N_per_mm": 0.0},  # after its removal
        {"advance_mm": 2.0, "Fc_N_per_mm": 4.0, "Ft_N_per_mm": 2.0},
        {"advance_mm": 4.0, "Fc_N_per_mm": 4.0, "Ft_N_per_mm": 2.0},
    ]

    class Chip:
        def __init__(self, advance_mm):
            self.advance_mm = advance_mm

    out = steady_forces(rows, [Chip(1.0), Chip(4.0)])
    assert out["from_mm"] == 1.0 and out["to_mm"] == 4.0
    assert out["mean_cutting_force"] == pytest.approx((2.0 + 8.0) / 3.0)
    assert out["mean_thrust_force"] == pytest.approx((1.0 + 4.0) / 3.0)
    # RMS from the trapezoids of the squared samples
    assert out["rms_cutting_force"] == pytest.approx(np.sqrt((8.0 + 32.0) / 3.0))
    # a mean needs a second chip: one chip and a stretch of cutting after it is no steady state
    assert steady_forces(rows, [Chip(1.0)]) is None
    assert steady_forces(rows, []) is None


def test_a_cut_longer_than_the_fine_zone_is_refused_with_the_fix():
    with pytest.raises(SettingError, match="fine_ahead_mm"):
        make_case(cut_length_mm=1.5)
    assert make_case(cut_length_mm=1.0).chips_wanted == np.inf
    assert make_case().chips_wanted == 1 and not make_case().multi_chip
    assert make_case(chips=3).multi_chip


def test_later_damage_does_not_couple_the_pinned_nodes_again(first_chip):
    _, _, chip, removal = first_chip
    new = removal.model
    pinned = np.repeat(removal.pinned_nodes, 2)
    # damage at the remaining points nearest the pinned nodes' share
    points = np.flatnonzero(~chip & (abs(new.region.phi[:, removal.pinned_nodes]).sum(axis=1).A1 > 0))
    assert points.size
    D = new.failure.point_stiffness(removal.damage, points)
    change = stiffness_change(new.region, new.pattern, points, D, 0.5 * D)
    coupled = new.pattern.matrix(change.data)[pinned]
    assert coupled.nnz == 0 or np.abs(coupled.data).max() == 0.0


def test_a_cut_length_ends_the_cut_there():
    result = simulate(build_model(make_case(nodes=1200, fibre_angle_deg=90.0, cut_length_mm=0.002)))
    assert result.stop_reason == "cut_length"
    assert result.final.advance == pytest.approx(0.002)
    assert not result.chips and result.steady is None


def test_paraview_shows_a_removed_chip_gone(two_chips, tmp_path):
    import meshio

    from efgcut.io.vtk import VtkWriter

    result = two_chips
    writer = VtkWriter(tmp_path, result.model)
    writer.write(0, result.snapshots[0])
    writer.write(1, result.snapshots[-1])
    removed = result.snapshots[-1].damage.removed
    before = meshio.read(tmp_path / "vtk" / "points_0000.vtu")
    after = meshio.read(tmp_path / "vtk" / "points_0001.vtu")
    assert len(before.points) == result.model.region.n_points
    assert len(after.points) == result.model.region.n_points - int(removed.sum())
    nodes_after = meshio.read(tmp_path / "vtk" / "workpiece_0001.vtu")
    assert len(nodes_after.points) < result.model.region.n_nodes


def test_paraview_snapshots_written_on_threads_are_the_serial_writers_files(two_chips, tmp_path):
    """The threaded writer (`write_all`) writes the same bytes as one snapshot after another, and
    its collection lists every snapshot in order."""
    from efgcut.io.vtk import VtkWriter

    snapshots = two_chips.snapshots
    assert len(snapshots) >= 4
    VtkWriter(tmp_path / "threads", two_chips.model).write_all(snapshots, workers=2)
    serial = VtkWriter(tmp_path / "serial", two_chips.model)
    for i, state in enumerate(snapshots):
        serial.write(i, state)
    files = sorted(p.name for p in (tmp_path / "serial" / "vtk").iterdir())
    assert len(files) == 3 * len(snapshots)
    assert files == sorted(p.name for p in (tmp_path / "threads" / "vtk").iterdir())
    for name in files:
        assert (tmp_path / "threads" / "vtk" / name).read_bytes() == (tmp_path / "serial" / "vtk" / name).read_bytes()
    assert (tmp_path / "threads" / "results.pvd").read_text() == (tmp_path / "serial" / "results.pvd").read_text()


def test_a_snapshot_that_cannot_be_written_stops_the_threaded_writer_with_whole_snapshots_listed(
    two_chips, tmp_path, monkeypatch
):
    import efgcut.io.vtk as vtk

    write = vtk._write_vtu

    def full_disk_at_the_third(path, mesh):
        if path.name.endswith("_0002.vtu"):
            raise OSError(28, "No space left on device", str(path))
        write(path, mesh)

    monkeypatch.setattr(vtk, "_write_vtu", full_disk_at_the_third)
    with pytest.raises(OSError, match="No space"):
        vtk.VtkWriter(tmp_path, two_chips.model).write_all(two_chips.snapshots, workers=2)
    listed = (tmp_path / "results.pvd").read_text()
    assert "_0000.vtu" in listed and "_0001.vtu" in listed and "_0002.vtu" not in listed


@pytest.mark.parametrize("where", ["removal", "later increment"])
def test_a_factorisation_that_fails_after_a_chip_ends_the_cut_with_its_results(monkeypatch, where):
    """A stiffness that cannot be factorised after the first chip (e.g. a piece the removal left
    held by nothing) ends the cut like a solve that does not converge: the chips cut so far and
    their forces are the result, stop_reason says why."""
    import efgcut.cutting.chips as chips_module
    import efgcut.cutting.simulation as simulation_module
    from efgcut.errors import SolverError

    def fail(*args, **kwargs):
        raise SolverError("PARDISO could not factorise the tangent (test)")

    if where == "removal":
        monkeypatch.setattr(chips_module, "initial_tangent", fail)
    else:
        real = simulation_module.solve_increment

        def fail_after_a_removal(model, base, *args, **kwargs):
            if base.damage.chips.removed is not None:
                fail()
            return real(model, base, *args, **kwargs)

        monkeypatch.setattr(simulation_module, "solve_increment", fail_after_a_removal)
    r = simulate(build_model(make_case(nodes=1200, fibre_angle_deg=90.0, chips=3)))
    assert r.stop_reason == "no_convergence" and len(r.chips) == 1 and r.chip_complete
    assert "could not be factorised" in r.stop_message and "(test)" in r.stop_message
    assert r.cutting_force > 0 and r.history


@pytest.mark.parametrize("directional_converges", [True, False])
def test_the_workpiece_a_chip_left_is_re_equilibrated_with_the_directional_search_where_the_plain_one_fails(
    two_chips, monkeypatch, directional_converges
):
    """After a removal there is no smaller step to cut back to: a re-equilibration that fails with
    the least-|r| line search is tried again with the directional one, and only if that fails
    too does the cut end (with the first failure)."""
    import efgcut.cutting.chips as chips_module
    from efgcut.cutting.equilibrium import NewtonFailure

    real, seen = chips_module.solve_increment, []

    def cycling_without_the_directional_search(model, base, eq, *args, **kwargs):
        seen.append(eq.directional)
        if not eq.directional or not directional_converges:
            raise NewtonFailure("cycling (test)" if not eq.directional else "the directional search too")
        return real(model, base, eq, *args, **kwargs)

    monkeypatch.setattr(chips_module, "solve_increment", cycling_without_the_directional_search)
    r = simulate(build_model(make_case(nodes=1200, fibre_angle_deg=45.0, chips=2)))
    assert seen[:2] == [False, True]
    if directional_converges:
        assert r.stop_reason == "chips" and len(r.chips) == 2 and r.counters.directional_rescues == 1
        assert [c.advance_mm for c in r.chips] == pytest.approx([c.advance_mm for c in two_chips.chips], rel=1e-6)
    else:
        assert r.stop_reason == "no_convergence" and len(r.chips) == 1
        assert "cycling (test)" in r.stop_message and r.counters.directional_rescues == 0


def test_the_stagnation_height_is_the_minimum_cutting_thickness_unless_given():
    # Son, Lim and Ahn (2005): h = r (1 - cos(pi/4 - beta/2)), beta = atan(mu)
    for mu in (0.0, 0.5, 1.0):
        case = make_case(edge_radius_mm=0.05, friction=mu, separation="stagnation-point")
        expected = 0.05 * (1.0 - np.cos(np.pi / 4 - np.arctan(mu) / 2))
        assert case.separation_y - case.cutting_plane_y == pytest.approx(expected, rel=1e-12)
    # by default, and always for a sharp tool, the chip separates on the cutting plane
    for case in (make_case(edge_radius_mm=0.05), make_case(separation="stagnation-point")):
        assert case.separation_y == case.cutting_plane_y
    given = make_case(edge_radius_mm=0.05, separation="stagnation-point", stagnation_height_mm=0.01)
    assert given.separation_y == pytest.approx(given.cutting_plane_y + 0.01)
    with pytest.raises(SettingError, match="stagnation_height_mm.*above the rounded edge"):
        make_case(edge_radius_mm=0.01, separation="stagnation-point", stagnation_height_mm=0.02)
    with pytest.raises(SettingError, match="stagnation_height_mm.*sharp tool"):
        make_case(separation="stagnation-point", stagnation_height_mm=0.005)
    with pytest.raises(SettingError, match="stagnation_height_mm.*separation = 'stagnation-point'"):
        make_case(edge_radius_mm=0.05, stagnation_height_mm=0.01)


def test_a_rounded_edge_separates_the_chip_at_its_stagnation_point():
    """The chip leaves above the stagnation point; the layer below it stays with the workpiece,
    to pass under the edge (a height above the coarse cloud's lowest row of points)."""
    case = make_case(
        nodes=1200, fibre_angle_deg=45.0, edge_radius_mm=0.05, separation="stagnation-point", stagnation_height_mm=0.02
    )
    model = build_model(case)
    zone, ip = model.zone, model.region.points
    y_sep = case.cutting_plane_y + 0.02
    assert zone.y_cut == pytest.approx(y_sep)
    np.testing.assert_allclose(zone.plane_points[:, 1], y_sep)  # the primary criterion's points
    result = simulate(model)
    assert result.chip_complete
    chip = chip_points(model, result.final.damage, result.final.advance)
    below = zone.chip_zone & (ip[:, 1] > case.cutting_plane_y) & (ip[:, 1] < y_sep)
    assert below.sum() > 10 and chip.sum() > 10
    assert np.all(ip[chip, 1] > y_sep) and not chip[below].any()


def test_nodes_the_chips_reached_hang_on_weak_springs_and_leave_no_zero_energy_mode():
    """Nodes that still reach remaining material, but fewer remaining points than their degrees of
    freedom need, span zero-energy modes: on this coarse theta 90 cut the stiffness after the
    second chip had four exact zero eigenvalues and its factorisation failed. With the weak springs
    of the nodes the removed material reached the cut goes on to its three chips, and every
    removal's stiffness is positive definite."""
    import scipy.sparse.linalg as sla

    from efgcut.cutting.chips import ANCHOR_STIFFNESS

    smallest = []
    real = chips_module.remove_chip

    def remove_and_check(*args, **kwargs):
        removal = real(*args, **kwargs)
        K = removal.stiffness
        smallest.append(float(sla.eigsh(K, k=1, sigma=-1.0, which="LM", return_eigenvectors=False)[0]))
        springs = removal.model.anchor_springs
        assert springs.max() == pytest.approx(ANCHOR_STIFFNESS * np.median(K.diagonal()), rel=0.05)
        assert (springs[np.repeat(removal.pinned_nodes, 2)] == 0).all()  # pinned nodes are held already
        return removal

    case = make_case(
        nodes=1200,
        fibre_angle_deg=90.0,
        edge_radius_mm=0.05,
        degradation_law="unilateral",
        separation="stagnation-point",
        chips=3,
        cut_length_mm=0.3,
    )
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(chips_module, "remove_chip", remove_and_check)
        r = simulate(build_model(case))
    assert r.stop_reason == "chips" and len(r.chips) == 3
    # two removals (the third chip ends the cut); before the springs: 1.8e-2, then 3e-13
    assert len(smallest) == 2 and min(smallest) > 1e-2


@pytest.mark.parametrize(
    "field, rotation, ratio",
    [
        ((0.02, 0.0, 0.0, 0.0), 0.0, 0.01),  # a stretch along x by a: ratio a / 2
        ((0.0, 0.1, 0.0, 0.0), 0.05, 0.1),  # a simple shear gamma: rotation gamma / 2, ratio gamma
        ((0.001, -0.03, 0.03, 0.001), 0.03, 0.45),  # a rotation by 0.03 on a stretch 0.001
    ],
)
def test_the_small_strain_check_reads_the_rotation_and_quadratic_strain_of_a_linear_field(
    first_chip, field, rotation, ratio
):
    """Linear fields u = G x, which the MLS shape functions reproduce exactly: the rotation is
    (G_yx - G_xy) / 2, the quadratic part of the Green-Lagrange strain is G^T G / 2."""
    from efgcut.cutting.chips import SmallStrainCheck

    model = first_chip[0]
    gxx, gxy, gyx, gyy = field
    x, y = model.region.nodes[:, 0], model.region.nodes[:, 1]
    u = np.zeros(model.region.n_dof)
    u[0::2], u[1::2] = gxx * x + gxy * y, gyx * x + gyy * y
    inside = model.zone.chip_zone
    check = SmallStrainCheck.of(model.region, u, inside)
    assert check.rotation_p95_rad == pytest.approx(rotation, abs=1e-9)
    assert check.rotation_max_rad == pytest.approx(rotation, abs=1e-9)
    G = np.array([[gxx, gxy], [gyx, gyy]])
    expected = np.abs(0.5 * G.T @ G).max() / np.abs(0.5 * (G + G.T)).max()
    assert expected == pytest.approx(ratio, rel=0.02)
    assert check.finite_strain_ratio_p95 == pytest.approx(expected, rel=1e-6)
    assert SmallStrainCheck.of(model.region, u, np.zeros(model.region.n_points, bool)) is None


def test_every_chip_reports_its_small_strain_check(two_chips):
    for chip in two_chips.chips:
        d = chip.as_dict()
        assert 0 <= d["rotation_p95_rad"] <= d["rotation_max_rad"] and d["finite_strain_ratio_p95"] >= 0


def test_after_a_removal_the_stiffness_holds_the_damage_the_cut_goes_on_from(monkeypatch):
    """Where the failure that completed a chip already completes the next path, the removal's
    re-equilibration ends on a check that is not re-equilibrated; the next increment starts from
    that damage, so the stiffness must hold it (it lacked it, and the next increment's force was
    that of a stiffer workpiece)."""
    from efgcut.cutting.simulation import Stepper

    seen = []
    original = Stepper._remove

    def checked(self, gone):
        going_on = original(self, gone)
        if going_on:
            seen.append(self.stiffness_damage is self.state.damage)
        return going_on

    monkeypatch.setattr(Stepper, "_remove", checked)
    logged = []
    # the paper's scheme on a coarse cloud: its first removal leaves a further chip path complete
    case = make_case(nodes=1200, failure_model="seed", chips=2, detached_chip="wedged")
    simulate(build_model(case), log=logged.append)
    assert any("further chip path is complete right after chip 1" in line for line in logged)
    assert seen and all(seen)
