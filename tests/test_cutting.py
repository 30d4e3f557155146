import json
import subprocess
import sys

import numpy as np
import pytest

from efgcut.contact import OPEN, tangent_blocks
from efgcut.cutting import simulation as sim
from efgcut.cutting.config import make_case
from efgcut.cutting.equilibrium import STICK_CONTINUATION, Counters, Equilibrium, LowRankTangent, NewtonFailure
from efgcut.cutting.failure import AveragedStress, InstantFailure, InstantState, LocalStress, stiffness_change
from efgcut.cutting.geometry import build_workpiece
from efgcut.cutting.model import ContactPointKind, build_model, contact_points
from efgcut.cutting.simulation import StopReason, Tangent
from efgcut.errors import ConvergenceError
from efgcut.material import LONGITUDINAL, SHEAR, TRANSVERSE
from efgcut.material.damage import MODE_LABELS
from efgcut.solver import PatternSolver

COARSE = dict(nodes=1200, fibre_angle_deg=90.0)


@pytest.fixture(scope="module")
def coarse_model():
    return build_model(make_case(**COARSE))


def test_coarse_case_completes_a_chip(coarse_model):
    r = sim.simulate(coarse_model)
    assert r.chip_complete
    assert r.cutting_force > 0 and r.thrust_force > 0
    assert r.peak_cutting_force >= r.cutting_force
    assert r.history and r.history[-1]["advance_mm"] == pytest.approx(r.advance_at_chip)
    # shear or longitudinal failure reaches the free surface
    m = r.final.modes
    assert (((m & (SHEAR | LONGITUDINAL)) > 0) & coarse_model.zone.top_points).any()


@pytest.mark.parametrize("theta, advance, nodes", [(90.0, 0.6, 600), (0.0, 0.002, 1200)])
def test_reference_full_newton_path_agrees(theta, advance, nodes):
    """Refactorising the full tangent every iteration gives the same forces as the low-rank path
    (theta 90: to its chip, on the coarsest cloud, since the reference refactorises at every
    iteration; theta 0: many failure checks, absorbed as damage updates; its first 2 um)."""
    model = build_model(make_case(**{**COARSE, "nodes": nodes, "fibre_angle_deg": theta, "max_advance_mm": advance}))
    fast = sim.simulate(model)
    ref = sim.simulate(model, tangent="direct")
    assert theta != 0.0 or fast.counters.damage_updates > 0
    assert ref.chip_complete == fast.chip_complete
    assert ref.cutting_force == pytest.approx(fast.cutting_force, rel=5e-3)
    assert ref.thrust_force == pytest.approx(fast.thrust_force, rel=5e-3, abs=1e-3)


def test_damage_as_low_rank_update_gives_the_refactorised_forces():
    """Failure checks absorbed by the Woodbury update give the forces of refactorising after each."""
    # theta 0: the shear failure spreads over ~60 re-equilibrations at 1,200 nodes
    fast = sim.simulate(build_model(make_case(nodes=1200, fibre_angle_deg=0.0, failure_model="seed")))
    assert fast.chip_complete
    assert fast.counters.damage_updates > 0.8 * fast.counters.failure_loops
    assert fast.counters.factorizations < 0.2 * fast.counters.failure_loops
    every = sim.simulate(
        build_model(make_case(nodes=1200, fibre_angle_deg=0.0, damage_update_rank=0, failure_model="seed"))
    )
    assert every.counters.damage_updates == 0
    assert every.cutting_force == pytest.approx(fast.cutting_force, rel=1e-6)
    assert every.peak_thrust_force == pytest.approx(fast.peak_thrust_force, rel=1e-6)
    assert every.advance_at_chip == pytest.approx(fast.advance_at_chip)
    # the same updates on a backend without a kept symbolic analysis
    lu = sim.simulate(
        build_model(make_case(nodes=1200, fibre_angle_deg=0.0, linear_solver="superlu", failure_model="seed"))
    )
    assert lu.counters.damage_updates == fast.counters.damage_updates
    assert lu.cutting_force == pytest.approx(fast.cutting_force, rel=1e-6)


