"""Live streaming: chunks of <= 0.1 s that add up to the buffers; sinks bind to loopback only."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from fosc_mj.run.single import run_scenario, theta_reference
from fosc_mj.scenario import Scenario
from fosc_mj.viz import readback
from fosc_mj.viz.live import LiveSink, LiveStream, rerun_executable, stop
from tests.support import ENV


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def listening_addresses(port: int) -> set[str]:
    """Local addresses with a socket listening on `port` (from /proc/net/tcp, IPv4)."""
    found = set()
    for line in Path("/proc/net/tcp").read_text().splitlines()[1:]:
        local, state = line.split()[1], line.split()[3]
        address, hex_port = local.split(":")
        if state == "0A" and int(hex_port, 16) == port:
            found.add(socket.inet_ntoa(bytes.fromhex(address)[::-1]))
    return found


def connections_to(port: int) -> int:
    """Established IPv4 connections whose remote end is `port` (from /proc/net/tcp)."""
    count = 0
    for line in Path("/proc/net/tcp").read_text().splitlines()[1:]:
        remote, state = line.split()[2], line.split()[3]
        if state == "01" and int(remote.split(":")[1], 16) == port:
            count += 1
    return count


def wait_for(condition, timeout_s: float = 120.0) -> bool:
    """Poll `condition` until it holds (a loaded machine may take long to start a process)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(0.05)
    return False


class FileLiveStream(LiveStream):
    """The live chunking (0.1 s), into a file sink, so the test can read back what was streamed."""

    def __init__(self, path: Path):
        super().__init__(LiveSink(save_path=str(path), chunk_s=0.1))
        self.chunks = 0

    def __call__(self, result, rows):
        self.chunks += 1
        super().__call__(result, rows)


def test_streamed_chunks_add_up_to_the_buffers_exactly(tmp_path):
    stream = FileLiveStream(tmp_path / "live.rrd")
    scenario = Scenario().replace(duration_s=1.05)
    run = run_scenario(scenario, progress=stream)
    assert not (tmp_path / "live.rrd").exists()  # written under a temporary name until it is whole
    assert stream.finish(run.result, run.provenance(), theta_reference(scenario)) == tmp_path / "live.rrd"
    assert stream.chunks == 10  # one chunk per 0.1 s of simulated time; the last 0.05 s at finish
    assert sorted(p.name for p in tmp_path.iterdir()) == ["live.rrd"]  # no temporary left
    back = readback.read(tmp_path / "live.rrd", ["/tracking/position", "/adaptation/theta_hat"])
    t, position = back.series["/tracking/position"]
    r = run.result
    np.testing.assert_allclose(t, r.t_s, atol=1e-9, rtol=0)
    np.testing.assert_array_equal(position, 1e3 * np.column_stack([r.ref[:, 0], r.x[:, 0], r.x[:, 2]]))
    np.testing.assert_array_equal(back.series["/adaptation/theta_hat"][1], r.signals[:, -6:])


def test_connect_streams_to_a_local_viewer_server():
    port = free_port()
    server = subprocess.Popen(  # the binary itself: killing the `rerun` wrapper script would leave it running
        [str(rerun_executable()), "--serve-grpc", "--bind", "127.0.0.1", "--port", str(port)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        env=ENV,
    )
    try:
        for _ in range(50):
            if listening_addresses(port):
                break
            time.sleep(0.1)
        url = f"rerun+http://127.0.0.1:{port}/proxy"
        cmd = [sys.executable, "-m", "fosc_mj", "run", "--duration-s", "0.5", "--connect", url, "--quiet"]
        result = subprocess.run(cmd, capture_output=True, text=True, env=ENV, timeout=120)
        assert result.returncode == 0, result.stderr
    finally:
        server.kill()
        server.wait()


def test_connect_to_nothing_is_a_one_line_error_before_the_run():
    url = f"rerun+http://127.0.0.1:{free_port()}/proxy"
    cmd = [sys.executable, "-m", "fosc_mj", "run", "--connect", url]
    result = subprocess.run(cmd, capture_output=True, text=True, env=ENV, timeout=120)
    assert result.returncode == 2
    assert result.stderr.strip().splitlines() == [
        f"fosc-mj: error: nothing listens at {url} (start a viewer with `rerun`, or use --serve-web); "
        "nothing was streamed"
    ]


@pytest.mark.skipif(not Path("/proc/net/tcp").exists(), reason="reads listening sockets from /proc")
def test_serve_web_binds_to_loopback_by_default():
    grpc_port, web_port = free_port(), free_port()
    stream = LiveStream(LiveSink(serve_web=True, grpc_port=grpc_port, web_port=web_port))
    scenario = Scenario().replace(duration_s=0.3)
    try:
        run = run_scenario(scenario, progress=stream)
        stream.finish(run.result, run.provenance(), theta_reference(scenario))
        assert listening_addresses(grpc_port) == {"127.0.0.1"}
        assert listening_addresses(web_port) == {"127.0.0.1"}
    finally:
        if stream.viewer_process is not None:
            stop(stream.viewer_process)


def test_serve_web_prints_how_to_stop_the_viewer_that_outlives_the_run():
    grpc_port, web_port = free_port(), free_port()
    code = (
        "from fosc_mj.viz import live; import sys; "
        f"live.LiveStream(live.LiveSink(serve_web=True, grpc_port={grpc_port}, web_port={web_port}))"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=ENV, timeout=120)
    assert result.returncode == 0, result.stderr
    line = result.stderr.strip().splitlines()[-1]
    pid = int(line.split("(PID ")[1].split(";")[0])
    try:
        assert f"stop it with `kill {pid}`" in line
        assert listening_addresses(grpc_port) == {"127.0.0.1"}  # still serving after its run ended
    finally:
        os.kill(pid, signal.SIGTERM)
        for _ in range(100):
            if not Path(f"/proc/{pid}").exists() or "Z" in Path(f"/proc/{pid}/stat").read_text().split()[2]:
                break
            time.sleep(0.05)


def test_the_viewer_is_found_beside_the_interpreter_without_an_activated_venv():
    assert rerun_executable().is_file()
    env = {k: v for k, v in ENV.items() if k != "PATH"} | {"PATH": "/nonexistent"}
    code = "from fosc_mj.viz.live import rerun_executable; print(rerun_executable())"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120)
    assert result.returncode == 0 and Path(result.stdout.strip()).is_file(), result.stderr


