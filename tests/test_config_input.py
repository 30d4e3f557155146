"""Configuration that must not be read silently wrong (issue 19, class 5): a value of the wrong
kind (a boolean, a date, a table, lists in lists) is refused naming the key and where it is; a
setting given twice in one place is refused naming both; between places one rule holds for
every command (the command line over the config file over a --study); a file's layout is
explained when it is not followed. Property-based tests drive the text and TOML parsers with
arbitrary input: a value or an EfgcutError, never anything else.
"""

import json
import math
import re
import string
import tempfile
from pathlib import Path
from typing import Literal, get_origin

import pytest
from conftest import cli
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from efgcut.cli.run import run_settings
from efgcut.cutting.config import CuttingCase, load_config, make_case, parse_setting, parse_values
from efgcut.errors import EfgcutError, SettingError
from efgcut.studies.grid import STUDIES, build_sweep

TINY = "nodes = 300\nmax_advance_mm = 0.01\n"


def _toml(tmp_path: Path, text: str, name: str = "c.toml", bom: bool = False) -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8-sig" if bom else "utf-8")
    return path


def _number_fields():
    for name, field in CuttingCase.model_fields.items():
        # choices and text settings (a material's name, a file) have messages of their own
        if get_origin(field.annotation) is not Literal and field.annotation not in (str, str | None):
            yield name


# --- a value of the wrong kind ------------------------------------------------------------------


@pytest.mark.parametrize("name", list(_number_fields()))
def test_a_boolean_is_no_number_for_any_setting_in_the_api_and_in_a_file(tmp_path, name):
    default = CuttingCase.model_fields[name].default
    value = (default[0], True, *default[2:]) if isinstance(default, tuple) else True
    with pytest.raises(SettingError, match=rf"setting '{name}'.*true/false value, not a"):
        make_case(**{name: value})
    written = f"{name} = [{default[0]}, true]" if isinstance(default, tuple) else f"{name} = false"
    path = _toml(tmp_path, f"# a comment\n[case]\n{written}\n")
    with pytest.raises(EfgcutError, match=rf"{path}, line 3 \(under \[case\]\): {name}: .*true/false.*Fix: give"):
        load_config(path)


@pytest.mark.parametrize(
    "text, key, words",
    [
        ("rake_deg = 1979-05-27\n", "rake_deg", "date or time"),
        ("[case]\nfriction = 07:32:00\n", "friction", "date or time"),
        ("chips = 1979-05-27T07:32:00Z\n", "chips", "date or time"),
        ("normal_strength = [1, 1979-05-27]\n", "normal_strength", "date or time"),
        ("rake_deg = {value = 5}\n", "rake_deg", "inline table"),
        ("rake_deg = [5]\n", "rake_deg", "nested 1 deep where this key takes one value"),
        ('nodes = "300"\n', "nodes", "text in quotes, where nodes takes a number"),
        ('[case]\nevent_ratio = "0.9"\n', "event_ratio", "text in quotes"),
        ('normal_strength = [59, "87"]\n', "normal_strength", "text in quotes"),
        ("normal_strength = [[59, 60]]\n", "normal_strength", "nested 2 deep"),
        ("[sweep]\nrake_deg = [0, 1979-05-27]\n", "rake_deg", "date or time"),
        ("[sweep]\nchips = [1, true]\n", "chips", "true/false"),
        ("[sweep]\nrake_deg = [[0]]\n", "rake_deg", "nested"),
        ("[sweep]\nnormal_strength = [[[1]]]\n", "normal_strength", "nested"),
        ("[sweep]\ntheta = [{a = 1}]\n", "theta", "inline table"),
    ],
)
def test_values_of_a_kind_no_setting_takes_are_named_with_their_line(capsys, tmp_path, text, key, words):
    path = _toml(tmp_path, text)
    line = next(i for i, t in enumerate(text.splitlines(), start=1) if t.startswith(key))
    for command in (["settings"], ["run", "--quiet"], ["sweep"]):
        if command[0] != "sweep" and "[sweep]" in text:
            continue
        out = [] if command[0] == "settings" else ["--out", str(tmp_path / "o")]
        code, _, err = cli(capsys, *command, "--config", str(path), *out)
        assert code == 2 and f"{path}, line {line}" in err and key in err and words in err and "Fix" in err, err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("depth", [3_000, 200, 3])