def _degraded(m, points, old_modes, new_modes, K=None):
    """The stiffness K (intact by default) after the points' failure modes change."""
    K = m.stiffness_intact if K is None else K
    f = m.failure
    table = f.point_stiffness(InstantState(np.arange(16), np.zeros(0, bool), True))
    change = stiffness_change(m.region, m.pattern, points, table[old_modes], table[new_modes])
    return m.pattern.matrix(K.data + change.data)


def test_full_tangent_matches_finite_differences_with_degradation_and_contact(coarse_model):
    m = coarse_model
    counters = Counters()
    state = sim.State(
        advance=0.0,
        u=np.zeros(m.region.n_dof),
        damage=m.failure.initial_state(),
        tangential=np.zeros(m.n_slaves),
        slave_positions=m.slave_points.copy(),
    )
    # degrade a patch of points near the tip in several modes
    modes = state.modes.copy()
    near = np.linalg.norm(m.region.points - [m.workpiece.x_tip + 0.05, m.workpiece.y_cut + 0.05], axis=1) < 0.08
    modes[near] = TRANSVERSE
    modes[near & (m.region.points[:, 0] > m.workpiece.x_tip + 0.05)] |= SHEAR
    K = _degraded(m, np.flatnonzero(near), state.modes[near], modes[near])
    eq = Equilibrium(m, K, LowRankTangent(m, K, counters, PatternSolver(m.pattern)), counters)
    sol = eq.solve(state, state.u, 0.002)
    u, resp = sol.u, sol.response
    assert (resp.status != OPEN).sum() >= 3

    def residual(v):
        return eq.residual(v, state, 0.002).r

    rows, G = tangent_blocks(resp.tangent, resp.status != OPEN)
    N = m.slave_rows[rows]
    rng = np.random.default_rng(0)
    for _ in range(3):
        d = rng.normal(size=u.size)
        d /= np.linalg.norm(d)
        h = 1e-9
        fd = (residual(u + h * d) - residual(u - h * d)) / (2 * h)
        an = K @ d + N.T @ (G @ (N @ d))
        assert np.linalg.norm(fd - an) <= 1e-5 * np.linalg.norm(an)


def test_forced_divergence_recovers_by_cutback(monkeypatch, coarse_model):
    original = Equilibrium.solve
    calls = {"n": 0}

    def flaky(self, base, u0, advance):
        calls["n"] += 1
        if calls["n"] in (3, 4):  # the third and fourth solves fail, as a diverging Newton would
            raise NewtonFailure("forced divergence")
        return original(self, base, u0, advance)

    monkeypatch.setattr(Equilibrium, "solve", flaky)
    r = sim.simulate(coarse_model)
    assert r.counters.cutbacks == 2
    assert r.chip_complete
    steps = np.diff([0.0] + [h["advance_mm"] for h in r.history])
    assert steps.min() == pytest.approx(coarse_model.case.increment_mm / 4)
    assert steps.max() == pytest.approx(coarse_model.case.increment_mm)


def _loaded_state(model, increments: int = 3):
    """A stepper after a few converged increments, with the tool in contact."""
    stepper = sim.Stepper(model)
    for _ in range(increments):
        assert stepper.step()
    assert stepper.state.n_active > 0
    return stepper


def test_a_failed_newton_converges_again_through_a_softer_stick(monkeypatch, coarse_model):
    stepper = _loaded_state(coarse_model)
    state, eq, law = stepper.state, stepper.eq, coarse_model.contact_law
    target = state.advance + coarse_model.case.increment_mm
    plain = eq.solve(state, state.u, target)
    original, sticks = Equilibrium._newton, []

    def cycling_once(self, base, u0, advance):
        assert not self.directional  # the directional search is the last resort, not needed here
        sticks.append(self.model.contact_law.alpha_t)
        if len(sticks) == 1:
            raise NewtonFailure("stick and slip cycling")
        return original(self, base, u0, advance)

    monkeypatch.setattr(Equilibrium, "_newton", cycling_once)
    got = eq.solve(state, state.u, target)
    # the softer stick first, from the same start, then the true one from its solution
    assert sticks == [law.alpha_t, law.alpha_t / STICK_CONTINUATION, law.alpha_t]
    assert stepper.counters.stick_continuations == 1
    assert got.relative_residual <= coarse_model.case.newton_rtol
    # the same equations: the same solution as the plain solve
    assert np.abs(got.u - plain.u).max() <= 1e-6 * np.abs(plain.u).max()
    assert got.response.force.sum(axis=0) == pytest.approx(plain.response.force.sum(axis=0), rel=1e-6)


