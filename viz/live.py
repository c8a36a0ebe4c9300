"""Live sinks: stream a running simulation to a Rerun viewer (chunks of <= 0.1 s simulated time)
or to a file (larger chunks), one `send_columns` per entity per chunk; nothing per scalar per step.

Sinks, as Rerun's own scripts name them: `--connect [URL]` (a running viewer or server),
`--serve-web` (starts `rerun --serve-web` bound to 127.0.0.1 unless `--bind` says otherwise, and
prints the address and how to stop it), `--spawn` (a native viewer bound to 127.0.0.1), and a
file (`--save`). Viewers are started before the run, so one that cannot start is a one-line error
before any work; one that goes away during the run is a one-line warning and the run goes on.

A chunk is sent whole: SIGINT / SIGTERM arriving meanwhile are acted on after it, so an
interrupted recording holds every time once and all its series end at the same time. A file is
written under a temporary name in its folder and moved into place when the stream finishes.
"""

from __future__ import annotations

import os
import shutil
import socket
import subprocess
import sys
import tempfile
import time
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import urlparse

import rerun as rr

from fosc_mj import outputs
from fosc_mj.errors import ConfigError
from fosc_mj.sim.result import SimulationResult

from . import recording
from .blueprint import blueprint

FILE_CHUNK_S = 10.0  # a streamed --save writes its recording in chunks of this much simulated time (bench: cost)
FLUSH_TIMEOUT_S = 10.0  # a viewer that went away must not hang the run's exit
START_TIMEOUT_S = 15.0  # how long a viewer we start may take to listen on its port
VIEWER_SURVIVE_S = 1.5  # a native viewer that cannot open a window exits within this (measured: < 0.5 s)


def viewer_address(url: str) -> tuple[str, int]:
    """(host, port) of a viewer URL, or a one-line `ConfigError` for one that is not a Rerun URL
    (no host or port, a broken IPv6 bracket, a port beyond 65535)."""
    allowed = "allowed: e.g. rerun+http://127.0.0.1:9876/proxy"
    try:
        parsed = urlparse(url.replace("rerun+", "", 1))
        host, port = parsed.hostname, parsed.port
    except ValueError as exc:  # urllib's "Invalid IPv6 URL", "Port out of range 0-65535"
        raise ConfigError(f"--connect {url!r} is not a Rerun URL ({exc}); {allowed}") from None
    if not host or not port:
        raise ConfigError(f"--connect {url!r} is not a Rerun URL; {allowed}")
    return host, port


def _require_listener(url: str) -> None:
    """Fail fast, with one line, when nothing listens at `url` (the SDK would wait forever)."""
    host, port = viewer_address(url)
    if not _listening(host, port):
        raise ConfigError(
            f"nothing listens at {url} (start a viewer with `rerun`, or use --serve-web); nothing was streamed"
        )


def _listening(host: str, port: int) -> bool:
    try:
        socket.create_connection((host, port), timeout=2.0).close()
    except OSError:
        return False
    return True


