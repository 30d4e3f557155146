"""Bad input and hostile conditions: every failure is a message naming the setting or path and the
fix, exit status 2 and no traceback; sweeps survive kill -9 and concurrent starts; nothing but
complete results is left behind (issue 12). Each test covers a class of failure over several
settings or paths, not one instance.
"""

import json
import math
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import get_origin

import pytest
from conftest import alive, cli, events, wait_for

import efgcut
from efgcut.cutting.config import CuttingCase, allowed_range, derived_table, make_case
from efgcut.cutting.model import build_model
from efgcut.cutting.resources import check_resources, estimate
from efgcut.errors import (
    EfgcutError,
    FolderError,
    ResourceError,
    SettingError,
    SingularMomentMatrixError,
    SolverError,
)
from efgcut.io.folder import OwnedFolder
from efgcut.studies import build_sweep, run_sweep
from efgcut.studies.grid import Sweep, case_id, parse_values
from efgcut.studies.sweep import LOCK_FILE, check_scheduler_address, connect

TINY = {"nodes": 300, "max_advance_mm": 0.01}
TINY_ARGS = ["--nodes", "300", "--set", "max_advance_mm=0.01"]
REPO = Path(__file__).resolve().parents[1]


def efgcut_args(*args):
    return [sys.executable, "-m", "efgcut.cli", *args]


def tiny_sweep(**axes) -> Sweep:
    sweep = build_sweep(None, axes, None)
    return Sweep(base={**TINY, **sweep.base}, axes=sweep.axes)


# --- numeric settings: one validation driven by the declared ranges ------------------------


def _float_fields():
    for name, field in CuttingCase.model_fields.items():
        annotation = field.annotation
        if get_origin(annotation) is tuple:
            size = len(field.default)
            yield (
                name,
                [
                    lambda bad, i=i, d=field.default: tuple(bad if j == i else v for j, v in enumerate(d))
                    for i in range(size)
                ],
            )
        elif "float" in str(annotation) or annotation is float:
            yield name, [lambda bad: bad]


@pytest.mark.parametrize("name, builders", list(_float_fields()), ids=[n for n, _ in _float_fields()])
def test_every_float_setting_and_table_item_refuses_nan_and_inf(name, builders):
    for build in builders:
        for bad in (math.nan, math.inf, -math.inf):
            with pytest.raises(SettingError) as info:
                make_case(**{name: build(bad)})
            assert info.value.setting == name and "finite" in str(info.value)


def _bounded_fields():
    for name, _field in CuttingCase.model_fields.items():
        if allowed_range(name):
            yield name


def _outside(bound_text: str, integer: bool):
    """Values just outside each side of an allowed range such as '-30 .. 45' or '> 0 and <= 100'."""
    values = []
    if " .. " in bound_text:
        lo, hi = (float(t.replace(",", "")) for t in bound_text.split(" .. "))
        step = 1 if integer else 1e-6 * max(1.0, abs(lo), abs(hi))
        return [lo - step, hi + step]
    for part in bound_text.split(" and "):
        op, value = part.split(" ")
        v = float(value.replace(",", ""))
        step = 1 if integer else 1e-6 * max(1.0, abs(v))
        values.append({">": v, ">=": v - step, "<": v, "<=": v + step}[op])
    return values


@pytest.mark.parametrize("name", list(_bounded_fields()))
def test_every_declared_range_is_enforced_with_a_message_naming_the_setting(name):
    field = CuttingCase.model_fields[name]
    integer = field.annotation is int
    table = get_origin(field.annotation) is tuple
    for value in _outside(allowed_range(name), integer):
        value = int(value) if integer else value
        given = tuple([value, *field.default[1:]]) if table else value
        with pytest.raises(SettingError) as info:
            make_case(**{name: given})
        message = str(info.value)
        assert info.value.setting == name and allowed_range(name) in message and "Fix:" in message


def test_a_new_field_with_a_declared_range_is_validated_without_more_code():
    from pydantic import Field, ValidationError

    class Extended(CuttingCase):
        fracture_energy_n_per_mm: float = Field(
            1.0, gt=0.0, le=100.0, json_schema_extra={"unit": "N/mm"}, description="fracture energy"
        )

    for bad in (math.nan, -1.0, 1e308):
        with pytest.raises(ValidationError):
            Extended(fracture_energy_n_per_mm=bad)
    assert Extended(fracture_energy_n_per_mm=2.0).fracture_energy_n_per_mm == 2.0


def test_every_setting_has_a_unit_a_meaning_and_numbers_a_declared_range():
    for name, field in CuttingCase.model_fields.items():
        assert field.description, name
        assert (field.json_schema_extra or {}).get("unit"), name
        numeric = field.annotation in (int, float) or "float" in str(field.annotation)
        if numeric:
            assert allowed_range(name), f"{name} declares no range"


@pytest.mark.parametrize(
    "args, setting",
    [
        (["--set", "fine_below_mm=-1"], "fine_below_mm"),
        (["--set", "max_failure_loops=-5"], "max_failure_loops"),
        (["--set", "XT=nan"], "XT"),
        (["--set", "degradation_shear=1,0.01,nan"], "degradation_shear"),
        (["--set", "normal_strength=59,87,128,380,598,999,inf"], "normal_strength"),
        (["--edge-radius", "nan"], "edge_radius_mm"),
        (["--set", "length_mm=inf"], "length_mm"),
        (["--set", "height_mm=1e308"], "height_mm"),
        (["--set", "quadrature_order=1000"], "quadrature_order"),
        (["--depth", "1e-308"], "depth_mm"),
    ],
)
def test_cli_refuses_bad_settings_naming_them_and_writes_nothing(capsys, tmp_path, args, setting):
    out = tmp_path / "run"
    code, _, err = cli(capsys, "run", *args, "--out", str(out), "--quiet")
    assert code == 2 and f"'{setting}'" in err and "Fix:" in err
    assert not out.exists()