@pytest.mark.parametrize("friction, tries", [(0.0, ["first"]), (0.5, ["first", "second"])])
def test_a_newton_failure_without_friction_or_through_the_softer_stick_is_the_first_one(monkeypatch, friction, tries):
    model = build_model(make_case(**COARSE, friction=friction))
    stepper = _loaded_state(model)
    state, failures, seen = stepper.state, iter(["first", "second"]), []

    def fails(self, base, u0, advance):
        assert not self.directional  # the least-|r| line search unless the stepper retries
        seen.append(next(failures))
        raise NewtonFailure(seen[-1])

    monkeypatch.setattr(Equilibrium, "_newton", fails)
    with pytest.raises(NewtonFailure, match="^first$"):
        stepper.eq.solve(state, state.u, state.advance + model.case.increment_mm)
    assert seen == tries and stepper.counters.stick_continuations == 0


def _cycling_unless_directional(monkeypatch, directional_converges: bool) -> list:
    """Newton fails with the least-|r| line search; with the directional one it is the real one
    (or fails too). Returns the list of the directional flags of the calls."""
    original, calls = Equilibrium._newton, []

    def newton(self, base, u0, advance):
        calls.append(self.directional)
        if not self.directional:
            raise NewtonFailure("cycling")
        if not directional_converges:
            raise NewtonFailure("the directional search too")
        return original(self, base, u0, advance)

    monkeypatch.setattr(Equilibrium, "_newton", newton)
    return calls


def test_an_increment_that_fails_down_to_its_smallest_step_is_retried_with_the_directional_search(monkeypatch):
    """The directional line search is the stepper's last resort: the increment is first cut back
    as before (so that a run that converged before is unchanged), and only once the cutbacks are
    exhausted retried at the same step with it; the next increment goes back to the least-|r|
    search."""
    model = build_model(make_case(**COARSE, max_cutbacks=2))
    stepper = _loaded_state(model)
    before = stepper.state.advance
    calls = _cycling_unless_directional(monkeypatch, directional_converges=True)
    for _ in range(3):  # the increment and two cutbacks fail, the third failure exhausts them
        assert stepper.step() and stepper.state.advance == before
    assert not any(calls)
    assert stepper.step() and stepper.state.advance > before
    assert calls[-1] is True and stepper.counters.directional_rescues == 1 and stepper.counters.cutbacks == 3
    assert stepper.eq.directional is False
    # at the step the cutbacks reached (two halvings)
    assert stepper.state.advance == pytest.approx(before + model.case.increment_mm / 4)


def test_an_increment_the_directional_search_cannot_save_reports_the_first_failure(monkeypatch):
    model = build_model(make_case(**COARSE, max_cutbacks=1))
    stepper = _loaded_state(model)
    calls = _cycling_unless_directional(monkeypatch, directional_converges=False)
    with pytest.raises(ConvergenceError, match=r"after 1 cutback\(s\).*last: cycling") as err:
        while stepper.step():
            pass
    assert "directional search too" not in str(err.value)  # the first failure is the one reported
    assert True in calls and stepper.counters.directional_rescues == 0 and stepper.rescuing is None


