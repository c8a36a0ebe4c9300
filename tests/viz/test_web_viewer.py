"""A comparison's recording as a student sees it in Rerun's web viewer (headless Chromium): the
panel that holds every run's z1 draws each run in its own colour, the colour of its PNG."""

from __future__ import annotations

import socket
import subprocess
import time
import urllib.parse

import numpy as np
import pytest

from fosc_mj.run import compare
from fosc_mj.scenario import SCENARIOS
from fosc_mj.viz import palette
from fosc_mj.viz.live import rerun_executable
from tests import browser


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _pixels_near(image: np.ndarray, rgb: tuple[int, int, int], tolerance: int = 40) -> int:
    return int(np.sum(np.all(np.abs(image[..., :3].astype(int) - rgb) <= tolerance, axis=-1)))


@pytest.mark.slow
def test_the_z1_panel_of_a_comparison_shows_each_run_in_its_own_colour(tmp_path):
    from PIL import Image

    sync_playwright = browser.sync_playwright()
    runs = compare.compare(SCENARIOS["paper"].replace(duration_s=2.0), ("arc", "pid"))
    path = compare.save_recording(runs, tmp_path / "compare.rrd")
    grpc, web = _free_port(), _free_port()
    cmd = [str(rerun_executable()), "--serve-web", "--bind", "127.0.0.1", "--port", str(grpc)]
    server = subprocess.Popen(
        [*cmd, "--web-viewer-port", str(web), str(path)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    arc, pid = palette.CONTROLLER["arc"], palette.CONTROLLER["pid"]
    shot = tmp_path / "viewer.png"
    found = {}
    try:
        source = urllib.parse.quote(f"rerun+http://127.0.0.1:{grpc}/proxy", safe="")
        with sync_playwright() as p:
            chromium = browser.launch(p)
            page = chromium.new_page(viewport={"width": 1400, "height": 1000})
            deadline = time.monotonic() + 90
            while True:  # the server takes a moment to listen, the viewer to stream and draw
                try:
                    page.goto(f"http://127.0.0.1:{web}/?url={source}")
                    break
                except Exception:
                    if time.monotonic() > deadline:
                        raise
                    time.sleep(0.5)
            while time.monotonic() < deadline:
                page.wait_for_timeout(2_000)
                page.screenshot(path=str(shot))
                image = np.asarray(Image.open(shot).convert("RGB"))
                # the viewer draws on a canvas: the z1 view is the first one, below the toolbar,
                # in the top quarter of the page (the blueprint's first of four rows)
                z1_view = image[40 : image.shape[0] // 4]
                found = {"arc": _pixels_near(z1_view, arc), "pid": _pixels_near(z1_view, pid)}
                if min(found.values()) > 200:
                    break
            chromium.close()
    finally:
        server.terminate()
        server.wait(timeout=10)
    assert arc != pid
    assert found["arc"] > 200 and found["pid"] > 200, f"pixels of each run's colour in the z1 view: {found}"
