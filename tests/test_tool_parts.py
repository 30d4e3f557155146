"""Where the forces come from: the tool's parts (rake face, edge, clearance face) in the tool's
query, the forces booked to them, and their outputs."""

import numpy as np
import pytest

import efgcut
from efgcut.cutting.results import edge_flank_thrust_share, tool_parts
from efgcut.cutting.tool import TOOL_PARTS, RigidTool, ToolPart

RAKE, EDGE, FLANK = ToolPart.RAKE, ToolPart.EDGE, ToolPart.FLANK


def _unit(angle):
    return np.array([np.cos(angle), np.sin(angle)])


def _arc_angles(tool):
    """The rounded edge's angles about the inner apex: from the rake face's normal clockwise to
    the clearance face's."""
    a0 = np.arctan2(*tool.rake_normal[::-1])
    a1 = np.arctan2(*tool.clearance_normal[::-1])
    return a0, a1 - 2 * np.pi if a1 > a0 else a1


@pytest.mark.parametrize("radius", [0.0, 0.02, 0.05])
def test_the_outline_is_on_the_tool_surface(radius):
    """The drawn outline (damage.png, the ParaView tool) is the tool's surface: its arc the short
    way round the tip, not through the tool."""
    tool = RigidTool(5.0, 6.0, radius, (1.0, 1.0))
    outline = tool.outline(0.01, length=0.1)
    assert np.abs(tool.query(outline, 0.01).gap).max() < 1e-12


@pytest.mark.parametrize("pen", [5e-4, -5e-4])  # inside the tool, and outside it
def test_points_against_each_face_and_on_the_arc_are_classified(pen):
    tool = RigidTool(5.0, 6.0, 0.02, (1.0, 1.0))
    c, rho = tool.apex(0.0), tool.edge_radius
    rake_end, flank_end = c + rho * tool.rake_normal, c + rho * tool.clearance_normal  # the arc's ends
    points, parts = [], []
    for s in (1e-3, 0.01, 0.1):
        points += [rake_end + s * tool.rake_dir - pen * tool.rake_normal]
        points += [flank_end + s * tool.clearance_dir - pen * tool.clearance_normal]
        parts += [RAKE, FLANK]
    a0, a1 = _arc_angles(tool)
    for t in (0.02, 0.3, 0.5, 0.7, 0.98):
        points.append(c + (rho - pen) * _unit(a0 + t * (a1 - a0)))
        parts.append(EDGE)
    q = tool.query(np.array(points), 0.0)
    assert np.array_equal(q.part, parts)
    assert np.allclose(q.gap, -pen)
    assert np.array_equal(q.on_edge, np.array(parts) == EDGE)
    # on the faces the normal is the face's: the part is the face whose normal the query used
    normals = {RAKE: tool.rake_normal, FLANK: tool.clearance_normal}
    for k, part in enumerate(parts):
        if part != EDGE:
            assert np.allclose(q.normal[k], normals[part])


def _segment_distance(points, a, b):
    """Distance of (n, 2) points to the segment from a to b."""
    d = b - a
    t = np.clip((points - a) @ d / (d @ d), 0.0, 1.0)
    return np.linalg.norm(points - (a + t[:, None] * d), axis=1)


def _nearest_part(tool, points, length=0.4):
    """Brute force: the part of the tool's outline (its faces as segments, its arc densely
    sampled) nearest each point, the distance to it, and the margin to the next nearest part."""
    c, rho = tool.apex(0.0), tool.edge_radius
    rake_end, flank_end = c + rho * tool.rake_normal, c + rho * tool.clearance_normal
    dist = np.full((len(points), 3), np.inf)
    dist[:, RAKE] = _segment_distance(points, rake_end, rake_end + length * tool.rake_dir)
    dist[:, FLANK] = _segment_distance(points, flank_end, flank_end + length * tool.clearance_dir)
    if rho > 0:
        a0, a1 = _arc_angles(tool)
        t = np.linspace(a0, a1, 2001)
        arc = c + rho * np.column_stack([np.cos(t), np.sin(t)])
        dist[:, EDGE] = np.linalg.norm(points[:, None, :] - arc[None], axis=2).min(axis=1)
    ordered = np.sort(dist, axis=1)
    return dist.argmin(axis=1), ordered[:, 0], ordered[:, 1] - ordered[:, 0]


