"""A detached chip wedged on the rake face (efgcut.cutting.segment): the self-locking condition,
the measured wedge angle, the crack face's normals and its contact, against exact answers."""

import numpy as np
import pytest

from efgcut.cutting.config import make_case
from efgcut.cutting.segment import (
    NORMAL_NEIGHBOURS,
    WedgeAngle,
    WedgedSegment,
    face_normals,
    wedge_angle,
    wedged_segment,
)
from efgcut.cutting.tool import RigidTool, ToolPart, ToolQuery
from efgcut.errors import SettingError


def _crack(theta_deg: float, n: int = 20, length: float = 0.2):
    """Points of a straight crack face from the origin at theta to the cutting direction, and a
    hint pointing into the material ahead of (below) it."""
    t = np.deg2rad(theta_deg)
    s = np.linspace(0.0, length, n)[:, None]
    points = s * np.array([np.cos(t), np.sin(t)])
    hint = np.tile([np.sin(t), -np.cos(t)], (n, 1))
    return points, hint


@pytest.mark.parametrize("beta_deg", [10.0, 50.0, 80.0])
def test_a_wedge_locks_exactly_when_friction_reaches_tan_of_half_its_angle(beta_deg):
    critical = np.tan(np.deg2rad(beta_deg) / 2)
    assert WedgeAngle(beta_deg, critical * (1 + 1e-9)).locks
    assert not WedgeAngle(beta_deg, critical * (1 - 1e-9)).locks
    assert not WedgeAngle(beta_deg, 0.0).locks


@pytest.mark.parametrize(("rake", "theta"), [(5.0, 45.0), (0.0, 45.0), (10.0, 30.0), (5.0, 90.0)])
def test_the_wedge_angle_of_a_crack_along_the_fibres_is_ninety_plus_rake_minus_theta(rake, theta):
    tool = RigidTool(rake, 6.0, 0.0, (0.0, 0.0))
    points, hint = _crack(theta)
    normal = face_normals(points, hint)
    wedge = wedge_angle(tool, points, normal, mu=0.5)
    assert wedge.beta_deg == pytest.approx(90.0 + rake - theta, abs=1e-9)
    assert wedge.locks == (0.5 >= np.tan(np.deg2rad(90.0 + rake - theta) / 2))


def test_the_normals_of_a_sampled_circle_are_radial_and_follow_the_hint():
    a = np.linspace(0.0, np.pi / 2, 30)
    points = np.column_stack([np.cos(a), np.sin(a)])
    outward = face_normals(points, points)
    inward = face_normals(points, -points)
    # a point with its neighbours on both sides alike: radial by symmetry; the points near each
    # end have one-sided neighbourhoods, off by at most half the neighbourhood's steps of the arc
    side = NORMAL_NEIGHBOURS // 2
    inner = slice(side, -side)
    assert np.allclose(outward[inner], points[inner], atol=1e-12)
    assert np.allclose(inward[inner], -points[inner], atol=1e-12)
    off = np.degrees(np.arccos(np.clip(np.einsum("ni,ni->n", outward, points), -1, 1)))
    assert off.max() <= side * np.degrees(a[1]) + 1e-9


def test_a_crack_face_with_too_few_forward_facing_points_makes_no_segment():
    tool = RigidTool(5.0, 6.0, 0.0, (0.0, 0.0))
    points, hint = _crack(45.0, n=2)
    assert wedged_segment(tool, np.arange(2), points, hint, 0.0, 0.5) == (None, None)
    points, hint = _crack(45.0)
    # a face whose normals point back, against the tool's motion, is no face the tool pushes
    assert wedge_angle(tool, points, -face_normals(points, hint), 0.5) is None
    # points that coincide have no direction: not measured (rather than a direction by default)
    same = np.zeros((5, 2))
    assert wedge_angle(tool, same, np.tile([1.0, 0.0], (5, 1)), 0.5) is None


def test_the_segment_keeps_only_the_points_that_face_the_tools_motion():
    tool = RigidTool(5.0, 6.0, 0.0, (0.0, 0.0))
    points, hint = _crack(45.0, n=30)
    # the last five turned back (their hint points against the motion: a face behind the chip)
    hint[-5:] *= -1.0
    segment, wedge = wedged_segment(tool, np.arange(30), points, hint, 0.0, 0.5)
    assert wedge.beta_deg == pytest.approx(50.0)
    assert segment.slaves.tolist() == list(range(25))
    assert np.all(segment.normal[:, 0] > 0)


def test_a_segment_that_does_not_lock_is_not_kept_but_its_angle_is_reported():
    tool = RigidTool(5.0, 6.0, 0.0, (0.0, 0.0))
    points, hint = _crack(15.0)  # beta = 80 deg: tan 40 deg = 0.84 > 0.5
    segment, wedge = wedged_segment(tool, np.arange(len(points)), points, hint, 0.01, 0.5)
    assert segment is None and wedge.beta_deg == pytest.approx(80.0) and not wedge.locks


def test_the_segment_moves_with_the_tool_and_pushes_the_crack_face():
    tool = RigidTool(5.0, 6.0, 0.0, (0.0, 0.0))
    points, hint = _crack(45.0)
    segment, wedge = wedged_segment(tool, np.arange(len(points)), points, hint, 0.01, 0.5)
    assert segment is not None and wedge.locks
    n = np.array([np.sin(np.pi / 4), -np.cos(np.pi / 4)])
    assert np.allclose(segment.normal, n)
    assert np.allclose(segment.gap(points, 0.01), 0.0, atol=1e-15)
    # the tool advances by d: a point that stays where it was is inside the segment by d n_x
    d = 0.003
    assert np.allclose(segment.gap(points, 0.01 + d), -d * n[0])
    # sliding along the face changes nothing; moving off it along n opens the gap by as much
    along = np.array([np.cos(np.pi / 4), np.sin(np.pi / 4)])
    assert np.allclose(segment.gap(points + 0.002 * along, 0.01), 0.0, atol=1e-15)
    assert np.allclose(segment.gap(points + 0.002 * n, 0.01), 0.002)


