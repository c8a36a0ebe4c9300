"""`fosc-mj controllers`: the registered controllers."""

from __future__ import annotations

import argparse

from fosc_mj.cli.common import (
    EXIT_OK,
)


def add_parser(sub: argparse._SubParsersAction, raw: type[argparse.HelpFormatter]) -> None:
    sub.add_parser(
        "controllers",
        help="list the registered controllers",
        description="List the registered controllers: what each is, its gains section, the loop that runs it.",
        epilog="examples:\n  fosc-mj controllers\n  fosc-mj compare --controllers arc,arc_paper",
        formatter_class=raw,
    )


def execute(args: argparse.Namespace) -> int:
    from fosc_mj.catalog.controllers import describe

    print(describe())
    return EXIT_OK
