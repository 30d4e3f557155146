"""The film of a cut: a run with --animate keeps one frame per converged state and writes a GIF
with that many frames; `efgcut animate` draws it again from the frames it kept, and refuses a
folder that is not a run, or a run that kept no frames, with a message."""

import json

import numpy as np
import pytest
from conftest import cli
from PIL import Image

from efgcut.io.film import FRAMES_FILE, GIF_FILE, Frames
from efgcut.io.folder import foreign_names

TINY = ["--nodes", "300", "--set", "max_advance_mm=0.01", "--quiet", "--no-vtk"]


def _gif_frames(path) -> int:
    with Image.open(path) as im:
        return im.n_frames


@pytest.fixture(scope="module")
def animated_run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("film") / "run"
    from efgcut.cutting.config import make_case
    from efgcut.runner import run_case

    case = make_case(nodes=300, max_advance_mm=0.01)
    out = run_case(case, folder, show_progress=False, vtk=False, figures=False, animate=True)
    return out


def test_an_animated_run_writes_one_frame_per_converged_increment(animated_run):
    folder, history = animated_run.folder, animated_run.result.history
    frames = Frames.load(folder / FRAMES_FILE)
    # the start, then every converged increment (the last one is the final state)
    assert len(frames.advance) == len(history) + 1 >= 3
    np.testing.assert_allclose(frames.advance[1:], [r["advance_mm"] for r in history])
    np.testing.assert_allclose(frames.forces[1:, 0], [r["Fc_N_per_mm"] for r in history])
    assert _gif_frames(folder / GIF_FILE) == len(frames.advance)
    own = json.loads((folder / ".efgcut-files").read_text())
    assert {FRAMES_FILE, GIF_FILE} <= set(own) and own[-1] == "summary.json"  # summary.json still last


def test_the_frames_hold_the_displacements_of_the_window_and_the_failure_modes(animated_run):
    frames = Frames.load(animated_run.folder / FRAMES_FILE)
    result = animated_run.result
    assert frames.u.shape == (len(frames.advance), len(frames.points), 2) and not frames.u[0].any()
    assert frames.code[0].max() == 0  # nothing has failed at the start
    if result.chip_complete:  # the last frame is the state that completed the chip
        assert frames.code[-1].max() > 0 and frames.chips[-1] == 1


def test_efgcut_animate_draws_the_film_again_at_a_chosen_step(animated_run, capsys):
    folder = animated_run.folder
    frames = Frames.load(folder / FRAMES_FILE)
    code, out, err = cli(capsys, "animate", str(folder), "--every-um", "2", "--fps", "4")
    assert code == 0, err
    chosen = frames.pick(2.0)
    assert 2 <= len(chosen) < len(frames.advance) and chosen[0] == 0 and chosen[-1] == len(frames.advance) - 1
    assert _gif_frames(folder / GIF_FILE) == len(chosen) and f"{len(chosen)} frames" in out
    assert not foreign_names(folder) and not list(folder.glob(".*.tmp"))  # the film is the run's own


def test_animate_refuses_a_folder_that_is_not_a_run_and_a_run_without_frames(tmp_path, capsys):
    (tmp_path / "notes").mkdir()
    code, _, err = cli(capsys, "animate", str(tmp_path / "notes"))
    assert code == 2 and "is not a finished run" in err and "Traceback" not in err
    code, _, err = cli(capsys, "animate", str(tmp_path / "missing"))
    assert code == 2 and "is not a folder" in err
    code, _, _ = cli(capsys, "run", *TINY, "--out", str(tmp_path / "plain"))
    assert code == 0
    code, _, err = cli(capsys, "animate", str(tmp_path / "plain"))
    assert code == 2 and "kept no frames" in err and "--animate" in err


def test_efgcut_run_animate_names_the_film(tmp_path, capsys):
    code, out, err = cli(capsys, "run", *TINY, "--animate", "--out", str(tmp_path / "r"))
    assert code == 0, err
    assert "film:" in out and (tmp_path / "r" / GIF_FILE).is_file()


def test_a_long_cut_keeps_a_bounded_record_with_its_first_and_last_states():
    from efgcut.cutting.config import make_case
    from efgcut.cutting.model import build_model
    from efgcut.cutting.simulation import simulate
    from efgcut.io.film import FrameRecorder

    model = build_model(make_case(nodes=300, max_advance_mm=0.01))
    recorder = FrameRecorder(model, max_frames=4)
    result = simulate(model, progress=recorder.add)
    recorder.finish(result.final, int(result.chip_complete))
    assert len(result.history) > 5 and recorder.stride > 1
    assert len(recorder.frames) <= 5 + 1
    assert recorder.frames[0]["advance"] == 0.0 and recorder.frames[-1]["advance"] == result.final.advance
    advances = [f["advance"] for f in recorder.frames]
    assert advances == sorted(advances)
