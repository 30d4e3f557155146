import json
import os
import subprocess
import sys

import pytest
from conftest import cli

import efgcut.bench
import efgcut.verification
from efgcut.bench import in_child
from efgcut.errors import Interrupted
from efgcut.verification import Check, cantilever_study, checks


def run(*args):
    return subprocess.run([sys.executable, "-m", "efgcut.cli", *args], capture_output=True, text=True)


@pytest.mark.slow
def test_verify_writes_json_and_passes(tmp_path):
    out = tmp_path / "v.json"
    res = run("verify", "--json", str(out))
    assert res.returncode == 0, res.stdout + res.stderr
    data = json.loads(out.read_text())
    assert data["checks"] and all(c["passed"] for c in data["checks"])
    assert all(isinstance(c["passed"], bool) and "name" in c for c in data["checks"])
    cant = data["cantilever"]
    for key in ("nodes", "h", "l2_error", "energy_error", "l2_rate", "energy_rate"):
        assert key in cant
    assert len(cant["nodes"]) == len(cant["l2_error"]) >= 5
    assert "passed, 0 failed" in res.stdout


def _small_suite(extra=()):
    """A suite shaped as run_all's, of real checks on small problems (the whole suite: the slow test)."""

    def run_all(*args, **kwargs):
        found = [checks.check_mls_consistency("cubic", "circular"), checks.check_neighbours("circular"), *extra]
        study = cantilever_study((5, 9, 13), "cubic")
        return {
            "checks": [c.as_dict() for c in found],
            "cantilever": {"by_weight": {"cubic": study}},
            "passed": all(c.passed for c in found),
            "seconds": 0.5,
        }

    return run_all


def test_verify_prints_each_check_and_writes_them_as_json(capsys, tmp_path, monkeypatch):
    monkeypatch.setattr(efgcut.verification, "run_all", _small_suite())
    out = tmp_path / "v.json"
    code, stdout, err = cli(capsys, "verify", "--json", str(out))
    assert code == 0, err
    assert "2 passed, 0 failed" in stdout and f"wrote {out}" in stdout
    assert "Timoshenko cantilever, cubic spline" in stdout and "rates: L2" in stdout
    data = json.loads(out.read_text(), parse_constant=lambda c: pytest.fail(f"non-standard {c}"))
    assert [c["name"] for c in data["checks"]] == [c["name"] for c in _small_suite()()["checks"]]
    assert all(c["passed"] is True for c in data["checks"])
    assert data["cantilever"]["by_weight"]["cubic"]["nodes"] == [85, 297, 637]


def test_verify_exits_1_when_a_check_fails(capsys, tmp_path, monkeypatch):
    failing = Check("made to fail", False, {"error": 1.0})
    monkeypatch.setattr(efgcut.verification, "run_all", _small_suite([failing]))
    code, stdout, _ = cli(capsys, "verify", "--json", str(tmp_path / "v.json"))
    assert code == 1 and "2 passed, 1 failed" in stdout and "FAIL" in stdout
    assert json.loads((tmp_path / "v.json").read_text())["checks"][-1]["passed"] is False


def test_bad_option_exits_non_zero_without_traceback():
    res = run("bench", "--nodes", "abc")
    assert res.returncode == 2
    assert "Traceback" not in res.stderr and "--nodes" in res.stderr


def test_a_benchmark_process_that_dies_is_an_error_naming_how(capsys, monkeypatch):
    assert in_child(divmod, 7, 2) == (3, 1)
    assert "killed by SIGABRT" in in_child(os.abort)["error"]
    monkeypatch.setattr(efgcut.bench, "run_cutting_isolated", lambda settings, reference: in_child(os._exit, 9))
    code, _, err = cli(capsys, "bench", "--no-reference")
    assert code == 2 and "exited with status 9" in err and "Fix:" in err and "Traceback" not in err


def _interrupted(*args, **kwargs):
    raise Interrupted()  # what the SIGINT handler of main raises


@pytest.mark.parametrize(
    "command, patch, kept",
    [
        (["verify"], (efgcut.verification, "run_all"), "verify writes its --json file only when"),
        (["bench", "--core", "--nodes", "100"], (efgcut.bench, "run_ladder"), "bench writes its --json file only"),
        (["bench", "--no-reference"], (efgcut.bench, "run_cutting_isolated"), "bench writes its --json file only"),
        (["bench", "--sweep", "paper-forces"], (efgcut.bench, "bench_sweep"), "temporary files"),
    ],
)
def test_an_interrupt_says_what_the_command_kept(capsys, monkeypatch, command, patch, kept):
    monkeypatch.setattr(*patch, _interrupted)
    code, _, err = cli(capsys, *command)
    assert code == 130 and "interrupted" in err and kept in err
    assert "sweep keeps" not in err and "Traceback" not in err


def test_an_interrupted_report_says_what_it_kept(capsys, monkeypatch, tmp_path):
    import efgcut.studies
    import efgcut.studies.sweep

    monkeypatch.setattr(efgcut.studies.sweep, "check_results_file", lambda folder: "")
    monkeypatch.setattr(efgcut.studies, "build_report", _interrupted)
    code, _, err = cli(capsys, "report", str(tmp_path))
    assert code == 130 and "interrupted" in err and "results are kept" in err and "report/" in err
