"""Live sinks: stream a running simulation to a Rerun viewer in chunks of <= 0.1 s simulated time.

Sinks, as the issue and Rerun's own scripts name them: `--connect [URL]` (a running viewer or
server), `--serve-web` (starts `rerun --serve-web` bound to 127.0.0.1 unless `--bind` says
otherwise, and prints the address), `--spawn` (a native viewer). Each chunk is one `send_columns`
per entity for the new rows; nothing is ever logged per scalar per step.
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import urlparse

import rerun as rr

from fosc_mj.errors import ConfigError
from fosc_mj.sim.simulation import SimulationResult

from . import recording
from .blueprint import blueprint

FLUSH_TIMEOUT_S = 10.0  # a viewer that went away must not hang the run's exit


def _require_listener(url: str) -> None:
    """Fail fast, with one line, when nothing listens at `url` (the SDK would wait forever)."""
    parsed = urlparse(url.replace("rerun+", "", 1))
    if not parsed.hostname or not parsed.port:
        raise ConfigError(f"--connect {url!r} is not a Rerun URL; allowed: e.g. rerun+http://127.0.0.1:9876/proxy")
    try:
        socket.create_connection((parsed.hostname, parsed.port), timeout=2.0).close()
    except OSError:
        raise ConfigError(
            f"nothing listens at {url} (start a viewer with `rerun`, or use --serve-web); nothing was streamed"
        ) from None


@dataclass(frozen=True)
class LiveSink:
    connect_url: str | None = None
    serve_web: bool = False
    spawn: bool = False
    bind: str = "127.0.0.1"
    grpc_port: int = 9876
    web_port: int = 9090
    save_path: str | None = None  # a file sink instead of a viewer: a long run is written as it goes
    chunk_s: float = 0.1  # simulated seconds per chunk (live viewers: <= 0.1 s; files: larger is cheaper)


class LiveStream:
    """`progress(result, rows)` for `Simulation`: opens the sink on the first chunk, then streams."""

    def __init__(self, sink: LiveSink, *, lyapunov: tuple[float, float] | None = None):
        self.sink, self.lyapunov = sink, lyapunov
        if sink.connect_url and not sink.serve_web:
            _require_listener(sink.connect_url)  # before the run, not after its first chunk
        if sink.save_path:
            recording._writable(sink.save_path)
        self.rec: rr.RecordingStream | None = None
        self.sent = 0
        self.viewer_process: subprocess.Popen | None = None

    def _open(self, result: SimulationResult) -> rr.RecordingStream:
        os.environ.setdefault("RERUN_ANALYTICS", "0")
        rec = rr.RecordingStream("fosc_mj", send_properties=True)
        bp = blueprint(result.signal_names)
        sink = self.sink
        if sink.save_path:
            rec.save(recording._writable(sink.save_path), default_blueprint=bp)
        elif sink.serve_web:
            self.viewer_process = _start_web_viewer(sink)
            url = f"rerun+http://{sink.bind}:{sink.grpc_port}/proxy"
            rec.connect_grpc(url, default_blueprint=bp)
            print(f"web viewer: http://{sink.bind}:{sink.web_port}/?url={url}", file=sys.stderr)
        elif sink.connect_url:
            rec.connect_grpc(sink.connect_url, default_blueprint=bp)
        else:
            rec.spawn(default_blueprint=bp)
        recording.send_static(rec, {})
        return rec

    def __call__(self, result: SimulationResult, rows: int) -> None:
        if (rows - self.sent) * result.control_period_s < self.sink.chunk_s - 1e-9:
            return  # not a whole chunk yet
        if self.rec is None:
            self.rec = self._open(result)
        recording.send_rows(
            self.rec, result, self.sent, rows, lyapunov=self.lyapunov, geometry={}, first=self.sent == 0
        )
        self.sent = rows

    def finish(self, result: SimulationResult, properties: Mapping, theta_reference: Mapping) -> None:
        """Send the rows left after the last chunk, then what is known only at the end."""
        if self.rec is None:
            if not result.samples:
                return
            self.rec = self._open(result)
        recording.send_rows(
            self.rec, result, self.sent, result.samples, lyapunov=self.lyapunov, geometry={}, first=self.sent == 0
        )
        self.sent = result.samples
        recording.send_final(self.rec, result, properties, theta_reference)
        self.rec.flush(timeout_sec=FLUSH_TIMEOUT_S)
        self.rec.disconnect()


def _start_web_viewer(sink: LiveSink) -> subprocess.Popen:
    rerun_cli = Path(sys.executable).with_name("rerun")
    if not rerun_cli.exists():
        raise ConfigError("--serve-web needs the `rerun` command of rerun-sdk next to this Python; reinstall fosc-mj")
    cmd = [str(rerun_cli), "--serve-web", "--bind", sink.bind, "--port", str(sink.grpc_port)]
    cmd += ["--web-viewer-port", str(sink.web_port)]
    # Its own session: the viewer keeps serving after this run ends, until the user stops it.
    process = subprocess.Popen(
        cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True, env=dict(os.environ)
    )
    time.sleep(1.0)
    if process.poll() is not None:
        raise ConfigError(f"the web viewer could not start on {sink.bind}:{sink.grpc_port}; allowed: free ports")
    return process
