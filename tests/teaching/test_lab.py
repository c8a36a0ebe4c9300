"""`fosc-mj lab`: the knobs build the runs the command line would (same numbers, same one-line
messages), and the page, driven in headless Chromium, reruns and redraws when a slider moves, shows
a demo's note, downloads a recording, listens on 127.0.0.1 only and stops on Ctrl-C."""

from __future__ import annotations

import contextlib
import math
import os
import signal
import socket
import subprocess
import sys
import time
import urllib.request

import pytest

from fosc_mj.errors import ConfigError
from fosc_mj.run.single import run_scenario
from fosc_mj.scenario import apply_settings, resolve
from fosc_mj.teaching.lab import knobs
from tests.browser import launch, sync_playwright

SHORT = 1.0  # s per run: the numbers are compared, not judged


def numbers(run) -> dict:
    """A run's metrics without its wall time (the one value that differs between two runs)."""
    return {k: v for k, v in run.metrics.to_dict().items() if k != "wall_time_s"}


def test_a_gain_knob_is_the_cli_setting_of_that_gain_times_its_factor():
    choice = knobs.Choice(scenario="paper", controllers=("arc", "pid"), duration_s=SHORT,
                          gain_log10={("arc", "k1"): 0.25, ("pid", "kp_v_per_m"): -0.5})  # fmt: skip
    runs = knobs.runs_of(choice).runs
    paper = resolve("paper")
    arc = apply_settings(paper, [f"arc.k1={paper.arc.k1 * 10**0.25!r}"]).replace(duration_s=SHORT)
    pid = apply_settings(paper, [f"pid.kp_v_per_m={paper.pid.kp_v_per_m * 10**-0.5!r}"]).replace(duration_s=SHORT)
    assert list(runs) == ["arc", "pid"]
    assert numbers(runs["arc"]) == numbers(run_scenario(arc, "arc"))
    assert numbers(runs["pid"]) == numbers(run_scenario(pid, "pid"))
    unmoved = knobs.runs_of(knobs.Choice(scenario="paper", controllers=("arc",), duration_s=SHORT)).runs["arc"]
    assert numbers(unmoved) != numbers(runs["arc"])


def test_the_adaptation_rates_move_together_and_an_effect_knob_is_the_cli_effect():
    paper = resolve("paper")
    choice = knobs.Choice(controllers=("arc",), duration_s=SHORT, gain_log10={("arc", "gamma"): -1.0},
                          effect=("motor_lag", "time_constant_s", 0.01))  # fmt: skip
    expected = apply_settings(paper, [f"arc.gamma={[g * 10.0**-1.0 for g in paper.arc.gamma]!r}"])
    expected = expected.replace(duration_s=SHORT, effects={"motor_lag": {"time_constant_s": 0.01}})
    assert numbers(knobs.runs_of(choice).runs["arc"]) == numbers(run_scenario(expected, "arc"))
    assert set(knobs.gain_knobs(paper, "arc")) >= {"k1", "k2", "k3", "k4", "gamma"}


def _cli_error(*args: str) -> str:
    done = subprocess.run([sys.executable, "-m", "fosc_mj", "run", "--duration-s", "0.1", *args],
                          capture_output=True, text=True, timeout=120)  # fmt: skip
    assert done.returncode == 2, done.stderr
    return done.stderr.strip().removeprefix("fosc-mj: error: ")


@pytest.mark.parametrize(
    ("choice", "cli"),
    [
        (knobs.Choice(settings=("arc.k1=true",)), ("--set", "arc.k1=true")),
        (knobs.Choice(effect=("motor_lag", "time_constant_s", 5.0)), ("--effect", "motor_lag:time_constant_s=5.0")),
        (knobs.Choice(settings=("reference.nowhere=1",)), ("--set", "reference.nowhere=1")),
    ],
)  # fmt: skip
def test_a_bad_value_is_the_command_lines_own_one_line_message(choice, cli):
    with pytest.raises(ConfigError) as caught:
        knobs.runs_of(choice)
    assert str(caught.value) == _cli_error(*cli)


def test_knobs_the_page_could_send_wrong_are_one_line():
    for choice, words in [
        (knobs.Choice(duration_s=0.0), "duration 0.0 s is invalid"),
        (knobs.Choice(controllers=()), "no controller chosen"),
        (knobs.Choice(gain_log10={("arc", "k1"): 3.0}), "gain factor 10^3.0 is invalid"),
        (knobs.Choice(gain_log10={("arc", "nothing"): 0.5}), "gain arc.nothing has no knob"),
    ]:
        with pytest.raises(ConfigError) as caught:
            knobs.runs_of(choice)
        assert words in str(caught.value) and "allowed:" in str(caught.value)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextlib.contextmanager
