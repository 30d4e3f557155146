"""Damaged files and streams (issue 19, class 6): every file efgcut reads back (sweep.json, a
case's summary.json and error.json, history.csv, results.csv, the .efgcut-files record) that is
torn, not UTF-8, not JSON or CSV, or of the wrong shape is named with a fix, in the CLI and the
API alike, and is never counted as a result; atomic writes refuse what a rename would destroy
(a FIFO, a device, a stream) and write through a symbolic link; a folder path that cannot become
a folder is named; standard streams that cannot encode a character or whose reader left do not
turn a finished command into a traceback.
"""

import io
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import cli

import efgcut
from efgcut.cli.output import CLOSED_OUTPUT_STATUS, GuardedStream, encodable
from efgcut.cutting.results import summary_problem
from efgcut.errors import EfgcutError, FolderError
from efgcut.io.atomic import write_json_atomic, write_target, write_text_atomic
from efgcut.io.folder import RECORD_FILE, check_folder_path
from efgcut.studies import build_sweep, run_sweep
from efgcut.studies.grid import Sweep
from efgcut.studies.sweep import case_status, check_results_file, collect

TINY = {"nodes": 300, "max_advance_mm": 0.01}
TINY_ARGS = ["--nodes", "300", "--set", "max_advance_mm=0.01"]


def efgcut_args(*args):
    return [sys.executable, "-m", "efgcut.cli", *args]


@pytest.fixture(scope="module")
def finished_sweep(tmp_path_factory):
    """A finished two-case sweep, copied by each test that damages it."""
    out = tmp_path_factory.mktemp("sweep") / "s"
    sweep = build_sweep(None, {"rake": "0,5"}, None)
    run_sweep(out, Sweep(base={**TINY, **sweep.base}, axes=sweep.axes), jobs=1)
    return out


@pytest.fixture
def sweep_copy(finished_sweep, tmp_path):
    out = tmp_path / "s"
    shutil.copytree(finished_sweep, out, symlinks=True)
    return out


def _tiny_sweep() -> Sweep:
    sweep = build_sweep(None, {"rake": "0,5"}, None)
    return Sweep(base={**TINY, **sweep.base}, axes=sweep.axes)


# --- sweep.json -------------------------------------------------------------------------------