def test_a_contact_point_nearer_the_segment_than_the_tool_takes_the_segments_gap_normal_and_part():
    points, hint = _crack(45.0, n=4)
    segment = WedgedSegment(np.array([1, 3]), points[[1, 3]], face_normals(points, hint)[[1, 3]], 0.0, None)
    far = np.full(4, 1.0)
    query = ToolQuery(far.copy(), np.tile([1.0, 0.0], (4, 1)), np.zeros((4, 2, 2)), np.zeros(4, int))
    x = points.copy()
    x[1] += [-0.001, 0.0]  # the tool has not moved; point 1 moved into the segment
    merged = segment.merged(query, x, 0.0)
    assert merged.part.tolist() == [ToolPart.RAKE, ToolPart.SEGMENT, ToolPart.RAKE, ToolPart.SEGMENT]
    assert merged.gap[1] == pytest.approx(-0.001 * segment.normal[0, 0])
    assert merged.gap[3] == pytest.approx(0.0, abs=1e-15)
    assert np.allclose(merged.normal[[1, 3]], segment.normal)
    assert merged.gap[0] == 1.0 and np.array_equal(query.gap, far)  # the tool's query is not changed
    # where the tool is nearer, the tool's answer stands
    near = ToolQuery(np.full(4, -0.01), query.normal, query.dnormal, query.part)
    assert segment.merged(near, x, 0.0).part.tolist() == [ToolPart.RAKE] * 4


def test_wedged_needs_consecutive_chips():
    with pytest.raises(SettingError, match="detached_chip"):
        make_case(detached_chip="wedged")
    assert make_case(detached_chip="wedged", chips=2).detached_chip == "wedged"


@pytest.fixture(scope="module")
def wedged_and_removed():
    """The same cut (1,200 nodes, theta 45, unilateral law, two chips) with the first chip wedged
    on the rake face and with it removed."""
    from efgcut.cutting.model import build_model
    from efgcut.cutting.simulation import simulate

    common = dict(nodes=1200, fibre_angle_deg=45.0, degradation_law="unilateral", chips=2)
    return tuple(simulate(build_model(make_case(**common, detached_chip=mode))) for mode in ("wedged", "leaves"))


def _rows_at(result, advance):
    return [r for r in result.history if r["advance_mm"] == advance]


def test_a_wedged_chip_keeps_the_crack_face_loaded_where_a_removed_one_leaves_it_free(wedged_and_removed):
    from efgcut.cutting.tool import TOOL_PARTS

    wedged, removed = wedged_and_removed
    first = wedged.chips[0]
    # the same first chip: nothing differs before it completes
    assert first.advance_mm == removed.chips[0].advance_mm and first.area_mm2 == removed.chips[0].area_mm2
    assert first.wedged and first.wedge_angle_deg is not None
    assert WedgeAngle(first.wedge_angle_deg, 0.5).locks
    assert removed.chips[0].wedged is None  # not measured when chips leave
    # the chip's fracture releases the load in both: the tool touches nothing right after it
    for result in (wedged, removed):
        after = _rows_at(result, first.advance_mm)[1]
        assert after["Fc_N_per_mm"] == 0.0 and after["active_contacts"] == 0
    # wedged, the tool's next moves press the segment into the crack face and the force comes
    # back through it; removed, the tool moves through empty space
    upto = wedged.chips[1].advance_mm
    pressed = [r for r in wedged.history if first.advance_mm < r["advance_mm"] < upto]
    assert pressed
    assert all(r["contacts_segment"] > 0 and r["Fc_segment_N_per_mm"] > 0 for r in pressed)
    touching = [r["advance_mm"] for r in removed.history if r["advance_mm"] > first.advance_mm and r["active_contacts"]]
    assert min(touching) >= upto
    assert all(r["Fc_segment_N_per_mm"] >= 0.9 * r["Fc_N_per_mm"] for r in pressed)
    for symbol in ("Fc", "Ft"):
        for row in wedged.history:
            split = sum(row[f"{symbol}_{p}_N_per_mm"] for p in TOOL_PARTS)
            assert split == pytest.approx(row[f"{symbol}_N_per_mm"], rel=1e-9, abs=1e-12)
    # the balance's remainder, the failure's dissipation, never falls (closure booked apart)
    from efgcut.cutting.energy import ENERGY_COLUMNS

    W = wedged.history[-1][ENERGY_COLUMNS[0]]
    D = np.array([r["D_failure_Nmm_per_mm"] for r in wedged.history])
    assert np.all(np.diff(D) >= -1e-9 * W)


def test_the_next_chip_pushes_the_wedged_one_off(wedged_and_removed):
    from efgcut.cutting.chips import chip_points, remove_chip

    wedged, _ = wedged_and_removed
    # the cut ends with its second chip in place (the last is not removed): the first chip's
    # segment is on the rake face; removing the second takes it off (its contact points are
    # renumbered by the removal, so it must not survive it)
    model, final = wedged.final_model, wedged.final
    assert model.segment is not None and model.segment.advance_mm == wedged.chips[0].advance_mm
    assert model.segment.wedge.beta_deg == wedged.chips[0].wedge_angle_deg
    gone = chip_points(model, final.damage, final.advance)
    assert gone.any()
    removal = remove_chip(model, final.u, final.damage, model.stiffness_intact, gone, final.advance)
    assert removal.model.segment is None
