"""Benchmark of the EFG core: time of each phase and peak memory at several node counts.

Each size runs in a fresh process so that its peak memory is its own. The problem: a 10 x 5 mm
UD-GFRP plate, fibres at 30 deg, regular nodes with one background cell
per node spacing, the bottom edge clamped and the top edge loaded.
"""

from __future__ import annotations

import functools
import json
import multiprocessing as mp
import os
import queue as queues
import resource
import signal
import tempfile
import time
from pathlib import Path

import numpy as np

#: (nodes along x, nodes along y) giving about 2,000, 9,300 and 40,000 nodes on 10 x 5 mm.
LADDER = {2016: (63, 32), 9288: (129, 72), 39903: (283, 141)}


def check_backends(text: str) -> tuple[str, ...]:
    """The solver names of --backends, each one efgcut knows (an unknown name is refused, not
    skipped: a typo would otherwise time nothing and say so nowhere)."""
    from .errors import EfgcutError
    from .solver.linear import BACKENDS, available_backends

    names = tuple(b.strip() for b in text.split(",") if b.strip())
    unknown = [b for b in names if b not in BACKENDS]
    if not names or unknown:
        raise EfgcutError(
            f"option --backends {text!r}: {'unknown ' + ', '.join(unknown) if unknown else 'no solver named'}. "
            f"Fix: use some of {', '.join(BACKENDS)} (installed here: {', '.join(available_backends())})"
        )
    missing = [b for b in names if b not in available_backends()]
    if len(missing) == len(names):
        raise EfgcutError(
            f"option --backends {text!r}: none of these solvers is installed. "
            f"Fix: use some of {', '.join(available_backends())}"
        )
    return names


