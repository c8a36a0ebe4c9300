"""`fosc-mj lab` as a web server left open beside other pages: it answers only its own page on a
loopback name, refuses session ids and websocket origins it did not make, deletes files only in its
own folder, runs nothing for a bare GET, bounds and coalesces each page's runs, and stops at once
on Ctrl-C or SIGTERM, mid-run too."""

from __future__ import annotations

import http.client
import signal
import threading
import time
from pathlib import Path

import pytest
from bokeh.document import Document
from bokeh.events import DocumentReady

from fosc_mj.catalog.controllers import CONTROLLERS
from fosc_mj.errors import ConfigError
from fosc_mj.scenario import resolve
from fosc_mj.teaching.lab import knobs
from fosc_mj.teaching.lab.page import LabPage, make_document
from fosc_mj.teaching.lab.runner import Runner
from fosc_mj.teaching.lab.server import recording_path, trusted
from tests.browser import launch, sync_playwright
from tests.teaching.test_lab import _lab, _wait_for

FOREIGN = "evil.example"


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    """One lab for the HTTP tests, started with an environment that tries to widen its origins."""
    folder = tmp_path_factory.mktemp("lab")
    with _lab(folder, env={"BOKEH_ALLOW_WS_ORIGIN": f"{FOREIGN}:1,{FOREIGN}"}) as started:
        yield started


def _get(port: int, path: str = "/", **headers: str) -> tuple[int, str]:
    connection = http.client.HTTPConnection("127.0.0.1", port, timeout=30)
    try:
        connection.request("GET", path, headers=headers)
        response = connection.getresponse()
        return response.status, response.read().decode(errors="replace")
    finally:
        connection.close()


def _websocket_status(port: int, origin: str) -> int:
    status, _ = _get(port, "/ws", Connection="Upgrade", Upgrade="websocket", Origin=origin,
                     **{"Sec-WebSocket-Version": "13", "Sec-WebSocket-Key": "dGhlIHNhbXBsZSBub25jZQ=="})  # fmt: skip
    return status


def test_a_session_id_the_client_picks_is_refused_so_no_file_of_its_naming_is_deleted(lab, tmp_path):
    process, url, port = lab
    victim = tmp_path / "victim.rrd"
    victim.write_bytes(b"keep me")
    for chosen in (str(victim.with_suffix("")), "../../" + victim.stem, "plainname"):
        status, _ = _get(port, "/?bokeh-session-id=" + chosen)
        assert status == 403, chosen
    status, _ = _get(port, "/", **{"Bokeh-Session-Id": str(victim.with_suffix(""))})
    assert status == 403
    assert _get(port, "/")[0] == 200  # the lab's own sessions still open
    assert victim.read_bytes() == b"keep me"


def test_a_recording_path_is_a_page_key_inside_the_labs_folder(tmp_path):
    key = "0123456789abcdef" * 2
    assert recording_path(tmp_path, key) == (tmp_path / f"{key}.rrd").resolve()
    for forged in ("../" + key, "/etc/passwd", key + "/..", "x" * 32, key.upper(), ""):
        with pytest.raises(ValueError):
            recording_path(tmp_path, forged)


def test_only_loopback_hosts_and_the_labs_own_pages_are_answered(lab):
    process, url, port = lab
    assert _get(port, "/", Host=f"{FOREIGN}:{port}")[0] == 403  # DNS rebinding
    status, body = _get(port, "/", Host=f"{FOREIGN}:{port}")
    assert "refused; allowed: the lab's own page" in body and "\n" == body[-1] and body.count("\n") == 1
    assert _get(port, "/", Host=f"localhost:{port}")[0] == 200
    # another site's <img src> or <iframe> of the lab: refused by the browser's fetch metadata
    for dest in ("image", "iframe", "script", "empty"):
        status, _ = _get(
            port, "/", **{"Sec-Fetch-Site": "cross-site", "Sec-Fetch-Mode": "no-cors", "Sec-Fetch-Dest": dest}
        )
        assert status == 403, dest
    assert _get(port, "/", **{"Sec-Fetch-Site": "same-site", "Sec-Fetch-Dest": "image"})[0] == 403
    # a person's click on a link to it, or the address typed
    clicked = {"Sec-Fetch-Site": "cross-site", "Sec-Fetch-Mode": "navigate", "Sec-Fetch-Dest": "document",
               "Sec-Fetch-User": "?1"}  # fmt: skip
    assert _get(port, "/", **clicked)[0] == 200
    assert _get(port, "/", **{"Sec-Fetch-Site": "none", "Sec-Fetch-Mode": "navigate"})[0] == 200


