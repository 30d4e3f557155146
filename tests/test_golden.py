"""Golden regression test: first-chip forces on coarse clouds and at the default case.

A change that moves any of these numbers changes what efgcut predicts. Such a change must be
deliberate and named in its commit message; refresh the file with
`python -m pytest tests/test_golden.py --update-golden` and commit it with the change.
"""

import json
from pathlib import Path

import pytest

from efgcut.cutting.config import make_case
from efgcut.cutting.model import build_model
from efgcut.cutting.simulation import simulate

GOLDEN = Path(__file__).with_name("golden") / "forces.json"

#: Cases that cover the failure paths of the paper's model ("seed"): a clean chip (90), one
#: failure check (45, 15, 60 at rake 0) and a long shear cascade (0 at rake 10; docs/benchmarks.md
#: counts it), all on coarse clouds, and its default case (9,356 nodes); then the nonlocal model
#: (the default) with each criterion, and the default case itself.
CASES = {
    "coarse-theta90": dict(nodes=1200, fibre_angle_deg=90.0, failure_model="seed"),
    "coarse-theta45": dict(nodes=1200, fibre_angle_deg=45.0, failure_model="seed"),
    "coarse-theta15": dict(nodes=1200, fibre_angle_deg=15.0, failure_model="seed"),
    "coarse-theta0-rake10": dict(nodes=1200, fibre_angle_deg=0.0, rake_deg=10.0, failure_model="seed"),
    "coarse-theta60-rake0": dict(nodes=2000, fibre_angle_deg=60.0, rake_deg=0.0, failure_model="seed"),
    "default-seed": dict(failure_model="seed"),
    "nonlocal-coarse-theta90": dict(nodes=1200, fibre_angle_deg=90.0),
    "nonlocal-coarse-theta15-rake10": dict(nodes=2000, fibre_angle_deg=15.0, rake_deg=10.0),
    "nonlocal-coarse-hashin": dict(nodes=1200, fibre_angle_deg=45.0, criterion="hashin"),
    "nonlocal-coarse-larc03": dict(nodes=2000, fibre_angle_deg=30.0, criterion="larc03"),
    "default": dict(),
}

#: Cases on the default cloud besides "default" itself: run with `-m slow` (the default suite keeps
#: one default-cloud case and the coarse ones).
SLOW_CASES = ("default-seed",)

FORCE_KEYS = ("cutting_force", "thrust_force", "peak_cutting_force", "peak_thrust_force")
#: Forces agree to 1e-6 relative (plus 1e-6 N/mm absolute for near-zero thrusts): far above
#: round-off of the direct solvers, far below any modelling change.
RTOL, ATOL = 1e-6, 1e-6


def _measure(settings: dict) -> dict:
    r = simulate(build_model(make_case(**settings)))
    out = {k: float(getattr(r, k)) for k in FORCE_KEYS}
    out["chip_complete"] = bool(r.chip_complete)
    out["advance_at_chip_mm"] = r.advance_at_chip
    out["increments"] = r.counters.increments
    return out


@pytest.fixture(scope="module")
def golden(request):
    if request.config.getoption("--update-golden"):
        data = {name: {"settings": s, **_measure(s)} for name, s in CASES.items()}
        GOLDEN.parent.mkdir(exist_ok=True)
        GOLDEN.write_text(json.dumps(data, indent=2) + "\n")
    return json.loads(GOLDEN.read_text())


@pytest.mark.parametrize(
    "name", [pytest.param(name, marks=pytest.mark.slow) if name in SLOW_CASES else name for name in CASES]
)
def test_forces_match_the_golden_values(golden, name):
    expected = golden[name]
    assert expected["settings"] == CASES[name], "the golden file is stale: rerun with --update-golden"
    got = _measure(CASES[name])
    assert got["chip_complete"] == expected["chip_complete"]
    assert got["increments"] == expected["increments"]
    if expected["advance_at_chip_mm"] is not None:
        assert got["advance_at_chip_mm"] == pytest.approx(expected["advance_at_chip_mm"], rel=1e-9)
    for key in FORCE_KEYS:
        assert got[key] == pytest.approx(expected[key], rel=RTOL, abs=ATOL), key


def test_one_chip_asked_for_is_the_golden_first_chip(golden):
    """chips = 1 given explicitly is the first-chip run the golden values pin."""
    settings = CASES["nonlocal-coarse-theta90"]
    got = _measure({**settings, "chips": 1})
    for key in FORCE_KEYS:
        assert got[key] == pytest.approx(golden["nonlocal-coarse-theta90"][key], rel=RTOL, abs=ATOL), key
    assert got["increments"] == golden["nonlocal-coarse-theta90"]["increments"]
