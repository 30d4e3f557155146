"""Options derived from the case settings, and the checks of paths and options that every
command makes before any work."""

from __future__ import annotations

import functools
import inspect
import os
from pathlib import Path
from typing import Literal, Optional, get_origin

import typer
from rich.markup import escape

from ..cutting.config import OPTION_NAMES, CuttingCase, allowed_range, choices
from ..errors import EfgcutError, FolderError
from ..io.atomic import write_target
from ..io.folder import check_folder_path

# --- options of the case settings, derived from CuttingCase ---------------------------------


def setting_help(name: str, as_list: bool = False) -> str:
    field = CuttingCase.model_fields[name]
    unit = (field.json_schema_extra or {}).get("unit", "-")
    rng = allowed_range(name)
    allowed_values = choices(name)
    allowed = " or ".join(allowed_values) if allowed_values else rng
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
    check_folder_path(Path(text), option)
    return Path(text)


def writable_file(path: Path | None, option: str) -> None:
    """A file that a command writes at its end: checked at its start, not after the work."""
    if path is None:
        return
    if str(path).strip() == "" or path.is_dir():
        raise FolderError(f"{option} {path}: is a folder or empty. Fix: name a file, e.g. {option} out.json")
    write_target(path, option)  # a FIFO, a device, a stream or a link loop: refused before the work
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise FolderError(f"{option} {path}: the folder {parent} does not exist. Fix: create it or name another file")
    if not os.access(parent, os.W_OK | os.X_OK) or (path.exists() and not os.access(path, os.W_OK)):
        raise FolderError(f"{option} {path}: cannot be written. Fix: name a file in a folder you can write to")


def key_value(item: str, form: str) -> tuple[str, str]:
    if "=" not in item:
        raise EfgcutError(f"option --set {item!r}: expected {form}. Fix: e.g. --set max_advance_mm=0.1")
    key, _, value = item.partition("=")
    return key.strip(), value


def int_list(text: str, option: str) -> list[int]:
    try:
        values = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise EfgcutError(f"option {option}: {text!r} is not a comma-separated list of whole numbers") from None
    if not values or min(values) < 10:
        raise EfgcutError(f"option {option}: give node counts of at least 10, e.g. 2016,9288")
    return values


def check_jobs(jobs: int | None, fix: str) -> None:
    from ..studies.sweep.local import check_jobs as check

    check(jobs, fix)