@pytest.mark.parametrize("table", ["", "[sweep]\n", "[case]\n"])
def test_deeply_nested_lists_are_a_message_not_a_recursion_error(capsys, tmp_path, depth, table):
    path = _toml(tmp_path, f"{table}rake_deg = {'[' * depth}1{']' * depth}\n")
    code, _, err = cli(capsys, "sweep", "--config", str(path), "--out", str(tmp_path / "o"))
    assert code == 2 and str(path) in err and "nested" in err and "Fix" in err, err
    assert "RecursionError" not in err


def test_a_utf8_byte_order_mark_is_accepted(capsys, tmp_path):
    plain = load_config(_toml(tmp_path, f"rake_deg = 7\n[case]\n{TINY}", "plain.toml"))
    marked = _toml(tmp_path, f"rake_deg = 7\n[case]\n{TINY}", "bom.toml", bom=True)
    assert marked.read_bytes().startswith(b"\xef\xbb\xbf")
    assert load_config(marked) == plain == {"rake_deg": 7, "nodes": 300, "max_advance_mm": 0.01}
    sweep_file = _toml(tmp_path, f"{TINY}[sweep]\nrake_deg = [0, 5]\n", "sweep.toml", bom=True)
    assert build_sweep(None, {}, sweep_file).axes == {"rake_deg": [0, 5]}
    code, _, err = cli(capsys, "settings", "--config", str(marked))
    assert code == 0, err


@pytest.mark.parametrize(
    "text, words",
    [
        ("[[case]]\nrake_deg = 5\n[[case]]\nrake_deg = 10\n", "[[case]] is an array of tables"),
        ("[[sweep]]\nrake_deg = [5]\n", "[[sweep]] is an array of tables"),
        ("case = 5\n", "[case] must be a table"),
        ("[tool]\nrake_deg = 5\n", "[tool] is not a table efgcut reads"),
        ("[case.tool]\nrake_deg = 5\n", "[case.tool] is not a table efgcut reads"),
    ],
)
def test_a_file_that_does_not_follow_the_layout_is_told_the_layout(capsys, tmp_path, text, words):
    path = _toml(tmp_path, text)
    for command in ("run", "sweep", "settings"):
        code, _, err = cli(capsys, command, "--config", str(path))
        assert code == 2 and str(path) in err and words in err, err
        assert "at the top level or under one [case] table" in err


def test_a_sweep_table_given_to_a_one_case_command_says_which_command_reads_it(capsys, tmp_path):
    path = _toml(tmp_path, f"{TINY}[sweep]\nrake_deg = [0, 5]\n")
    for command in ("run", "settings"):
        code, _, err = cli(capsys, command, "--config", str(path))
        assert code == 2 and "read by `efgcut sweep` only" in err and f"efgcut sweep --config {path}" in err


def test_a_short_name_in_a_file_is_pointed_to_its_setting(tmp_path):
    for short, name in (("rake", "rake_deg"), ("fibre_angle", "fibre_angle_deg"), ("theta", "fibre_angle_deg")):
        with pytest.raises(EfgcutError, match=rf"unknown key\(s\) {short}\. .*{short} is {name} here"):
            load_config(_toml(tmp_path, f"{short} = 5\n"))


# --- a setting given twice in one place -------------------------------------------------------


@pytest.mark.parametrize("key, value", [("rake_deg", "10"), ("nodes", "400"), ("weight", '"quartic"')])
def test_a_key_at_the_top_level_and_under_case_is_refused_naming_both_lines(capsys, tmp_path, key, value):
    path = _toml(tmp_path, f"{key} = {value}\nfriction = 0.4\n\n[case]\nheight_mm = 5\n{key} = {value}\n")
    for command in ("run", "sweep", "settings"):
        code, _, err = cli(capsys, command, "--config", str(path))
        assert code == 2 and f"{key} is given twice, at the top level (line 1) and under [case] (line 6)" in err


@pytest.mark.parametrize(
    "first, second", [("rake_deg", "rake"), ("theta", "fibre_angle_deg"), ("fibre-angle", "theta"), ("nodes", "nodes")]
)
def test_one_setting_twice_in_a_sweep_table_is_refused_naming_both_lines(tmp_path, first, second):
    if first == second:  # TOML itself refuses a key defined twice, with its line
        path = _toml(tmp_path, f'[sweep]\n"{first}" = [1200]\n{second} = [1300]\n')
        with pytest.raises(EfgcutError, match="does not parse.*line 3"):
            build_sweep(None, {}, path)
        return
    path = _toml(tmp_path, f'{TINY}[sweep]\n"{first}" = [0, 5]\n{second} = [10]\n')
    with pytest.raises(EfgcutError, match=r"given twice, as config file .*line 4 .*\[sweep\].* and as .*line 5"):
        build_sweep(None, {}, path)