def test_trusted_reads_the_host_name_and_the_fetch_metadata():
    assert trusted("127.0.0.1", {}) and trusted("localhost", {"Sec-Fetch-Site": "same-origin"})
    assert not trusted(FOREIGN, {}) and not trusted("127.0.0.2", {}) and not trusted("localhost.evil.example", {})
    assert not trusted("localhost", {"Sec-Fetch-Site": "cross-site", "Sec-Fetch-Mode": "navigate",
                                     "Sec-Fetch-Dest": "iframe", "Sec-Fetch-User": "?1"})  # fmt: skip


def test_the_websocket_origins_are_the_labs_own_whatever_the_environment_says(lab):
    process, url, port = lab
    assert _websocket_status(port, f"http://{FOREIGN}:1") == 403
    assert _websocket_status(port, f"http://{FOREIGN}") == 403
    assert _websocket_status(port, f"http://127.0.0.1:{port}") == 101  # then closed: no session token


def test_a_page_runs_nothing_until_its_websocket_reports_the_document_ready():
    runner, pages, dropped = Runner(), {}, []
    doc = Document()
    make_document(pages, runner, lambda key: f"/recording/{key}.rrd", dropped.append)(doc)
    ((key, page),) = pages.items()
    assert runner.idle(5) and runner.jobs_run == 0 and page.outcome is None  # a GET builds the page only
    doc.callbacks.trigger_event(DocumentReady())
    assert runner.idle(60) and runner.jobs_run == 1
    for callback in doc.session_callbacks:  # what the session's loop would run next
        callback.callback()
    assert page.outcome is not None and set(page.outcome.runs) == {"arc", "pid"}


def test_a_burst_of_changes_runs_the_job_under_way_and_the_latest_one_only():
    runner, release, order = Runner(), threading.Event(), []

    def job(name: str):
        def run():
            if name == "a0":
                release.wait(10)
            order.append(name)
            return name

        return run

    runner.submit("a", job("a0"), lambda value: None)
    _wait_for(lambda: runner.busy, "the first job under way", 10)
    for i in range(1, 200):
        runner.submit("a", job(f"a{i}"), lambda value: None)
        if i == 100:
            runner.submit("b", job("b"), lambda value: None)
    release.set()
    assert runner.idle(10)
    assert order == ["a0", "a199", "b"]  # "a" was queued before "b": it keeps its place


def test_a_page_given_200_slider_values_while_runs_are_under_way_runs_once_with_the_last():
    runner, gate = Runner(), threading.Event()
    runner.submit("another tab", lambda: gate.wait(30), lambda value: None)  # the runs thread is busy
    _wait_for(lambda: runner.busy, "the other tab's runs under way", 10)
    page = LabPage("/recording/x.rrd", runner, lambda callback: callback())
    for value in [1.0 + 0.05 * (i % 19) for i in range(199)] + [2.5]:
        page.duration.value = value
        page.update()
    gate.set()
    assert runner.idle(60)
    assert runner.jobs_run == 2 and page.updates == 1  # the other tab's job, then this page's once
    assert all(run.result.t_s[-1] > 2.4 for run in page.outcome.runs.values())


