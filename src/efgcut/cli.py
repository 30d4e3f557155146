"""Command-line interface: `efgcut run`, `efgcut verify`, `efgcut bench`.

Every expected failure (bad input, singular moment matrix, solver failure) is an EfgcutError: the
CLI prints its message and exits with status 2, without a traceback.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Optional

import typer
from rich.console import Console
from rich.table import Table

from . import __version__
from .errors import EfgcutError
from .io.atomic import write_json_atomic

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  help="efgcut: Element-Free Galerkin simulation of orthogonal cutting of fibre composites.")
console = Console()
err_console = Console(stderr=True)


def _fmt(v) -> str:
    return f"{v:.2e}" if isinstance(v, float) else str(v)


@app.command()
def verify(json_file: Optional[Path] = typer.Option(None, "--json", help="Also write the results to this JSON file.")) -> None:
    """Run the verification suite of the EFG core against exact answers; exit 1 if any check fails."""
    from .verification import run_all

    with console.status("running the verification suite ..."):
        result = run_all()
    table = Table(title="efgcut verify: EFG core against exact answers")
    table.add_column("check")
    table.add_column("result")
    table.add_column("measured")
    for c in result["checks"]:
        shown = {k: v for k, v in c.items() if k not in ("name", "passed", "required", "tolerance")}
        measured = ", ".join(f"{k}={_fmt(v)}" for k, v in list(shown.items())[:4])
        table.add_row(c["name"], "[green]pass[/]" if c["passed"] else "[red]FAIL[/]", measured)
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
    console.print(f"{len(result['checks']) - n_fail} passed, {n_fail} failed in {result['seconds']:.1f} s")
    if json_file:
        write_json_atomic(json_file, result)
        console.print(f"wrote {json_file}")
    raise typer.Exit(1 if n_fail else 0)


@app.command()
def bench(json_file: Optional[Path] = typer.Option(None, "--json", help="Also write the figures to this JSON file."),
          ladder: bool = typer.Option(False, "--ladder", help="Cutting cases at --nodes instead of the default case only."),
          core: bool = typer.Option(False, "--core", help="Benchmark the EFG core (plate problem) at --nodes instead."),
          sweep: Optional[str] = typer.Option(None, "--sweep", help="Time a whole built-in sweep instead, e.g. paper-forces."),
          jobs: int = typer.Option(2, "--jobs", help="Worker processes of --sweep."),
          nodes: str = typer.Option("2016,9288,39903", help="Comma-separated node counts for --ladder and --core."),
          fibre_angle: float = typer.Option(45.0, "--fibre-angle", help="Fibre angle of the cutting cases."),
          reference: bool = typer.Option(True, "--reference/--no-reference", help="Also run the plain full-Newton path."),
          dmax: float = typer.Option(2.0, "--dmax", help="d_max of the core benchmark."),
          weight: str = typer.Option("cubic", help="Weight function of the core benchmark."),
          integration: str = typer.Option("consistent", help="Integration rule of the core benchmark."),
          backends: str = typer.Option("pardiso,superlu", help="Solvers timed by the core benchmark.")) -> None:
    """Time the default cutting case phase by phase (or a node ladder, or the EFG core) with peak memory."""
    from .bench import run_cutting_isolated, run_ladder

    sizes = _int_list(nodes, "--nodes")
    rows = []
    if sweep:
        from .bench import bench_sweep

        with console.status(f"running the {sweep} sweep with {jobs} workers ..."):
            r = bench_sweep(sweep, jobs)
        rows.append(r)
        slow = ", ".join(f"{c['case_id']} {c['wall_s']:.1f} s" for c in r["slowest_cases"])
        console.print(f"sweep {r['study']}: {r['done']} of {r['cases']} cases done in {r['wall_s']:.1f} s wall with "
                      f"{r['jobs']} workers (sum of the cases' own wall times {r['sum_of_case_wall_s']:.1f} s); "
                      f"slowest: {slow}")
    elif core:
        for n in sizes:
            with console.status(f"benchmarking the core at about {n} nodes ..."):
                r = run_ladder((n,), d_max=dmax, weight=weight, integration=integration,
                               backends=tuple(b.strip() for b in backends.split(",") if b.strip()))[0]
            if "error" in r:
                raise EfgcutError(r["error"])
            rows.append(r)
            solves = ", ".join(f"{k} {v:.3f} s" for k, v in r["solve_s"].items())
            console.print(
                f"{r['nodes']:>6} nodes {r['dofs']:>6} dofs | neighbours {r['neighbours_s']:.3f} s | shape functions "
                f"{r['shape_functions_s']:.3f} s | region {r['region_total_s']:.3f} s | stiffness {r['stiffness_s']:.3f} s | "
                f"BCs {r['boundary_conditions_s']:.3f} s | factor+solve: {solves} | peak {r.get('peak_memory_mb', 0):.0f} MB")
    else:
        cases = [{"nodes": n, "fibre_angle_deg": fibre_angle} for n in sizes] if ladder else [{"fibre_angle_deg": fibre_angle}]
        for settings in cases:
            with console.status(f"benchmarking the cutting case {settings} ..."):
                r = run_cutting_isolated(settings, reference)
            if "error" in r:
                raise EfgcutError(r["error"])
            rows.append(r)
            _print_cutting_bench(r)
    if json_file:
        write_json_atomic(json_file, {"efgcut_version": __version__, "cases": rows})
        console.print(f"wrote {json_file}")


def _print_cutting_bench(r: dict) -> None:
    t = Table(title=f"cutting case {r['settings'] or 'default'}: {r['nodes']} nodes, {r['dofs']} DOFs")
    t.add_column("quantity")
    t.add_column("value", justify="right")
    rows = [("increments / Newton iterations / cutbacks", f"{r['increments']} / {r['newton_iterations']} / {r['cutbacks']}"),
            ("factorisations / back-substitutions / failure loops", f"{r['factorizations']} / {r['back_substitutions']} / {r['failure_loops']}"),
            ("failure loops absorbed as low-rank damage updates", f"{r['damage_updates']}"),
            ("set-up", f"{r['setup_s']:.2f} s")]
    rows += [(f"  set-up: {k}", f"{v:.3f} s") for k, v in r["setup_phases_s"].items()]
    rows += [(f"  solution: {k}", f"{v:.3f} s") for k, v in r["solution_phases_s"].items()]
    rows += [("wall time (set-up + solution)", f"{r['wall_s']:.2f} s"),
             ("output (summary, history, ParaView snapshots, figures)", f"{r['output_s']:.2f} s"),
             ("one factorisation + solve of the initial stiffness", f"{r['solve_equivalent_s']:.3f} s"),
             ("solve equivalents", f"{r['solve_equivalents']:.1f}"),
             ("peak memory", f"{r['peak_memory_mb']:.0f} MB"),
             ("Fc / Ft at chip (N/mm)", f"{r['cutting_force']:.3f} / {r['thrust_force']:.3f}")]
    if "reference" in r:
        ref = r["reference"]
        rows += [("reference path Fc / Ft (N/mm)", f"{ref['cutting_force']:.3f} / {ref['thrust_force']:.3f}"),
                 ("difference Fc / Ft", f"{r['cutting_force_difference_pct']:+.3f} % / {r['thrust_force_difference_pct']:+.3f} %"),
                 ("reference wall / factorisations", f"{ref['wall_s']:.1f} s / {ref['factorizations']}")]
    for row in rows:
        t.add_row(*row)
    console.print(t)


@app.command()
def run(
    rake: Optional[float] = typer.Option(None, "--rake", help="Rake angle, deg (-30 .. 45; default 5)."),
    fibre_angle: Optional[float] = typer.Option(None, "--fibre-angle", help="Fibre orientation theta, deg (0 .. 90; default 45)."),
    depth: Optional[float] = typer.Option(None, "--depth", help="Depth of cut, mm (default 0.2)."),
    clearance: Optional[float] = typer.Option(None, "--clearance", help="Clearance angle, deg (default 6)."),
    edge_radius: Optional[float] = typer.Option(None, "--edge-radius", help="Cutting-edge radius, mm (default 0 = sharp)."),
    friction: Optional[float] = typer.Option(None, "--friction", help="Coulomb friction coefficient (default 0.5)."),
    dmax: Optional[float] = typer.Option(None, "--dmax", help="Support size factor d_max (default 1.5)."),
    weight: Optional[str] = typer.Option(None, "--weight", help="MLS weight: cubic or quartic (default cubic)."),
    nodes: Optional[int] = typer.Option(None, "--nodes", help="Target node count (default 9288)."),
    config: Optional[Path] = typer.Option(None, "--config", help="TOML file with any settings (see docs/cutting.md)."),
    out: Optional[Path] = typer.Option(None, "--out", help="Output folder (default a new folder under ./runs)."),
    vtk: bool = typer.Option(True, "--vtk/--no-vtk", help="Write the ParaView collection."),
    quiet: bool = typer.Option(False, "--quiet", help="No progress bar."),
) -> None:
    """Simulate orthogonal cutting until the first chip is complete; print Fc and Ft."""
    from .cutting.config import load_config, make_case
    from .cutting.run import default_run_folder, run_case

    settings = load_config(config) if config else {}
    given = {"rake_deg": rake, "fibre_angle_deg": fibre_angle, "depth_mm": depth, "clearance_deg": clearance,
             "edge_radius_mm": edge_radius, "friction": friction, "d_max": dmax, "weight": weight, "nodes": nodes}
    settings.update({k: v for k, v in given.items() if v is not None})
    case = make_case(**settings)
    folder = out or default_run_folder(case)
    if (Path(folder) / "summary.json").exists():
        raise EfgcutError(f"--out {folder}: holds a finished run already; choose another folder or remove it")
    result, data = run_case(case, folder, show_progress=not quiet, vtk=vtk)
    state = "chip complete" if result.chip_complete else "NO chip by max_advance_mm"
    console.print(f"[bold]{state}[/] at tool advance {result.final.advance * 1000:.2f} µm, "
                  f"{data['n_nodes']} nodes, {data['n_increments']} increments, {data['wall_time_s']:.1f} s")
    console.print(f"cutting force Fc = [bold]{result.cutting_force:.2f}[/] N/mm   thrust force Ft = [bold]{result.thrust_force:.2f}[/] N/mm"
                  f"   (peaks {result.peak_cutting_force:.2f} / {result.peak_thrust_force:.2f})")
    console.print(f"results in {folder}")


@app.command()
def sweep(
    rake: Optional[str] = typer.Option(None, "--rake", help="Rake angles, e.g. 0,5,10."),
    fibre_angle: Optional[str] = typer.Option(None, "--fibre-angle", help="Fibre angles, e.g. 0,15,30,45,60,75,90."),
    dmax: Optional[str] = typer.Option(None, "--dmax", help="d_max values, e.g. 1,1.5,2."),
    weight: Optional[str] = typer.Option(None, "--weight", help="Weights, e.g. cubic,quartic."),
    nodes: Optional[str] = typer.Option(None, "--nodes", help="Node counts, e.g. 2000,9288."),
    depth: Optional[str] = typer.Option(None, "--depth", help="Depths of cut, mm."),
    friction: Optional[str] = typer.Option(None, "--friction", help="Friction coefficients."),
    edge_radius: Optional[str] = typer.Option(None, "--edge-radius", help="Edge radii, mm."),
    set_: Optional[list[str]] = typer.Option(None, "--set", help="Any other setting as KEY=V1,V2 (repeatable)."),
    study: Optional[str] = typer.Option(None, "--study", help="A built-in study: paper-forces, dmax-weight, node-density."),
    config: Optional[Path] = typer.Option(None, "--config", help="TOML: base settings ([case] or flat) and a [sweep] table of lists."),
    out: Optional[Path] = typer.Option(None, "--out", help="Results folder (default ./sweeps/<study>-<hash>; the same command resumes)."),
    jobs: Optional[int] = typer.Option(None, "--jobs", help="Worker processes on this machine (default: the number of cores)."),
    scheduler: Optional[str] = typer.Option(None, "--scheduler", help="Run on a Dask cluster, e.g. tcp://HOST:8786."),
    vtk: bool = typer.Option(False, "--vtk/--no-vtk", help="Write each case's ParaView collection (off: saves disk)."),
    retry_failed: bool = typer.Option(False, "--retry-failed", help="Run failed cases again."),
) -> None:
    """Run many cases (full factorial over the given lists), in parallel, resumably."""
    import hashlib

    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    from .studies import build_sweep, run_sweep

    lists = {"rake_deg": rake, "fibre_angle_deg": fibre_angle, "d_max": dmax, "weight": weight, "nodes": nodes,
             "depth_mm": depth, "friction": friction, "edge_radius_mm": edge_radius}
    axes_text = {k: v for k, v in lists.items() if v is not None}
    for item in set_ or []:
        if "=" not in item:
            raise EfgcutError(f"--set {item!r}: expected KEY=V1,V2")
        key, _, values = item.partition("=")
        axes_text[key.strip()] = values
    if jobs is not None and jobs < 1:
        raise EfgcutError(f"--jobs {jobs}: need at least 1 worker")
    definition = build_sweep(study, axes_text, config)
    if out is None:
        digest = hashlib.sha1(json.dumps(definition.definition(), sort_keys=True).encode()).hexdigest()[:8]
        out = Path("sweeps") / f"{study or 'sweep'}-{digest}"
    columns = [TextColumn("[bold]sweep"), BarColumn(), TextColumn("{task.fields[counts]}"), TimeElapsedColumn(),
               TextColumn("ETA"), TimeRemainingColumn()]
    with Progress(*columns) as bar:
        task = bar.add_task("sweep", total=None, counts="starting ...")

        def show(c):
            bar.update(task, total=c["total"] - c["skipped"], completed=c["done"] + c["failed"] - c["skipped"],
                       counts=f"{c['done']}/{c['total']} done, {c['running']} running, {c['failed']} failed")

        rows = run_sweep(out, definition, jobs=jobs, scheduler=scheduler, vtk=vtk, retry_failed=retry_failed, on_progress=show)
    n_done = sum(r["status"] == "done" for r in rows)
    n_failed = sum(r["status"] == "failed" for r in rows)
    console.print(f"{n_done} of {len(rows)} cases done, {n_failed} failed; results in {out / 'results.csv'}")
    if n_failed:
        for r in rows:
            if r["status"] == "failed":
                console.print(f"  [red]failed[/] {r['case_id']}: {r['error']}")


@app.command()
def report(folder: Path = typer.Argument(..., help="A sweep's results folder.")) -> None:
    """Figures, a Markdown report and a self-contained HTML page from a sweep folder."""
    from .studies import build_report

    out = build_report(folder)
    console.print(f"wrote {len(out['figures'])} figure(s), report.md and report.html in {out['folder']}")
    for rake, lines in out["tables"]:
        t = Table(title=f"rake {rake:g} deg (N/mm)")
        for h in ("theta", "case", "peak Fc", "peak Ft", "Fc at chip", "Ft at chip", "seed Fc", "diff %"):
            t.add_column(h, justify="right")
        for line in lines:
            t.add_row(*line)
        console.print(t)


@app.command()
def version() -> None:
    """Print the efgcut version."""
    console.print(__version__)


def _int_list(text: str, option: str) -> list[int]:
    try:
        values = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise EfgcutError(f"option {option}: {text!r} is not a comma-separated list of whole numbers") from None
    if not values or min(values) < 10:
        raise EfgcutError(f"option {option}: give node counts of at least 10, e.g. 2016,9288")
    return values


def main() -> None:
    try:
        app()
    except EfgcutError as err:
        err_console.print(f"[bold red]efgcut: error:[/] {err}")
        sys.exit(2)


if __name__ == "__main__":
    main()