def test_the_experiments_edge_at_theta_75_forms_its_first_chip():
    # rake 5, a 0.05 mm edge, the default cloud: the onset of the chip fails thousands of points
    # in one check, and Newton on the softened workpiece cycled between stick and slip at every
    # advance down to the smallest increment (a ConvergenceError before the first chip)
    r = sim.simulate(build_model(make_case(rake_deg=5.0, fibre_angle_deg=75.0, edge_radius_mm=0.05)))
    assert r.chip_complete and r.counters.stick_continuations >= 1
    assert r.peak_cutting_force > 0.0


def test_max_cutbacks_zero_raises_clear_error(monkeypatch):
    model = build_model(make_case(**COARSE, max_cutbacks=0))

    def always_fails(self, base, u0, advance):
        raise NewtonFailure("forced divergence")

    monkeypatch.setattr(Equilibrium, "solve", always_fails)
    with pytest.raises(ConvergenceError) as info:
        sim.simulate(model)
    msg = str(info.value)
    assert "tool advance 0.0005 mm" in msg and "max_cutbacks" in msg and "forced divergence" in msg


def test_edge_radius_is_accepted():
    r = sim.simulate(build_model(make_case(**COARSE, edge_radius_mm=0.02, max_advance_mm=0.003)))
    assert r.counters.increments >= 1 and r.final.forces[0] > 0


def run_cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "efgcut.cli", *args], capture_output=True, text=True, cwd=cwd)


def test_cli_run_writes_every_result_file(tmp_path):
    out = tmp_path / "run"
    res = run_cli("run", "--nodes", "1200", "--fibre-angle", "90", "--out", str(out), "--quiet")
    assert res.returncode == 0, res.stderr
    summary = json.loads((out / "summary.json").read_text())
    for key in (
        "efgcut_version",
        "inputs",
        "cutting_force",
        "thrust_force",
        "peak_cutting_force",
        "peak_thrust_force",
        "tool_advance_at_chip",
        "chip_complete",
        "n_nodes",
        "n_increments",
        "n_newton_iterations",
        "n_cutbacks",
        "wall_time_s",
    ):
        assert key in summary
    assert summary["inputs"]["fibre_angle_deg"] == 90.0 and summary["chip_complete"] is True
    # the values the unset settings resolved to, as `efgcut settings` shows them
    assert summary["derived"]["tangential_ratio"] == 0.1 and summary["derived"]["plane_spacing"] == 0.02
    for name in ("history.csv", "results.pvd", "forces.png", "damage.png", "run.log"):
        assert (out / name).stat().st_size > 0
    assert list((out / "vtk").glob("workpiece_*.vtu"))
    import meshio

    mesh = meshio.read(sorted((out / "vtk").glob("points_*.vtu"))[-1])
    assert "damage_mode" in mesh.point_data and mesh.point_data["damage_mode"].max() > 0
    assert "Fc" in res.stdout or "cutting force" in res.stdout
    # the same folder is refused: nothing is overwritten
    again = run_cli("run", "--nodes", "1200", "--out", str(out), "--quiet")
    assert again.returncode == 2 and "Traceback" not in again.stderr


@pytest.mark.parametrize(
    "args, words",
    [
        (["--depth", "-0.1"], ["depth", "> 0"]),
        (["--depth", "6"], ["depth", "height"]),
        (["--rake", "50"], ["rake", "-30 .. 45"]),
        (["--clearance", "0"], ["clearance"]),
        (["--fibre-angle", "95"], ["fibre-angle", "0 .. 90"]),
        (["--edge-radius", "0.5"], ["edge-radius", "depth"]),
        (["--weight", "gauss"], ["weight"]),
    ],
)
def test_bad_input_is_refused_with_a_named_setting(tmp_path, args, words):
    out = tmp_path / "bad"
    res = run_cli("run", *args, "--out", str(out), "--quiet")
    assert res.returncode == 2, res.stdout + res.stderr
    assert "Traceback" not in res.stderr
    for w in words:
        assert w in res.stderr
    assert not (out / "summary.json").exists()