@pytest.mark.parametrize("name", ["fine_ahead_mm", "fine_behind_mm", "fine_below_mm"])
@pytest.mark.parametrize("depth, nodes", [(0.05, 2000), (0.2, 9288), (1.0, 300)])
def test_a_fine_zone_shorter_than_the_finest_cell_is_blamed_on_itself(name, depth, nodes):
    with pytest.raises(SettingError) as info:
        make_case(**{name: 0.1 * depth, "depth_mm": depth, "nodes": nodes})
    assert info.value.setting == name and f"at least {0.2 * depth:g} mm" in str(info.value)


# --- sizes that cannot fit: estimated and refused before anything is built -----------------


@pytest.mark.parametrize(
    "settings, culprit",
    [
        ({"nodes": 5_000_000}, "nodes"),
        ({"depth_mm": 1e-6}, "depth_mm"),
        # the seed model: the default one refuses its failure length beyond this depth first (below);
        # an increment that resolves the chip at this depth (the default one is refused first)
        ({"depth_mm": 1e-3, "failure_model": "seed", "increment_mm": 5e-5}, "depth_mm"),
        ({"depth_mm": 1e-308}, "depth_mm"),
        ({"nodes": 400_000, "quadrature_order": 10}, "nodes"),
        ({"nodes": 300_000, "d_max": 5.0}, "nodes"),
        ({"nodes": 20_000, "max_memory_mb": 200}, "nodes"),
    ],
)
def test_cases_that_cannot_fit_are_refused_at_once_with_the_estimate_and_the_limit(settings, culprit):
    t0 = time.perf_counter()
    with pytest.raises(ResourceError) as info:
        check_resources(make_case(**settings))
    assert time.perf_counter() - t0 < 2.0
    message = str(info.value)
    assert info.value.setting == culprit
    assert "max_memory_mb" in message or "at most" in message


def test_a_depth_too_small_for_the_default_model_names_the_depth_in_the_fix():
    # 1e-3 mm meshes on some machine (check_resources decides) but not with a 0.05 mm failure length
    with pytest.raises(SettingError) as info:
        make_case(depth_mm=1e-3)
    assert info.value.setting == "failure_length_mm" and "a deeper cut" in str(info.value)


def test_the_resource_check_comes_before_anything_is_built_in_a_run_and_a_sweep(capsys, tmp_path, monkeypatch):
    import efgcut.cutting.geometry
    import efgcut.cutting.model

    for module in (efgcut.cutting.geometry, efgcut.cutting.model):
        monkeypatch.setattr(module, "build_workpiece", lambda *a, **k: pytest.fail("built"))
    out = tmp_path / "run"
    code, _, err = cli(capsys, "run", "--nodes", "5000000", "--out", str(out), "--quiet")
    assert code == 2 and "'nodes'" in err and "at most" in err and not out.exists()
    with pytest.raises(ResourceError, match="max_memory_mb"):
        build_sweep(None, {"nodes": "300,20000", "max_memory_mb": "200"}, None)


def test_constructing_a_case_reads_no_host_file_and_builds_no_cells(monkeypatch):
    """Validation is arithmetic on the settings (the finest cell a cloud will have counts grid
    lines): it reads nothing of the host and builds no cells, so a case is valid or not on every
    machine alike."""
    import builtins

    import efgcut.cutting.geometry

    def refuse(*args, **kwargs):
        raise AssertionError("constructing a case touched the host or built cells")

    for owner, name in [
        (builtins, "open"),
        (os, "open"),
        (os, "sysconf"),
        (Path, "read_text"),
        (Path, "open"),
        (efgcut.cutting.geometry, "build_workpiece"),
        (efgcut.cutting.geometry, "structured_cells"),
    ]:
        monkeypatch.setattr(owner, name, refuse)
    tiny_depth = {"depth_mm": 1e-3, "failure_model": "seed", "increment_mm": 5e-5}
    for settings in ({}, {"nodes": 5_000_000}, tiny_depth, {"fibre_angle_deg": 0}):
        # valid cases, some of which check_resources refuses on any machine
        case = make_case(**settings)
        assert CuttingCase(**settings) == case
        assert derived_table(case)


def test_the_limits_are_settings_and_not_part_of_a_case():
    big = {"nodes": 40_000}
    needed = estimate(make_case(**big))["memory_mb"]
    with pytest.raises(ResourceError, match=f"limit is {0.5 * needed:,.0f} MB"):
        check_resources(make_case(**big, max_memory_mb=0.5 * needed))
    check_resources(make_case(**big, max_memory_mb=2 * needed))
    with pytest.raises(ResourceError, match="max_hours"):
        check_resources(make_case(**big, max_hours=1e-6))
    assert case_id({**big, "max_memory_mb": 2 * needed}) == case_id(big)


def test_derived_values_are_resolved_in_one_place_with_their_rule():
    rows = {name: (value, why) for name, value, _, why in derived_table(make_case())}
    assert rows["tangential_ratio"][0] == 0.1 and rows["min_increment"][0] == 0.0005 / 1024
    assert rows["plane_spacing"] == (0.02, "depth_mm / 10")
    seed = make_case(failure_model="seed", chips=3, min_increment_mm=1e-5)
    assert seed.derived.tangential_ratio == seed.tangential_ratio == 1.0
    assert seed.multi_chip and seed.chips_wanted == 3 and seed.min_increment == 1e-5
    assert make_case(cut_length_mm=0.5).derived.chips_wanted == math.inf


