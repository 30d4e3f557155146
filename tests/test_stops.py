"""Runs and sweeps that are stopped from outside (issue 19, classes 2, 7 and 9): by a signal, a
full disk, a killed client, a lost Dask cluster. Each stops with a message and exit status, leaves
only complete results, and resumes to run every case exactly once; results.csv stays the table
that a rebuild from the case folders gives, at a cost linear in the cases.
"""

import errno
import functools
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from conftest import alive, cli, events, wait_for

from efgcut import bench
from efgcut.errors import EfgcutError, FolderError, Interrupted
from efgcut.io.folder import LOCK_FILE, exclusive_lock
from efgcut.studies import build_sweep, run_sweep
from efgcut.studies.grid import Sweep
from efgcut.studies.sweep import collect, run_one, store, write_results
from efgcut.studies.sweep import run as sweep_run

TINY = {"nodes": 300, "max_advance_mm": 0.01}
TINY_ARGS = ["--nodes", "300", "--set", "max_advance_mm=0.01"]
ENOSPC = OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))  # as write() raises it: no file named


def efgcut_args(*args):
    return [sys.executable, "-m", "efgcut.cli", *args]


def tiny_sweep(**axes) -> Sweep:
    sweep = build_sweep(None, axes, None)
    return Sweep(base={**TINY, **sweep.base}, axes=sweep.axes)


def serial(work, tasks, workers, on_start, on_done):
    """run_locally in this process, one case after another (so that a monkeypatch reaches the cases)."""
    on_start(len(tasks))
    for args in tasks:
        on_done(work(*args))


def rebuilt(out: Path) -> str:
    """results.csv as a rebuild from the case folders writes it (the file itself left as it was)."""
    saved = (out / "results.csv").read_bytes()
    write_results(out)
    text = (out / "results.csv").read_text()
    (out / "results.csv").write_bytes(saved)
    return text


@pytest.fixture(scope="module")
def template(tmp_path_factory) -> str:
    """The summary.json of a real tiny run, which the stub cases of `efgcut.bench` write."""
    from efgcut.cutting.config import make_case
    from efgcut.runner import run_case

    folder = tmp_path_factory.mktemp("template") / "run"
    run_case(make_case(**TINY), folder, show_progress=False, vtk=False, figures=False)
    return str(folder / "summary.json")


