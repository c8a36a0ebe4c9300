"""`fosc-mj effects`: the engine effects, sensors and estimators with their parameters."""

from __future__ import annotations

import argparse

from fosc_mj.cli.common import (
    EXIT_OK,
)


def add_parser(sub: argparse._SubParsersAction, raw: type[argparse.HelpFormatter]) -> None:
    sub.add_parser(
        "effects",
        help="list the engine effects, their parameters and ranges",
        description="List the engine effects: what each breaks in the design model, its parameters and ranges.",
        epilog="examples:\n  fosc-mj effects\n  fosc-mj compare --effect encoder --effect delay:periods=2",
        formatter_class=raw,
    )


def execute(args: argparse.Namespace) -> int:
    from fosc_mj.plant.effects import describe

    print(describe())
    return EXIT_OK