def test_the_memory_estimate_follows_a_measured_run(tmp_path):
    # peak RSS of the child's own address space (VmHWM): ru_maxrss would include the parent's
    # (the pytest process) from before the exec
    if not Path("/proc/self/status").exists():
        pytest.skip("VmHWM is Linux's")
    code = (
        "import json; from efgcut.cutting.config import make_case; from efgcut.cutting.resources import estimate; "
        "from efgcut.cutting.model import build_model; from efgcut.cutting.simulation import simulate; "
        "c = make_case(nodes=1200, max_advance_mm=0.01); simulate(build_model(c)); "
        "hwm = [l for l in open('/proc/self/status') if l.startswith('VmHWM:')][0]; "
        "print(json.dumps([int(hwm.split()[1]) / 1024.0, estimate(c)['memory_mb']]))"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    measured, estimated = json.loads(res.stdout.strip().splitlines()[-1])
    assert 0.5 < estimated / measured < 2.0, (measured, estimated)


# --- paths and options that cannot work: refused before any work, nothing created ----------


def test_folders_and_files_that_cannot_be_used_are_refused_by_name(capsys, tmp_path, monkeypatch):
    import efgcut.verification

    monkeypatch.setattr(efgcut.verification, "run_all", lambda *a, **k: pytest.fail("the suite ran before the check"))
    a_file = tmp_path / "a-file"
    a_file.write_text("x")
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    cases = [
        (["run", "--out", str(a_file)], str(a_file)),
        (["run", "--out", str(a_file / "sub")], str(a_file)),
        (["run", "--out", str(other)], "notes.txt"),
        (["run", "--out", ""], "--out"),
        (["run", "--out", "/proc/efgcut-cannot-exist"], "/proc/efgcut-cannot-exist"),
        (["sweep", "--fibre-angle", "90", "--out", str(a_file)], str(a_file)),
        (["sweep", "--fibre-angle", "90", "--out", ""], "--out"),
        (["sweep", "--fibre-angle", "90", "--out", str(other)], str(other)),
        (["sweep", "--fibre-angle", "90", "--out", "/proc/efgcut-cannot-exist"], "/proc/efgcut-cannot-exist"),
        (["verify", "--json", str(tmp_path)], str(tmp_path)),
        (["verify", "--json", str(tmp_path / "missing" / "v.json")], "missing"),
        (["bench", "--json", str(tmp_path)], str(tmp_path)),
        (["settings", "--write", str(tmp_path / "missing" / "s.md")], "missing"),
        (["report", str(a_file)], str(a_file)),
    ]
    if os.geteuid() != 0:  # root writes anywhere; /proc above stands in for it then
        locked = tmp_path / "locked"
        locked.mkdir(mode=0o500)
        cases += [
            (["run", "--out", str(locked / "r")], str(locked)),
            (["sweep", "--out", str(locked / "s")], str(locked)),
        ]
    for args, named in cases:
        before = sorted(p.name for p in tmp_path.iterdir())
        code, _, err = cli(capsys, *args, *(["--quiet"] if args[0] == "run" else []))
        assert code == 2 and named in err and "Fix" in err, (args, err)
        assert sorted(p.name for p in tmp_path.iterdir()) == before, args
        assert [p.name for p in other.iterdir()] == ["notes.txt"], args


def test_options_out_of_range_are_refused_before_any_work(capsys, monkeypatch):
    import efgcut.bench

    for name in ("run_ladder", "run_cutting_isolated", "bench_sweep"):
        monkeypatch.setattr(efgcut.bench, name, lambda *a, **k: pytest.fail("benchmark ran"))
    for args, named in [
        (["bench", "--jobs", "0"], "--jobs"),
        (["bench", "--sweep", "paper-forces", "--jobs", "-3"], "--jobs"),
        (["bench", "--core", "--backends", "pardiso,superlu,foo"], "foo"),
        (["bench", "--core", "--backends", ","], "--backends"),
        (["bench", "--ladder", "--nodes", "5000000"], "at most"),
        (["sweep", "--fibre-angle", "90", "--jobs", "0"], "--jobs"),
        (["sweep", "--fibre-angle", "90", "--max-cases", "0"], "--max-cases"),
        (["run", "--set", "friction"], "--set"),
        (["run", "--set", "frictio=0.3"], "frictio"),
        (["run", "--set", "friction=0.1,0.2"], "friction"),
    ]:
        code, _, err = cli(capsys, *args)
        assert code == 2 and named in err, (args, err)


def test_run_refuses_a_folder_inside_a_sweep(capsys, tmp_path):
    from efgcut.studies.sweep import prepare_store, sweep_lock

    sweep_dir = tmp_path / "s"
    with sweep_lock(sweep_dir):
        prepare_store(sweep_dir, tiny_sweep(**{"fibre-angle": "90"}))
    for target in (sweep_dir, sweep_dir / "cases" / "new", sweep_dir / "elsewhere"):
        code, _, err = cli(capsys, "run", *TINY_ARGS, "--out", str(target), "--quiet")
        assert code == 2 and "inside the sweep folder" in err and str(sweep_dir) in err
    assert not (sweep_dir / "elsewhere").exists() and not (sweep_dir / "cases" / "new").exists()


def test_config_files_that_are_not_utf8_toml_are_named(capsys, tmp_path):
    latin = tmp_path / "latin.toml"
    latin.write_bytes("rake_deg = 5\n# d\xe9j\xe0\n".encode("latin-1"))
    binary = tmp_path / "binary.toml"
    binary.write_bytes(b"\xff\xfe\x00\x01")
    for path in (latin, binary, tmp_path):
        for command in (["run", "--quiet"], ["sweep"]):
            code, _, err = cli(capsys, *command, "--config", str(path), "--out", str(tmp_path / "o"))
            assert code == 2 and str(path) in err and "Fix" in err


# --- sweeps: crashes, concurrency, damaged files ---------------------------------------------


def _children(pid: int) -> list[int]:
    kids = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            kids.append(int(stat.parent.name))
    return kids


def test_kill_9_of_the_sweep_kills_its_workers_and_the_resume_runs_every_case_once(tmp_path):
    out = tmp_path / "k"
    args = efgcut_args("sweep", "--fibre-angle", "45,60,75,90", *TINY_ARGS, "--jobs", "2", "--out", str(out))
    proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)

    def running_and_one_done():
        ev = events(out)
        done = {c for e, c in ev if e == "done"}
        return bool(done) and any(e == "start" and c not in done for e, c in ev)

    assert wait_for(running_and_one_done, 120)
    workers = _children(proc.pid)
    assert workers
    os.kill(proc.pid, signal.SIGKILL)  # the main process alone, as `kill -9 PID` does
    proc.wait()
    assert wait_for(lambda: not any(map(alive, workers)), 10), "workers outlived their sweep"
    res = subprocess.run(args, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    done = [c for e, c in events(out) if e == "done"]
    assert len(done) == len(set(done)) == 4
    rows = (out / "results.csv").read_text().splitlines()
    assert len(rows) == 5 and all(",done," in r for r in rows[1:])
    assert not list(out.rglob(".*.tmp"))


def test_a_sweep_of_multi_chip_cases_resumes_as_a_single_chip_one(tmp_path):
    """Real tiny runs that ask for two chips (at 300 nodes and 0.01 mm the second may not
    complete: resuming does not depend on it): a case that was cut short (its folder without
    summary.json) runs again, a finished one is not recomputed, and the chip count is part of
    every case id and of the sweep's definition."""
    out = tmp_path / "m"
    sweep = tiny_sweep(**{"fibre-angle": "60,90", "chips": "2"})
    rows = run_sweep(out, sweep, jobs=1)
    assert [r["status"] for r in rows] == ["done", "done"] and {r["chips"] for r in rows} == {2}
    ids = [r["case_id"] for r in rows]
    assert ids == [case_id(s) for s in sweep.cases()]
    assert not set(ids) & {case_id({**s, "chips": None}) for s in sweep.cases()}
    kept, cut_short = (out / "cases" / cid / "summary.json" for cid in ids)
    stamp = kept.stat().st_mtime_ns
    cut_short.unlink()  # as a sweep killed while this case ran leaves it
    rows = run_sweep(out, sweep, jobs=1)
    assert [r["status"] for r in rows] == ["done", "done"] and cut_short.exists()
    assert kept.stat().st_mtime_ns == stamp
    started = [c for e, c in events(out) if e == "start"]
    assert sorted(started) == sorted([*ids, ids[1]])  # the cut-short case twice, the other once
    lines = (out / "results.csv").read_text().splitlines()
    assert len(lines) == 3 and all(",done," in line for line in lines[1:])
    with pytest.raises(FolderError, match="different sweep"):
        run_sweep(out, tiny_sweep(**{"fibre-angle": "60,90", "chips": "3"}), jobs=1)


def test_two_sweeps_on_one_folder_never_run_a_case_twice(tmp_path):
    out = tmp_path / "c"
    args = efgcut_args("sweep", "--fibre-angle", "60,75,90", *TINY_ARGS, "--jobs", "1", "--out", str(out))
    # started together: whichever takes the folder first runs, the other must refuse
    procs = [subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True) for _ in range(2)]
    results = sorted((p.wait(timeout=300), p.stderr.read(), p.pid) for p in procs)
    (ok, _, winner), (refused, message, _) = results
    assert ok == 0 and refused == 2, results
    assert "in use by a running sweep" in message and f"pid {winner}" in message and "Traceback" not in message
    done = [c for e, c in events(out) if e == "done"]
    assert len(done) == len(set(done)) == 3