# --- class 7: signals stop a run or a sweep as Ctrl-C does ----------------------------------------


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP])
def test_sigterm_and_sighup_of_a_run_leave_nothing_and_say_so(tmp_path, sig):
    out = tmp_path / "run"
    # fibres along the cut fail in a long shear cascade: a run that is still going when signalled
    proc = subprocess.Popen(
        efgcut_args("run", "--nodes", "1200", "--fibre-angle", "0", "--out", str(out), "--quiet"),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    assert wait_for(lambda: (out / "run.log").exists(), 120)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + sig, err
    assert f"stopped by {signal.Signals(sig).name}" in err and "Traceback" not in err
    assert not out.exists()


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP])
def test_sigterm_of_a_sweep_stops_its_workers_and_keeps_a_store_that_resumes(tmp_path, sig):
    out = tmp_path / "s"
    args = efgcut_args("sweep", "--fibre-angle", "60,75,90", *TINY_ARGS, "--jobs", "1", "--out", str(out))
    proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    assert wait_for(lambda: any(e == "start" for e, _ in events(out)), 120, step=0.02)
    proc.send_signal(sig)
    err = proc.communicate(timeout=60)[1]
    assert proc.returncode == 128 + sig and "resume" in err and "Traceback" not in err
    assert (out / "results.csv").read_text() == rebuilt(out)
    res = subprocess.run(args, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    done = [c for e, c in events(out) if e == "done"]
    assert len(done) == len(set(done)) == 3
    assert not list(out.rglob("error.json"))


@pytest.mark.parametrize("moment", ["creating the lock", "writing the definition"])
def test_a_signal_before_a_sweep_is_defined_leaves_no_folder(tmp_path, monkeypatch, moment):
    """The moments of a SIGTERM early in a sweep, made certain: the signal handler raises
    Interrupted wherever the sweep is."""

    def interrupted(*args, **kwargs):
        raise Interrupted(signal.SIGTERM)

    if moment == "creating the lock":
        monkeypatch.setattr(store, "exclusive_lock", interrupted)
    else:
        monkeypatch.setattr(store, "write_json_atomic", interrupted)
    for out in (tmp_path / "new", tmp_path / "existing"):
        if out.name == "existing":
            out.mkdir()
        with pytest.raises(Interrupted):
            run_sweep(out, tiny_sweep(**{"fibre-angle": "90"}), jobs=1)
        assert not out.exists() if out.name == "new" else list(out.iterdir()) == []


def test_a_signal_in_a_subprocess_sweep_never_leaves_a_folder_holding_only_its_lock(tmp_path):
    for k, delay in enumerate((0.3, 0.6, 0.9)):
        out = tmp_path / f"early{k}"
        proc = subprocess.Popen(
            efgcut_args("sweep", "--fibre-angle", "90", *TINY_ARGS, "--jobs", "1", "--out", str(out)),
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        time.sleep(delay)
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=60)
        assert not out.exists() or (out / "sweep.json").exists(), sorted(p.name for p in out.iterdir())


# --- class 7: a full disk ------------------------------------------------------------------------


def _fail_after(calls: int):
    """A write that works `calls` times, then fails as on a full disk."""
    count = {"n": 0}

    def write(*args, **kwargs):
        count["n"] += 1
        if count["n"] > calls:
            raise ENOSPC
        return original[0](*args, **kwargs)

    original = []
    return write, original


@pytest.mark.parametrize(
    "target, calls, file",
    [
        ("efgcut.io.vtk.meshio.write", 2, "vtk/tool_0000.vtu"),
        ("efgcut.io.results.write_csv_atomic", 0, "history.csv"),
        ("efgcut.io.plots.write_bytes_atomic", 1, "damage.png"),
        ("efgcut.io.results.write_json_atomic", 0, "summary.json"),
    ],
)
@pytest.mark.parametrize("existing", [False, True])
def test_a_full_disk_names_the_file_and_removes_the_unfinished_run(
    capsys, tmp_path, monkeypatch, target, calls, file, existing
):
    import importlib

    module, name = target.rsplit(".", 1)
    owner = importlib.import_module(module) if not module.endswith("meshio") else importlib.import_module("meshio")
    write, original = _fail_after(calls)
    original.append(getattr(owner, name))
    monkeypatch.setattr(owner, name, write)
    out = tmp_path / "full"
    if existing:
        out.mkdir()
    code, _, err = cli(capsys, "run", *TINY_ARGS, "--out", str(out), "--quiet")
    assert code == 2 and "No space left on device" in err and f"{out / file}" in err, err
    assert "were removed" in err and "Traceback" not in err
    # nothing of the run is left: its folder if it made it, else all but the folder's lock
    assert (sorted(p.name for p in out.iterdir()) == [".lock"]) if existing else not out.exists()


@pytest.mark.parametrize(
    "target, file",
    [
        ("efgcut.io.folder.os.pwrite", ".lock"),
        ("efgcut.studies.sweep.store.write_json_atomic", "sweep.json"),
        ("efgcut.studies.sweep.store.os.write", "events.log"),
    ],
)
def test_a_full_disk_as_a_sweep_starts_names_the_file_and_leaves_no_folder(capsys, tmp_path, monkeypatch, target, file):
    """The writes before any case (the lock's holder line, the definition, the first event)."""
    import importlib

    monkeypatch.setattr(sweep_run, "run_locally", serial)
    module, name = target.rsplit(".", 1)
    if module.endswith(".os"):
        real = getattr(os, name)

        def write(fd, *args, **kwargs):  # only the file under test is on a full disk
            if os.readlink(f"/proc/self/fd/{fd}").endswith(file):
                raise ENOSPC
            return real(fd, *args, **kwargs)

        monkeypatch.setattr(os, name, write)
    else:

        def fail(*args, **kwargs):
            raise ENOSPC

        monkeypatch.setattr(importlib.import_module(module), name, fail)
    out = tmp_path / "s"
    code, _, err = cli(capsys, "sweep", "--fibre-angle", "60,90", *TINY_ARGS, "--jobs", "1", "--out", str(out))
    assert code == 2 and "No space left on device" in err and f"{out / file}" in err, err
    assert "Traceback" not in err
    assert not out.exists() or (out / "sweep.json").exists()  # no folder holding only a lock


def test_a_full_disk_stops_a_sweep_resumably_without_failing_the_case(capsys, tmp_path, monkeypatch):
    import efgcut.io.plots as plots

    monkeypatch.setattr(sweep_run, "run_locally", serial)
    write, original = _fail_after(2)  # the first case's two figures; the second case's first fails
    original.append(plots.write_bytes_atomic)
    monkeypatch.setattr(plots, "write_bytes_atomic", write)
    out = tmp_path / "s"
    args = ("sweep", "--fibre-angle", "60,90", *TINY_ARGS, "--jobs", "1", "--out", str(out))
    code, _, err = cli(capsys, *args)
    assert code == 2 and "No space left on device" in err and "forces.png" in err
    assert "resume" in err and "Traceback" not in err
    assert not list(out.rglob("error.json"))  # a full disk is no property of the case
    statuses = [r["status"] for r in collect(out)]
    assert sorted(statuses) == ["done", "pending"]
    pending = next(r["case_id"] for r in collect(out) if r["status"] == "pending")
    assert not (out / "cases" / pending).exists()  # its unfinished files removed with its folder
    assert (out / "results.csv").read_text() == rebuilt(out)
    monkeypatch.setattr(plots, "write_bytes_atomic", original[0])
    code, _, err = cli(capsys, *args)
    assert code == 0, err
    done = [c for e, c in events(out) if e == "done"]
    assert len(done) == len(set(done)) == 2


def test_a_full_disk_when_results_csv_grows_stops_the_sweep_and_leaves_whole_rows(capsys, tmp_path, monkeypatch):
    monkeypatch.setattr(sweep_run, "run_locally", serial)
    real_write = os.write

    def short_write(fd, data):  # the disk fills in the middle of a row
        if data.endswith(b"\r\n") and data.count(b",") > 3:
            return real_write(fd, data[: len(data) // 2])
        return real_write(fd, data)

    monkeypatch.setattr(store.os, "write", short_write)
    out = tmp_path / "s"
    code, _, err = cli(capsys, "sweep", "--fibre-angle", "60,90", *TINY_ARGS, "--jobs", "1", "--out", str(out))
    assert code == 2 and f"{out / 'results.csv'}" in err and "No space left" in err and "Traceback" not in err
    assert "resume" in err and not list(out.rglob("error.json"))


def test_an_append_cut_short_is_taken_back(tmp_path, monkeypatch):
    path = tmp_path / "results.csv"
    path.write_bytes(b"a,b\r\n1,2\r\n")
    real_write = os.write
    monkeypatch.setattr(store.os, "write", lambda fd, data: real_write(fd, data[:3]))
    fd = os.open(path, os.O_WRONLY | os.O_APPEND)
    with pytest.raises(OSError) as err:
        store._append(fd, b"3,4444\r\n")
    os.close(fd)
    assert err.value.errno == errno.ENOSPC
    assert path.read_bytes() == b"a,b\r\n1,2\r\n"


# --- class 7: --jobs and bench ------------------------------------------------------------------------


@pytest.mark.parametrize("command", ["sweep", "bench"])
@pytest.mark.parametrize("jobs", ["99999999999", "1025", "0"])
def test_an_impossible_number_of_jobs_is_refused_before_any_folder(capsys, tmp_path, monkeypatch, command, jobs):
    monkeypatch.chdir(tmp_path)
    extra = ["--out", "s", "--fibre-angle", "90"] if command == "sweep" else ["--sweep", "paper-forces"]
    code, _, err = cli(capsys, command, "--jobs", jobs, *extra)
    assert code == 2 and f"--jobs {jobs}" in err and "Fix:" in err and "Traceback" not in err
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(EfgcutError, match="--jobs"):
        run_sweep(tmp_path / "api", tiny_sweep(**{"fibre-angle": "90"}), jobs=int(jobs))
    assert not (tmp_path / "api").exists()


def test_a_benchmark_whose_child_dies_reports_it_at_once():
    t0 = time.perf_counter()
    r = bench.in_child(os._exit, 3)
    assert "exited with status 3" in r["error"] and time.perf_counter() - t0 < 30


def test_a_killed_benchmark_takes_its_child_with_it(tmp_path):
    script = (
        "import threading, time\n"
        "from efgcut import bench\n"
        "threading.Thread(target=bench.in_child, args=(time.sleep, 120), daemon=True).start()\n"
        "time.sleep(300)\n"
    )
    for sig in (signal.SIGKILL,):  # no chance for the parent to clean up (SIGTERM of `efgcut bench` has one)
        parent = subprocess.Popen([sys.executable, "-c", script])
        assert wait_for(lambda p=parent.pid: _kids(p), 60)
        child = _kids(parent.pid)[0]
        parent.send_signal(sig)
        parent.wait(timeout=30)
        assert wait_for(lambda c=child: not alive(c), 10), f"the child outlived its benchmark ({sig.name})"


def _kids(pid: int) -> list[int]:
    kids = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid and "resource_tracker" not in Path(stat.parent / "cmdline").read_text(
            errors="replace"
        ):
            kids.append(int(stat.parent.name))
    return kids


# --- class 2: a case's folder is claimed by the one process that runs it ---------------------------


def _store(tmp_path: Path, **axes) -> tuple[Path, list[dict], str]:
    """A sweep's store with its cases pending, and its owner text as a running sweep holds it."""
    out = tmp_path / "s"
    out.mkdir()
    cases = store.prepare_store(out, tiny_sweep(**axes))
    owner = "pid 1, started 2026-01-01 00:00:00"
    (out / LOCK_FILE).write_text(owner + "\n")
    return out, cases, owner


def test_a_live_claim_is_waited_for_and_a_case_it_finished_is_not_run_again(tmp_path, template):
    out, cases, owner = _store(tmp_path, **{"fibre-angle": "90"})
    folder = out / "cases" / cases[0]["id"]
    folder.mkdir(parents=True)
    box = {}
    with exclusive_lock(folder, FolderError):  # an earlier sweep's task still holds the case
        worker = threading.Thread(target=lambda: box.update(run_one(cases[0]["settings"], str(folder), False, owner)))
        worker.start()
        time.sleep(1.5)
        assert worker.is_alive() and events(out) == []  # waiting, writing nothing
        shutil.copy(template, folder / "summary.json")  # ... which finishes the case
    worker.join(30)
    assert box["status"] == "done" and events(out) == []  # not run a second time


def test_a_stale_claim_is_retaken_and_its_unfinished_files_removed(tmp_path):
    out, cases, owner = _store(tmp_path, **{"fibre-angle": "90"})
    folder = out / "cases" / cases[0]["id"]
    folder.mkdir(parents=True)
    (folder / LOCK_FILE).write_text("pid 99999999, started long ago\n")  # its holder died: no flock
    (folder / ".efgcut-files").write_text('["run.log", "history.csv"]')
    (folder / "history.csv").write_text("torn")
    record = run_one(cases[0]["settings"], str(folder), False, owner)
    assert record["status"] == "done" and [e for e, _ in events(out)] == ["start", "done"]
    assert "torn" not in (folder / "history.csv").read_text()


def test_a_case_that_its_sweep_no_longer_wants_stops_and_leaves_nothing(tmp_path):
    out, cases, owner = _store(tmp_path, **{"fibre-angle": "0", "nodes": "1200"})
    folder = out / "cases" / cases[0]["id"]
    settings = {**cases[0]["settings"], "max_advance_mm": 0.05}
    # a resumed sweep names itself in the lock: the tasks of the old one stop at once ...
    assert run_one(settings, str(folder), False, "pid 2, started 2026-01-01")["status"] == "cancelled"
    assert not folder.exists() and events(out) == []
    # ... and during the run, at the next increment
    box = {}
    worker = threading.Thread(target=lambda: box.update(run_one(settings, str(folder), False, owner)))
    worker.start()
    assert wait_for(lambda: (folder / "run.log").exists(), 60)
    (out / LOCK_FILE).write_text("pid 3, started 2026-01-02 00:00:00\n")
    worker.join(60)
    assert box["status"] == "cancelled" and [e for e, _ in events(out)] == ["start", "cancelled"]
    assert not folder.exists()


def test_paths_sent_to_workers_are_absolute(tmp_path, monkeypatch, template):
    seen = []

    def recording(tasks_work, tasks, workers, on_start, on_done):
        seen.extend(Path(args[1]) for args in tasks)
        serial(tasks_work, tasks, workers, on_start, on_done)

    monkeypatch.setattr(sweep_run, "run_locally", recording)
    monkeypatch.chdir(tmp_path)
    rows = run_sweep(Path("rel") / "out", tiny_sweep(**{"fibre-angle": "45,90"}), jobs=1, work=_stub(template))
    assert seen and all(p.is_absolute() and p.parent.parent == (tmp_path / "rel" / "out").resolve() for p in seen)
    assert [r["status"] for r in rows] == ["done", "done"]


def _stub(template: str):
    return functools.partial(bench.stub_case, template)


# --- class 9: results.csv appended per case, equal to the rebuild -----------------------------------


def test_results_csv_grows_by_one_row_per_case_and_equals_the_rebuild(tmp_path, monkeypatch, template):
    rebuilds = []
    monkeypatch.setattr(store, "collect", lambda out, real=store.collect: rebuilds.append(out) or real(out))
    out = tmp_path / "s"
    sizes = []
    sweep = tiny_sweep(**{"fibre-angle": "15,30,45,60,75,90"})

    def progress(counts):
        if counts["done"]:
            sizes.append(len((out / "results.csv").read_text().splitlines()))

    monkeypatch.setattr(sweep_run, "run_locally", serial)
    rows = run_sweep(out, sweep, jobs=2, work=_stub(template), on_progress=progress)
    assert len(rebuilds) == 1  # at the start only, not after every case
    assert sizes == [2, 3, 4, 5, 6, 7]  # the header, then a row per finished case
    assert [r["status"] for r in rows] == ["done"] * 6
    assert (out / "results.csv").read_text() == rebuilt(out)


def test_results_csv_after_an_interrupted_sweep_its_resume_and_a_report(capsys, tmp_path, monkeypatch, template):
    out = tmp_path / "s"
    sweep = tiny_sweep(**{"fibre-angle": "15,30,45,60,75,90"})

    def interrupt_after_two(counts):
        if counts["done"] == 2:
            raise Interrupted(signal.SIGINT)

    monkeypatch.setattr(sweep_run, "run_locally", serial)
    with pytest.raises(Interrupted):
        run_sweep(out, sweep, jobs=1, work=_stub(template), on_progress=interrupt_after_two)
    assert (out / "results.csv").read_text() == rebuilt(out)
    assert [r["status"] for r in collect(out)].count("done") == 2
    run_sweep(out, sweep, jobs=1, work=_stub(template))
    assert (out / "results.csv").read_text() == rebuilt(out)
    assert [r["status"] for r in collect(out)] == ["done"] * 6
    # a case that finished after its sweep last wrote the file (kill -9 in between): the report rebuilds
    (out / "cases" / collect(out)[0]["case_id"] / "summary.json").unlink()
    write_results(out)
    shutil.copy(template, out / "cases" / collect(out)[0]["case_id"] / "summary.json")
    code, _, err = cli(capsys, "report", str(out))
    assert code == 0, err
    assert (out / "results.csv").read_text() == rebuilt(out) and ",pending," not in rebuilt(out)


def test_a_report_of_a_running_sweep_leaves_its_results_csv_alone(capsys, tmp_path, template):
    out = tmp_path / "s"
    run_sweep(out, tiny_sweep(**{"fibre-angle": "45,90"}), jobs=1, work=_stub(template))
    (out / "results.csv").write_text((out / "results.csv").read_text().splitlines()[0] + "\n")
    with exclusive_lock(out, FolderError):  # a sweep runs there
        code, out_text, err = cli(capsys, "report", str(out))
    assert "a sweep is running" in out_text
    assert len((out / "results.csv").read_text().splitlines()) == 1


@pytest.mark.slow
def test_the_results_store_benchmark_measures_the_share_of_results_csv(tmp_path):
    r = bench.bench_results_store(50, jobs=1)
    assert r["cases"] == r["done"] == 50  # 50 rake angles x 1 friction coefficient
    assert 0 < r["results_csv_s"] < r["wall_s"] and r["results_csv_share_pct"] == pytest.approx(
        100 * r["results_csv_s"] / r["wall_s"]
    )


# --- class 2: a sweep on a Dask cluster ------------------------------------------------------------

SLOW_CASE = {"nodes": 1200, "fibre_angle_deg": 0.0, "max_advance_mm": 0.05}  # a long shear cascade


@pytest.fixture
def threads_cluster():
    """A cluster of one worker thread in this process (so that a monkeypatch reaches it)."""
    with _local_cluster(1) as cluster:
        yield cluster


def _local_cluster(workers: int):
    """A Dask cluster of worker threads in this process, reached over TCP as a real one."""
    from distributed import LocalCluster

    return LocalCluster(
        n_workers=workers,
        threads_per_worker=1,
        processes=False,
        protocol="tcp",
        host="127.0.0.1",
        dashboard_address=None,
        silence_logs=50,
    )


def test_a_cancelled_dask_task_stops_itself_and_leaves_nothing(tmp_path, threads_cluster):
    from distributed import Client

    out, cases, owner = _store(tmp_path, **{"fibre-angle": "0"})
    folder = out / "cases" / cases[0]["id"]
    with Client(threads_cluster.scheduler_address) as client:
        future = client.submit(run_one, {**cases[0]["settings"], **SLOW_CASE}, str(folder), False, owner, pure=False)
        assert wait_for(lambda: (folder / "run.log").exists(), 60)
        client.cancel([future])  # what an interrupted sweep does; Dask itself cannot stop a running task
        assert wait_for(lambda: ("cancelled", cases[0]["id"]) in events(out), 60)
    assert wait_for(lambda: not folder.exists(), 10)


def test_a_dask_sweep_with_no_worker_stops_in_the_stated_time_keeping_its_cases(capsys, tmp_path, monkeypatch):
    from efgcut.studies.sweep import cluster

    monkeypatch.setattr(cluster, "CLUSTER_GONE_S", 2.0)
    out = tmp_path / "s"
    args = ("sweep", "--fibre-angle", "45,90", *TINY_ARGS, "--out", str(out))
    with _local_cluster(0) as empty:
        t0 = time.perf_counter()
        code, _, err = cli(capsys, *args, "--scheduler", empty.scheduler_address)
    assert code == 2 and "no worker for 2 s" in err and "resume" in err and "Traceback" not in err
    assert time.perf_counter() - t0 < 2.0 + 15
    assert [r["status"] for r in collect(out)] == ["pending", "pending"]


def test_a_dask_sweep_whose_scheduler_goes_away_says_so(capsys, tmp_path, monkeypatch):
    from efgcut.studies.sweep import cluster

    monkeypatch.setattr(cluster, "CLUSTER_GONE_S", 2.0)
    out = tmp_path / "s"
    lost = _local_cluster(1)

    def close_when_started():
        wait_for(lambda: any(e == "start" for e, _ in events(out)), 60)
        lost.close()

    closer = threading.Thread(target=close_when_started)
    closer.start()
    args = ("sweep", "--fibre-angle", "0", "--nodes", "1200", "--set", "max_advance_mm=0.05", "--out", str(out))
    code, _, err = cli(capsys, *args, "--scheduler", lost.scheduler_address)
    closer.join(30)
    assert code == 2 and "the sweep stopped" in err and "scheduler" in err and "resume" in err
    assert "Traceback" not in err and "CancelledError" not in err


def test_an_interrupted_dask_sweep_leaves_no_task_running(tmp_path, threads_cluster):
    out = tmp_path / "s"
    sweep = Sweep(base={**TINY, **SLOW_CASE}, axes={"rake_deg": [0.0, 5.0]})
    started = []

    def interrupt_once_running(counts):
        started.append(counts)
        if wait_for(lambda: any(e == "start" for e, _ in events(out)), 60):
            raise Interrupted(signal.SIGINT)

    with pytest.raises(Interrupted):
        run_sweep(out, sweep, scheduler=threads_cluster.scheduler_address, on_progress=interrupt_once_running)
    assert wait_for(lambda: all(("cancelled", c) in events(out) for e, c in events(out) if e == "start"), 60)
    assert not [c for e, c in events(out) if e == "done"]
    assert [r["status"] for r in collect(out)] == ["pending", "pending"]


@pytest.mark.slow
def test_a_dask_sweep_killed_and_interrupted_resumes_each_case_once_in_its_own_folder(tmp_path):
    """Scheduler and workers as on a cluster (processes of their own, the workers in another
    working directory); the sweep's client killed with kill -9, then interrupted with Ctrl-C, then
    resumed: the tasks of the killed client stop themselves, every case finishes exactly once, in
    the folder the relative --out names from the client's directory."""
    port = 18700 + os.getpid() % 1000
    address = f"tcp://127.0.0.1:{port}"
    elsewhere = tmp_path / "workers"
    elsewhere.mkdir()
    scheduler = subprocess.Popen(
        [sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1", "--port", str(port)]
        + ["--no-dashboard"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    workers = subprocess.Popen(
        [sys.executable, "-m", "distributed.cli.dask_worker", address, "--nthreads", "1", "--nworkers", "2"]
        + ["--no-dashboard"],
        cwd=elsewhere,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        args = efgcut_args(
            "sweep", "--fibre-angle", "0,15,90", "--nodes", "1200", "--out", "rel", "--scheduler", address
        )
        out = tmp_path / "rel"
        for stop in (signal.SIGKILL, signal.SIGINT):
            client = subprocess.Popen(args, cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
            assert wait_for(lambda: any(e == "start" for e, _ in events(out)), 120)
            client.send_signal(stop)
            err = client.communicate(timeout=60)[1]
            assert "Traceback" not in err
            started = [c for e, c in events(out) if e == "start"]
            finished = lambda s=started: [c for e, c in events(out) if e in ("cancelled", "done")]  # noqa: E731
            assert wait_for(lambda s=started, f=finished: len(f()) >= len(s), 60), "a task outlived its sweep"
        res = subprocess.run(args, cwd=tmp_path, capture_output=True, text=True, timeout=300)
        assert res.returncode == 0 and "3 of 3 cases done" in res.stdout, res.stderr
        done = [c for e, c in events(out) if e == "done"]
        assert len(done) == len(set(done)) == 3
        assert not list(out.rglob("error.json")) and not (elsewhere / "rel").exists()
        # the scheduler killed under a running sweep: a message, none of the client's tracebacks
        client = subprocess.Popen(
            [*args[:-4], "--out", "other", "--scheduler", address],
            cwd=tmp_path,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
        )
        assert wait_for(lambda: any(e == "start" for e, _ in events(tmp_path / "other")), 120)
        scheduler.kill()
        err = client.communicate(timeout=120)[1]
        assert client.returncode == 2 and "scheduler" in err and "resume" in err and "Traceback" not in err, err
    finally:
        for proc in (workers, scheduler):
            proc.terminate()
            proc.wait(timeout=30)
