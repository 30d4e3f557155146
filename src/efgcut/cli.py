"""Command-line interface: `efgcut run`, `sweep`, `report`, `verify`, `bench`, `settings`.

Every expected failure (bad input, an unusable folder, a singular moment matrix, a solver failure)
is an EfgcutError: the CLI prints its message and exits with status 2, without a traceback; an
interrupt (Ctrl-C) exits with 130 after saying what was kept. The options of the case settings and
their help come from the CuttingCase fields (one source: description, unit, range, default).
"""

from __future__ import annotations

import functools
import inspect
import json
import os
import sys
from pathlib import Path
from typing import Literal, Optional, get_origin

import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from ._version import __version__
from .cutting.config import OPTION_NAMES, CuttingCase, allowed_range
from .errors import EfgcutError, FolderError, Interrupted
from .io.atomic import write_json_atomic
from .studies.grid import STUDIES

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    help="efgcut: Element-Free Galerkin simulation of orthogonal cutting of fibre composites.",
)
# Messages and paths are user text: printed with markup off, so that "[sweep]" or a path with
# brackets is shown as given (rich would take them for style tags).
# soft_wrap: a long message or path stays one line (copyable, greppable) instead of being broken
console = Console(soft_wrap=True)
err_console = Console(stderr=True, soft_wrap=True)


def say(text: str) -> None:
    console.print(text, markup=False, highlight=False)


def _fmt(v) -> str:
    return f"{v:.2e}" if isinstance(v, float) else str(v)


# --- options of the case settings, derived from CuttingCase ---------------------------------


def setting_help(name: str, as_list: bool = False) -> str:
    field = CuttingCase.model_fields[name]
    unit = (field.json_schema_extra or {}).get("unit", "-")
    rng = allowed_range(name)
    choices = _literal_choices(name)
    allowed = " or ".join(choices) if choices else rng
    default = (
        "unset"
        if field.default is None
        else f"{field.default:g}"
        if isinstance(field.default, float)
        else field.default
    )
    text = field.description[0].upper() + field.description[1:]
    head = f"Comma-separated values of: {text}" if as_list else text
    # help is rendered as rich markup: a description's "[...]" must stay text
    return escape(f"{head}{'' if unit == '-' else ', ' + unit} ({allowed + '; ' if allowed else ''}default {default}).")


def _literal_choices(name: str) -> list[str]:
    annotation = CuttingCase.model_fields[name].annotation
    return [str(a) for a in annotation.__args__] if get_origin(annotation) is Literal else []


def _option_type(name: str, as_list: bool):
    annotation = CuttingCase.model_fields[name].annotation
    if as_list or get_origin(annotation) is Literal:
        return Optional[str]  # noqa: UP045 (typer reads typing.Optional; X | None is not understood by every version)
    return Optional[annotation]  # noqa: UP045


def with_case_options(as_list: bool):
    """Adds an option per OPTION_NAMES setting to a command that takes `case_options: dict`:
    {setting: value given} (values unparsed text for a sweep's lists)."""

    def decorate(func):
        signature = inspect.signature(func)
        own = [
            p.replace(kind=inspect.Parameter.KEYWORD_ONLY)
            for p in signature.parameters.values()
            if p.name != "case_options"
        ]
        added = [
            inspect.Parameter(
                f"opt_{name}",
                inspect.Parameter.KEYWORD_ONLY,
                annotation=_option_type(name, as_list),
                default=typer.Option(None, f"--{option}", help=setting_help(name, as_list)),
            )
            for name, option in OPTION_NAMES.items()
        ]

        @functools.wraps(func)
        def wrapper(**kwargs):
            given = {name: kwargs.pop(f"opt_{name}") for name in OPTION_NAMES}
            return func(case_options={k: v for k, v in given.items() if v is not None}, **kwargs)

        wrapper.__signature__ = signature.replace(parameters=added + own)
        return wrapper

    return decorate


# --- checks of paths and options, made before any work ----------------------------------------


def out_path(text: str | None, option: str = "--out") -> Path | None:
    if text is None:
        return None
    if not text.strip():
        raise FolderError(f"{option} is empty. Fix: name a folder, e.g. {option} results")
    return Path(text)


