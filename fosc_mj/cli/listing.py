"""`fosc-mj list`: the built-in scenarios."""

from __future__ import annotations

import argparse
import json

from fosc_mj.cli.common import (
    EXIT_OK,
)
from fosc_mj.scenario import SCENARIOS


def add_parser(sub: argparse._SubParsersAction, raw: type[argparse.HelpFormatter]) -> None:
    lister = sub.add_parser(
        "list",
        help="list the built-in scenarios",
        description="List the built-in scenarios with a one-line description each.",
        epilog="examples:\n  fosc-mj list\n  fosc-mj list --json",
        formatter_class=raw,
    )
    lister.add_argument("--json", action="store_true", help="print names and descriptions as JSON")


def execute(args: argparse.Namespace) -> int:
    if args.json:
        print(json.dumps([{"name": s.name, "description": s.description} for s in SCENARIOS.values()], indent=2))
        return EXIT_OK
    width = max(len(name) for name in SCENARIOS)
    for name, scenario in SCENARIOS.items():
        print(f"{name:{width}s}  {scenario.description}")
    return EXIT_OK