@pytest.mark.parametrize("radius", [0.0, 0.02])
def test_the_part_is_the_nearest_part_of_the_outline(radius):
    """Against an independent answer: the nearest of densely sampled rake face, arc and clearance
    face, for points inside and outside the tool around its tip (away from ties)."""
    tool = RigidTool(5.0, 6.0, radius, (1.0, 1.0))
    rng = np.random.default_rng(7)
    points = np.array(tool.tip) + rng.uniform(-0.06, 0.06, size=(1500, 2))
    q = tool.query(points, 0.0)
    part, dist, margin = _nearest_part(tool, points)
    # ties: a sharp tip is nearest to both faces from the sector behind it (outside the tool)
    clear = margin > 1e-6
    assert clear.mean() > 0.6
    assert np.array_equal(q.part[clear], part[clear])
    assert np.allclose(np.abs(q.gap), dist, atol=1e-6)  # the arc sampled every 2e-5 mm
    if radius == 0.0:
        assert not np.any(q.part == EDGE)
    else:
        assert np.any(q.part[clear] == EDGE)


def test_the_passing_arc_is_no_edge_of_a_sharp_tool_and_the_edge_of_a_rounded_one():
    """Material below the cutting plane sees the edge rounded to passing_radius: on a sharp tool
    that arc belongs to the face whose normal is nearer its normal; on a tool with an edge radius
    smaller than passing_radius it is the edge."""
    for radius, expected in ((0.0, None), (0.002, EDGE)):
        tool = RigidTool(5.0, 6.0, radius, (1.0, 1.0), passing_radius=0.005)
        rounded = RigidTool(5.0, 6.0, 0.005, (1.0, 1.0))
        c = rounded.apex(0.0)
        a0, a1 = _arc_angles(rounded)
        t = np.linspace(0.02, 0.98, 24)  # not on the bisector, where the faces tie
        normals = np.column_stack([np.cos(a0 + t * (a1 - a0)), np.sin(a0 + t * (a1 - a0))])
        points = c + (0.005 - 1e-4) * normals
        q = tool.query(points, 0.0, below=np.ones(len(points), bool))
        assert np.all(q.gap < 0) and np.allclose(q.normal, normals)
        if expected is None:
            nearer_rake = normals @ tool.rake_normal >= normals @ tool.clearance_normal
            assert np.array_equal(q.part, np.where(nearer_rake, RAKE, FLANK))
            assert {RAKE, FLANK} <= set(q.part.tolist())
        else:
            assert np.all(q.part == expected)
        if radius == 0.0:  # the same points above the cutting plane: a sharp tool has no edge at all
            assert not np.any(tool.query(points, 0.0).on_edge)


def _history(rows):
    names = ("advance_mm", "chips", "Fc_N_per_mm", "Ft_N_per_mm")
    out = []
    for values in rows:
        row = dict(zip(names, values[:4], strict=True))
        for k, name in enumerate(TOOL_PARTS):
            row[f"Fc_{name}_N_per_mm"], row[f"Ft_{name}_N_per_mm"], row[f"contacts_{name}"] = values[4 + k]
        out.append(row)
    return out


def test_part_peaks_and_means_against_hand_computed_values():
    """Peaks until the first chip (largest magnitude, signed), advance-weighted means after it, the
    contact share of each part and the thrust share of edge and flank."""
    from types import SimpleNamespace

    from efgcut.cutting.simulation import steady_forces

    history = _history(
        [
            # advance, chips, Fc, Ft, (Fc, Ft, contacts) for rake, edge, flank, segment
            (0.0, 0, 0.0, 0.0, (0.0, 0.0, 0), (0.0, 0.0, 0), (0.0, 0.0, 0), (0.0, 0.0, 0)),
            (1.0, 0, 9.0, -3.0, (6.0, -4.0, 2), (2.0, 2.0, 1), (1.0, -1.0, 1), (0.0, 0.0, 0)),
            (2.0, 1, 7.0, 1.0, (5.0, -1.0, 2), (1.0, 1.0, 1), (1.0, 1.0, 1), (0.0, 0.0, 0)),  # first chip completes
            (2.0, 1, 0.0, 0.0, (0.0, 0.0, 0), (0.0, 0.0, 0), (0.0, 0.0, 0), (0.0, 0.0, 0)),  # after its removal
            (3.0, 1, 5.0, 1.5, (4.0, 0.0, 1), (0.0, 0.0, 0), (0.0, 2.0, 1), (1.0, -0.5, 1)),
            (5.0, 2, 5.0, 1.5, (4.0, 0.0, 1), (0.0, 0.0, 0), (0.0, 2.0, 1), (1.0, -0.5, 1)),  # second chip
        ]
    )
    chips = [SimpleNamespace(advance_mm=2.0), SimpleNamespace(advance_mm=5.0)]
    result = SimpleNamespace(history=history, chips=chips, steady=steady_forces(history, chips))
    parts = tool_parts(result)
    assert parts["rake"]["peak_cutting_force"] == 6.0 and parts["rake"]["peak_thrust_force"] == -4.0
    assert parts["edge"]["peak_thrust_force"] == 2.0 and parts["flank"]["peak_thrust_force"] == -1.0
    # means over [2, 5]: trapezoids (0 + 4) / 2 * 1 + 4 * 2 = 10 over 3 mm for the rake's Fc
    assert parts["rake"]["mean_cutting_force"] == pytest.approx(10.0 / 3.0)
    assert parts["flank"]["mean_thrust_force"] == pytest.approx(5.0 / 3.0)
    assert parts["edge"]["mean_cutting_force"] == 0.0
    # a chip wedged on the rake face: (0 + 1) / 2 * 1 + 1 * 2 = 2.5 and -1.25 over 3 mm
    assert parts["segment"]["mean_cutting_force"] == pytest.approx(2.5 / 3.0)
    assert parts["segment"]["mean_thrust_force"] == pytest.approx(-1.25 / 3.0)
    assert parts["rake"]["contact_share"] == 1.0 and parts["edge"]["contact_share"] == 0.0
    assert parts["segment"]["contact_share"] == 1.0
    for force in ("cutting", "thrust"):
        total = sum(parts[p][f"mean_{force}_force"] for p in TOOL_PARTS)
        assert total == pytest.approx(result.steady[f"mean_{force}_force"])
    # the flank carries 5 / 3, the segment pulls -1.25 / 3: (0 + 5 / 3) / (3.75 / 3)
    assert edge_flank_thrust_share(result) == pytest.approx(5.0 / 3.75)
    single = SimpleNamespace(history=history[:3], chips=chips[:1], steady=None)
    assert tool_parts(single)["rake"]["mean_cutting_force"] is None
    assert edge_flank_thrust_share(single) is None


