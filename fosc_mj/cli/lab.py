"""`fosc-mj lab`: a local page to turn the knobs and watch the runs (fosc_mj.teaching.lab)."""

from __future__ import annotations

import argparse
import os
import sys

from fosc_mj.cli.common import EXIT_OK, INTERRUPT_EXIT, received_signal

DEFAULT_PORT = 5006


def add_parser(sub: argparse._SubParsersAction, raw: type[argparse.HelpFormatter]) -> None:
    lab = sub.add_parser(
        "lab",
        help="a local web page to turn the knobs (scenario, controllers, gains, an effect, a demo)",
        description=(
            "Serve a page on http://127.0.0.1:PORT/ (this machine only): pick a scenario or a demo, "
            "controllers, gains, an effect and its magnitude; every change runs the compiled loop again and "
            "plots z1 (mm), u and theta_hat side by side, with each run's metrics and its recording to download. "
            "Needs the fosc-mj[lab] extra (Bokeh). Ctrl-C stops it."
        ),
        epilog="examples:\n  fosc-mj lab\n  fosc-mj lab --port 5100 --no-browser",
        formatter_class=raw,
    )
    lab.add_argument("--port", type=int, default=DEFAULT_PORT, help=f"port on 127.0.0.1 (default {DEFAULT_PORT})")
    lab.add_argument("--no-browser", action="store_true", help="do not open a browser tab")


def execute(args: argparse.Namespace) -> int:
    from fosc_mj.teaching.lab.runner import Runner
    from fosc_mj.teaching.lab.server import serve

    runner = Runner()
    try:
        serve(args.port, open_browser=not args.no_browser, runner=runner)  # until Ctrl-C or SIGTERM
    except KeyboardInterrupt:
        if not runner.busy:
            raise  # the CLI's own exit: 130 / 143
        # a run is under way in the engine: the interpreter's exit would free its memory under it.
        # The server has stopped and its folder is gone; end the process here.
        print("fosc-mj: interrupted", file=sys.stderr, flush=True)
        sys.stdout.flush()
        os._exit(INTERRUPT_EXIT.get(received_signal[0], 130))
    return EXIT_OK
