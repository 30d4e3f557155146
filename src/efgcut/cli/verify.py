"""`efgcut verify` (the EFG core against exact answers) and `efgcut bench` (timings and memory)."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.markup import escape
from rich.table import Table

from .._version import __version__
from ..errors import EfgcutError
from ..io.atomic import write_json_atomic
from .options import check_jobs, int_list, setting_help, writable_file
from .output import console, fmt, on_interrupt, say


def verify(
    json_file: Path | None = typer.Option(None, "--json", help="Also write the results to this JSON file."),
) -> None:
    """Run the verification suite of the EFG core against exact answers; exit 1 if any check fails."""
    from .. import verification

    writable_file(json_file, "--json")
    on_interrupt("Nothing was written: verify writes its --json file only when the whole suite has run")
    with console.status("running the verification suite ..."):
        result = verification.run_all()
    table = Table(title="efgcut verify: EFG core against exact answers")
    table.add_column("check")
    table.add_column("result")
    table.add_column("measured")
    for c in result["checks"]:
        shown = {k: v for k, v in c.items() if k not in ("name", "passed", "required", "tolerance")}
        measured = ", ".join(f"{k}={fmt(v)}" for k, v in list(shown.items())[:4])
        table.add_row(escape(c["name"]), "[green]pass[/]" if c["passed"] else "[red]FAIL[/]", escape(measured))
    console.print(table)
    for weight, study in result["cantilever"]["by_weight"].items():
        t = Table(title=f"Timoshenko cantilever, {weight} spline, d_max 2, consistent 2 x 2 integration")
        for col in ("nodes", "h", "rel. L2 error", "rel. energy error"):
            t.add_column(col, justify="right")
        for n, h, l2, en in zip(study["nodes"], study["h"], study["l2_error"], study["energy_error"]):
            t.add_row(str(n), f"{h:.4g}", f"{l2:.3e}", f"{en:.3e}")
        t.caption = f"rates: L2 {study['l2_rate']:.2f}, energy {study['energy_rate']:.2f}"
        console.print(t)
    n_fail = sum(not c["passed"] for c in result["checks"])
    say(f"{len(result['checks']) - n_fail} passed, {n_fail} failed in {result['seconds']:.1f} s")
    if json_file:
        write_json_atomic(json_file, result)
        say(f"wrote {json_file}")
    raise typer.Exit(1 if n_fail else 0)


def bench(
    json_file: Path | None = typer.Option(None, "--json", help="Also write the figures to this JSON file."),
    ladder: bool = typer.Option(False, "--ladder", help="Cutting cases at --nodes instead of the default case only."),
    core: bool = typer.Option(False, "--core", help="Benchmark the EFG core (plate problem) at --nodes instead."),
    sweep: str | None = typer.Option(None, "--sweep", help="Time a whole built-in sweep instead, e.g. paper-forces."),
    jobs: int = typer.Option(2, "--jobs", help="Worker processes of --sweep and --results-store (at least 1)."),
    results_store: int | None = typer.Option(
        None,
        "--results-store",
        help="Time the results store instead: a sweep of N stub cases (e.g. 5000) and its share spent on results.csv.",
    ),
    nodes: str = typer.Option("2016,9288,39903", help="Comma-separated node counts for --ladder and --core."),
    fibre_angle: float = typer.Option(45.0, "--fibre-angle", help=setting_help("fibre_angle_deg")),
    reference: bool = typer.Option(True, "--reference/--no-reference", help="Also run the plain full-Newton path."),
    dmax: float = typer.Option(2.0, "--dmax", help="d_max of the core benchmark."),
    weight: str = typer.Option("cubic", help="Weight function of the core benchmark."),
    integration: str = typer.Option("consistent", help="Integration rule of the core benchmark."),
    backends: str = typer.Option("pardiso,superlu", help="Solvers timed by the core benchmark."),
) -> None:
    """Time the default cutting case phase by phase (or a node ladder, or the EFG core) with peak memory."""
    from .. import bench as benchmarks

    writable_file(json_file, "--json")
    sizes = int_list(nodes, "--nodes")
    check_jobs(jobs, "use e.g. --jobs 2")
    names = benchmarks.check_backends(backends) if core else ()
    on_interrupt(
        "Nothing was written: bench writes its --json file only when every benchmark has run, "
        "and a benchmark's temporary files and process end with it"
    )
    if results_store is not None:
        rows = [_bench_results_store(results_store, jobs)]
    elif sweep:
        rows = [_bench_sweep(sweep, jobs)]
    elif core:
        core_settings = {"d_max": dmax, "weight": weight, "integration": integration, "backends": names}
        rows = [_bench_core(n, core_settings) for n in sizes]
    else:
        cases = (
            [{"nodes": n, "fibre_angle_deg": fibre_angle} for n in sizes]
            if ladder
            else [{"fibre_angle_deg": fibre_angle}]
        )
        rows = [_bench_cutting(settings, reference) for settings in cases]
    if json_file:
        write_json_atomic(json_file, {"efgcut_version": __version__, "cases": rows})
        say(f"wrote {json_file}")


def _bench_sweep(study: str, jobs: int) -> dict:
    from .. import bench as benchmarks

    with console.status(f"running the {escape(study)} sweep with {jobs} workers ..."):
        r = benchmarks.bench_sweep(study, jobs)
    slow = ", ".join(f"{c['case_id']} {c['wall_s']:.1f} s" for c in r["slowest_cases"])
    say(
        f"sweep {r['study']}: {r['done']} of {r['cases']} cases done in {r['wall_s']:.1f} s wall with "
        f"{r['jobs']} workers (sum of the cases' own wall times {r['sum_of_case_wall_s']:.1f} s); slowest: {slow}"
    )
    return r


def _bench_results_store(n_cases: int, jobs: int) -> dict:
    from .. import bench as benchmarks

    if not 1 <= n_cases <= 10_000:
        raise EfgcutError(f"option --results-store {n_cases}: give a number of cases from 1 to 10000, e.g. 5000")
    with console.status(f"running a sweep of {n_cases} stub cases with {jobs} workers ..."):
        r = benchmarks.bench_results_store(n_cases, jobs)
    say(
        f"results store: {r['done']} of {r['cases']} stub cases in {r['wall_s']:.1f} s wall with {r['jobs']} "
        f"workers, {r['results_csv_s']:.2f} s of it maintaining results.csv ({r['results_csv_share_pct']:.2f} %); "
        f"one rebuild of the finished table from every case's summary takes {r['one_rebuild_s']:.2f} s"
    )
    return r


def _bench_core(n: int, settings: dict) -> dict:
    from .. import bench as benchmarks

    with console.status(f"benchmarking the core at about {n} nodes ..."):
        r = benchmarks.run_ladder((n,), **settings)[0]
    if "error" in r:
        raise EfgcutError(r["error"])
    solves = ", ".join(f"{k} {v:.3f} s" for k, v in r["solve_s"].items())
    say(
        f"{r['nodes']:>6} nodes {r['dofs']:>6} dofs | neighbours {r['neighbours_s']:.3f} s | "
        f"shape functions {r['shape_functions_s']:.3f} s | region {r['region_total_s']:.3f} s | "
        f"stiffness {r['stiffness_s']:.3f} s | BCs {r['boundary_conditions_s']:.3f} s | "
        f"factor+solve: {solves} | peak {r.get('peak_memory_mb', 0):.0f} MB"
    )
    return r


def _bench_cutting(settings: dict, reference: bool) -> dict:
    from .. import bench as benchmarks
    from ..cutting.config import make_case
    from ..cutting.resources import check_resources

    # refused here, with its message, rather than in the child process
    check_resources(make_case(**settings))
    with console.status(f"benchmarking the cutting case {escape(str(settings))} ..."):
        r = benchmarks.run_cutting_isolated(settings, reference)
    if "error" in r:
        raise EfgcutError(r["error"])
    _print_cutting_bench(r)
    return r


def _print_cutting_bench(r: dict) -> None:
    t = Table(title=escape(f"cutting case {r['settings'] or 'default'}: {r['nodes']} nodes, {r['dofs']} DOFs"))
    t.add_column("quantity")
    t.add_column("value", justify="right")
    rows = [
        (
            "increments / Newton iterations / cutbacks",
            f"{r['increments']} / {r['newton_iterations']} / {r['cutbacks']}",
        ),
        (
            "factorisations / back-substitutions / failure loops",
            f"{r['factorizations']} / {r['back_substitutions']} / {r['failure_loops']}",
        ),
        ("failure loops absorbed as low-rank damage updates", f"{r['damage_updates']}"),
        ("set-up", f"{r['setup_s']:.2f} s"),
    ]
    rows += [(f"  set-up: {k}", f"{v:.3f} s") for k, v in r["setup_phases_s"].items()]
    rows += [(f"  solution: {k}", f"{v:.3f} s") for k, v in r["solution_phases_s"].items()]
    rows += [
        ("wall time (set-up + solution)", f"{r['wall_s']:.2f} s"),
        ("output (summary, history, ParaView snapshots, figures)", f"{r['output_s']:.2f} s"),
        ("one factorisation + solve of the initial stiffness", f"{r['solve_equivalent_s']:.3f} s"),
        ("solve equivalents", f"{r['solve_equivalents']:.1f}"),
        ("peak memory", f"{r['peak_memory_mb']:.0f} MB"),
        ("Fc / Ft at chip (N/mm)", f"{r['cutting_force']:.3f} / {r['thrust_force']:.3f}"),
    ]
    if "reference" in r:
        ref = r["reference"]
        rows += [
            ("reference path Fc / Ft (N/mm)", f"{ref['cutting_force']:.3f} / {ref['thrust_force']:.3f}"),
            (
                "difference Fc / Ft",
                f"{r['cutting_force_difference_pct']:+.3f} % / {r['thrust_force_difference_pct']:+.3f} %",
            ),
            ("reference wall / factorisations", f"{ref['wall_s']:.1f} s / {ref['factorizations']}"),
        ]
    for row in rows:
        t.add_row(*(escape(x) for x in row))
    console.print(t)
