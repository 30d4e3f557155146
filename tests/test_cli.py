import json
import subprocess
import sys


def run(*args):
    return subprocess.run([sys.executable, "-m", "efgcut.cli", *args], capture_output=True, text=True)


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


def test_bad_option_exits_non_zero_without_traceback():
    res = run("bench", "--nodes", "abc")
    assert res.returncode == 2
    assert "Traceback" not in res.stderr and "--nodes" in res.stderr