def test_a_stale_lock_does_not_block_and_a_live_one_names_its_holder(tmp_path):
    import fcntl

    out = tmp_path / "s"
    out.mkdir()
    (out / LOCK_FILE).write_text("pid 999999, started long ago\n")  # left by a killed sweep: no flock held
    rows = run_sweep(out, tiny_sweep(**{"fibre-angle": "90"}), jobs=1)
    assert [r["status"] for r in rows] == ["done"]
    with open(out / LOCK_FILE, "r+") as fh:
        fh.write(f"pid {os.getpid()}, started now\n")
        fh.flush()
        fcntl.flock(fh, fcntl.LOCK_EX)
        # the sweep's own lock file descriptor is a separate open file: flock conflicts as with another process
        with pytest.raises(FolderError, match=f"pid {os.getpid()}"):
            run_sweep(out, tiny_sweep(**{"fibre-angle": "90"}), jobs=1)


@pytest.mark.parametrize(
    "content",
    [
        b"[]",
        b'{"definition": 1, "cases": []}',
        b'{"definition": {"axes": {}, "base": {}}, "cases": [1]}',
        b'{"definition": {"axes": {}, "base": {}}, "cases": [{"id": "../escape", "settings": {}}]}',
        b'{"definition": {"axes": [], "base": {}}, "cases": []}',
        b'{"trunc',
        b"\xff\xfe binary",
    ],
)
def test_a_sweep_file_of_the_wrong_shape_is_named(tmp_path, content):
    out = tmp_path / "w"
    out.mkdir()
    (out / "sweep.json").write_bytes(content)
    with pytest.raises(FolderError, match="sweep.json"):
        run_sweep(out, tiny_sweep(**{"fibre-angle": "90"}), jobs=1)
    assert not (out / "cases").exists()


def test_damaged_case_results_are_rerun_and_a_damaged_results_csv_is_rebuilt(capsys, tmp_path):
    out = tmp_path / "d"
    sweep = tiny_sweep(**{"fibre-angle": "90"})
    run_sweep(out, sweep, jobs=1)
    summary = next(out.glob("cases/*/summary.json"))
    summary.write_text(summary.read_text()[:40])  # torn after the fact
    rows = run_sweep(out, sweep, jobs=1)
    assert [r["status"] for r in rows] == ["done"]
    assert isinstance(json.loads(summary.read_text())["chip_complete"], bool)
    for damage in (
        "case_id,status\nx,done,1,2,3\n",
        "\xff garbage",
        'case_id,status,cutting_force\nx,done,"unclosed\n',
    ):
        (out / "results.csv").write_text(damage, encoding="latin-1" if "\xff" in damage else "utf-8")
        code, stdout, err = cli(capsys, "report", str(out))
        assert code == 0, err
        assert "rebuilt" in stdout and len((out / "results.csv").read_text().splitlines()) == 2
    (out / "sweep.json").unlink()
    (out / "results.csv").write_text("case_id,status\nx,done,1\n")
    code, _, err = cli(capsys, "report", str(out))
    assert code == 2 and "results.csv" in err and "Fix" in err


