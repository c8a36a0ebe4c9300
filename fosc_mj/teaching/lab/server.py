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
from pathlib import Path

from fosc_mj.errors import ConfigError

HOST = "127.0.0.1"


def _free(port: int) -> bool:
    with socket.socket() as probe:
        try:
            probe.bind((HOST, port))
        except OSError:
            return False
    return True


def serve(port: int, *, open_browser: bool, ready=None) -> None:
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

        origins = [f"{HOST}:{port}", f"localhost:{port}"]
        server = Server(
            {"/": make_document(pages, lambda session: f"/recording/{session}.rrd")},
            address=HOST,
            port=port,
            allow_websocket_origin=origins,
            extra_patterns=[(r"/recording/([A-Za-z0-9_-]+)\.rrd", Recording)],
        )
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