def test_region_is_reused_for_the_same_cloud_only():
    from efgcut.cutting.model import clear_region_cache

    clear_region_cache()
    a = build_model(make_case(nodes=1200, fibre_angle_deg=30.0))
    b = build_model(make_case(nodes=1200, fibre_angle_deg=60.0, friction=0.3))  # same cloud
    c = build_model(make_case(nodes=1200, fibre_angle_deg=30.0, rake_deg=10.0))  # another cloud
    d = build_model(make_case(nodes=1200, fibre_angle_deg=30.0, d_max=2.0))  # other supports
    assert b.region is a.region and "region_reused" in b.timings
    assert c.region is not a.region and d.region is not a.region
    assert "region_reused" not in c.timings
    # a reused region gives the forces of a freshly built one
    clear_region_cache()
    fresh = sim.simulate(build_model(make_case(nodes=1200, fibre_angle_deg=60.0, friction=0.3)))
    # (to round-off: PARDISO is not bitwise reproducible between runs)
    assert sim.simulate(b).cutting_force == pytest.approx(fresh.cutting_force, rel=1e-9)


def test_negative_damage_update_rank_is_a_named_error():
    from efgcut.errors import SettingError

    with pytest.raises(SettingError, match="damage_update_rank"):
        make_case(damage_update_rank=-1)


def test_config_file_errors(tmp_path):
    bad_key = tmp_path / "a.toml"
    bad_key.write_text("rake_deg = 5\nfibre_angel_deg = 30\n")
    res = run_cli("run", "--config", str(bad_key), "--out", str(tmp_path / "o1"), "--quiet")
    assert res.returncode == 2 and "fibre_angel_deg" in res.stderr and "fibre_angle_deg" in res.stderr
    broken = tmp_path / "b.toml"
    broken.write_text("rake_deg = 5\nnodes = = 3\n")
    res = run_cli("run", "--config", str(broken), "--out", str(tmp_path / "o2"), "--quiet")
    assert res.returncode == 2 and "line 2" in res.stderr and "Traceback" not in res.stderr


