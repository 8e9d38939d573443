"""`compliant render`: a short real run drawn headless (MUJOCO_GL=egl or osmesa), its frames and its MP4 checked.

The run is task1-parallel shortened (no identification, 0.1 m/s on the circle: 9 s of run time, ~2 s
wall); the frames come from a window of it. What is checked is what a viewer of the video would
see: the frame is not blank, robot 1's pixels move between two times, the overlay is drawn, the MP4
decodes back to the expected number of frames; and the CLI's bad inputs exit 2 with one line.
"""

from __future__ import annotations

import builtins
import os
import sys

import numpy as np
import pytest

from compliant.app.cli import main
from compliant.errors import ConfigError
from compliant.tasks.experiments import load_config
from compliant.tasks.runner import run_experiment
from compliant.viewer.render import FrameRenderer, camera_names, render_video
from compliant.viewer.scene import Replay

# CI installs the test extra (imageio-ffmpeg with it): there a missing encoder fails, elsewhere it skips
imageio_ffmpeg = __import__("imageio_ffmpeg") if os.environ.get("CI") == "true" else pytest.importorskip("imageio_ffmpeg")

SHORT = ["identification.enabled=false", "circle.peak_speed_mps=0.1"]
W, H = 320, 240


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("render") / "task1"
    run_experiment(load_config("task1-parallel", overrides=SHORT, seed=0), d, progress=False, figures=False)
    return d


@pytest.fixture(scope="module")
def replay(run_dir):
    return Replay.from_run(run_dir)