def test_a_sweep_whose_every_case_failed_exits_non_zero(capsys, tmp_path):
    code, stdout, err = cli(
        capsys,
        "sweep",
        "--fibre-angle",
        "45",
        "--nodes",
        "1200",
        "--set",
        "max_advance_mm=0.03",
        "--set",
        "max_newton_iterations=1",
        "--jobs",
        "1",
        "--out",
        str(tmp_path / "f"),
    )
    assert code == 1 and "every case of the sweep failed" in err and "max_newton_iterations" in stdout


# --- factorials: counted before they are enumerated ------------------------------------------


def test_a_huge_factorial_is_refused_at_once_with_its_count(tmp_path):
    axes = {
        "rake": ",".join(str(v) for v in range(10)),
        "fibre-angle": ",".join(str(v) for v in range(0, 90, 9)),
        "friction": ",".join(f"0.{v}" for v in range(10)),
        "nodes": ",".join(str(300 + v) for v in range(10)),
        "dmax": ",".join(f"1.{v}" for v in range(10)),
        "depth": ",".join(f"{(v + 1) / 100:g}" for v in range(10)),
    }
    t0 = time.perf_counter()
    with pytest.raises(EfgcutError, match="1,000,000 cases"):
        build_sweep(None, axes, None)
    cfg = tmp_path / "big.toml"
    cfg.write_text(
        "[sweep]\n"
        + "\n".join(
            f"{k.replace('-', '_')} = [{v}]"
            for k, v in {
                "rake_deg": axes["rake"],
                "friction": axes["friction"],
                "d_max": axes["dmax"],
                "depth_mm": axes["depth"],
                "fibre_angle_deg": axes["fibre-angle"],
            }.items()
        )
    )
    with pytest.raises(EfgcutError, match="100,000 cases.*--max-cases"):
        build_sweep(None, {}, cfg)
    assert time.perf_counter() - t0 < 2.0
    with pytest.raises(EfgcutError, match="12 cases"):
        build_sweep(None, {"rake": "0,5,10", "fibre-angle": "0,30,60,90"}, None, max_cases=10)
    assert len(build_sweep(None, {"rake": "0,5,10", "fibre-angle": "0,30,60,90"}, None, max_cases=12).cases()) == 12


def test_duplicate_values_and_spellings_run_a_case_once():
    assert parse_values("rake", "0,0,5,5.0") == [0.0, 5.0]
    assert parse_values("nodes", "300,300") == [300]
    sweep = Sweep(base=dict(TINY), axes={"rake_deg": [5, 5.0, 10], "fibre_angle_deg": [90, 90.0]})
    assert len(sweep.cases()) == 2
    assert len(build_sweep(None, {"weight": "cubic,cubic,quartic"}, None).axes["weight"]) == 2


# --- the Dask scheduler: bad addresses named, the timeout kept --------------------------------


@pytest.mark.parametrize(
    "address",
    [
        "localhost",
        "tcp://10.0.0.5",
        "http://localhost:8787",
        "https://h:443",
        "tcp://h:port",
        "tcp://h:70000",
        "udp://h:8786",
        "tcp://:8786",
    ],
)
def test_scheduler_addresses_that_cannot_work_are_named(capsys, tmp_path, address):
    with pytest.raises(EfgcutError, match="tcp://HOST:PORT"):
        check_scheduler_address(address)
    code, _, err = cli(capsys, "sweep", "--fibre-angle", "90", "--scheduler", address, "--out", str(tmp_path / "x"))
    assert code == 2 and address in err and not (tmp_path / "x").exists()


def _server(reply: bytes | None):
    """A local TCP server that accepts and then sends reply (None: stays silent)."""
    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))
    sock.listen(4)
    stop = threading.Event()

    def serve():
        sock.settimeout(0.2)
        held = []
        while not stop.is_set():
            try:
                conn, _ = sock.accept()
            except OSError:
                continue
            held.append(conn)
            if reply:
                conn.sendall(reply)
        for c in held:
            c.close()

    threading.Thread(target=serve, daemon=True).start()
    return sock, stop


@pytest.mark.parametrize(
    "reply", [None, b"HTTP/1.1 400 Bad Request\r\n\r\n", b"\xff" * 64, b"\x10\x00\x00\x00\x00\x00\x00\x00ab"]
)
def test_a_server_that_does_not_speak_dask_is_refused_within_the_timeout(reply):
    sock, stop = _server(reply)
    try:
        t0 = time.perf_counter()
        with pytest.raises(EfgcutError, match="within 1 s"):
            connect(f"tcp://127.0.0.1:{sock.getsockname()[1]}", timeout_s=1.0)
        assert time.perf_counter() - t0 < 3.0
    finally:
        stop.set()
        sock.close()


# --- messages: the right setting, readable, as given -----------------------------------------


def test_user_text_in_square_brackets_is_printed_as_given(capsys, tmp_path):
    for name in ("[sweep]", "[bold]x[/bold]", "a[1]"):
        code, _, err = cli(capsys, "run", "--config", str(tmp_path / name / "c.toml"))
        assert code == 2 and f"{name}/c.toml" in err
    out = tmp_path / "r[1] [red]"
    code, stdout, err = cli(
        capsys, "run", *TINY_ARGS, "--set", "friction=0.3", "--no-vtk", "--out", str(out), "--quiet"
    )
    assert code == 0, err
    assert f"results in {out}" in stdout
    summary = json.loads((out / "summary.json").read_text(), parse_constant=lambda c: pytest.fail(f"non-standard {c}"))
    assert summary["inputs"]["friction"] == 0.3 and summary["inputs"]["max_advance_mm"] == 0.01