@pytest.fixture(scope="module")
def rounded_cut():
    """Coarse, two chips, the experiments' edge radius: the edge carries force at theta 90."""
    return efgcut.simulate(nodes=1200, fibre_angle_deg=90.0, chips=2, edge_radius_mm=0.05)


def test_the_parts_sum_to_the_totals_on_a_cut_with_an_edge_radius(rounded_cut):
    result = rounded_cut
    assert result.n_chips == 2
    h = result.history
    for symbol in ("Fc", "Ft"):
        split = h[[f"{symbol}_{p}_N_per_mm" for p in TOOL_PARTS]].sum(axis=1)
        scale = h[f"{symbol}_N_per_mm"].abs().max()
        assert np.abs(split - h[f"{symbol}_N_per_mm"]).max() <= 1e-12 * scale
    assert (h[[f"contacts_{p}" for p in TOOL_PARTS]].sum(axis=1) == h["active_contacts"]).all()
    assert (h["Fc_edge_N_per_mm"].abs() > 0).any() and (h["contacts_edge"] > 0).any()
    parts = result.tool_parts
    assert result.peak_cutting_force_edge == parts["edge"]["peak_cutting_force"] != 0.0
    for force in ("cutting", "thrust"):
        total = sum(parts[p][f"mean_{force}_force"] for p in TOOL_PARTS)
        assert total == pytest.approx(getattr(result, f"mean_{force}_force"), abs=1e-12)


@pytest.mark.parametrize("rake, clearance", [(-5.0, 6.0), (5.0, 6.0), (30.0, 3.0), (10.0, 10.0)])
@pytest.mark.parametrize("radius", [0.0, 0.005, 0.05])
def test_the_tool_bottoms_out_on_the_cutting_plane_with_its_rake_face_on_the_step(rake, clearance, radius):
    """The depth of cut is measured to the lowest point of the edge; the rake face stays on the
    line of the step face through the corner (x0, y_c), so that nothing starts inside the tool."""
    corner = (4.0, 4.8)
    tool = RigidTool.on_plane(rake, clearance, radius, corner)
    outline = tool.outline(0.0, n_arc=4001)
    assert outline[:, 1].min() == pytest.approx(corner[1], abs=1e-9 + 1e-6 * radius)
    face = np.array(corner) + np.outer(np.linspace(0.1, 0.2, 5), tool.rake_dir)
    np.testing.assert_allclose(tool.query(face, 0.0).gap, 0.0, atol=1e-12)
    # the arc's bottom: the apex's height less the radius, a small fraction of the radius
    assert 0.0 <= tool.lift <= 0.25 * radius
    if radius == 0.0:
        assert tool.tip == corner


def test_a_state_touching_nothing_has_a_zero_row_for_every_part():
    from efgcut.cutting.equilibrium import PART_COLUMNS, PartForces

    row = PartForces().row()
    assert list(row) == list(PART_COLUMNS) and all(v == 0 for v in row.values())
