"""`fosc-mj show`: a scenario as TOML."""

from __future__ import annotations

import argparse

from fosc_mj.cli.common import (
    EXIT_OK,
    add_scenario_arguments,
    scenario_from_args,
)


def add_parser(sub: argparse._SubParsersAction, raw: type[argparse.HelpFormatter]) -> None:
    show = sub.add_parser(
        "show",
        help="print a scenario as TOML (a starting point for your own file)",
        description=(
            "Print every field of a scenario as TOML, each with a comment giving its meaning, [unit] and allowed "
            "range ([mismatch] lists the plant parameters it scales); edit it and pass the file to run or compare."
        ),
        epilog="example:\n  fosc-mj show sinusoid > mine.toml && fosc-mj run mine.toml",
        formatter_class=raw,
    )
    add_scenario_arguments(show)


def execute(args: argparse.Namespace) -> int:
    from fosc_mj.scenario import to_toml

    print(to_toml(scenario_from_args(args)), end="")
    return EXIT_OK