def test_each_change_is_bounded_by_steps_and_periods_not_only_by_duration():
    for settings, what in [(("engine.timestep_s=1e-5", "control_period_s=1e-5"), "1,000,000 engine steps"),
                           (("engine.timestep_s=2e-6",), "engine steps")]:  # fmt: skip
        with pytest.raises(ConfigError) as caught:
            knobs.runs_of(knobs.Choice(settings=settings))
        assert what in str(caught.value) and "allowed: at most" in str(caught.value), caught.value
    # what the page's own knobs can ask for fits: every controller for the slider's 20 s
    every = [resolve("paper").replace(duration_s=20.0) for _ in CONTROLLERS]
    knobs.check_cost(every)
    with pytest.raises(ConfigError, match="control periods"):
        knobs.check_cost([resolve("paper").replace(duration_s=20.0, control_period_s=1e-4)] * 2)


@pytest.mark.slow
@pytest.mark.parametrize("signum, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_ctrl_c_or_sigterm_mid_run_stops_the_lab_at_once(tmp_path, signum, code):
    with _lab(tmp_path) as (process, url, port), sync_playwright()() as p:
        browser = launch(p)
        page = browser.new_page()
        page.goto(url)
        page.wait_for_selector(".lab-metrics td.rms", timeout=60_000)
        # about 500,000 engine steps: a second or more of runs
        page.locator("input[type=text]").first.fill("engine.timestep_s=2e-5")
        page.keyboard.press("Enter")
        _wait_for(lambda: page.locator(".lab-running").count(), "the runs under way", 30)
        time.sleep(0.2)
        sent = time.monotonic()
        process.send_signal(signum)
        out, err = process.communicate(timeout=30)
        waited = time.monotonic() - sent
        browser.close()
    assert process.returncode == code, (out, err)
    assert waited < 1.0, waited
    assert "Traceback" not in err, err
    assert not list(Path(tmp_path).iterdir())  # nothing left behind in the working folder


def test_the_docs_page_states_the_budget_the_lab_applies():
    from fosc_mj.teaching.page import DOCS_PAGE_HEADER

    text = " ".join(DOCS_PAGE_HEADER.split())
    assert f"at most {knobs.MAX_STEPS:,} engine steps and {knobs.MAX_PERIODS:,} control periods" in text
    every = len(CONTROLLERS) * round(20.0 / resolve("paper").engine.timestep_s)
    assert f"every controller for 20 s at the default 1 ms is {every:,}" in text


@pytest.mark.slow
def test_in_chromium_another_sites_frame_of_the_lab_is_refused_and_a_click_on_a_link_opens_it(tmp_path):
    """What Chromium itself sends: a page of another origin that frames the lab gets the refusal;
    a person's click on a link to the lab on that page opens the lab, which runs."""
    import functools
    import http.server

    with _lab(tmp_path) as (process, url, port), sync_playwright()() as p:
        site = tmp_path / "site"
        site.mkdir()
        (site / "frame.html").write_text(f'<iframe id="lab" src="{url}" width="600" height="300"></iframe>')
        (site / "link.html").write_text(f'<a id="go" href="{url}">the lab</a>')
        handler = functools.partial(http.server.SimpleHTTPRequestHandler, directory=str(site))
        other = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)  # another origin: another port
        threading.Thread(target=other.serve_forever, daemon=True).start()
        try:
            browser = launch(p)
            page = browser.new_page()
            page.goto(f"http://127.0.0.1:{other.server_port}/frame.html")
            frame = _wait_for(lambda: next((f for f in page.frames if f.url.startswith(url)), None), "the frame", 30)
            _wait_for(lambda: "this request is refused" in frame.content(), "the refusal in the frame", 30)
            page.goto(f"http://127.0.0.1:{other.server_port}/link.html")
            page.click("#go")
            page.wait_for_selector(".lab-metrics td.rms", timeout=60_000)  # the lab opened and ran
            browser.close()
        finally:
            other.shutdown()