def test_suggested_d_max_is_short_and_sensible():
    for growth in (1e300, math.inf, 1e6):
        message = str(SingularMomentMatrixError("A(x) singular at (1, 2)", (1.0, 2.0), 2, growth, d_max=1.5))
        assert "add nodes" in message and len(message) < 300
        assert not any(len(t) > 8 for t in message.replace(".", " ").replace(",", " ").split() if t.isdigit())
    assert "at least 1.85 " in str(SingularMomentMatrixError("x", (0, 0), 2, 1.2345, d_max=1.5))


def test_a_failed_factorisation_names_d_max(capsys, tmp_path, monkeypatch):
    import efgcut.runner as run_module

    def fails(*a, **k):
        raise SolverError("PARDISO could not factorise the tangent (error -4); it is not positive definite")

    monkeypatch.setattr(run_module, "simulate", fails)
    code, _, err = cli(capsys, "run", *TINY_ARGS, "--dmax", "0.7", "--out", str(tmp_path / "p"), "--quiet")
    assert code == 2 and "'d_max'" in err and "0.7" in err and "not positive definite" in err


# --- what a run leaves behind -----------------------------------------------------------------


def test_a_set_up_error_leaves_no_folder(capsys, tmp_path, monkeypatch):
    import efgcut.runner as run_module

    def fails(case):
        raise SettingError("d_max", "the supports do not cover the cloud", "raise d_max")

    monkeypatch.setattr(run_module, "build_model", fails)
    for target in (tmp_path / "new", tmp_path / "deeper" / "new"):
        code, _, err = cli(capsys, "run", *TINY_ARGS, "--out", str(target), "--quiet")
        assert code == 2 and "d_max" in err
        assert not target.exists() and not (tmp_path / "deeper").exists()


def test_a_rerun_clears_what_a_killed_run_left_and_no_temporary_goes_to_the_system(capsys, tmp_path, monkeypatch):
    import tempfile

    system_tmp = tmp_path / "system-tmp"
    system_tmp.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(system_tmp))
    out = tmp_path / "killed"
    out.mkdir()
    killed = OwnedFolder(out)  # what a killed run left: the files it recorded before writing them
    killed.record("vtk").mkdir()
    (out / "vtk" / "workpiece_0099.vtu").write_text("old")
    (out / "vtk" / ".points_0003.vtu.123.tmp").write_text("torn")
    (out / ".history.csv.abc.tmp").write_text("torn")
    killed.record("results.pvd").write_text("old")
    killed.record("run.log").write_text("# old log\n")
    code, _, err = cli(capsys, "run", *TINY_ARGS, "--out", str(out), "--quiet")
    assert code == 0, err
    assert not list(out.rglob("*.tmp")) and not (out / "vtk" / "workpiece_0099.vtu").exists()
    assert "old" not in (out / "run.log").read_text() and list((out / "vtk").glob("workpiece_*.vtu"))
    assert not list(system_tmp.iterdir())