SWEEP_DAMAGE = {
    "truncated": lambda text: text[: len(text) // 2].encode(),
    "a list": lambda text: b"[1, 2]",
    "not UTF-8": lambda text: b"\xff\xfe" + text.encode("utf-16-le"),
    "definition not a table": lambda text: b'{"definition": 5, "cases": []}',
    "cases not a list": lambda text: json.dumps({**json.loads(text), "cases": {"a": 1}}).encode(),
    "a case without settings": lambda text: json.dumps({**json.loads(text), "cases": [{"id": "x"}]}).encode(),
    "empty": lambda text: b"",
    "a fixed value of the wrong type": lambda text: _edit(text, lambda d: d["base"].update(nodes="300")),
    "an unknown setting": lambda text: _edit(text, lambda d: d["base"].update(speed=5)),
    "an axis that is no list": lambda text: _edit(text, lambda d: d["axes"].update(rake_deg=5)),
    "an axis of booleans": lambda text: _edit(text, lambda d: d["axes"].update(rake_deg=[True])),
}


def _edit(text: str, change) -> bytes:
    data = json.loads(text)
    change(data["definition"])
    return json.dumps(data).encode()


@pytest.mark.parametrize("damage", list(SWEEP_DAMAGE))
def test_a_damaged_sweep_file_is_one_message_in_report_load_sweep_and_a_resume(capsys, sweep_copy, damage):
    path = sweep_copy / "sweep.json"
    path.write_bytes(SWEEP_DAMAGE[damage](path.read_text()))
    code, _, err = cli(capsys, "report", str(sweep_copy))
    assert code == 2 and f"{path}:" in err and "Fix: restore sweep.json" in err, err
    with pytest.raises(EfgcutError, match="sweep.json"):
        efgcut.load_sweep(sweep_copy)
    (sweep_copy / "results.csv").unlink()  # the report must not depend on results.csv to notice
    code, _, err = cli(capsys, "report", str(sweep_copy))
    assert code == 2 and f"{path}:" in err
    with pytest.raises(FolderError, match="sweep.json"):
        run_sweep(sweep_copy, _tiny_sweep(), jobs=1)


CASES_EDITED = {
    "emptied": lambda cases: [],
    "a case duplicated": lambda cases: cases + cases[:1],
    "a case removed": lambda cases: cases[1:],
    "a case's setting changed": lambda cases: (
        [{**cases[0], "settings": {**cases[0]["settings"], "rake_deg": 20.0}}] + cases[1:]
    ),
}


@pytest.mark.parametrize("edit", list(CASES_EDITED))
def test_report_refuses_a_list_of_cases_that_its_definition_does_not_give(capsys, sweep_copy, edit):
    """As a resume does: results must not be shown under settings they are not of, nor a
    results.csv emptied or doubled by a hand-edited sweep.json."""
    path = sweep_copy / "sweep.json"
    data = json.loads(path.read_text())
    data["cases"] = CASES_EDITED[edit](data["cases"])
    path.write_text(json.dumps(data))
    table = (sweep_copy / "results.csv").read_bytes()
    code, _, err = cli(capsys, "report", str(sweep_copy))
    assert code == 2 and f"{path}:" in err and "is not the one its definition gives" in err, err
    assert (sweep_copy / "results.csv").read_bytes() == table  # nothing rebuilt from it
    with pytest.raises(FolderError, match="is not the one its definition gives"):
        run_sweep(sweep_copy, _tiny_sweep(), jobs=1)


# --- a case's summary.json and error.json -----------------------------------------------------

SUMMARY_DAMAGE = {
    "{}": lambda data: {},
    "a list": lambda data: [data],
    "a force as text": lambda data: {**data, "cutting_force": "29.4 N/mm"},
    "a flag as a number": lambda data: {**data, "chip_complete": 1},
    "a count as a float": lambda data: {**data, "n_increments": 2.5},
    "no inputs": lambda data: {k: v for k, v in data.items() if k != "inputs"},
    "inputs not a table": lambda data: {**data, "inputs": [1]},
    "a nested part force as text": lambda data: {
        **data,
        "tool_parts": {**data["tool_parts"], "rake": {**data["tool_parts"]["rake"], "peak_cutting_force": "x"}},
    },
}


@pytest.mark.parametrize("damage", list(SUMMARY_DAMAGE))
def test_a_summary_of_the_wrong_shape_is_no_result(sweep_copy, damage):
    path = next(sweep_copy.glob("cases/rake0-*/summary.json"))
    cid = path.parent.name
    good = json.loads(path.read_text())
    assert summary_problem(good) is None
    path.write_text(json.dumps(SUMMARY_DAMAGE[damage](good)))
    assert summary_problem(json.loads(path.read_text())) is not None
    assert case_status(sweep_copy, cid) == "pending"
    row = next(r for r in collect(sweep_copy) if r["case_id"] == cid)
    assert row["status"] == "pending" and "summary.json is damaged" in row["error"] and row["cutting_force"] is None
    with pytest.raises(EfgcutError, match=f"{path}: .*no run's result"):
        efgcut.load_run(path.parent)


def test_damaged_summaries_are_said_in_the_report_and_rerun_by_the_resume(capsys, sweep_copy):
    paths = sorted(sweep_copy.glob("cases/*/summary.json"))
    for path, damage in zip(paths, ("{}", "a force as text")):
        path.write_text(json.dumps(SUMMARY_DAMAGE[damage](json.loads(path.read_text()))))
    # results.csv damaged as well: the report rebuilds it, says which cases are not done, and
    # does not crash on the wrong types after saying so
    (sweep_copy / "results.csv").write_text("garbage\n")
    code, stdout, err = cli(capsys, "report", str(sweep_copy))
    assert code == 2 and "no finished case" in err, err
    assert all(f"case {p.parent.name}: summary.json is damaged" in stdout for p in paths)
    notes = []
    rows = run_sweep(sweep_copy, _tiny_sweep(), jobs=1, on_note=notes.append)
    assert [r["status"] for r in rows] == ["done", "done"]
    assert len(notes) == 2 and all("runs again" in n for n in notes)
    assert all(summary_problem(json.loads(p.read_text())) is None for p in paths)
    assert "discarded" in (sweep_copy / "events.log").read_text()
    code, stdout, err = cli(capsys, "report", str(sweep_copy))
    assert code == 0 and "is damaged" not in stdout, err


def test_a_damaged_error_record_is_no_failure_and_its_case_runs_again(sweep_copy):
    folder = next(sweep_copy.glob("cases/rake5-*"))
    (folder / "summary.json").unlink()
    for record in ('{"error": 5}', "[]", '{"err'):
        (folder / "error.json").write_text(record)
        assert case_status(sweep_copy, folder.name) == "pending"
        assert "error.json is damaged" in next(r["error"] for r in collect(sweep_copy) if r["case_id"] == folder.name)
    (folder / "error.json").write_text('{"error": "it failed"}')
    assert case_status(sweep_copy, folder.name) == "failed"
    (folder / "error.json").write_text('{"error": 5}')
    rows = run_sweep(sweep_copy, _tiny_sweep(), jobs=1)
    assert [r["status"] for r in rows] == ["done", "done"] and not (folder / "error.json").exists()


def test_check_results_file_rebuilds_a_missing_table_of_a_sweep(sweep_copy):
    (sweep_copy / "results.csv").unlink()
    note = check_results_file(sweep_copy)
    assert "was missing; rebuilt it" in note and (sweep_copy / "results.csv").exists()
    assert check_results_file(sweep_copy) == ""


# --- a run read back: summary.json and history.csv --------------------------------------------


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("run") / "r"
    efgcut.simulate(**TINY).save(folder, vtk=False, figures=False)
    return folder


@pytest.fixture
def run_copy(finished_run, tmp_path):
    folder = tmp_path / "r"
    shutil.copytree(finished_run, folder)
    return folder


@pytest.mark.parametrize(
    "name, content, words",
    [
        ("summary.json", b'{"inputs": {"rake_deg": 5', "not complete JSON"),
        ("summary.json", b"\xff\xfe{}", "not UTF-8"),
        ("summary.json", b"{}", "lacks inputs"),
        ("summary.json", b"[1]", "not a JSON object"),
        ("history.csv", b"\xff\xfeadvance_mm\n", "not UTF-8"),
        ("history.csv", b'advance_mm,Fc_N_per_mm,Ft_N_per_mm\n1,2,3\n4,"5\n', "does not parse"),
        ("history.csv", b"advance_mm,Fc_N_per_mm,Ft_N_per_mm\n1,2,3\n4,5,6,7,8\n", "does not parse"),
        ("history.csv", b"advance_mm,Fc\n1,2\n", "no column Fc_N_per_mm, Ft_N_per_mm"),
        ("history.csv", b"advance_mm,Fc_N_per_mm,Ft_N_per_mm\n1,abc,3\n", "Fc_N_per_mm holds values that are not"),
        ("history.csv", b"\n\n", "does not parse"),
    ],
)
def test_load_run_names_a_damaged_file_instead_of_a_parser_error(run_copy, name, content, words):
    assert efgcut.load_run(run_copy).cutting_force is not None
    (run_copy / name).write_bytes(content)
    with pytest.raises(EfgcutError, match=f"{name}: .*{words}.*Fix"):
        efgcut.load_run(run_copy)


def test_an_empty_or_missing_history_is_damage_and_a_header_reads_as_no_rows(run_copy):
    """A finished run writes history.csv, header and all, before its summary.json."""
    (run_copy / "history.csv").write_bytes(b"")
    with pytest.raises(EfgcutError, match="history.csv: .*it is empty.*Fix"):
        efgcut.load_run(run_copy)
    (run_copy / "history.csv").unlink()
    with pytest.raises(EfgcutError, match="history.csv: .*it is missing.*Fix"):
        efgcut.load_run(run_copy)
    (run_copy / "history.csv").write_bytes(b"advance_mm,Fc_N_per_mm,Ft_N_per_mm\n")
    assert efgcut.load_run(run_copy).history.empty


@pytest.mark.parametrize(
    "content",
    [b"\xff\xfe", b"case_id,status\nx,done,1,2\n", b"no header here\n", b'case_id,status\n"x,done\n'],
)
def test_load_sweep_names_a_damaged_results_table(sweep_copy, content):
    assert len(efgcut.load_sweep(sweep_copy)) == 2
    (sweep_copy / "results.csv").write_bytes(content)
    with pytest.raises(EfgcutError, match=r"results.csv: .*Fix: `efgcut report"):
        efgcut.load_sweep(sweep_copy)


@pytest.mark.parametrize("record", [b"{not json", b'{"a": 1}', b'["../x"]', b"\xff"])
def test_a_damaged_record_of_efgcut_files_is_named_and_nothing_is_deleted(capsys, tmp_path, record):
    folder = tmp_path / "r"
    folder.mkdir()
    (folder / "history.csv").write_text("mine\n")
    (folder / RECORD_FILE).write_bytes(record)
    code, _, err = cli(capsys, "run", "--quiet", *TINY_ARGS, "--out", str(folder))
    assert code == 2 and RECORD_FILE in err and "is damaged" in err and "deletes none" in err, err
    assert (folder / "history.csv").read_text() == "mine\n"


# --- atomic writes: through a link, never over a FIFO, a device or a stream -------------------


def test_an_atomic_write_goes_through_a_symbolic_link_and_keeps_it(tmp_path):
    target = tmp_path / "data" / "real.json"
    target.parent.mkdir()
    target.write_text("old")
    link = tmp_path / "link.json"
    link.symlink_to(target)
    write_json_atomic(link, {"a": 1})
    assert link.is_symlink() and json.loads(target.read_text()) == {"a": 1}
    chain = tmp_path / "chain.json"
    chain.symlink_to(link)
    write_text_atomic(chain, "x")
    assert chain.is_symlink() and link.is_symlink() and target.read_text() == "x"
    dangling = tmp_path / "new.json"
    dangling.symlink_to(tmp_path / "data" / "made.json")
    write_text_atomic(dangling, "made")
    assert dangling.is_symlink() and (tmp_path / "data" / "made.json").read_text() == "made"
    assert sorted(p.name for p in (tmp_path / "data").iterdir()) == ["made.json", "real.json"]  # no temporaries


def test_an_atomic_write_refuses_what_a_rename_would_destroy(tmp_path):
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    loop = tmp_path / "loop"
    loop.symlink_to(tmp_path / "loop2")
    (tmp_path / "loop2").symlink_to(loop)
    to_fifo = tmp_path / "to-fifo"
    to_fifo.symlink_to(fifo)
    nowhere = tmp_path / "nowhere.json"
    nowhere.symlink_to(tmp_path / "missing" / "x.json")
    to_stdout = tmp_path / "to-stdout.json"
    to_stdout.symlink_to("/dev/stdout")
    cases = {
        to_stdout: "a stream",
        Path("/dev/fd/1"): "a stream",
        fifo: "a FIFO",
        to_fifo: "a FIFO",
        Path("/dev/null"): "a character device",
        Path("/dev/stdout"): "",
        Path("/proc/self/fd/1"): "",
        loop: "loops",
        tmp_path: "a folder",
        nowhere: "whose folder does not exist",
    }
    for path, words in cases.items():
        with pytest.raises(FolderError, match=f"{path}: .*{words}.*Fix"):
            write_target(path)
        with pytest.raises(FolderError):
            write_text_atomic(path, "x")
    assert fifo.exists() and not fifo.is_file() and Path("/dev/null").is_char_device()
    if Path("/dev/shm").is_dir():  # a tmpfs under /dev is a folder of files like any other
        assert write_target(Path("/dev/shm") / "efgcut-test.json") == Path("/dev/shm") / "efgcut-test.json"
    assert not any(p.name.endswith(".tmp") for p in tmp_path.iterdir())


def test_the_cli_refuses_such_a_file_before_any_work(capsys, tmp_path):
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    for args in (
        ["verify", "--json", str(fifo)],
        ["bench", "--json", "/dev/stdout"],
        ["settings", "--write", str(fifo)],
    ):
        code, stdout, err = cli(capsys, *args)
        assert code == 2 and args[-1] in err and ("not a regular file" in err or "a stream" in err), err
        assert "passed" not in stdout


# --- folder paths that cannot become a folder -------------------------------------------------


def test_an_out_folder_behind_a_loop_a_dangling_link_or_a_file_is_named(capsys, tmp_path):
    loop = tmp_path / "loop"
    loop.symlink_to(tmp_path / "loop2")
    (tmp_path / "loop2").symlink_to(loop)
    dangling = tmp_path / "dangling"
    dangling.symlink_to(tmp_path / "gone")
    a_file = tmp_path / "file"
    a_file.write_text("x")
    cases = {loop: "loops", loop / "sub": "loops", dangling: "does not exist", dangling / "sub": "does not exist"}
    cases[a_file / "sub"] = "passes through a file"
    for folder, words in cases.items():
        with pytest.raises(FolderError, match=words):
            check_folder_path(folder)
        for command in (["run", "--quiet"], ["sweep", "--rake", "0"]):
            code, _, err = cli(capsys, *command, *TINY_ARGS, "--out", str(folder))
            assert code == 2 and str(folder) in err and words in err and "Fix" in err, err
        with pytest.raises(FolderError, match=words):
            run_sweep(folder, _tiny_sweep(), jobs=1)
    assert not (tmp_path / "gone").exists() and sorted(p.name for p in tmp_path.iterdir()) == [
        "dangling",
        "file",
        "loop",
        "loop2",
    ]


def test_a_link_to_a_folder_is_used_as_that_folder(tmp_path):
    real = tmp_path / "real"
    real.mkdir()
    link = tmp_path / "link"
    link.symlink_to(real)
    efgcut.simulate(**TINY).save(link / "run", vtk=False, figures=False)
    assert (real / "run" / "summary.json").exists() and efgcut.load_run(link / "run").chip_complete is not None


# --- standard streams ---------------------------------------------------------------------------


class _Pipe(io.StringIO):
    """A stream whose reader leaves after `limit` characters, as `| head -c N` does."""

    def __init__(self, limit: int, encoding: str = "utf-8"):
        super().__init__()
        self.limit, self._encoding = limit, encoding

    @property
    def encoding(self):
        return self._encoding

    def write(self, text):
        text.encode(self._encoding)  # UnicodeEncodeError, as a stream of that encoding
        if self.tell() + len(text) > self.limit:
            raise BrokenPipeError(32, "Broken pipe")
        return super().write(text)


def test_a_guarded_stream_spells_what_it_cannot_encode_and_drops_output_once_its_reader_left():
    stream = GuardedStream(_Pipe(60, "ascii"))
    stream.write("advance 2.50 µm, θ = 45°, 3 × 2 … done\n")
    assert stream.getvalue() == "advance 2.50 um, theta = 45 deg, 3 x 2 ... done\n" and not stream.reader_gone
    stream.write("x" * 100)
    assert stream.reader_gone
    stream.write("more")
    stream.flush()
    assert encodable("é ß µm θ", "ascii") == "e ? um theta" and encodable("µm θ", "latin-1") == "µm theta"


def _run(args, **kwargs):
    env = {**os.environ, **kwargs.pop("env", {})}
    return subprocess.run(args, capture_output=True, text=True, env=env, timeout=120, **kwargs)


def test_an_ascii_stdout_gets_the_results_spelled_in_ascii(tmp_path):
    done = _run(
        efgcut_args("run", "--no-vtk", *TINY_ARGS, "--out", str(tmp_path / "r-θ")),
        env={"PYTHONIOENCODING": "ascii"},
    )
    assert done.returncode == 0, done.stderr
    assert "Traceback" not in done.stderr and " um" in done.stdout and "r-theta" in done.stdout
    assert (tmp_path / "r-θ" / "summary.json").exists()
    bad = _run(
        efgcut_args("run", "--set", "rake_deg=99", "--out", str(tmp_path / "θ")), env={"PYTHONIOENCODING": "ascii"}
    )
    assert bad.returncode == 2 and "Traceback" not in bad.stderr and "rake_deg" in bad.stderr


def test_a_closed_stdout_neither_tracebacks_nor_costs_the_run_its_folder(tmp_path):
    folder = tmp_path / "piped"
    shell = f"{' '.join(efgcut_args('run', '--no-vtk', *TINY_ARGS, '--out', str(folder)))} | head -c 10"
    piped = subprocess.run(["bash", "-c", shell + "; exit ${PIPESTATUS[0]}"], capture_output=True, timeout=120)
    assert piped.returncode == CLOSED_OUTPUT_STATUS and piped.stderr == b"", piped.stderr
    assert efgcut.load_run(folder).chip_complete is not None
    # a reader that has gone before efgcut writes (`true` exits at once, efgcut's start takes
    # longer): with `head -1` the whole listing could fit into the pipe before head closed it, and
    # then nothing was closed (exit 0, seen under load)
    listing = subprocess.run(
        ["bash", "-c", " ".join(efgcut_args("settings")) + " | true; exit ${PIPESTATUS[0]}"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert listing.returncode == CLOSED_OUTPUT_STATUS and listing.stderr == ""
    shut = subprocess.run(
        ["bash", "-c", " ".join(efgcut_args("run", "--no-vtk", *TINY_ARGS, "--out", str(tmp_path / "s"))) + " >&-"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert shut.returncode == 0 and "Traceback" not in shut.stderr, shut.stderr
    assert efgcut.load_run(tmp_path / "s").chip_complete is not None
    assert sorted(p.name for p in (tmp_path / "s").iterdir() if not p.name.startswith(".")) == [
        "damage.png",
        "forces.png",
        "history.csv",
        "run.log",
        "summary.json",
    ]


def test_an_atomic_write_gives_the_file_the_users_permissions_without_touching_the_umask(tmp_path, monkeypatch):
    """The file gets 0666 less the umask, as any file the user creates, and the umask is never set
    (setting it to read it would race with the ParaView writer's threads creating files)."""
    import os

    old = os.umask(0o027)
    try:
        monkeypatch.setattr(os, "umask", lambda *a: pytest.fail("the umask was set"))
        write_text_atomic(tmp_path / "a.txt", "x")
    finally:
        monkeypatch.undo()
        os.umask(old)
    assert (tmp_path / "a.txt").stat().st_mode & 0o777 == 0o640
    assert (tmp_path / "a.txt").read_text() == "x" and not list(tmp_path.glob(".*.tmp"))