def peak_mb() -> float:
    """Peak resident memory of this process (MB). VmHWM where Linux has it: it belongs to this
    address space, whereas ru_maxrss also counts the parent's memory before the exec of a child."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def bench_case(
    nx: int,
    ny: int,
    d_max: float = 2.0,
    weight: str = "cubic",
    integration: str = "consistent",
    backends: tuple[str, ...] = ("pardiso", "superlu"),
) -> dict:
    from .assembly import Dirichlet, assemble_stiffness, build_region, dirichlet_terms, traction_load
    from .discretisation import grid_nodes, structured_cells
    from .material import UD_GFRP
    from .solver import available_backends, factorize

    xs, ys = np.linspace(0.0, 10.0, nx), np.linspace(0.0, 5.0, ny)
    t0 = time.perf_counter()
    region = build_region(grid_nodes(xs, ys), structured_cells(xs, ys), d_max, weight, "circular", integration)
    t_region = time.perf_counter() - t0
    D = UD_GFRP.stiffness(30.0)
    t = time.perf_counter()
    K = assemble_stiffness(region, D)
    t_stiff = time.perf_counter() - t
    t = time.perf_counter()
    Kd, Fd = dirichlet_terms(region, [Dirichlet("bottom", lambda p, n: p[:, 1] < 1e-9)], UD_GFRP.stiffness_scale, D=D)
    F = traction_load(region, (0.0, -10.0), lambda p, n: p[:, 1] > 5.0 - 1e-9)
    A = (K + Kd).tocsr()
    t_bc = time.perf_counter() - t
    out = {
        "nodes": region.n_nodes,
        "dofs": region.n_dof,
        "integration_points": region.n_points,
        "stiffness_nnz": int(A.nnz),
        "d_max": d_max,
        "weight": weight,
        "integration": integration,
        "neighbours_s": region.timings.get("neighbours", 0.0),
        "shape_functions_s": region.timings.get("shape_functions", 0.0) + region.timings.get("smoothing", 0.0),
        "region_total_s": t_region,
        "stiffness_s": t_stiff,
        "boundary_conditions_s": t_bc,
        "setup_peak_memory_mb": peak_mb(),
        "solve_s": {},
    }
    reference = None
    for name in backends:
        if name not in available_backends():
            continue
        t = time.perf_counter()
        x = factorize(A, name, symmetric=region.symmetric).solve(F + Fd)
        out["solve_s"][name] = time.perf_counter() - t
        if reference is None:
            reference = x
            out["peak_memory_mb"] = peak_mb()
        else:
            out.setdefault("max_relative_difference", {})[name] = float(
                np.abs(x - reference).max() / np.abs(reference).max()
            )
    return out


def _child(queue, parent_pid, func, args, kwargs):
    from .studies.sweep.local import die_with_parent

    die_with_parent(parent_pid)  # a benchmark killed with kill -9 leaves no process behind
    try:
        queue.put(func(*args, **kwargs))
    except BaseException as err:  # reported in the parent
        queue.put({"error": f"{type(err).__name__}: {err}"})


#: How often the parent looks whether a benchmark's process is still alive (s).
CHILD_POLL_S = 0.5


def in_child(func, *args, **kwargs):
    """func(*args, **kwargs) in a fresh process (its peak memory its own); a failure in it comes
    back as {"error": message}, and so does a process that dies without an answer (killed, out
    of memory), rather than a parent waiting for it forever."""
    ctx = mp.get_context("spawn")
    queue = ctx.Queue()
    # daemon: an interrupted parent does not wait for the benchmark at its exit
    proc = ctx.Process(target=_child, args=(queue, os.getpid(), func, args, kwargs), daemon=True)
    proc.start()
    try:
        while True:
            try:
                return queue.get(timeout=CHILD_POLL_S)
            except queues.Empty:
                if not proc.is_alive():
                    break
        try:  # an answer sent just before the process ended
            return queue.get(timeout=CHILD_POLL_S)
        except queues.Empty:
            return {"error": _died(proc.exitcode)}
    finally:
        if proc.is_alive():
            proc.terminate()
        proc.join()


def _died(exitcode: int | None) -> str:
    if exitcode is not None and exitcode < 0:
        name = signal.Signals(-exitcode).name
        how = f"was killed by {name}" + (" (often: out of memory)" if name == "SIGKILL" else "")
    else:
        how = f"exited with status {exitcode}"
    return f"the benchmark's process {how} before it reported. Fix: benchmark fewer nodes, or check the free memory"


def run_isolated(nx: int, ny: int, **kwargs) -> dict:
    return in_child(bench_case, nx, ny, **kwargs)


def run_ladder(sizes=tuple(LADDER), **kwargs) -> list[dict]:
    return [run_isolated(*LADDER[n], **kwargs) if n in LADDER else run_isolated(*_grid_for(n), **kwargs) for n in sizes]


def _grid_for(n_nodes: int) -> tuple[int, int]:
    ny = max(2, int(round(np.sqrt(n_nodes / 2.0))))
    return max(2, int(round(n_nodes / ny))), ny


def bench_cutting(settings: dict | None = None, reference: bool = True) -> dict:
    """One cutting case: set-up and solution phases, solve equivalents, peak memory, and the forces
    next to those of the plain full-Newton reference path (refactorise every iteration)."""
    from .cutting.config import make_case
    from .cutting.model import build_model
    from .cutting.simulation import simulate

    case = make_case(**(settings or {}))
    t0 = time.perf_counter()
    model = build_model(case)
    t_setup = time.perf_counter() - t0
    result = simulate(model)
    wall = time.perf_counter() - t0
    peak = peak_mb()  # of set-up and solution, before the output below
    t_output = _output_seconds(result, wall)
    unit_s = _solve_equivalent_seconds(model)
    c = result.counters
    out = {
        "settings": settings or {},
        "nodes": model.region.n_nodes,
        "dofs": model.region.n_dof,
        "integration_points": model.region.n_points,
        "increments": c.increments,
        "newton_iterations": c.newton_iterations,
        "cutbacks": c.cutbacks,
        "factorizations": c.factorizations,
        "back_substitutions": c.back_substitutions,
        "failure_loops": c.failure_loops,
        "damage_updates": c.damage_updates,
        "setup_s": t_setup,
        "setup_phases_s": dict(model.timings),
        "solution_phases_s": dict(c.times),
        "wall_s": wall,
        "output_s": t_output,
        "wall_with_output_s": wall + t_output,
        "solve_equivalent_s": unit_s,
        "solve_equivalents": wall / unit_s,
        "peak_memory_mb": peak,
        "chip_complete": result.chip_complete,
        "cutting_force": result.cutting_force,
        "thrust_force": result.thrust_force,
        "peak_cutting_force": result.peak_cutting_force,
        "peak_thrust_force": result.peak_thrust_force,
    }
    if reference:
        out.update(_against_reference(model, result))
    return out


def _output_seconds(result, wall: float) -> float:
    """Time to write what `efgcut run` writes besides: summary, history, ParaView snapshots, figures."""
    from .io.results import write_run

    with tempfile.TemporaryDirectory(prefix="efgcut-bench-") as tmp:
        t = time.perf_counter()
        write_run(result, Path(tmp), wall, vtk=True, figures=True)
        return time.perf_counter() - t


def _solve_equivalent_seconds(model) -> float:
    """The unit of cost: one factorisation and solve of the case's own initial stiffness (median of 3)."""
    from .solver import factorize

    b = np.ones(model.region.n_dof)
    unit = []
    for _ in range(3):
        t = time.perf_counter()
        factorize(model.stiffness_intact, "auto", model.region.symmetric).solve(b)
        unit.append(time.perf_counter() - t)
    return float(np.median(unit))


