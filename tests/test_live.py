"""Live streaming: chunks of <= 0.1 s that add up to the buffers; sinks bind to loopback only."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import rerun as rr

from fosc_mj.study.runner import run_scenario, theta_reference
from fosc_mj.study.scenario import Scenario
from fosc_mj.viz import readback
from fosc_mj.viz.live import LiveSink, LiveStream

ENV = dict(os.environ, RERUN_ANALYTICS="0")
RERUN = Path(sys.executable).with_name("rerun")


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


class FileLiveStream(LiveStream):
    """The same chunking, into a file sink, so the test can read back what was streamed."""

    def __init__(self, path: Path):
        super().__init__(LiveSink(spawn=True))
        self.path, self.chunks = path, 0

    def _open(self, result):
        rec = rr.RecordingStream("fosc_mj")
        rec.save(self.path)
        return rec

    def __call__(self, result, rows):
        self.chunks += 1
        super().__call__(result, rows)


def test_streamed_chunks_add_up_to_the_buffers_exactly(tmp_path):
    stream = FileLiveStream(tmp_path / "live.rrd")
    scenario = Scenario().replace(duration_s=1.05)
    run = run_scenario(scenario, progress=stream)
    stream.finish(run.result, run.provenance(), theta_reference(scenario))
    assert stream.chunks == 10  # one chunk per 0.1 s of simulated time; the last 0.05 s at finish
    back = readback.read(stream.path, ["/tracking/position", "/adaptation/theta_hat"])
    t, position = back.series["/tracking/position"]
    r = run.result
    np.testing.assert_allclose(t, r.t_s, atol=1e-9, rtol=0)
    np.testing.assert_array_equal(position, np.column_stack([r.ref[:, 0], r.x[:, 0], r.x[:, 2]]))
    np.testing.assert_array_equal(back.series["/adaptation/theta_hat"][1], r.signals[:, -6:])


def test_connect_streams_to_a_local_viewer_server():
    port = free_port()
    server = subprocess.Popen(
        [str(RERUN), "--serve-grpc", "--bind", "127.0.0.1", "--port", str(port)],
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
            stream.viewer_process.kill()
            stream.viewer_process.wait()
