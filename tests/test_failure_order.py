"""When the secondary criterion checks the points (secondary_onset) and how many of those it finds
failing fail before the next re-equilibration (event_ratio)."""

import numpy as np
import pytest

from efgcut.cutting import simulation as sim
from efgcut.cutting.config import make_case
from efgcut.cutting.model import build_model
from efgcut.errors import SettingError
from efgcut.material import LONGITUDINAL, SHEAR, TRANSVERSE, UD_GFRP_STRENGTHS, max_stress_index, max_stress_modes


@pytest.mark.parametrize(
    "sigma, expected",
    [
        ((1200.0, 0.0, 0.0), 1.0),
        ((-400.0, 0.0, 0.0), 0.5),  # X_C = 800
        ((0.0, 118.0, 0.0), 2.0),  # Y_T = 59
        ((0.0, -64.0, 10.0), 0.5),  # Y_C = 128; |tau| / S12 = 0.4
        ((0.0, 0.0, -50.0), 2.0),  # S12 = 25
    ],
)
def test_max_stress_index_hand_values(sigma, expected):
    s = np.array([sigma])
    assert max_stress_index(s, UD_GFRP_STRENGTHS)[0] == pytest.approx(expected, rel=1e-14)
    # the index reaches 1 exactly where eq. (22) flags a mode
    assert (max_stress_modes(s, UD_GFRP_STRENGTHS)[0] != 0) == (expected > 1.0)


def test_options_belong_to_the_nonlocal_model():
    for setting in ({"secondary_onset": "start"}, {"event_ratio": 0.9}):
        for model in ("seed", "progressive"):
            with pytest.raises(SettingError, match=next(iter(setting))):
                make_case(failure_model=model, **setting)
    case = make_case()
    assert case.secondary_onset == "plane" and case.event_ratio is None  # the paper's scheme by default
    with pytest.raises(SettingError, match="event_ratio"):
        make_case(event_ratio=0.0)
    with pytest.raises(SettingError, match="event_ratio"):
        make_case(event_ratio=1.5)


@pytest.fixture(scope="module")
def failure():
    return build_model(make_case(nodes=1200, fibre_angle_deg=45.0, event_ratio=0.9)).failure


def test_events_fail_only_the_most_critical_new_points(failure):
    modes = np.array([0, 0, 0, SHEAR, 0])
    found = np.array([SHEAR, SHEAR, TRANSVERSE, SHEAR | LONGITUDINAL, 0])
    index = np.array([2.0, 1.7, 1.85, 3.0, 0.5])
    # point 3 gains LONGITUDINAL at the largest index (3.0): only points within 0.9 x 3.0 = 2.7
    # fail now; points 0-2 wait for the next check on the re-equilibrated field
    got = failure._events(modes, found, index)
    assert got.tolist() == [0, 0, 0, SHEAR | LONGITUDINAL, 0]
    # a point that only keeps its modes is not a new event and does not set the scale
    modes = np.array([0, 0, 0, SHEAR | LONGITUDINAL, 0])
    got = failure._events(modes, found, index)
    assert got.tolist() == [SHEAR, 0, TRANSVERSE, SHEAR | LONGITUDINAL, 0]


def test_without_event_ratio_every_found_mode_fails():
    f = build_model(make_case(nodes=1200, fibre_angle_deg=45.0)).failure
    found = np.array([SHEAR, TRANSVERSE, 0])
    assert f._events(np.zeros(3, np.int64), found, np.array([5.0, 1.1, 0.2])).tolist() == found.tolist()


def test_secondary_from_start_checks_from_the_first_increment():
    plane = build_model(make_case(nodes=1200, fibre_angle_deg=45.0)).failure
    start = build_model(make_case(nodes=1200, fibre_angle_deg=45.0, secondary_onset="start")).failure
    assert not plane.initial_state().onset and start.initial_state().onset