def _against_reference(model, result) -> dict:
    """The plain full-Newton path of the same model: its cost and its forces beside the fast path's."""
    from .cutting.simulation import simulate

    t = time.perf_counter()
    ref = simulate(model, tangent="direct")
    return {
        "reference": {
            "wall_s": time.perf_counter() - t,
            "factorizations": ref.counters.factorizations,
            "cutting_force": ref.cutting_force,
            "thrust_force": ref.thrust_force,
            "chip_complete": ref.chip_complete,
        },
        "cutting_force_difference_pct": 100.0 * (result.cutting_force - ref.cutting_force) / ref.cutting_force,
        "thrust_force_difference_pct": (
            100.0 * (result.thrust_force - ref.thrust_force) / abs(ref.thrust_force) if ref.thrust_force else 0.0
        ),
    }


def run_cutting_isolated(settings: dict | None = None, reference: bool = True) -> dict:
    return in_child(bench_cutting, settings, reference)


def bench_sweep(study: str = "paper-forces", jobs: int = 2) -> dict:
    """A whole built-in sweep in a temporary folder: its wall time with `jobs` workers, the sum of
    the cases' own wall times, and the slowest cases."""
    from .studies import build_sweep, run_sweep

    sweep = build_sweep(study, {}, None)
    with tempfile.TemporaryDirectory(prefix="efgcut-bench-sweep-") as tmp:
        t = time.perf_counter()
        rows = run_sweep(Path(tmp) / "sweep", sweep, jobs=jobs)
        wall = time.perf_counter() - t
    done = [r for r in rows if r.get("status") == "done"]
    times = sorted(((float(r["wall_time_s"]), r["case_id"]) for r in done), reverse=True)
    return {
        "study": study,
        "jobs": jobs,
        "cases": len(rows),
        "done": len(done),
        "wall_s": wall,
        "sum_of_case_wall_s": sum(t for t, _ in times),
        "slowest_cases": [{"case_id": cid, "wall_s": w} for w, cid in times[:5]],
    }


def stub_case(template: str, settings: dict, folder: str, vtk: bool = False, owner: str | None = None) -> dict:
    """A stand-in for a sweep's `run_one` in `bench_results_store`: the case's folder claimed as a
    real case's, and the summary.json of a real run (template) written into it, with the events
    log's lines, in a few milliseconds instead of seconds."""
    from .cutting.results import csv_values
    from .io.atomic import write_json_atomic
    from .runner import claimed_folder
    from .studies.sweep.run import still_wanted
    from .studies.sweep.store import event

    path = Path(folder)
    out = path.parent.parent
    data = json.loads(Path(template).read_text(encoding="utf-8"))
    with claimed_folder(path, still_wanted(out, owner)) as owned:
        event(out, f"start {path.name}")
        write_json_atomic(owned.record("summary.json"), data)
        event(out, f"done {path.name}")
    return {"case_id": path.name, "status": "done", **csv_values(data)}


def bench_results_store(n_cases: int = 5000, jobs: int = 2) -> dict:
    """A sweep of n_cases stub cases (`stub_case`) in a temporary folder: its wall time, the time it
    spent maintaining results.csv (rebuilt at the start, a row appended per case, written whole at
    the end) and that share; and, for scale, one rebuild of the finished table from every case's
    summary, which the store did after every case before."""
    from .cutting.config import make_case
    from .runner import run_case
    from .studies import build_sweep, run_sweep
    from .studies.sweep import write_results

    rakes = [f"{r}" for r in range(-20, 30)]  # 50 rake angles x n_cases / 50 friction coefficients
    n_friction = max(1, -(-n_cases // len(rakes)))
    frictions = [f"{0.9 * k / n_friction:.6f}" for k in range(n_friction)]
    sweep = build_sweep(None, {"rake": ",".join(rakes), "friction": ",".join(frictions)}, None)
    with tempfile.TemporaryDirectory(prefix="efgcut-bench-store-") as tmp:
        template = (
            run_case(
                make_case(nodes=300, max_advance_mm=0.01), Path(tmp) / "template", show_progress=False, vtk=False
            ).folder
            / "summary.json"
        )
        timings: dict = {}
        t = time.perf_counter()
        rows = run_sweep(
            Path(tmp) / "sweep", sweep, jobs=jobs, work=functools.partial(stub_case, str(template)), timings=timings
        )
        wall = time.perf_counter() - t
        t = time.perf_counter()
        write_results(Path(tmp) / "sweep")
        rebuild = time.perf_counter() - t
    return {
        "cases": len(rows),
        "done": sum(r["status"] == "done" for r in rows),
        "jobs": jobs,
        "wall_s": wall,
        "results_csv_s": timings["results_csv_s"],
        "results_csv_share_pct": 100.0 * timings["results_csv_s"] / wall,
        "one_rebuild_s": rebuild,
    }
