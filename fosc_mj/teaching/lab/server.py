"""The lab's web server: Bokeh's (tornado) on 127.0.0.1 only, one page per browser tab, and each
tab's last runs as a Rerun recording at /recording/<session>.rrd, written when it is asked for.

Only this machine can reach it: the server binds to 127.0.0.1, and its websocket takes the page's
own origin only. Ctrl-C (or SIGTERM) stops the server and removes the recordings it wrote.
"""

from __future__ import annotations

import contextlib
import socket
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path

from fosc_mj.errors import ConfigError

HOST = "127.0.0.1"


def _free(port: int) -> bool:
    """Whether the server can listen on `port` (probed as tornado binds: with SO_REUSEADDR, so a
    port a stopped lab left in TIME_WAIT counts as free)."""
    with socket.socket() as probe:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            probe.bind((HOST, port))
        except OSError:
            return False
    return True


def serve(port: int, *, open_browser: bool, ready: Callable[[str], None] | None = None) -> None:
    """Serve the lab at http://127.0.0.1:PORT/ until Ctrl-C; `ready(url)` is called once it listens."""
    try:
        from bokeh.server.server import Server
        from tornado.web import HTTPError, RequestHandler
    except ImportError:
        raise ConfigError("fosc-mj lab needs Bokeh: pip install 'fosc-mj[lab]'") from None
    from fosc_mj.teaching.lab.page import make_document

    if not (isinstance(port, int) and 1024 <= port <= 65535):
        raise ConfigError(f"--port {port!r} is invalid; allowed: an integer in [1024, 65535]")
    if not _free(port):
        raise ConfigError(f"port {port} on {HOST} is taken; allowed: a free port (--port)")
    pages: dict = {}
    with tempfile.TemporaryDirectory(prefix="fosc-mj-lab-") as folder:

        class Recording(RequestHandler):
            def get(self, session: str) -> None:
                page = pages.get(session)
                if page is None or page.outcome is None:
                    raise HTTPError(404)
                from fosc_mj.run import compare

                path = compare.save_recording(page.outcome.runs, Path(folder) / f"{session}.rrd",
                                              explanation=page.outcome.note)  # fmt: skip
                self.set_header("Content-Type", "application/octet-stream")
                self.set_header("Content-Disposition", 'attachment; filename="fosc-mj-lab.rrd"')
                self.write(path.read_bytes())

        def dropped(session: str) -> None:  # a tab closed: its recording goes with it
            (Path(folder) / f"{session}.rrd").unlink(missing_ok=True)

        try:  # Bokeh binds the port here
            server = Server(
                {"/": make_document(pages, lambda session: f"/recording/{session}.rrd", dropped)},
                address=HOST,
                port=port,
                allow_websocket_origin=[f"{HOST}:{port}", f"localhost:{port}"],
                extra_patterns=[(r"/recording/([A-Za-z0-9_-]+)\.rrd", Recording)],
            )
        except OSError as exc:  # another server took the port since the probe
            refused = f"cannot listen on {HOST}:{port} ({exc.strerror})"
            raise ConfigError(f"{refused}; allowed: a free port (--port)") from None
        server.start()
        url = f"http://{HOST}:{port}/"
        print(f"fosc-mj lab at {url} (this machine only); Ctrl-C stops it", flush=True)
        if ready is not None:
            ready(url)
        if open_browser:
            with contextlib.suppress(Exception):
                server.io_loop.add_callback(server.show, "/")
        try:
            server.io_loop.start()  # until Ctrl-C: its KeyboardInterrupt reaches the CLI (exit 130)
        finally:
            server.stop()
            sys.stdout.flush()