def test_a_spawned_viewer_that_cannot_open_a_window_is_one_line_before_the_run(tmp_path):
    env = {k: v for k, v in ENV.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    metrics = tmp_path / "m.json"
    cmd = [sys.executable, "-m", "fosc_mj", "run", "--spawn", "--duration-s", "0.2", "--metrics", str(metrics)]
    result = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=120)
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("fosc-mj: error: the Rerun viewer could not start on 127.0.0.1:")
    assert not metrics.exists()  # refused before the run


@pytest.mark.skipif(not Path("/proc/net/tcp").exists(), reason="reads listening sockets from /proc")
def test_a_viewer_that_dies_mid_run_is_a_warning_and_the_other_outputs_are_written(tmp_path):
    port = free_port()
    server = subprocess.Popen(
        [str(rerun_executable()), "--serve-grpc", "--bind", "127.0.0.1", "--port", str(port)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        env=ENV,
    )
    try:
        assert wait_for(lambda: listening_addresses(port)), "the viewer never listened"
        url = f"rerun+http://127.0.0.1:{port}/proxy"
        out = tmp_path / "m.json"
        cmd = [sys.executable, "-m", "fosc_mj", "run", "--duration-s", "120", "--connect", url, "--metrics", str(out)]
        run = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV)
        assert wait_for(lambda: connections_to(port) > 0 or run.poll() is not None), "the run never connected"
        time.sleep(0.5)  # the run streams; then its viewer goes away
        stop(server)
        try:
            _, err = run.communicate(timeout=300)
        except subprocess.TimeoutExpired:
            run.kill()
            raise
    finally:
        stop(server)
    assert run.returncode == 0, err
    assert "Traceback" not in err
    assert [line for line in err.splitlines() if line.strip()] == [
        line for line in err.splitlines() if line.startswith("fosc-mj: warning: the viewer at ")
    ] and err.strip(), err
    assert out.is_file()


def test_a_web_viewer_stops_with_the_run_unless_asked_to_stay(capsys):
    from fosc_mj.cli import run as run_command

    class Stream:
        def __init__(self):
            self.sink = LiveSink(serve_web=True)
            self.viewer_process = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])

    kept, stopped = Stream(), Stream()
    try:
        run_command._stop_web_viewer([stopped], keep=False, quiet=False)
        assert stopped.viewer_process.poll() is not None
        run_command._stop_web_viewer([kept], keep=True, quiet=False)
        assert kept.viewer_process.poll() is None
        assert f"stop it with `kill {kept.viewer_process.pid}`" in capsys.readouterr().out
    finally:
        for stream in (kept, stopped):
            stream.viewer_process.kill()
            stream.viewer_process.wait()


@pytest.mark.parametrize(
    ("flags", "warned"),
    [
        (dict(serve_web=True, bind="0.0.0.0", connect=None), "--bind 0.0.0.0 serves the viewer"),
        (dict(serve_web=True, bind="127.0.0.1", connect=None), None),
        (
            dict(serve_web=False, bind="127.0.0.1", connect="rerun+http://10.1.2.3:9876/proxy"),
            "streams the run to 10.1.2.3",
        ),
        (dict(serve_web=False, bind="127.0.0.1", connect="rerun+http://localhost:9876/proxy"), None),
        (dict(serve_web=False, bind="127.0.0.1", connect="rerun+http://[::1]:9876/proxy"), None),
    ],
)
def test_listeners_and_streams_beyond_loopback_get_a_one_line_warning(flags, warned):
    import argparse
    import warnings

    from fosc_mj.cli import run as run_command

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        run_command._warn_beyond_loopback(argparse.Namespace(**flags))
    messages = [str(w.message) for w in caught]
    assert messages == ([] if warned is None else [m for m in messages if warned in m]) and len(messages) == (
        warned is not None
    )


def test_keep_viewer_needs_serve_web():
    from tests.support import fosc

    result = fosc("run", "--duration-s", "0.1", "--keep-viewer")
    assert result.returncode == 2
    assert (
        result.stderr.strip() == "fosc-mj: error: --keep-viewer without --serve-web; allowed: --serve-web --keep-viewer"
    )


def test_a_web_viewer_never_streams_into_a_port_someone_else_holds():
    from fosc_mj.errors import ConfigError

    grpc_port, web_port = free_port(), free_port()
    squatter = socket.socket()
    squatter.bind(("127.0.0.1", grpc_port))
    squatter.listen()
    try:
        with pytest.raises(ConfigError, match=f"something already listens on 127.0.0.1:{grpc_port}"):
            LiveStream(LiveSink(serve_web=True, grpc_port=grpc_port, web_port=web_port))
    finally:
        squatter.close()