def rerun_executable() -> Path:
    """Rerun's viewer binary: the one rerun-sdk ships (`rerun_cli/rerun`), else `rerun` beside this
    Python, else on PATH. The binary itself, so that the PID printed is the viewer's."""
    candidates = []
    try:
        import rerun_cli

        candidates.append(Path(rerun_cli.__file__).with_name("rerun"))
    except ImportError:
        pass
    candidates.append(Path(sys.executable).with_name("rerun"))
    found = shutil.which("rerun")
    if found:
        candidates.append(Path(found))
    for candidate in candidates:
        if candidate.is_file() and os.access(candidate, os.X_OK):
            return candidate
    raise ConfigError(
        f"cannot find Rerun's viewer (`rerun` of rerun-sdk) beside {sys.executable} or on PATH; "
        "allowed: reinstall fosc-mj (pip install rerun-sdk==0.41.*)"
    )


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
    """`progress(result, rows)` for `Simulation`: starts its viewer (if any) at once, opens the
    stream on the first chunk, then sends each whole chunk; `finish` sends the rest and closes."""

    def __init__(self, sink: LiveSink, *, lyapunov: tuple[float, float] | None = None):
        self.sink, self.lyapunov = sink, lyapunov
        self.rec: rr.RecordingStream | None = None
        self.sent = 0
        self.viewer_process: subprocess.Popen | None = None
        self.url: str | None = None
        self.failed = ""  # why a viewer stopped receiving (then the run goes on without it)
        self._tmp: Path | None = None
        self.path: Path | None = None  # the finished file of a file sink
        os.environ.setdefault("RERUN_ANALYTICS", "0")
        if sink.save_path:
            Path(sink.save_path).parent.mkdir(parents=True, exist_ok=True)
        elif sink.serve_web:
            self.viewer_process = _start_web_viewer(sink)
            self.url = f"rerun+http://{_host(sink.bind)}:{sink.grpc_port}/proxy"
        elif sink.connect_url:
            _require_listener(sink.connect_url)  # before the run, not after its first chunk
            self.url = sink.connect_url
        elif sink.spawn:
            self.viewer_process = _start_native_viewer(sink)
            self.url = f"rerun+http://127.0.0.1:{sink.grpc_port}/proxy"

    def _open(self, result: SimulationResult) -> rr.RecordingStream:
        rec = rr.RecordingStream("fosc_mj", send_properties=True)
        bp = blueprint(result.signal_names, sensing=result.x_estimated is not None)
        if self.sink.save_path:
            self._tmp = outputs.temporary(Path(self.sink.save_path))
            rec.save(self._tmp, default_blueprint=bp)
        else:
            rec.connect_grpc(self.url, default_blueprint=bp)
        recording.send_static(rec, {})
        return rec

    def __call__(self, result: SimulationResult, rows: int) -> None:
        if self.failed or (rows - self.sent) * result.control_period_s < self.sink.chunk_s - 1e-9:
            return  # not a whole chunk yet (or a viewer that went away)
        with outputs.signals_deferred():  # one whole chunk, never half of one
            if self.rec is None:
                self.rec = self._open(result)
            recording.send_rows(
                self.rec, result, self.sent, rows, lyapunov=self.lyapunov, geometry={}, first=self.sent == 0
            )
            self.sent = rows
        self._check_viewer(result)

    def _check_viewer(self, result: SimulationResult) -> None:
        process = self.viewer_process
        if process is not None and not self.failed and process.poll() is not None:
            t = self.sent * result.control_period_s
            self._give_up(f"the viewer (PID {process.pid}) exited with code {process.returncode} at t = {t:.2f} s")

    def _give_up(self, reason: str) -> None:
        self.failed = reason
        warnings.warn(f"{reason}; the run goes on and writes its other outputs", RuntimeWarning, stacklevel=2)
        if self.rec is not None:
            try:
                self.rec.disconnect()
            except Exception:  # a severed gRPC sink may refuse even this
                pass

    def finish(self, result: SimulationResult, properties: Mapping, theta_reference: Mapping) -> Path | None:
        """Send the rows left after the last chunk, then what is known only at the end; a file
        sink's file is moved into place (returned). A viewer that went away is a warning."""
        if self.failed:
            return None
        with outputs.signals_deferred():
            if self.rec is None:  # a run that stopped before its first sample still says why
                self.rec = self._open(result)
            recording.send_rows(
                self.rec, result, self.sent, result.samples, lyapunov=self.lyapunov, geometry={}, first=self.sent == 0
            )
            self.sent = result.samples
            recording.send_final(self.rec, result, properties, theta_reference)
            try:
                self.rec.flush(timeout_sec=FLUSH_TIMEOUT_S)
                self.rec.disconnect()
            except Exception as exc:  # a viewer that went away: the SDK's "gRPC connection severed"
                if self.sink.save_path:
                    self.abandon()
                    raise ConfigError(f"cannot write recording {self.sink.save_path!r}: {exc}") from None
                self._give_up(f"the viewer at {self.url} stopped receiving ({' '.join(str(exc).split()[:6])} ...)")
                return None
            if self._tmp is not None:
                self.path = outputs.commit(self._tmp, Path(self.sink.save_path))
                self._tmp = None
        return self.path

    def abandon(self) -> None:
        """The run did not happen (refused) or ended without outputs: remove the unfinished file;
        stop a viewer started for this run that received nothing."""
        if self.rec is not None:
            try:
                self.rec.disconnect()
            except Exception:
                pass
        if self._tmp is not None:
            outputs.discard(self._tmp)
            self._tmp = None
        if self.viewer_process is not None and self.sent == 0:
            stop(self.viewer_process)