def test_config_file_sets_values(tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text("[case]\nfibre_angle_deg = 90\nnodes = 1200\nmax_advance_mm = 0.002\n")
    out = tmp_path / "o"
    res = run_cli("run", "--config", str(cfg), "--rake", "10", "--out", str(out), "--quiet", "--no-vtk")
    assert res.returncode == 0, res.stderr
    inputs = json.loads((out / "summary.json").read_text())["inputs"]
    assert inputs["fibre_angle_deg"] == 90 and inputs["nodes"] == 1200 and inputs["rake_deg"] == 10


def test_damage_may_fill_couplings_that_cancel_in_the_intact_stiffness():
    """At theta 90 some stiffness couplings vanish exactly by symmetry; degrading one side of a
    symmetric pair brings them back, and they must fit the fixed sparsity pattern."""
    m = build_model(make_case(nodes=1200, fibre_angle_deg=90.0, rake_deg=10.0))
    ip = m.region.points
    pts = np.flatnonzero(
        (ip[:, 1] > m.workpiece.y_cut) & (ip[:, 0] > m.workpiece.x_tip + 0.02) & (ip[:, 0] < m.workpiece.x_tip + 0.05)
    )
    old = np.zeros(len(pts), np.int64)
    K = _degraded(m, pts, old, old | SHEAR)
    K2 = _degraded(m, pts[::2], old[::2] | SHEAR, old[::2] | SHEAR | TRANSVERSE | LONGITUDINAL, K)
    assert K2.nnz == m.pattern.nnz
    # contact blocks couple x and y of every node pair in a contact point's support
    G = np.zeros((m.n_slaves, 2, 2))
    G[:] = [[1e3, 2e2], [-3e2, 5e2]]
    LowRankTangent(m, K2, Counters(), PatternSolver(m.pattern), base_tangent=G)


def test_increment_never_shrinks_below_the_minimum(monkeypatch):
    model = build_model(make_case(**COARSE, max_cutbacks=100, min_increment_mm=0.0001))
    original = Equilibrium.solve
    tried = []

    def fails_after_start(self, base, u0, advance):
        tried.append(advance - base.advance)
        if base.advance > 0:
            raise NewtonFailure("forced divergence")
        return original(self, base, u0, advance)

    monkeypatch.setattr(Equilibrium, "solve", fails_after_start)
    with pytest.raises(ConvergenceError, match="min_increment_mm"):
        sim.simulate(model)
    assert min(tried) >= 0.0001 * (1 - 1e-9)


def test_going_back_to_an_earlier_factor_is_counted_as_a_factorisation(coarse_model):
    """PARDISO keeps one numeric factor: solving with an earlier one (after a cutback) refactorises
    it, and that shows in the solver's counters rather than hiding in a solve."""
    m = coarse_model
    patterns = PatternSolver(m.pattern)
    if patterns.backend != "pardiso":
        pytest.skip("only PARDISO keeps a single numeric factor")
    K = m.stiffness_intact
    first = patterns.factor(K.data)
    second = patterns.factor(1.5 * K.data)
    b = np.ones(K.shape[0])
    x2 = second.solve(b)
    assert patterns.n_restored == 0
    x1 = first.solve(b)
    assert patterns.n_restored == 1 and patterns.restore_seconds > 0
    assert np.allclose(x1, 1.5 * x2, rtol=1e-8)


def test_progressive_damage_grows_never_heals_and_dissipates_energy():
    """The experimental crack-band model on a coarse cloud, its first 10 um: damage stays in
    [0, 1], never decreases from one converged state to the next, and the energy it has
    dissipated grows with it."""
    model = build_model(make_case(nodes=1200, fibre_angle_deg=45.0, failure_model="progressive", max_advance_mm=0.01))
    r = sim.simulate(model)
    states = [s.damage for s in r.snapshots]
    assert states[-1].damage.max() > 0.5
    energies = [model.failure.dissipated_energy(d) for d in states]
    for a, b in zip(states, states[1:]):
        assert np.all(b.damage >= a.damage) and np.all((b.damage >= 0) & (b.damage <= 1))
    assert np.all(np.diff(energies) >= -1e-12) and energies[-1] > 0
    # its damage variables as fields for output, one per mode, zero outside the chip zone
    fields = model.failure.damage_fields(states[-1])
    assert set(fields) == set(MODE_LABELS)
    assert max(f.max() for f in fields.values()) == pytest.approx(states[-1].damage.max())
    assert not any(f[~model.zone.chip_zone].any() for f in fields.values())


def test_paraview_output_carries_the_progressive_damage(tmp_path):
    import meshio

    from efgcut.io.results import write_run

    model = build_model(make_case(nodes=1200, fibre_angle_deg=45.0, failure_model="progressive", max_advance_mm=0.004))
    r = sim.simulate(model)
    write_run(r, tmp_path, r.wall_time_s, figures=False)
    mesh = meshio.read(sorted((tmp_path / "vtk").glob("points_*.vtu"))[-1])
    field = mesh.point_data["damage_matrix_compression"]
    assert field.max() == pytest.approx(r.final.damage.damage[:, 3].max())


def test_stop_reasons_read_as_text_and_serialise_as_their_values():
    assert [r.value for r in StopReason] == ["chips", "max_advance", "cut_length", "fine_zone", "no_convergence"]
    for reason in StopReason:
        assert reason.describe() and str(reason) == reason.value == f"{reason}"
        assert StopReason(reason.value) is reason
    assert json.dumps({"stop_reason": StopReason.FINE_ZONE}) == '{"stop_reason": "fine_zone"}'


def test_the_tangent_strategy_is_named_by_enum_or_string():
    assert Tangent.of("direct") is Tangent.DIRECT and Tangent.of(Tangent.LOWRANK) is Tangent.LOWRANK
    with pytest.raises(ValueError, match="lowrank"):
        Tangent.of("cholesky")


def test_the_failure_model_is_the_instant_model_with_the_sampler_the_case_names(coarse_model):
    seed = build_model(make_case(**COARSE, failure_model="seed")).failure
    assert isinstance(seed, InstantFailure) and isinstance(seed.sampler, LocalStress) and seed.name == "seed"
    averaged = coarse_model.failure  # the default
    assert isinstance(averaged, InstantFailure) and isinstance(averaged.sampler, AveragedStress)
    assert averaged.name == "nonlocal" and averaged.damage_fields(averaged.initial_state()) == {}


def test_consecutive_chips_give_the_top_surface_contact_points_through_the_fine_zone():
    single = make_case(**COARSE)
    multi = make_case(**COARSE, chips=2)
    wp = build_workpiece(single)
    idx, kinds = contact_points(single, wp)
    assert set(kinds) == {ContactPointKind.STEP_FACE, ContactPointKind.TOP_SURFACE, ContactPointKind.MACHINED_SURFACE}
    idx_multi, kinds_multi = contact_points(multi, wp)
    top = wp.nodes[idx[kinds == ContactPointKind.TOP_SURFACE], 0]
    top_multi = wp.nodes[idx_multi[kinds_multi == ContactPointKind.TOP_SURFACE], 0]
    reach = float(wp.step_x(single.height_mm))
    assert top.max() <= reach + single.max_advance_mm + 2 * single.depth_mm
    assert top_multi.max() > top.max() and top_multi.max() <= reach + multi.fine_ahead_mm
    assert ContactPointKind(3).label == "new surface"


class _PenaltyOnALine(Equilibrium):
    """A two-dof stand-in for Equilibrium's residual: r(u) = A u - b + k max(u_0 - c, 0) e_0, the
    gradient of E(u) = u.A u / 2 - b.u + k max(u_0 - c, 0)^2 / 2, a contact point at u_0 = c
    behind a stiff penalty k. From u = 0 (open) the Newton step of the open tangent A closes it."""

    A = np.array([[2.0, 0.5], [0.5, 1.0]])
    b = np.array([1.0, 0.2])
    k = 1e9

    def __init__(self, c):  # only what the line search reads
        self.c, self.counters = c, Counters()

    def residual(self, u, base, advance):
        from types import SimpleNamespace

        return SimpleNamespace(r=self.A @ u - self.b + self.k * max(u[0] - self.c, 0.0) * np.array([1.0, 0.0]))

    def energy(self, u):
        return 0.5 * u @ self.A @ u - self.b @ u + 0.5 * self.k * max(u[0] - self.c, 0.0) ** 2


def test_where_no_step_length_lowers_the_residual_the_step_goes_to_the_energy_minimum_along_it():
    u = np.zeros(2)
    du = np.linalg.solve(_PenaltyOnALine.A, _PenaltyOnALine.b)  # the open tangent's Newton step
    line = _PenaltyOnALine(c=1e-6 * du[0])  # closes at s = 1e-6, below the last halving (1/4096)
    res0 = line.residual(u, None, 0.0)
    norm0 = np.linalg.norm(res0.r)
    # every trial length of the backtracking raises |r|
    assert all(np.linalg.norm(line.residual(0.5**j * du, None, 0.0).r) > norm0 for j in range(13))
    got, res = Equilibrium._line_search(line, u, du, res0, None, 0.0, directional=True)
    s = got[0] / du[0]
    assert got == pytest.approx(s * du, rel=1e-12)
    # the exact minimum of the energy along du (it is quadratic once the point has closed)
    p = du @ res0.r
    s_exact = (line.k * du[0] * line.c - p) / (line.k * du[0] ** 2 + du @ line.A @ du)
    g = du @ res.r
    assert abs(g) <= 0.1 * abs(p)
    assert s == pytest.approx(s_exact, rel=0.1)
    assert line.energy(got) < line.energy(u)
    assert line.counters.directional_line_searches == 1


def test_without_the_directional_search_the_least_residual_trial_is_taken():
    u = np.zeros(2)
    du = np.linalg.solve(_PenaltyOnALine.A, _PenaltyOnALine.b)
    line = _PenaltyOnALine(c=1e-6 * du[0])
    res0 = line.residual(u, None, 0.0)
    got, _ = Equilibrium._line_search(line, u, du, res0, None, 0.0)
    trials = [0.5**j * du for j in range(13)]
    least = min(trials, key=lambda t: np.linalg.norm(line.residual(t, None, 0.0).r))
    assert got == pytest.approx(least) and line.counters.directional_line_searches == 0


def test_a_step_that_does_not_descend_takes_the_least_residual_trial():
    u = np.zeros(2)
    du = -np.linalg.solve(_PenaltyOnALine.A, _PenaltyOnALine.b)  # uphill: du . r(0) > 0
    line = _PenaltyOnALine(c=1.0)  # open all along: |r| grows at every length
    res0 = line.residual(u, None, 0.0)
    got, _ = Equilibrium._line_search(line, u, du, res0, None, 0.0, directional=True)
    trials = [0.5**j * du for j in range(13)]
    least = min(trials, key=lambda t: np.linalg.norm(line.residual(t, None, 0.0).r))
    assert got == pytest.approx(least) and line.counters.directional_line_searches == 0


def test_newton_starts_from_the_extrapolation_only_where_its_residual_is_lower(coarse_model):
    stepper = _loaded_state(coarse_model, increments=2)
    before = stepper.state
    assert stepper.step()
    state, eq = stepper.state, stepper.eq
    # du/da of the last converged increment
    np.testing.assert_allclose(stepper.rate, (state.u - before.u) / (state.advance - before.advance), rtol=1e-12)
    target = state.advance + coarse_model.case.increment_mm

    def norm(u):
        return np.linalg.norm(eq.residual(u, state, target).r)

    ahead = eq.start(state, target, stepper.rate)
    np.testing.assert_allclose(ahead, state.u + (target - state.advance) * stepper.rate, rtol=1e-12)
    assert norm(ahead) < norm(state.u)
    # an extrapolation that starts worse than base.u is refused, as is none at all
    assert eq.start(state, target, -10.0 * stepper.rate) is state.u
    assert eq.start(state, target, None) is state.u
    assert eq.start(state, state.advance, stepper.rate) is state.u


def test_a_chips_removal_drops_the_predictor(monkeypatch):
    """After a removal the workpiece has changed: the next increment starts from the state the
    re-equilibration left, not from an extrapolation across the removal."""
    seen = []
    remove = sim.Stepper._remove

    def removing(self, gone):
        assert self.rate is not None
        out = remove(self, gone)
        seen.append(self.rate)
        return out

    monkeypatch.setattr(sim.Stepper, "_remove", removing)
    r = sim.simulate(build_model(make_case(nodes=1200, fibre_angle_deg=45.0, chips=2)))
    assert len(r.chips) == 2 and seen == [None]
    assert 0 < r.counters.extrapolated_starts < r.counters.increments


def test_the_extrapolated_start_changes_the_newton_iterations_not_the_equilibria(monkeypatch, coarse_model):
    """Where every increment converges from either start, the predictor only moves where Newton
    starts: this cut reaches the same converged states (forces to the Newton tolerance, the same
    chip at the same advance) in fewer iterations (measured: 50 against 133 on this cloud). Where
    the start decides whether an increment converges or is cut back, the path changes (docs/model.md,
    sec. 6)."""
    model = coarse_model
    fast = sim.simulate(model)
    monkeypatch.setattr(Equilibrium, "start", lambda self, base, advance, rate: base.u)
    plain = sim.simulate(model)
    assert fast.chip_complete and plain.chip_complete
    assert fast.advance_at_chip == plain.advance_at_chip
    assert [r["advance_mm"] for r in fast.history] == [r["advance_mm"] for r in plain.history]
    tol = 10 * model.case.newton_rtol
    for a, b in zip(fast.history, plain.history, strict=True):
        assert a["Fc_N_per_mm"] == pytest.approx(b["Fc_N_per_mm"], rel=tol, abs=tol)
        assert a["Ft_N_per_mm"] == pytest.approx(b["Ft_N_per_mm"], rel=tol, abs=tol)
    assert fast.counters.newton_iterations < 0.5 * plain.counters.newton_iterations
    assert 0 < fast.counters.extrapolated_starts < fast.counters.increments and plain.counters.extrapolated_starts == 0
