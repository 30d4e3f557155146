"""Studies at the default discretisation: run with `python -m pytest -m slow` (docs/benchmarks.md times it)."""

import pytest

from efgcut.cutting.config import make_case
from efgcut.cutting.model import build_model
from efgcut.cutting.simulation import simulate

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def forces_by_theta():
    out = {}
    for theta in (15.0, 45.0, 90.0):
        r = simulate(build_model(make_case(fibre_angle_deg=theta)))
        assert r.chip_complete
        out[theta] = r.peak_cutting_force
    return out


def test_default_case_trend_matches_the_paper(forces_by_theta):
    """The paper's trend at rake 5: the cutting force is lowest near 15 deg and grows towards 90."""
    f = forces_by_theta
    assert f[15.0] < f[45.0] < f[90.0]


@pytest.mark.parametrize("d_max", [1.0, 2.0])
def test_papers_d_max_range_runs_on_the_default_cloud(d_max):
    r = simulate(build_model(make_case(d_max=d_max, fibre_angle_deg=45.0)))
    assert r.chip_complete and r.peak_cutting_force > 0


@pytest.mark.parametrize("theta", [15.0, 45.0])
def test_nonlocal_forces_converge_under_refinement(theta):
    """The default (nonlocal) model: peak Fc changes by at most 10 % from 9,288 to 16,000 nodes,
    where the paper's model loses half its force (docs/benchmarks.md: the change measured)."""
    peaks = {}
    for n in (9288, 16000):
        r = simulate(build_model(make_case(fibre_angle_deg=theta, nodes=n)))
        assert r.chip_complete
        peaks[n] = r.peak_cutting_force
    assert peaks[16000] == pytest.approx(peaks[9288], rel=0.10)


def test_the_experiments_edge_at_theta_90_cuts_past_the_contact_cycle_that_stopped_it():
    """4,000 nodes, rake 5, a 0.05 mm edge, theta 90, unilateral law with continuous closure,
    tracked growth: at 22.6 um, before the first chip, a contact point under the edge went open ->
    stick -> slip -> open while |r| backtracking took the least bad trial, until the stepper gave
    up. With the step to where du . r vanishes, tried once the increment has failed down to its
    smallest step, the first chip completes and the cut goes on."""
    case = make_case(
        nodes=4000,
        fibre_angle_deg=90.0,
        edge_radius_mm=0.05,
        chips=40,
        cut_length_mm=0.04,
        degradation_law="unilateral",
        separation="stagnation-point",
        failure_growth="tracked",
        max_failure_loops=3000,
        closure_law="continuous",
    )
    r = simulate(build_model(case))
    assert r.stop_reason == "cut_length" and len(r.chips) >= 1
    assert r.counters.directional_rescues > 0 and r.counters.directional_line_searches > 0
    assert r.chips[0].peak_cutting_force > 0