def stop(process: subprocess.Popen) -> None:
    """Stop a viewer process we started (and wait for it)."""
    if process.poll() is None:
        process.terminate()
        try:
            process.wait(timeout=5.0)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


def _host(bind: str) -> str:
    return "127.0.0.1" if bind in ("0.0.0.0", "::", "") else bind


def _start(
    cmd: list[str], port: int, bind: str, what: str, allowed: str, *, survive_s: float = 0.0
) -> subprocess.Popen:
    """Start `cmd` in its own session (it may outlive this run), wait until it listens on `port`,
    then `survive_s` more (a native viewer listens before it opens its window, which may fail)."""
    if _listening(_host(bind), port):  # someone else's server would take the stream: never send it there
        raise ConfigError(f"{what} cannot start: something already listens on {bind}:{port}; allowed: {allowed}")
    log = tempfile.TemporaryFile()
    process = subprocess.Popen(
        cmd, stdout=subprocess.DEVNULL, stderr=log, start_new_session=True, env=dict(os.environ, RERUN_ANALYTICS="0")
    )
    try:
        deadline = time.monotonic() + START_TIMEOUT_S
        while process.poll() is None and not _listening(_host(bind), port):
            if time.monotonic() > deadline:
                stop(process)
                break
            time.sleep(0.05)
        settled = time.monotonic() + survive_s
        while process.poll() is None and time.monotonic() < settled:
            time.sleep(0.05)
    except BaseException:  # interrupted while it starts: it must not outlive the run
        stop(process)
        log.close()
        raise
    if process.poll() is not None:
        log.seek(0)
        said = [line for line in log.read().decode(errors="replace").splitlines() if line.strip()]
        log.close()
        detail = f": {' '.join(said[-1].split())[:160]}" if said else ""
        raise ConfigError(
            f"{what} could not start on {bind}:{port} (exit code {process.returncode}{detail}); allowed: {allowed}"
        )
    log.close()
    return process


def _start_web_viewer(sink: LiveSink) -> subprocess.Popen:
    cmd = [str(rerun_executable()), "--serve-web", "--bind", sink.bind, "--port", str(sink.grpc_port)]
    cmd += ["--web-viewer-port", str(sink.web_port)]
    process = _start(
        cmd, sink.grpc_port, sink.bind, "the web viewer", "free ports (or stop the other viewer), --bind ADDR"
    )
    host = _host(sink.bind)
    url = f"rerun+http://{host}:{sink.grpc_port}/proxy"
    print(
        f"web viewer: http://{host}:{sink.web_port}/?url={url} (PID {process.pid}; "
        f"it stops with the run unless --keep-viewer, or stop it with `kill {process.pid}`)",
        file=sys.stderr,
    )
    return process


def _start_native_viewer(sink: LiveSink) -> subprocess.Popen | None:
    """A native viewer listening on 127.0.0.1 only; one already listening there is reused."""
    if _listening("127.0.0.1", sink.grpc_port):
        return None
    cmd = [str(rerun_executable()), "--bind", "127.0.0.1", "--port", str(sink.grpc_port), "--expect-data-soon"]
    allowed = "a display and GPU the viewer supports, or --serve-web, or --save PATH.rrd to view it later"
    return _start(cmd, sink.grpc_port, "127.0.0.1", "the Rerun viewer", allowed, survive_s=VIEWER_SURVIVE_S)
