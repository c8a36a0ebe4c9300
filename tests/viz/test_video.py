"""`--video` renders headless, decodes with the same library, at 50 Hz, and its frames change."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from fosc_mj import cli
from fosc_mj.viz import video
from tests.support import ENV, fosc

# Rendering runs in a child process: an OpenGL context in the suite's own process would meet
# whatever GL state earlier tests left there (a failing driver aborts the whole process).
HEADLESS = {k: v for k, v in ENV.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
PROBE = "from fosc_mj.teaching import replay; replay.gl_context(16, 16).free()"


def _renders() -> str | None:
    probe = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True, env=HEADLESS, timeout=120)
    if probe.returncode != 0:  # no EGL/OSMesa on this machine
        return f"no OpenGL backend for offscreen rendering ({probe.stderr.strip().splitlines()[-1:]})"
    return None


def test_run_video_writes_a_decodable_mp4_at_50_hz(tmp_path):
    reason = _renders()
    if reason:
        pytest.skip(reason)
    path = tmp_path / "arc.mp4"
    done = fosc("run", "--duration-s", "0.6", "--video", str(path), env=HEADLESS)
    assert done.returncode == 0, done.stderr
    assert f"video written to {path}" in done.stdout
    frames = video.read_frames(path)
    assert len(frames) == 30  # 0.6 s at 50 Hz
    assert frames[0].shape == (360, 640, 3)
    first, last = frames[0].astype(int), frames[-1].astype(int)
    assert np.abs(first - last).mean() > 0.1  # the carts moved, the caption changed
    # y_d's yellow post stands on the rail (red and green high, blue low, after H.264's rounding)
    yellow = (first[..., 0] > 180) & (first[..., 1] > 150) & (first[..., 2] < 90)
    assert yellow.sum() > 20


def test_demo_video(tmp_path):
    reason = _renders()
    if reason:
        pytest.skip(reason)
    path = tmp_path / "demo.mp4"
    args = ("demo", "unmatched", "--duration-s", "0.2", "--out", str(tmp_path), "--video", str(path))
    done = fosc(*args, env=HEADLESS)
    assert done.returncode == 0, done.stderr
    assert len(video.read_frames(path)) == 10


def test_mujoco_gl_disable_leaves_the_video_its_own_backend(tmp_path, monkeypatch):
    """MUJOCO_GL=disable (what importing fosc_mj.env sets for dm_control) turns MuJoCo's renderer
    off, not a video's: the backend is chosen as if it were unset, and the video renders."""
    from fosc_mj.teaching import replay

    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.delenv("MUJOCO_GL", raising=False)
    unset = replay.gl_backend()
    for off in ("disable", "OFF", "0"):
        monkeypatch.setenv("MUJOCO_GL", off)
        assert replay.gl_backend() == unset in ("egl", "osmesa")
    monkeypatch.setenv("MUJOCO_GL", "osmesa")
    assert replay.gl_backend() == "osmesa"  # a named backend is kept
    reason = _renders()
    if reason:
        pytest.skip(reason)
    path = tmp_path / "disabled.mp4"
    done = fosc("run", "--duration-s", "0.2", "--video", str(path), env=HEADLESS | {"MUJOCO_GL": "disable"})
    assert done.returncode == 0, done.stderr
    assert len(video.read_frames(path)) == 10


def test_a_bad_suffix_is_one_line_before_any_run(capsys):
    assert cli.main(["run", "--video", "out.avi"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--video" in err and ".mp4" in err
    assert cli.main(["demo", "unmatched", "--video", "out.gif"]) == 2
    assert ".mp4" in capsys.readouterr().err


def test_caption_draws_on_the_frame():
    frame = np.zeros((90, 160, 3), np.uint8)
    drawn = video.caption(frame, ["z1 = +0.1 mm"])
    assert drawn.shape == frame.shape and drawn.max() == 255 and frame.max() == 0


def test_ctrl_c_while_encoding_keeps_the_frames_so_far_as_a_valid_mp4(tmp_path):
    def frames():
        for i in range(100):
            if i == 7:
                raise KeyboardInterrupt  # what SIGINT raises between two frames
            yield np.full((90, 160, 3), 20 * i, np.uint8), [f"frame {i}"]

    seen = []
    with pytest.raises(KeyboardInterrupt, match="holds the first 7 frames"):
        video.write(tmp_path / "cut.mp4", frames(), 50.0, progress=seen.append)
    assert seen == list(range(1, 8))
    assert len(video.read_frames(tmp_path / "cut.mp4")) == 7
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cut.mp4"]  # moved into place, no temporary left