def writable_file(path: Path | None, option: str) -> None:
    """A file that a command writes at its end: checked at its start, not after the work."""
    if path is None:
        return
    if str(path).strip() == "" or path.is_dir():
        raise FolderError(f"{option} {path}: is a folder or empty. Fix: name a file, e.g. {option} out.json")
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise FolderError(f"{option} {path}: the folder {parent} does not exist. Fix: create it or name another file")
    if not os.access(parent, os.W_OK | os.X_OK) or (path.exists() and not os.access(path, os.W_OK)):
        raise FolderError(f"{option} {path}: cannot be written. Fix: name a file in a folder you can write to")


def sweep_folder_above(folder: Path) -> Path | None:
    from .studies.sweep import SWEEP_FILE

    for parent in (folder, *folder.resolve().parents):
        if (parent / SWEEP_FILE).is_file():
            return parent
    return None


# --- commands -------------------------------------------------------------------------------


@app.command()
def verify(
    json_file: Path | None = typer.Option(None, "--json", help="Also write the results to this JSON file."),
) -> None:
    """Run the verification suite of the EFG core against exact answers; exit 1 if any check fails."""
    from .verification import run_all

    writable_file(json_file, "--json")
    with console.status("running the verification suite ..."):
        result = run_all()
    table = Table(title="efgcut verify: EFG core against exact answers")
    table.add_column("check")
    table.add_column("result")
    table.add_column("measured")
    for c in result["checks"]:
        shown = {k: v for k, v in c.items() if k not in ("name", "passed", "required", "tolerance")}
        measured = ", ".join(f"{k}={_fmt(v)}" for k, v in list(shown.items())[:4])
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


@app.command()
def bench(
    json_file: Path | None = typer.Option(None, "--json", help="Also write the figures to this JSON file."),
    ladder: bool = typer.Option(False, "--ladder", help="Cutting cases at --nodes instead of the default case only."),
    core: bool = typer.Option(False, "--core", help="Benchmark the EFG core (plate problem) at --nodes instead."),
    sweep: str | None = typer.Option(None, "--sweep", help="Time a whole built-in sweep instead, e.g. paper-forces."),
    jobs: int = typer.Option(2, "--jobs", help="Worker processes of --sweep (at least 1)."),
    nodes: str = typer.Option("2016,9288,39903", help="Comma-separated node counts for --ladder and --core."),
    fibre_angle: float = typer.Option(45.0, "--fibre-angle", help=setting_help("fibre_angle_deg")),
    reference: bool = typer.Option(True, "--reference/--no-reference", help="Also run the plain full-Newton path."),
    dmax: float = typer.Option(2.0, "--dmax", help="d_max of the core benchmark."),
    weight: str = typer.Option("cubic", help="Weight function of the core benchmark."),
    integration: str = typer.Option("consistent", help="Integration rule of the core benchmark."),
    backends: str = typer.Option("pardiso,superlu", help="Solvers timed by the core benchmark."),
) -> None:
    """Time the default cutting case phase by phase (or a node ladder, or the EFG core) with peak memory."""
    from .bench import check_backends, run_cutting_isolated, run_ladder

    writable_file(json_file, "--json")
    sizes = _int_list(nodes, "--nodes")
    if jobs < 1:
        raise EfgcutError(f"option --jobs {jobs}: need at least 1 worker. Fix: use e.g. --jobs 2")
    names = check_backends(backends) if core else ()
    rows = []
    if sweep:
        from .bench import bench_sweep

        with console.status(f"running the {escape(sweep)} sweep with {jobs} workers ..."):
            r = bench_sweep(sweep, jobs)
        rows.append(r)
        slow = ", ".join(f"{c['case_id']} {c['wall_s']:.1f} s" for c in r["slowest_cases"])
        say(
            f"sweep {r['study']}: {r['done']} of {r['cases']} cases done in {r['wall_s']:.1f} s wall with "
            f"{r['jobs']} workers (sum of the cases' own wall times {r['sum_of_case_wall_s']:.1f} s); slowest: {slow}"
        )
    elif core:
        for n in sizes:
            with console.status(f"benchmarking the core at about {n} nodes ..."):
                r = run_ladder((n,), d_max=dmax, weight=weight, integration=integration, backends=names)[0]
            if "error" in r:
                raise EfgcutError(r["error"])
            rows.append(r)
            solves = ", ".join(f"{k} {v:.3f} s" for k, v in r["solve_s"].items())
            say(
                f"{r['nodes']:>6} nodes {r['dofs']:>6} dofs | neighbours {r['neighbours_s']:.3f} s | "
                f"shape functions {r['shape_functions_s']:.3f} s | region {r['region_total_s']:.3f} s | "
                f"stiffness {r['stiffness_s']:.3f} s | BCs {r['boundary_conditions_s']:.3f} s | "
                f"factor+solve: {solves} | peak {r.get('peak_memory_mb', 0):.0f} MB"
            )
    else:
        from .cutting.config import make_case

        cases = (
            [{"nodes": n, "fibre_angle_deg": fibre_angle} for n in sizes]
            if ladder
            else [{"fibre_angle_deg": fibre_angle}]
        )
        for settings in cases:
            make_case(**settings)  # refused here, with its message, rather than in the child process
            with console.status(f"benchmarking the cutting case {escape(str(settings))} ..."):
                r = run_cutting_isolated(settings, reference)
            if "error" in r:
                raise EfgcutError(r["error"])
            rows.append(r)
            _print_cutting_bench(r)
    if json_file:
        write_json_atomic(json_file, {"efgcut_version": __version__, "cases": rows})
        say(f"wrote {json_file}")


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


