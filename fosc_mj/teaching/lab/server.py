"""The lab's web server: Bokeh's (tornado) on 127.0.0.1 only, one page per browser tab, and each
tab's last runs as a Rerun recording at /recording/<session>.rrd, written when it is asked for.

Only this machine's pages can use it. The server binds to 127.0.0.1; it answers only requests
whose Host is a loopback name (a foreign name is a DNS-rebinding page) and that no other site's
page sent by itself (its fetch metadata: `trusted`), others get 403; its websocket takes
the page's own origin only (whatever BOKEH_ALLOW_WS_ORIGIN says); its sessions are signed with a
key made at start, so a session id a client picks is refused (403); and a recording's file name is
a random key of the server's own, deleted only inside the lab's temporary folder. The runs go on a
thread of their own (`runner`), so Ctrl-C (or SIGTERM) stops the server at once, mid-run too,
and removes the recordings it wrote.
"""

from __future__ import annotations

import contextlib
import re
import secrets
import socket
import sys
import tempfile
from collections.abc import Callable, Mapping
from pathlib import Path

from fosc_mj.errors import ConfigError
from fosc_mj.teaching.lab.runner import Runner

HOST = "127.0.0.1"
LOOPBACK_NAMES = ("127.0.0.1", "localhost")  # the Host names the lab answers (port aside)
RECORDING = r"/recording/([0-9a-f]{32})\.rrd"  # a page's key: secrets.token_hex(16)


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


def serve(
    port: int, *, open_browser: bool, ready: Callable[[str], None] | None = None, runner: Runner | None = None
) -> None:
    """Serve the lab at http://127.0.0.1:PORT/ until Ctrl-C; `ready(url)` is called once it listens;
    `runner` runs the pages' simulations (default: a new one)."""
    try:
        from bokeh.server.server import Server
        from bokeh.settings import settings as bokeh_settings
        from tornado.web import HTTPError, RequestHandler
    except ImportError:
        raise ConfigError("fosc-mj lab needs Bokeh: pip install 'fosc-mj[lab]'") from None
    from fosc_mj.teaching.lab.page import make_document

    runner = runner or Runner()

    class Untrusted(RequestHandler):  # another site's request, or a name that resolves here
        def prepare(self) -> None:
            self.set_status(403, "Forbidden")
            allowed = f"the lab's own page, http://{HOST}:{port}/ or http://localhost:{port}/, opened directly"
            self.finish(f"fosc-mj lab: this request is refused; allowed: {allowed}\n")

    if not (isinstance(port, int) and 1024 <= port <= 65535):
        raise ConfigError(f"--port {port!r} is invalid; allowed: an integer in [1024, 65535]")
    if not _free(port):
        raise ConfigError(f"port {port} on {HOST} is taken; allowed: a free port (--port)")
    pages: dict = {}
    with tempfile.TemporaryDirectory(prefix="fosc-mj-lab-") as folder:
        recordings = Path(folder).resolve()

        class Recording(RequestHandler):
            def get(self, key: str) -> None:
                page = pages.get(key)
                if page is None or page.outcome is None:
                    raise HTTPError(404)
                from fosc_mj.run import compare

                path = compare.save_recording(page.outcome.runs, recording_path(recordings, key),
                                              explanation=page.outcome.note)  # fmt: skip
                self.set_header("Content-Type", "application/octet-stream")
                self.set_header("Content-Disposition", 'attachment; filename="fosc-mj-lab.rrd"')
                self.write(path.read_bytes())

        def dropped(key: str) -> None:  # a tab closed: its recording goes with it
            recording_path(recordings, key).unlink(missing_ok=True)

        origins = [f"{name}:{port}" for name in LOOPBACK_NAMES]
        # Bokeh reads BOKEH_ALLOW_WS_ORIGIN at every websocket; a value set here comes first
        bokeh_settings.allowed_ws_origin.set_value(origins)
        try:
            try:  # Bokeh binds the port here
                server = Server(
                    {"/": make_document(pages, runner, lambda key: f"/recording/{key}.rrd", dropped)},
                    address=HOST,
                    port=port,
                    allow_websocket_origin=origins,
                    extra_patterns=[(RECORDING, Recording)],
                    sign_sessions=True,
                    secret_key=secrets.token_urlsafe(32).encode(),
                    generate_session_ids=True,
                )
            except OSError as exc:  # another server took the port since the probe
                refused = f"cannot listen on {HOST}:{port} ({exc.strerror})"
                raise ConfigError(f"{refused}; allowed: a free port (--port)") from None
            answer_trusted_requests_only(server._tornado, Untrusted)  # Bokeh has no hook of its own
            _run(server, port, open_browser, ready)
        finally:
            bokeh_settings.allowed_ws_origin.unset_value()


def _run(server, port: int, open_browser: bool, ready: Callable[[str], None] | None) -> None:
    """Start `server` and serve until Ctrl-C (its KeyboardInterrupt reaches the CLI: exit 130)."""
    server.start()
    url = f"http://{HOST}:{port}/"
    print(f"fosc-mj lab at {url} (this machine only); Ctrl-C stops it", flush=True)
    if ready is not None:
        ready(url)
    if open_browser:
        with contextlib.suppress(Exception):
            server.io_loop.add_callback(server.show, "/")
    try:
        server.io_loop.start()
    finally:
        server.stop()
        sys.stdout.flush()


def recording_path(folder: Path, key: str) -> Path:
    """Where page `key`'s recording lies: `folder/<key>.rrd`, refused (ValueError) unless `key` is a
    page key and the resolved path lies directly in the resolved `folder`."""
    if not re.fullmatch(r"[0-9a-f]{32}", key):
        raise ValueError(f"not a page key: {key!r}")
    path = (folder / f"{key}.rrd").resolve()
    if path.parent != folder.resolve():
        raise ValueError(f"{path} is not in {folder}")
    return path


def trusted(host_name: str, headers: Mapping[str, str]) -> bool:
    """Whether a request is one the lab answers: its Host is a loopback name (not a DNS-rebinding
    name that resolves here), and by the browser's fetch metadata it comes from the lab's own page,
    a typed address or bookmark, or a person's click on a link; not from another site's image,
    frame, script or fetch (a plain GET, which no Origin check sees). A client that sends no fetch
    metadata (curl, an old browser) is let through on its Host alone."""
    if host_name not in LOOPBACK_NAMES:
        return False
    site = headers.get("Sec-Fetch-Site")
    if site in (None, "same-origin", "none"):
        return True
    clicked = headers.get("Sec-Fetch-User") == "?1" and headers.get("Sec-Fetch-Mode") == "navigate"
    return clicked and headers.get("Sec-Fetch-Dest") == "document"


def answer_trusted_requests_only(app, refusal: type) -> None:
    """Route every request of the tornado `app` that is not `trusted` to the handler `refusal`."""
    from tornado.routing import AnyMatches, Matcher

    class Trusted(Matcher):
        def match(self, request):
            return {} if trusted(request.host_name, request.headers) else None

    router = app.default_router
    router.rules = []
    router.add_rules([(Trusted(), app.wildcard_router), (AnyMatches(), [(r".*", refusal)])])