@pytest.mark.parametrize("fixed", ["rake_deg = 5\n", "[case]\nrake_deg = 5\n"])
def test_a_setting_both_fixed_and_swept_in_one_file_is_refused_naming_both(tmp_path, fixed):
    path = _toml(tmp_path, f"{fixed}[sweep]\nrake = [0, 10]\n")
    where = "at the top level, line 1" if fixed.startswith("rake") else "under [case], line 2"
    with pytest.raises(
        EfgcutError, match=re.escape(f"rake_deg is given twice, as a fixed value ({where}) and as an axis")
    ):
        build_sweep(None, {}, path)


@pytest.mark.parametrize(
    "args, words",
    [
        (["--rake", "5", "--set", "rake_deg=10"], ["--rake 5", "--set rake_deg=10"]),
        (["--set", "theta=10", "--set", "fibre_angle_deg=20"], ["--set theta=10", "--set fibre_angle_deg=20"]),
        (["--nodes", "300", "--set", "nodes=400"], ["--nodes 300", "--set nodes=400"]),
        (["--set", "friction=0.1", "--set", "friction=0.2"], ["--set friction=0.1", "--set friction=0.2"]),
    ],
)
def test_a_setting_given_twice_on_the_command_line_is_refused_naming_both_in_every_command(
    capsys, tmp_path, args, words
):
    for command in ("run", "sweep", "settings"):
        if command == "settings" and args[0] != "--set":
            continue
        out = [] if command == "settings" else ["--out", str(tmp_path / "o")]
        code, _, err = cli(capsys, command, *args, *out)
        assert code == 2 and "is given twice" in err, (command, err)
        assert words[0].split()[0] in err and words[1] in err, err
    assert not (tmp_path / "o").exists()


# --- one rule between places: command line > config file > --study > defaults ----------------


def test_the_command_line_overrides_the_file_in_run_and_settings_and_says_so(capsys, tmp_path):
    path = _toml(tmp_path, f"rake_deg = 5\nfriction = 0.3\n{TINY}")
    settings, notes = run_settings(path, ["friction=0.4"], {"rake_deg": 10.0})
    assert settings["rake_deg"] == 10.0 and settings["friction"] == 0.4 and settings["nodes"] == 300
    assert len(notes) == 2 and all("(command line) replaces" in n and str(path) in n for n in notes)
    code, _, err = cli(capsys, "settings", "--config", str(path), "--set", "friction=0.4")
    assert code == 0, err


def test_the_same_rule_orders_a_sweeps_study_file_and_command_line(tmp_path):
    path = _toml(tmp_path, f"rake_deg = 5\n{TINY}[sweep]\nfibre_angle_deg = [15, 45]\n")
    sweep = build_sweep("paper-forces", {}, path)
    # the file's fixed rake replaces the study's rake axis; its fibre angles replace the study's
    assert sweep.axes == {"fibre_angle_deg": [15, 45]} and sweep.base["rake_deg"] == 5
    assert any("rake_deg = 5 of the config file" in n and "--study paper-forces" in n for n in sweep.notes)
    sweep = build_sweep("paper-forces", {"rake": "0,10", "theta": "90"}, path)
    assert sweep.axes == {"rake_deg": [0.0, 10.0], "fibre_angle_deg": [90.0]} and "rake_deg" not in sweep.base
    assert all("of the command line replaces" in n for n in sweep.notes[-2:])
    assert (
        build_sweep("paper-forces", {}, None).axes == STUDIES["paper-forces"]
        and not build_sweep("paper-forces", {}, None).notes
    )


def test_the_command_line_wins_over_the_file_in_run_as_in_sweep(capsys, tmp_path):
    path = _toml(tmp_path, f"rake_deg = 5\n{TINY}")
    code, stdout, err = cli(
        capsys, "run", "--quiet", "--no-vtk", "--config", str(path), "--rake", "3", "--out", str(tmp_path / "r")
    )
    assert code == 0, err
    assert "--rake 3" in stdout and "replaces rake_deg = 5" in stdout
    import json

    assert json.loads((tmp_path / "r" / "summary.json").read_text())["inputs"]["rake_deg"] == 3.0
    sweep = build_sweep(None, {"rake": "3"}, path)
    assert sweep.axes == {"rake_deg": [3.0]} and "rake_deg" not in sweep.base