@app.command()
@with_case_options(as_list=False)
def run(
    case_options: dict,
    set_: list[str] | None = typer.Option(
        None,
        "--set",
        help="Any setting as KEY=VALUE (repeatable; a table setting as KEY=V1,V2,...). See `efgcut settings`.",
    ),
    config: Path | None = typer.Option(None, "--config", help="TOML file with any settings (see docs/settings.md)."),
    out: str | None = typer.Option(None, "--out", help="Output folder (default a new folder under ./runs)."),
    vtk: bool = typer.Option(True, "--vtk/--no-vtk", help="Write the ParaView collection."),
    quiet: bool = typer.Option(False, "--quiet", help="No progress bar."),
) -> None:
    """Simulate orthogonal cutting until the first chip is complete (or --chips / --cut-length
    consecutive chips); print Fc and Ft."""
    from .cutting.config import load_config, make_case
    from .runner import check_run_folder, default_run_folder, run_case
    from .studies.grid import parse_setting

    folder = out_path(out)
    settings = load_config(config) if config else {}
    for item in set_ or []:
        key, value = _key_value(item, "KEY=VALUE")
        key, parsed = parse_setting(key, value)
        settings[key] = parsed
    settings.update(case_options)
    case = make_case(**settings)
    folder = folder or default_run_folder(case)
    sweep_root = sweep_folder_above(folder)
    if sweep_root is not None:
        raise FolderError(
            f"--out {folder}: is inside the sweep folder {sweep_root}, whose case folders the sweep "
            "manages. Fix: name a folder outside it"
        )
    check_run_folder(folder)
    result, data = run_case(case, folder, show_progress=not quiet, vtk=vtk)
    state = "chip complete" if result.chip_complete else "NO chip by max_advance_mm"
    if case.multi_chip:
        state = f"{len(result.chips)} chip(s), cut ended by {STOP_REASONS[result.stop_reason]}"
    console.print(
        f"[bold]{state}[/] at tool advance {result.final.advance * 1000:.2f} µm, "
        f"{data['n_nodes']} nodes, {data['n_increments']} increments, {data['wall_time_s']:.1f} s"
    )
    label = "first chip: " if case.multi_chip and result.chip_complete else ""
    console.print(
        f"{label}cutting force Fc = [bold]{result.cutting_force:.2f}[/] N/mm   "
        f"thrust force Ft = [bold]{result.thrust_force:.2f}[/] N/mm"
        f"   (peaks {result.peak_cutting_force:.2f} / {result.peak_thrust_force:.2f})"
    )
    if result.stop_message:
        console.print(f"[yellow]the cut ended early:[/] {result.stop_message}")
    if result.steady:
        s = result.steady
        console.print(
            f"after the first chip ({s['from_mm'] * 1000:.1f}-{s['to_mm'] * 1000:.1f} µm): mean Fc = "
            f"[bold]{s['mean_cutting_force']:.2f}[/] N/mm, mean Ft = [bold]{s['mean_thrust_force']:.2f}[/] N/mm "
            f"(RMS {s['rms_cutting_force']:.2f} / {s['rms_thrust_force']:.2f})"
        )
    deep = data["subsurface_damage_depth_mm"]["any"]
    if deep["max_mm"] > 0:
        console.print(
            f"damage below the machined surface: {deep['max_mm'] * 1000:.0f} µm deep at most, "
            f"{deep['mean_mm'] * 1000:.0f} µm on average"
        )
    say(f"results in {folder}")


