"""The `fosc-mj` command line, one module per command. Errors are one line on stderr: exit 2 bad
input, 3 diverged, 130 / 143 interrupted (what was computed is still written)."""

from __future__ import annotations

import argparse
import os
import re
import signal
import sys
import warnings

from fosc_mj.cli import (
    benchmark,
    compare,
    controllers,
    demo,
    effects,
    excite,
    identify,
    lab,
    listing,
    plot,
    report,
    run,
    show,
    stress,
    tune,
)
from fosc_mj.cli.common import (
    EXIT_BAD_INPUT,
    EXIT_CLOSED_PIPE,
    EXIT_OK,
    INTERRUPT_EXIT,
    received_signal,
    terminate,
)
from fosc_mj.errors import FoscError, unknown_name
from fosc_mj.outputs import os_error_in

# command name -> its module (add_parser, execute), in the order `fosc-mj --help` lists them
COMMANDS = {
    "run": run,
    "compare": compare,
    "stress": stress,
    "benchmark": benchmark,
    "tune": tune,
    "excite": excite,
    "identify": identify,
    "controllers": controllers,
    "effects": effects,
    "list": listing,
    "show": show,
    "demo": demo,
    "lab": lab,
    "plot": plot,
    "report": report,
}


# argparse's message for a value outside `choices=` (quoted or not, by Python version)
_INVALID_CHOICE = re.compile(
    r"^argument (?P<arg>[^:]+): invalid choice: '?(?P<value>.*?)'? \(choose from (?P<valid>.*)\)$"
)


def _with_suggestion(message: str) -> str:
    """argparse's invalid-choice message as the project's unknown-name one, with its closest choice."""
    match = _INVALID_CHOICE.match(message)
    if match is None:
        return message
    valid = [v.strip().strip("'") for v in match["valid"].split(",")]
    return f"argument {match['arg']}: {unknown_name('choice', match['value'], valid)}"


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # argparse's usage dump -> one line, exit 2
        self.exit(EXIT_BAD_INPUT, f"fosc-mj: error: {_with_suggestion(message)}\n")


def build_parser() -> argparse.ArgumentParser:
    from fosc_mj import __version__

    parser = _Parser(prog="fosc-mj", description="Adaptive robust control of the floating oscillator in MuJoCo.")
    parser.add_argument("--version", action="version", version=f"fosc-mj {__version__}")
    sub = parser.add_subparsers(dest="command", parser_class=_Parser, metavar="COMMAND")
    for module in COMMANDS.values():
        module.add_parser(sub, argparse.RawDescriptionHelpFormatter)
    return parser


def _one_line_warning(message, category, filename, lineno, line=None) -> str:
    return f"fosc-mj: warning: {message}\n"


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:  # bare `fosc-mj`: show what there is to do
        parser.print_help()
        return EXIT_OK
    if argv is None:  # the console script: SIGTERM behaves like Ctrl-C
        signal.signal(signal.SIGTERM, terminate)
    # rerun-sdk logs a severed viewer connection as multi-line errors; fosc-mj reports it in one line
    os.environ.setdefault("RUST_LOG", "off")
    warnings.formatwarning = _one_line_warning
    try:
        return COMMANDS[args.command].execute(args)
    except FoscError as exc:
        print(f"fosc-mj: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print("fosc-mj: interrupted", file=sys.stderr)
        return INTERRUPT_EXIT.get(received_signal[0], 130)
    except BrokenPipeError:  # the reader closed stdout (| head): stop quietly, outputs as they are
        _discard_stdout()
        return EXIT_CLOSED_PIPE
    except Exception as exc:  # an OSError (a full disk, a read-only folder) from a library's own write
        cause = os_error_in(exc)
        if cause is None:
            raise
        where = f" ({cause.filename!r})" if cause.filename else ""
        reason = cause.strerror or type(cause).__name__
        print(f"fosc-mj: error: {reason}{where}; allowed: free space and write access there", file=sys.stderr)
        return EXIT_BAD_INPUT


def _discard_stdout() -> None:
    """Point stdout at /dev/null, so that the interpreter's last flush at exit has nowhere to fail."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError):  # stdout is no file descriptor (a test's capture): nothing to flush
        pass


if __name__ == "__main__":
    sys.exit(main())