@pytest.fixture(scope="module")
def frames(replay):
    """Frames at two times of the circle (robot 1's tip a few cm apart), with and without the overlay."""
    circle = [i for i in replay.rows(fps=10) if replay.signals(i)["phase"] == 3]
    a, b = circle[0], circle[len(circle) // 2]
    with FrameRenderer(replay, W, H, "tool") as fr:
        out = {"a": fr.frame(a), "b": fr.frame(b), "rows": (a, b)}
        fr.overlay = False
        out["a_plain"] = fr.frame(a)
    return out


def test_a_frame_is_not_blank(frames):
    img = frames["a"]
    assert img.shape == (H, W, 3) and img.dtype == np.uint8
    assert img.std() > 20  # not one colour
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 50


def test_the_arm_moves_between_two_times(frames, replay):
    a, b = frames["rows"]
    assert np.linalg.norm(replay.signals(a)["p"] - replay.signals(b)["p"]) > 0.02  # the tip went a few cm
    da = np.abs(frames["a_plain"].astype(int) - frames["a"].astype(int)).sum(axis=2) > 0  # the overlay's pixels
    with FrameRenderer(replay, W, H, "cell", overlay=False) as fr:
        fa, fb, fa2 = fr.frame(a), fr.frame(b), fr.frame(a)
    np.testing.assert_array_equal(fa, fa2)  # the same row draws the same frame: what differs is the motion
    moved = np.abs(fa.astype(int) - fb.astype(int)).sum(axis=2) > 30
    assert moved.sum() > 50, "robot 1's pixels did not move between the two rows"
    assert da.any()


def test_the_overlay_is_drawn(frames):
    diff = np.abs(frames["a"].astype(int) - frames["a_plain"].astype(int)).sum(axis=2) > 0
    rows = np.where(diff.any(axis=1))[0]
    assert diff.sum() > 500  # text of time, phase and force
    assert rows.max() > H // 2 and rows.min() < H // 4  # values at the bottom left, the run's label at the top


def test_a_short_mp4_decodes_to_its_frame_count(replay, tmp_path):
    out = tmp_path / "short.mp4"
    s = render_video(replay, out, fps=10, camera="cell", t_from=5.0, t_to=6.0, size=(W, H))
    assert s.frames == 11
    reader = imageio_ffmpeg.read_frames(str(out))
    meta = next(reader)
    assert tuple(meta["size"]) == (W, H)
    decoded = [np.frombuffer(f, np.uint8).reshape(H, W, 3) for f in reader]
    assert len(decoded) == 11
    assert decoded[0].std() > 20
    # upright: the floor (light grey) fills the bottom rows, the sky (black) the top ones
    assert decoded[0][-10:].mean() > decoded[0][:10].mean()


def test_cameras_unknown_name_lists_the_valid_ones(replay):
    names = camera_names(replay.model)
    assert names[:2] == ["cell", "tool"]
    with pytest.raises(ConfigError, match="valid: cell, tool, front, side, top"):
        FrameRenderer(replay, W, H, "nope")


def _cli_bad(capsys, args, where):
    before = sorted(p.name for p in where.iterdir())
    try:
        status = main(args)
    except SystemExit as e:  # argparse's own usage errors
        status = e.code
    assert status == 2
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("compliant: "), err
    assert "Traceback" not in err and out == ""
    assert sorted(p.name for p in where.iterdir()) == before  # nothing written
    return lines[0]


def test_cli_bad_inputs_exit_2_with_one_line_and_write_nothing(run_dir, tmp_path, capsys):
    out = str(tmp_path / "v.mp4")
    nolog = tmp_path / "nolog"
    nolog.mkdir()
    (nolog / "config.toml").write_text((run_dir / "config.toml").read_text())
    assert "has no log" in _cli_bad(capsys, ["render", str(nolog), "--out", out], tmp_path)
    assert "not a run directory" in _cli_bad(capsys, ["render", str(tmp_path), "--out", out], tmp_path)
    assert "valid: cell, tool" in _cli_bad(capsys, ["render", str(run_dir), "--out", out, "--camera", "nope"], tmp_path)
    assert "outside the log's time range" in _cli_bad(capsys, ["render", str(run_dir), "--out", out, "--from", "99"], tmp_path)
    assert "before" in _cli_bad(capsys, ["render", str(run_dir), "--out", out, "--from", "3", "--to", "2"], tmp_path)
    assert ".mp4" in _cli_bad(capsys, ["render", str(run_dir), "--out", str(tmp_path / "v.avi")], tmp_path)
    assert "--size" in _cli_bad(capsys, ["render", str(run_dir), "--out", out, "--size", "640"], tmp_path)
    assert "--fps" in _cli_bad(capsys, ["render", str(run_dir), "--out", out, "--fps", "0"], tmp_path)


def test_cli_renders_a_window(run_dir, tmp_path, capsys):
    out = tmp_path / "w.mp4"
    assert main(["render", str(run_dir), "--out", str(out), "--from", "6", "--to", "6.5", "--fps", "10",
                 "--size", "160x120", "--camera", "top"]) == 0
    o, err = capsys.readouterr()
    assert "6 frames" in o and out.is_file()
    assert "100% (frame 6/6)" in err  # not a terminal: one progress line per 10 %


def test_missing_encoder_is_one_line_naming_the_extra(run_dir, tmp_path, monkeypatch, capsys):
    real_import = builtins.__import__

    def no_imageio(name, *a, **kw):
        if name == "imageio_ffmpeg":
            raise ImportError("No module named 'imageio_ffmpeg'")
        return real_import(name, *a, **kw)

    monkeypatch.delitem(sys.modules, "imageio_ffmpeg", raising=False)
    monkeypatch.setattr(builtins, "__import__", no_imageio)
    line = _cli_bad(capsys, ["render", str(run_dir), "--out", str(tmp_path / "v.mp4")], tmp_path)
    assert "pip install 'compliant[view]'" in line


def test_no_gl_back_end_is_one_line_naming_the_packages(run_dir, tmp_path, monkeypatch, capsys):
    from compliant.viewer import render

    def fails(gl, w, h):
        raise OSError(f"lib for {gl}: cannot open shared object file")

    monkeypatch.setattr(render, "_context", fails)
    monkeypatch.delenv("MUJOCO_GL", raising=False)
    monkeypatch.delenv("DISPLAY", raising=False)
    assert main(["render", str(run_dir), "--out", str(tmp_path / "v.mp4"), "--quiet"]) == 1
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "egl: lib for egl" in lines[0] and "osmesa: lib for osmesa" in lines[0]
    assert "libegl1 libgl1-mesa-dri" in lines[0] and "libosmesa6" in lines[0]
    assert not (tmp_path / "v.mp4").exists()


def test_bench_section_reports_render_speed_beside_its_floor(monkeypatch):
    """The bench's render section, small (160x120, 4 s of run time): its rows, its target, its tables."""
    from compliant import bench
    from compliant.bench import render as bench_render
    from compliant.bench.markdown import to_markdown

    monkeypatch.setattr(bench_render, "SIZE", (160, 120))
    monkeypatch.setattr(bench_render, "ENCODE_CLIP", 10)
    res = bench.run(quick=True, sections=("render",))
    assert not res["errors"], res["errors"]
    sec = res["sections"]["render"]
    names = [r["name"] for r in sec["rows"]]
    assert names[0] == "draw, empty scene (floor)" and names[-1] == "render_video"
    assert sec["rows"][0]["x_floor"] == 1.0 and sec["frames"] == 121
    assert sec["x_real_time"] == sec["rows"][-1]["frames_per_s"] / 30.0
    (t,) = [t for t in res["targets"] if t["metric"] == "x real time"]
    assert t["limit"] == 3.0 and t["relation"] == ">=" and t["value"] == sec["x_real_time"]
    assert "compliant render, 160x120 at 30 fps" in bench.format_report(res)
    assert "**compliant render** (160x120" in to_markdown(res)


def test_a_failed_render_leaves_an_earlier_video_as_it_was(replay, tmp_path):
    """The video goes to a hidden file beside `out`, renamed at the end: while it renders `out` is not
    there (or is the earlier file), and a failure part-way leaves the earlier file and no partial one."""
    from compliant.viewer import render

    out = tmp_path / "v.mp4"
    out.write_bytes(b"an earlier video")
    seen = []

    def progress(k, n):
        seen.append(out.read_bytes())
        if k == 3:
            raise RuntimeError("interrupted")

    with pytest.raises(RuntimeError, match="interrupted"):
        render.render_video(replay, out, fps=10, t_from=5.0, t_to=6.0, size=(W, H), progress=progress)
    assert seen == [b"an earlier video"] * 3
    assert out.read_bytes() == b"an earlier video"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["v.mp4"]  # no partial file left
    s = render.render_video(replay, out, fps=10, t_from=5.0, t_to=6.0, size=(W, H))
    assert s.frames == 11 and out.stat().st_size > 1000
    assert sorted(p.name for p in tmp_path.iterdir()) == ["v.mp4"]