#: How a cut ended (SimulationResult.stop_reason), in words.
STOP_REASONS = {
    "chips": "the chips asked for",
    "max_advance": "a chip not completing within max_advance_mm",
    "cut_length": "cut_length_mm",
    "fine_zone": "the end of the fine zone (raise fine_ahead_mm to cut further)",
    "no_convergence": "an increment that did not converge (see run.log)",
}


@app.command()
@with_case_options(as_list=True)
def sweep(
    case_options: dict,
    set_: list[str] | None = typer.Option(None, "--set", help="Any other setting as KEY=V1,V2 (repeatable)."),
    study: str | None = typer.Option(None, "--study", help=f"A built-in study: {', '.join(STUDIES)}."),
    config: Path | None = typer.Option(
        None, "--config", help="TOML: base settings ([case] or flat) and a [sweep] table of lists."
    ),
    out: str | None = typer.Option(
        None, "--out", help="Results folder (default ./sweeps/<study>-<hash>; the same command resumes)."
    ),
    jobs: int | None = typer.Option(None, "--jobs", help="Local worker processes (default: the number of cores)."),
    scheduler: str | None = typer.Option(None, "--scheduler", help="Run on a Dask cluster, e.g. tcp://HOST:8786."),
    max_cases: int = typer.Option(
        10_000, "--max-cases", help="Refuse a sweep of more cases than this (default 10000)."
    ),
    vtk: bool = typer.Option(False, "--vtk/--no-vtk", help="Write each case's ParaView collection (off: saves disk)."),
    retry_failed: bool = typer.Option(False, "--retry-failed", help="Run failed cases again."),
) -> None:
    """Run many cases (full factorial over the given lists), in parallel, resumably."""
    import hashlib

    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    from .studies import build_sweep, run_sweep
    from .studies.sweep import check_scheduler_address

    folder = out_path(out)
    axes_text = dict(case_options)
    for item in set_ or []:
        key, values = _key_value(item, "KEY=V1,V2")
        axes_text[key] = values
    if jobs is not None and jobs < 1:
        raise EfgcutError(f"option --jobs {jobs}: need at least 1 worker. Fix: use e.g. --jobs 2, or leave it out")
    if max_cases < 1:
        raise EfgcutError(f"option --max-cases {max_cases}: must be at least 1")
    if scheduler is not None:
        check_scheduler_address(scheduler)
    definition = build_sweep(study, axes_text, config, max_cases=max_cases)
    if folder is None:
        digest = hashlib.sha1(json.dumps(definition.definition(), sort_keys=True).encode()).hexdigest()[:8]
        folder = Path("sweeps") / f"{study or 'sweep'}-{digest}"
    columns = [
        TextColumn("[bold]sweep"),
        BarColumn(),
        TextColumn("{task.fields[counts]}", markup=False),
        TimeElapsedColumn(),
        TextColumn("ETA"),
        TimeRemainingColumn(),
    ]
    with Progress(*columns) as bar:
        task = bar.add_task("sweep", total=None, counts="starting ...")

        def show(c):
            bar.update(
                task,
                total=c["total"] - c["skipped"],
                completed=c["done"] + c["failed"] - c["skipped"],
                counts=f"{c['done']}/{c['total']} done, {c['running']} running, {c['failed']} failed",
            )

        rows = run_sweep(
            folder,
            definition,
            jobs=jobs,
            scheduler=scheduler,
            vtk=vtk,
            retry_failed=retry_failed,
            on_progress=show,
        )
    n_done = sum(r["status"] == "done" for r in rows)
    n_failed = sum(r["status"] == "failed" for r in rows)
    say(f"{n_done} of {len(rows)} cases done, {n_failed} failed; results in {folder / 'results.csv'}")
    for r in rows:
        if r["status"] == "failed":
            console.print("  [red]failed[/] ", end="")
            say(f"{r['case_id']}: {r['error']}")
    if rows and n_failed == len(rows):
        err_console.print("[bold red]efgcut: error:[/] ", end="")
        err_console.print(
            "every case of the sweep failed (see the messages above). Fix the settings they name; "
            "--retry-failed runs them again",
            markup=False,
            highlight=False,
        )
        raise typer.Exit(1)