@pytest.mark.parametrize("settings", [{"event_ratio": 0.9}, {"secondary_onset": "start", "event_ratio": 0.9}])
def test_event_by_event_failure_completes_a_chip_with_fewer_points_per_check(settings):
    """The chip still forms failing a few points at a time: through re-equilibrations at one
    advance, and with failure that only grows from increment to increment."""
    events = sim.simulate(build_model(make_case(nodes=1200, fibre_angle_deg=45.0, **settings)))
    assert events.chip_complete
    assert events.counters.failure_loops >= 1
    failed = [r["failed_shear"] + r["failed_transverse"] + r["failed_longitudinal"] for r in events.history]
    assert failed == sorted(failed)  # failure never heals


def test_removed_points_do_not_set_the_scale_of_the_events(failure):
    """A point that left with a chip is still evaluated (its strain follows the field), but it
    can no longer fail: it must not be the most critical point that holds every other back."""
    from dataclasses import replace

    from efgcut.cutting.failure import ChipMasks, StrainField

    state = failure.initial_state()
    state = replace(state, onset=True)
    n = len(state.modes)
    u = np.zeros(failure.region.n_dof)
    u[0::2] = 0.05 * failure.region.nodes[:, 1]  # a shear strain of 5 %: every point fails
    everything = failure.evaluate(u, 0.0, state)
    assert (everything.modes != 0).sum() > 0.5 * n
    # remove the points whose index is largest: the others must still fail
    sig = failure.sampler.point_stress(StrainField(failure.region, u), failure.point_stiffness(state))
    index = failure._secondary(failure.material.to_material_axes(sig))[1]
    removed = index >= np.quantile(index, 0.95)
    masked = replace(state, chips=ChipMasks(removed, np.zeros(n, bool)))
    after = failure.evaluate(u, 0.0, masked)
    assert (after.modes[removed] == 0).all()
    assert (after.modes[~removed] != 0).any()


def test_tracked_growth_fails_only_next_to_the_tool_tip_and_the_failure_linked_to_it():
    """Under a strain that puts every point over its strength, the paper's check fails the whole
    zone at once; tracked growth fails only what lies next to the tip or next to failure linked to
    it, so each check advances the failure by one ring of points and it stays one connected piece
    rooted at the tip."""
    from dataclasses import replace

    from scipy.spatial import cKDTree

    from efgcut.material import SEPARATION

    case = dict(nodes=1200, fibre_angle_deg=45.0)
    free = build_model(make_case(**case)).failure
    tracked = build_model(make_case(failure_growth="tracked", **case)).failure
    u = np.zeros(free.region.n_dof)
    u[0::2] = 0.05 * free.region.nodes[:, 1]  # a shear strain of 5 %: every point is over its strength
    ip, zone = free.region.points, free.zone
    near = zone.near_tip(ip, 0.0)
    everything = free.evaluate(u, 0.0, replace(free.initial_state(), onset=True))
    state = replace(tracked.initial_state(), onset=True)
    edges = zone.graph.adjacency.tocoo()
    reach = float(np.linalg.norm(ip[edges.row] - ip[edges.col], axis=1).max())  # one step on the graph
    grown = []
    for _ in range(3):
        before = state.modes.copy()
        state = tracked.evaluate(u, 0.0, state)
        secondary = (state.modes & ~SEPARATION) != 0
        # every failed point is linked to the tip through failed points
        failed = state.modes != 0
        labels = zone.graph.components(failed | near)
        assert np.isin(labels[failed], labels[near]).all()
        # what this check failed lies within one step of the tip or of what had failed before it
        # (the separated cutting plane included, which the primary criterion fails first)
        new = secondary & (before & ~SEPARATION == 0)
        old = (before != 0) | near | ((state.modes & SEPARATION) != 0)
        assert (cKDTree(ip[old]).query(ip[new])[0] <= reach).all()
        grown.append(int(secondary.sum()))
    assert grown == sorted(grown) and grown[0] < grown[1] < grown[2]  # a ring per check
    # the paper's check fails far more at once, out to points the tracked failure has not reached
    assert ((everything.modes & ~SEPARATION) != 0).sum() > 2 * grown[-1]


def test_tracked_growth_belongs_to_the_nonlocal_model():
    for model in ("seed", "progressive"):
        with pytest.raises(SettingError, match="failure_growth"):
            make_case(failure_model=model, failure_growth="tracked")
    assert make_case().failure_growth == "free"