def test_sigint_during_a_run_exits_130_with_a_message_and_leaves_nothing(tmp_path):
    out = tmp_path / "int"
    # fibres along the cut fail in a long shear cascade: a run that is still going when interrupted
    proc = subprocess.Popen(
        efgcut_args("run", "--nodes", "1200", "--fibre-angle", "0", "--out", str(out), "--quiet"),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    assert wait_for(lambda: (out / "run.log").exists(), 120, step=0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and "interrupted" in err and "Traceback" not in err
    assert not out.exists()


def test_sigint_during_a_sweep_stops_its_workers_and_keeps_a_resumable_store(tmp_path):
    out = tmp_path / "si"
    args = efgcut_args("sweep", "--fibre-angle", "60,75,90", *TINY_ARGS, "--jobs", "1", "--out", str(out))
    proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    assert wait_for(lambda: any(e == "start" for e, _ in events(out)), 120, step=0.02)
    workers = _children(proc.pid)
    proc.send_signal(signal.SIGINT)
    err = proc.communicate(timeout=60)[1]
    assert proc.returncode == 130 and "interrupted" in err and "resume" in err and "Traceback" not in err
    assert wait_for(lambda: not any(map(alive, workers)), 10)
    rows = (out / "results.csv").read_text().splitlines()  # kept, complete, resumable (resume: the kill -9 test)
    assert len(rows) == 4 and all(",pending," in r or ",done," in r for r in rows[1:])
    assert any(",pending," in r for r in rows[1:])


# --- JSON output, the settings reference, the CLI's options (issue 9) ---------------------------


def test_json_output_is_standard():
    from efgcut.io.atomic import write_json_atomic

    def strict(text):
        return json.loads(text, parse_constant=lambda c: pytest.fail(f"non-standard JSON constant {c}"))

    import tempfile

    import numpy as np

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "x.json"
        write_json_atomic(
            path, {"a": math.nan, "b": [1.0, np.float64(np.inf)], "c": np.array([1.0, np.nan]), "d": "nan"}
        )
        assert strict(path.read_text()) == {"a": None, "b": [1.0, None], "c": [1.0, None], "d": "nan"}


def test_the_settings_reference_is_up_to_date():
    from efgcut.settings_doc import markdown

    assert (REPO / "docs" / "settings.md").read_text() == markdown(), (
        "docs/settings.md is stale: run `efgcut settings --write docs/settings.md`"
    )
    text = markdown()
    for name in CuttingCase.model_fields:
        assert f"`{name}`" in text


def test_cli_options_and_their_help_come_from_the_settings(capsys):
    for command in ("run", "sweep"):
        code, stdout, _ = cli(capsys, command, "--help")
        assert code == 0
        flat = " ".join(stdout.replace("│", " ").split())
        for option, name in (("--rake", "rake_deg"), ("--nodes", "nodes"), ("--dmax", "d_max")):
            field = CuttingCase.model_fields[name]
            assert option in flat and f"default {field.default:g}" in flat
        assert allowed_range("rake_deg") in flat and "--set" in flat


def test_efgcut_settings_shows_the_derived_values_of_the_case_given(capsys, tmp_path):
    code, stdout, _ = cli(capsys, "settings", "--set", "failure_model=seed", "--set", "chips=3")
    flat = " ".join(stdout.replace("│", " ").split())
    assert code == 0 and "derived values of this case" in flat
    assert "tangential_ratio 1 - unset: 1 for the seed model" in flat and "chips_wanted 3" in flat
    code, stdout, _ = cli(capsys, "settings")
    assert code == 0 and "derived values of the default case" in stdout
    # a bad setting is refused before anything is printed
    code, stdout, err = cli(capsys, "settings", "--set", "nodes=-3")
    assert code == 2 and "nodes" in err and "efgcut settings" not in stdout


# --- a run owns its folder -------------------------------------------------------------------


def test_a_second_writer_of_a_run_folder_is_refused_naming_the_first(capsys, tmp_path):
    from efgcut.runner import owned_run_folder

    out = tmp_path / "busy"
    with owned_run_folder(out):
        code, _, err = cli(capsys, "run", *TINY_ARGS, "--out", str(out), "--quiet")
        assert code == 2 and "in use by another efgcut run" in err and f"pid {os.getpid()}" in err
        result = efgcut.simulate(**TINY)
        with pytest.raises(FolderError, match="in use by another efgcut run"):
            result.save(out)
    assert not (out / "summary.json").exists()
    # once the first has let go, the folder is free (and a finished run then refuses a third)
    code, _, err = cli(capsys, "run", *TINY_ARGS, "--out", str(out), "--quiet")
    assert code == 0, err
    with pytest.raises(FolderError, match="holds a finished run"):
        result.save(out)


@pytest.mark.parametrize("names", [("vtk/",), ("history.csv", "run.log"), ("results.pvd", "forces.png")])
@pytest.mark.parametrize("vtk", ["--vtk", "--no-vtk"])
def test_files_a_user_left_in_a_run_folder_are_never_deleted(capsys, tmp_path, names, vtk):
    out = tmp_path / "mine"
    out.mkdir()
    for name in names:
        if name.endswith("/"):
            (out / name).mkdir()
            (out / name / "keep.vtu").write_text("mine")
        else:
            (out / name).write_text("mine")
    before = sorted(str(p.relative_to(out)) for p in out.rglob("*"))
    code, _, err = cli(capsys, "run", *TINY_ARGS, "--out", str(out), "--quiet", vtk)
    assert code == 2 and "not a run's" in err and "does not touch" in err
    assert sorted(str(p.relative_to(out)) for p in out.rglob("*")) == before
    with pytest.raises(FolderError, match="not a run's"):
        efgcut.simulate(**TINY).save(out)


def test_save_follows_the_rules_of_a_run_folder(tmp_path):
    from efgcut.studies.sweep import prepare_store, sweep_lock

    result = efgcut.simulate(**TINY)
    first = result.save(tmp_path / "a")
    assert (first / "summary.json").exists()
    with pytest.raises(FolderError, match="holds a finished run"):
        result.save(first)
    sweep_dir = tmp_path / "sweep"
    with sweep_lock(sweep_dir):
        prepare_store(sweep_dir, build_sweep(None, {"rake": "0"}, None))
    for inside in (sweep_dir / "cases" / "anything", sweep_dir):
        with pytest.raises(FolderError, match="inside the sweep folder"):
            result.save(inside)


def test_runs_started_together_get_folders_of_their_own(tmp_path):
    from efgcut.runner import default_run_folder, run_case

    seed, nonlocal_ = make_case(**TINY, failure_model="seed"), make_case(**TINY)
    assert default_run_folder(seed, tmp_path) != default_run_folder(nonlocal_, tmp_path)
    name = default_run_folder(nonlocal_, tmp_path)
    folders = {run_case(nonlocal_, name, show_progress=False, vtk=False, unique=True).folder for _ in range(2)}
    assert len(folders) == 2 and all((f / "summary.json").exists() for f in folders)
    assert {f.name for f in folders} == {name.name, name.name + "-2"}


# --- words that say what happened ----------------------------------------------------------


def test_a_run_that_ends_without_a_chip_says_what_ended_it(capsys, tmp_path):
    out = tmp_path / "short"
    code, stdout, err = cli(capsys, "run", *TINY_ARGS, "--chips", "1", "--cut-length", "0.001", "--out", str(out))
    assert code == 0, err
    assert "NO chip: the cut ended by cut_length_mm" in stdout and "max_advance_mm" not in stdout.split("\n")[0]


@pytest.mark.parametrize(
    "args, fix",
    [
        (["run", "--set", "rake_deg="], "give one value, e.g. --set rake_deg=5"),
        (["run", "--set", "weight="], "give one value, e.g. --set weight=cubic"),
        (["sweep", "--rake", "0,,5"], "--rake 0,5,10"),
        (["sweep", "--set", "failure_model=seed,"], "--set failure_model=seed,nonlocal"),
    ],
)
def test_an_empty_value_gets_an_example_of_its_own_kind(capsys, args, fix):
    code, _, err = cli(capsys, *args)
    assert code == 2 and fix in err


def test_a_singular_stiffness_names_the_setting_that_likely_caused_it(capsys, tmp_path):
    code, _, err = cli(capsys, "run", *TINY_ARGS, "--set", "quadrature_order=1", "--out", str(tmp_path / "q"))
    assert code == 2 and "'quadrature_order' = 1" in err and "d_max" not in err


@pytest.mark.parametrize("inside", ["cases/x", "cases", "."])
def test_a_sweep_inside_another_sweeps_folder_is_refused(capsys, tmp_path, inside):
    outer = tmp_path / "outer"
    code, _, err = cli(
        capsys, "sweep", "--rake", "0", "--nodes", "300", "--set", "max_advance_mm=0.01", "--out", str(outer)
    )
    assert code == 0, err
    target = outer / inside
    code, _, err = cli(capsys, "sweep", "--rake", "5", "--nodes", "300", "--out", str(target / "inner"))
    assert code == 2 and "inside the sweep folder" in err and not (target / "inner").exists()


# --- the identity of a case ------------------------------------------------------------------


@pytest.mark.parametrize(
    "axes", [{"rake": "0,-0"}, {"rake": "-0.0,0,0.0"}, {"nodes": "1190,1200"}, {"nodes": "1200,1190", "rake": "-0,0"}]
)
def test_values_that_name_one_case_make_one_case(axes):
    sweep = build_sweep(None, axes, None)
    assert len(sweep.cases()) == 1 and len(sweep.merged()) == sweep.n_cases - 1


def test_a_toml_sweep_over_signed_zeros_is_one_case(tmp_path):
    config = tmp_path / "s.toml"
    config.write_text("[sweep]\nrake_deg = [-0.0, 0]\nclearance_deg = [3.0, 3]\n")
    assert len(build_sweep(None, {}, config).cases()) == 1
    assert make_case(rake_deg=-0.0).model_dump()["rake_deg"] == 0.0 and str(make_case(rake_deg=-0.0).rake_deg) == "0.0"


def test_node_targets_that_build_other_clouds_stay_two_cases():
    assert len(build_sweep(None, {"nodes": "1200,4000"}, None).cases()) == 2


@pytest.mark.parametrize("edit", ["duplicate", "empty", "drop", "other-settings"])
def test_a_sweep_file_whose_cases_do_not_follow_from_its_definition_is_refused(capsys, tmp_path, edit):
    out = tmp_path / "edited"
    args = ["sweep", "--rake", "0,5", "--nodes", "300", "--set", "max_advance_mm=0.002", "--out", str(out)]
    code, _, err = cli(capsys, *args)
    assert code == 0, err
    meta = json.loads((out / "sweep.json").read_text())
    if edit == "duplicate":
        meta["cases"].append(meta["cases"][0])
    elif edit == "empty":
        meta["cases"] = []
    elif edit == "drop":
        meta["cases"].pop()
    else:
        meta["cases"][0]["settings"]["friction"] = 0.1
    (out / "sweep.json").write_text(json.dumps(meta))
    code, _, err = cli(capsys, *args)
    assert code == 2 and "is not the one its definition gives" in err


# --- validation that cannot be skipped, and combinations that make a case meaningless ------------


@pytest.mark.parametrize(
    "update, setting",
    [({"depth_mm": -0.2}, "depth_mm"), ({"rake_deg": 80.0}, "rake_deg"), ({"nodes": 10}, "nodes")],
)
def test_a_case_changed_without_validation_is_refused_when_built(update, setting):
    case = make_case(**TINY).model_copy(update=update)  # pydantic's model_copy does not validate
    with pytest.raises(SettingError) as err:
        build_model(case)
    assert err.value.setting == setting
    with pytest.raises(SettingError):
        efgcut.simulate(CuttingCase.model_construct(**{**TINY, **update}))


@pytest.mark.parametrize(
    "settings, setting, words",
    [
        ({"rake_deg": 45.0, "clearance_deg": 44.9}, "clearance_deg", "tool wedge"),
        ({"rake_deg": 30.0, "clearance_deg": 41.0}, "clearance_deg", "tool wedge"),
        ({"increment_mm": 0.5}, "increment_mm", "skip its formation"),
        ({"increment_mm": 0.05, "depth_mm": 0.1}, "increment_mm", "skip its formation"),
        ({"failure_length_mm": 1e-9}, "failure_length_mm", "finest cell"),
        ({"failure_length_mm": 1e-5, "nodes": 1200}, "failure_length_mm", "finest cell"),
        ({"plane_spacing_mm": 1e-9}, "plane_spacing_mm", "finest cell"),
        ({"plane_spacing_mm": 1e-6, "nodes": 300}, "plane_spacing_mm", "finest cell"),
    ],
)
def test_combinations_that_make_a_case_meaningless_are_refused_by_name(settings, setting, words):
    with pytest.raises(SettingError) as err:
        make_case(**settings)
    assert err.value.setting == setting and words in str(err.value)


def test_the_limits_of_those_combinations_admit_the_paper_grid_and_small_depths():
    for rake in (0.0, 5.0, 10.0):
        make_case(rake_deg=rake, clearance_deg=10.0)
    make_case(depth_mm=0.01, failure_model="seed")  # the default increment is a 20th of it
    make_case(nodes=300)  # the default failure length on the coarsest cloud


def test_the_time_estimate_counts_the_chips_and_the_solver_is_checked_before_a_build(monkeypatch):
    from efgcut.cutting import resources

    one = resources.estimate(make_case())["hours"]
    assert resources.estimate(make_case(chips=5))["hours"] == pytest.approx(5 * one)
    assert resources.estimate(make_case(cut_length_mm=0.6))["hours"] == pytest.approx(3 * one)
    # the same advance in a tenth of the default increment: ten times the increments
    assert resources.estimate(make_case(increment_mm=0.00005))["hours"] == pytest.approx(10 * one)
    hours = resources.estimate(make_case(chips=100))["hours"]
    with pytest.raises(ResourceError, match="100 chip"):
        check_resources(make_case(chips=100, max_hours=hours / 2))
    monkeypatch.setattr("efgcut.solver.linear.backend_available", lambda name: name == "superlu")
    with pytest.raises(SettingError) as err:
        check_resources(make_case(linear_solver="cholmod"))
    assert err.value.setting == "linear_solver"