@app.command()
def report(folder: Path = typer.Argument(..., help="A sweep's results folder.")) -> None:
    """Figures, a Markdown report and a self-contained HTML page from a sweep folder."""
    from .studies import build_report
    from .studies.sweep import check_results_file

    note = check_results_file(folder)
    if note:
        say(note)
    out = build_report(folder)
    say(f"wrote {len(out['figures'])} figure(s), report.md and report.html in {out['folder']}")
    for rake, lines in out["tables"]:
        t = Table(title=f"rake {rake:g} deg (N/mm)")
        for h in ("theta", "case", "peak Fc", "peak Ft", "Fc at chip", "Ft at chip", "paper's Fc", "diff %"):
            t.add_column(h, justify="right")
        for line in lines:
            t.add_row(*(escape(str(x)) for x in line))
        console.print(t)


@app.command()
def settings(
    markdown: bool = typer.Option(False, "--markdown", help="Print the reference as Markdown (docs/settings.md)."),
    write: Path | None = typer.Option(None, "--write", help="Write the Markdown reference to this file."),
) -> None:
    """Every setting of a case: name, unit, default, allowed range and meaning."""
    from .settings_doc import markdown as render
    from .settings_doc import rows

    if write is not None:
        writable_file(write, "--write")
        from .io.atomic import write_text_atomic

        write_text_atomic(write, render())
        say(f"wrote {write}")
        return
    if markdown:
        sys.stdout.write(render())
        return
    t = Table(title="efgcut settings (TOML keys; --set KEY=VALUE)")
    for col in ("setting", "option", "unit", "default", "allowed", "meaning"):
        t.add_column(col)
    for row in rows():
        t.add_row(*(escape(str(x).replace("`", "")) for x in row))
    console.print(t)


@app.command()
def version() -> None:
    """Print the efgcut version."""
    say(__version__)


def _key_value(item: str, form: str) -> tuple[str, str]:
    if "=" not in item:
        raise EfgcutError(f"option --set {item!r}: expected {form}. Fix: e.g. --set max_advance_mm=0.1")
    key, _, value = item.partition("=")
    return key.strip(), value


def _int_list(text: str, option: str) -> list[int]:
    try:
        values = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise EfgcutError(f"option {option}: {text!r} is not a comma-separated list of whole numbers") from None
    if not values or min(values) < 10:
        raise EfgcutError(f"option {option}: give node counts of at least 10, e.g. 2016,9288")
    return values


def _error(text: str) -> None:
    err_console.print("[bold red]efgcut: error:[/] ", end="")
    err_console.print(text, markup=False, highlight=False)


def _interrupt(signum, frame):
    raise Interrupted()


def main() -> None:
    import signal

    previous = signal.signal(signal.SIGINT, _interrupt)
    try:
        app()
    except EfgcutError as err:
        _error(str(err))
        sys.exit(2)
    except (Interrupted, KeyboardInterrupt):
        _error(
            "interrupted. A run removes its unfinished folder; a sweep keeps its finished cases "
            "(repeat the same command to resume)"
        )
        sys.exit(130)
    except MemoryError:
        _error(
            "out of memory. Fix: use fewer nodes or a lower quadrature_order, or lower max_memory_mb so that "
            "such a case is refused before it starts"
        )
        sys.exit(2)
    except OSError as err:
        # a disk or permission problem met while writing results: name the path, not a traceback
        where = f" {err.filename}" if err.filename else ""
        _error(
            f"cannot use{where}: {err.strerror or err}. Fix: check the path, its permissions and the free disk space"
        )
        sys.exit(2)
    finally:
        signal.signal(signal.SIGINT, previous)


if __name__ == "__main__":
    main()
