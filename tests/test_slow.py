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