def _lab(folder, env: dict | None = None):
    """`fosc-mj lab` as a person starts it (Ctrl-C not ignored), on a free port, in `folder`:
    (process, url, port) once it answers."""
    port = _free_port()
    process = subprocess.Popen(
        [sys.executable, "-m", "fosc_mj", "lab", "--port", str(port), "--no-browser"], cwd=folder, text=True,
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
        env=None if env is None else {**os.environ, **env},
    )  # fmt: skip
    url = f"http://127.0.0.1:{port}/"
    deadline, up = time.monotonic() + 60, False
    while not up and time.monotonic() < deadline and process.poll() is None:
        with contextlib.suppress(OSError):
            urllib.request.urlopen(url, timeout=5).close()
            up = True
        time.sleep(0.3)
    if not up:
        process.kill()
        out, err = process.communicate()
        pytest.fail(f"fosc-mj lab never answered at {url}: {err[-500:]}")
    try:
        yield process, url, port
    finally:
        if process.poll() is None:
            process.kill()
            process.communicate()


@pytest.fixture
def lab_server(tmp_path):
    with _lab(tmp_path) as started:
        yield started


def _rms(page) -> dict[str, float]:
    cells = page.locator(".lab-metrics tr[data-run]")
    return {cells.nth(i).get_attribute("data-run"): float(cells.nth(i).locator("td.rms").inner_text())
            for i in range(cells.count())}  # fmt: skip


def _wait_for(predicate, what: str, timeout_s: float = 60.0):
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        value = predicate()
        if value:
            return value
        time.sleep(0.2)
    raise AssertionError(f"the page never showed {what}")


@pytest.mark.slow
def test_the_page_reruns_when_a_slider_moves_and_stops_on_ctrl_c(lab_server):
    process, url, port = lab_server
    psutil = pytest.importorskip("psutil")
    listening = {c.laddr.ip for c in psutil.Process(process.pid).net_connections(kind="inet")
                 if c.status == psutil.CONN_LISTEN}  # fmt: skip
    assert listening == {"127.0.0.1"}, listening
    with sync_playwright()() as p:
        browser = launch(p)
        page = browser.new_page(viewport={"width": 1700, "height": 1000})
        page.goto(url)
        page.wait_for_selector(".lab-metrics td.rms", timeout=60_000)
        before = _rms(page)
        assert set(before) == {"arc", "pid"} and all(v > 0 for v in before.values())
        # the page's numbers are the run's own: ARC and PID on paper for the default 5 s
        paper = resolve("paper").replace(duration_s=5.0)
        assert math.isclose(before["arc"], run_scenario(paper, "arc").metrics.e_rms_m * 1000, rel_tol=1e-3)

        handle = page.locator(".noUi-handle").first  # the first gain slider: arc.k1
        box = handle.bounding_box()
        page.mouse.move(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)
        page.mouse.down()
        page.mouse.move(box["x"] + 60, box["y"] + box["height"] / 2, steps=5)
        page.mouse.up()
        after = _wait_for(lambda: (r := _rms(page)) and r["arc"] != before["arc"] and r, "a new RMS for arc")
        assert after["pid"] == before["pid"]  # only ARC's gain moved

        link = page.locator(".lab-download a").get_attribute("href")
        with urllib.request.urlopen(f"http://127.0.0.1:{port}{link}", timeout=30) as response:
            recording = response.read()
        assert recording[:4] == b"RRF2" and len(recording) > 10_000

        page.locator("input[type=text]").first.fill("arc.k1=true")
        page.keyboard.press("Enter")
        message = _wait_for(lambda: page.locator(".lab-message span").all_inner_texts(), "an error")
        assert message[0] == "fosc-mj: error: " + _cli_error("--set", "arc.k1=true")
        assert _rms(page) == after  # the last good runs stay

        page.locator("input[type=text]").first.fill("")
        page.keyboard.press("Enter")
        page.locator("select").first.select_option("why_adapt")
        note = _wait_for(lambda: page.locator(".lab-note pre").all_inner_texts(), "the demo's note", 120)
        assert "Why adapt?" in note[0]
        browser.close()
    process.send_signal(signal.SIGINT)
    out, err = process.communicate(timeout=10)
    assert process.returncode == 130, (out, err)
    assert "Traceback" not in err, err


def test_a_demo_without_knobs_moved_shows_its_own_runs_and_with_them_says_so():
    from fosc_mj.teaching.demos import DEMOS

    own = knobs.runs_of(knobs.Choice(demo="why_adapt", duration_s=SHORT))
    built = DEMOS.lookup("why_adapt").build(SHORT, None)
    assert own.note == DEMOS.lookup("why_adapt").note(built.facts)
    assert {k: numbers(r) for k, r in own.runs.items()} == {k: numbers(r) for k, r in built.runs.items()}
    moved = knobs.runs_of(knobs.Choice(demo="why_adapt", duration_s=SHORT, gain_log10={("arc", "k1"): 0.5}))
    assert moved.note.startswith(knobs.KNOBS_MOVED) and list(moved.runs) == list(own.runs)


def test_the_settings_box_splits_at_commas_outside_brackets():
    assert knobs.split_settings(" arc.k1=20, arc.gamma=[1, 2, 3,4,5,6] ,, final_window_s=4 ") == (
        "arc.k1=20",
        "arc.gamma=[1, 2, 3,4,5,6]",
        "final_window_s=4",
    )
