"""``hexplan render``: png and gif replays of logged episodes, and clear errors for bad inputs."""

from __future__ import annotations

import json
import textwrap

import pytest
from PIL import Image

from hexplan.cli.app import main


@pytest.fixture(scope="module")
def log(tmp_path_factory):
    d = tmp_path_factory.mktemp("render")
    arena = d / "arena.yaml"
    arena.write_text(textwrap.dedent("""
        name: render
        layout: {radius: 4}
        obstacles: [20, 21, 30, 31]
        capture: {rule: same-cell}
    """))
    path = d / "run.jsonl"
    assert main(["run", str(arena), "-p", "shortest-path", "-n", "2", "--seed", "2", "-q", "--log", str(path)]) == 0
    return path


def steps_of(path, episode):
    return [r for r in map(json.loads, path.read_text().splitlines()) if r.get("type") == "step" and r["episode"] == episode]


def test_png_is_the_last_frame(log, tmp_path, capsys):
    out = tmp_path / "ep.png"
    assert main(["render", str(log), "--out", str(out)]) == 0
    with Image.open(out) as im:
        assert im.format == "PNG" and im.size[0] > 300 and im.size[1] > 300
        colours = im.convert("RGB").getcolors(maxcolors=1 << 20)
        assert len(colours) > 20  # not a blank canvas: tiles, heat map, paths


def test_gif_replays_every_step(log, tmp_path):
    out = tmp_path / "ep.gif"
    assert main(["render", str(log), "--out", str(out), "--episode", "1", "--fps", "10", "--dpi", "50"]) == 0
    with Image.open(out) as im:
        assert im.format == "GIF"
        assert im.n_frames == len(steps_of(log, 1)) + 1  # one per decision, plus the end


@pytest.mark.parametrize("content, message", [
    ("not json at all\n{}\n", "not a JSON line"),
    ('{"type": "step", "episode": 0}\n', "not a `hexplan run --log` file"),
    ("", "no run header"),
])
def test_bad_logs_are_clear_errors(tmp_path, capsys, content, message):
    bad = tmp_path / "bad.jsonl"
    bad.write_text(content)
    code = main(["render", str(bad), "--out", str(tmp_path / "x.png")])
    err = capsys.readouterr().err
    assert code != 0 and message in err and "Traceback" not in err


def test_unknown_episode_format_and_missing_file(log, tmp_path, capsys):
    assert main(["render", str(log), "--out", str(tmp_path / "x.png"), "--episode", "9"]) != 0
    assert "episodes: 0, 1" in capsys.readouterr().err
    assert main(["render", str(log), "--out", str(tmp_path / "x.bmp")]) == 2
    assert ".png" in capsys.readouterr().err
    assert main(["render", str(tmp_path / "missing.jsonl"), "--out", str(tmp_path / "x.png")]) != 0
    assert "cannot read the log" in capsys.readouterr().err


def test_a_log_cut_mid_line_still_renders(log, tmp_path):
    """A run killed while writing a record: the picture is that of every complete record before the cut."""
    lines = log.read_text().splitlines(keepends=True)
    last0 = max(i for i, line in enumerate(lines) if json.loads(line).get("episode") == 0 and json.loads(line)["type"] == "step")
    cut, whole = tmp_path / "cut.jsonl", tmp_path / "whole.jsonl"
    cut.write_text("".join(lines[:last0]) + lines[last0][: len(lines[last0]) // 2])
    whole.write_text("".join(lines[:last0]))
    assert main(["render", str(cut), "--out", str(tmp_path / "cut.png"), "--episode", "0"]) == 0
    assert main(["render", str(whole), "--out", str(tmp_path / "whole.png"), "--episode", "0"]) == 0
    assert main(["render", str(log), "--out", str(tmp_path / "full.png"), "--episode", "0"]) == 0
    with Image.open(tmp_path / "cut.png") as a, Image.open(tmp_path / "whole.png") as b, Image.open(tmp_path / "full.png") as c:
        cut_px, whole_px, full_px = (im.convert("RGB").tobytes() for im in (a, b, c))
        assert len(a.convert("RGB").getcolors(maxcolors=1 << 20)) > 20  # a drawing, not a blank canvas
    assert cut_px == whole_px  # the partial line is dropped, nothing else
    assert cut_px != full_px  # and the picture really is of the records before the cut