# --- property-based: the parsers give a value or an EfgcutError, never anything else -----------

FAST = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
KEYS = sorted(CuttingCase.model_fields) + ["rake", "theta", "fibre-angle", "nodes", "chips", "bogus"]


@FAST
@given(key=st.sampled_from(KEYS), text=st.text(max_size=40))
def test_parse_setting_and_parse_values_give_a_value_or_an_efgcut_error(key, text):
    for parse in (parse_setting, parse_values):
        try:
            parse(key, text)
        except EfgcutError:
            pass


@FAST
@given(values=st.lists(st.floats(allow_nan=False, allow_infinity=False, width=64), min_size=1, max_size=8))
def test_a_sweep_list_reads_back_the_numbers_written_each_once(values):
    parsed = parse_values("rake", ",".join(repr(v) for v in values))
    expected = []
    for v in values:
        if v + 0.0 not in expected:
            expected.append(v + 0.0)
    assert parsed == expected and all(math.copysign(1, v) == 1 for v in parsed if v == 0)


@FAST
@given(text=st.text(alphabet=string.printable + "[]{}=\"'.#\n\ufeff\u00b5\u03b8", max_size=120))
def test_any_text_as_a_config_file_gives_settings_or_an_efgcut_error(text):
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "c.toml"
        path.write_text(text, encoding="utf-8")
        for tables in ((), ("sweep",)):
            try:
                data = load_config(path, extra_tables=tables)
            except EfgcutError:
                continue
            assert set(data) <= set(CuttingCase.model_fields) | set(tables)


NUMBERS = [n for n in _number_fields() if get_origin(CuttingCase.model_fields[n].annotation) is not tuple]


@FAST
@given(
    chosen=st.dictionaries(
        st.sampled_from(NUMBERS),
        st.one_of(st.integers(-(10**6), 10**6), st.floats(allow_nan=False, allow_infinity=False)),
        max_size=6,
    ),
    under_case=st.booleans(),
)
def test_settings_written_to_a_file_read_back_as_written(chosen, under_case):
    text = ("[case]\n" if under_case else "") + "".join(f"{k} = {v!r}\n" for k, v in chosen.items())
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "c.toml"
        path.write_text(text, encoding="utf-8")
        assert load_config(path) == chosen


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return json.dumps(v) if isinstance(v, str) else repr(v)


SCALARS = st.one_of(
    st.integers(-100, 20_000),
    st.floats(-200, 200),
    st.booleans(),
    st.sampled_from(["cubic", "quartic", "seed", "nonlocal", "x"]),
)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    fixed=st.dictionaries(st.sampled_from(KEYS), SCALARS, max_size=3),
    swept=st.dictionaries(
        st.sampled_from(KEYS), st.one_of(SCALARS, st.lists(st.one_of(SCALARS, st.lists(SCALARS)), max_size=3))
    ),
)
def test_any_sweep_file_gives_a_sweep_or_an_efgcut_error(fixed, swept):
    text = "".join(f'"{k}" = {_toml_value(v)}\n' for k, v in {"nodes": 300, **fixed}.items())
    text += "[sweep]\n" + "".join(f'"{k}" = {_toml_value(v)}\n' for k, v in swept.items())
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "s.toml"
        path.write_text(text, encoding="utf-8")
        try:
            sweep = build_sweep(None, {}, path, max_cases=50)
        except EfgcutError:
            return
    assert all(isinstance(v, list) and v for v in sweep.axes.values())
    assert all(not isinstance(x, bool) for v in sweep.axes.values() for x in v)


def test_a_bad_item_of_a_table_setting_is_blamed_on_that_setting_with_an_example():
    from efgcut.errors import EfgcutError

    with pytest.raises(EfgcutError) as caught:
        parse_setting("degradation_transverse", "[1.0,0.01,0.01]")
    message = str(caught.value)
    assert "'degradation_transverse'" in message and "'E1'" not in message
    assert "--set degradation_transverse=1,0.01,0.2" in message
    assert parse_setting("degradation_transverse", "1.0,0.01,0.01") == ("degradation_transverse", (1.0, 0.01, 0.01))
