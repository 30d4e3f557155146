"""`efgcut run`: one cutting case from its settings to its folder."""

from __future__ import annotations

from pathlib import Path

import typer

from .options import key_value, out_path, with_case_options
from .output import console, say


def describe_stop(reason) -> str:
    """A stop reason (a `StopReason` or its value) in words."""
    from ..cutting.simulation import StopReason

    return StopReason(reason).describe()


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
    animate: bool = typer.Option(
        False, "--animate", help="Also write a film of the cut (film.gif; film.mp4 where ffmpeg is installed)."
    ),
) -> None:
    """Simulate orthogonal cutting until the first chip is complete (or --chips / --cut-length
    consecutive chips); print Fc and Ft."""
    from ..cutting.config import make_case
    from ..runner import check_own_run_folder, default_run_folder, run_case

    folder = out_path(out)
    settings, notes = run_settings(config, set_ or [], case_options)
    case = make_case(**settings)
    for note in notes:
        say(note)
    given = folder is not None
    folder = folder or default_run_folder(case)
    check_own_run_folder(folder)
    result, data, folder = run_case(case, folder, show_progress=not quiet, vtk=vtk, unique=not given, animate=animate)
    _print_result(case, result, data)
    if animate:
        from ..io.film import writers

        say(f"film: {', '.join(str(folder / name) for name in writers())}")
    say(f"results in {folder}")


def animate(
    run_dir: Path = typer.Argument(..., help="The folder of a run made with `efgcut run --animate`."),
    fps: float = typer.Option(8.0, "--fps", min=0.1, max=100.0, help="Frames per second of the film."),
    every_um: float | None = typer.Option(
        None,
        "--every-um",
        min=0.001,
        help="One frame per this much tool advance (µm; the last state at or before each); "
        "default one frame per converged increment.",
    ),
) -> None:
    """Write the film of a finished run again from the frames it kept (frames.npz): the failure
    modes near the tool, the tool and each chip's removal, one frame per converged increment
    (or --every-um), as film.gif (and film.mp4 where ffmpeg is installed) in the run's folder."""
    from ..runner import animate_run

    paths, n = animate_run(run_dir, fps=fps, every_um=every_um)
    say(f"wrote {', '.join(str(p) for p in paths)} ({n} frames at {fps:g} per second)")


def run_settings(config: Path | None, set_: list[str], case_options: dict) -> tuple[dict, list[str]]:
    """The settings of a run and the notes on what the command line replaced: the --config file,
    then the command line (each --set and the named options), which overrides the file. On the
    command line, as in the file, each setting is given once (`one_place`)."""
    from ..cutting.config import OPTION_NAMES, load_config, one_place, parse_setting

    settings = load_config(config) if config else {}
    given = []
    for item in set_:
        key, value = key_value(item, "KEY=VALUE")
        given.append((*parse_setting(key, value), f"--set {item}"))
    given += [(name, value, f"--{OPTION_NAMES[name]} {value}") for name, value in case_options.items()]
    command_line = one_place(given)
    notes = [
        f"note: {how} (command line) replaces {key} = {settings[key]!r} of the config file {config}"
        for key, _, how in given
        if key in settings and settings[key] != command_line[key]
    ]
    return {**settings, **command_line}, notes


def _print_result(case, result, data: dict) -> None:
    state = (
        "chip complete" if result.chip_complete else f"NO chip: the cut ended by {describe_stop(result.stop_reason)}"
    )
    if case.multi_chip:
        state = f"{len(result.chips)} chip(s), cut ended by {describe_stop(result.stop_reason)}"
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
