"""`fosc-mj report`: the docs' results tables, regenerated from runs as Markdown."""

from __future__ import annotations

import argparse
import os
import sys

from fosc_mj.cli.common import EXIT_OK
from fosc_mj.errors import ConfigError

EXIT_STALE = 1  # --check: a block of the docs differs from what the runs give


def add_parser(sub: argparse._SubParsersAction, raw: type[argparse.HelpFormatter]) -> None:
    report = sub.add_parser(
        "report",
        help="regenerate the docs' results tables from runs (print, --write or --check)",
        description=(
            "Every results table of README.md and docs/*.md, regenerated from runs as Markdown. The pages hold "
            "each table between '<!-- fosc-mj report: NAME -->' and '<!-- end -->'; --write rewrites those "
            "blocks, --check compares them (exit 1 where one differs). Without NAME: every table."
        ),
        epilog=(
            "examples:\n  fosc-mj report headline\n  fosc-mj report --list\n  fosc-mj report --write\n"
            "  fosc-mj report --check --fast --workers 1\n  fosc-mj report resolution --figures runs/report"
        ),
        formatter_class=raw,
    )
    report.add_argument("names", nargs="*", metavar="NAME", help="tables to print or refresh (default: all)")
    mode = report.add_mutually_exclusive_group()
    mode.add_argument("--write", action="store_true", help="rewrite the blocks of README.md and docs/*.md")
    mode.add_argument("--check", action="store_true", help="compare the blocks with the runs; exit 1 if one differs")
    mode.add_argument("--list", action="store_true", help="the tables, the pages that hold them, which are slow")
    report.add_argument("--fast", action="store_true", help="leave out the slow tables (over a minute of CPU)")
    report.add_argument("--workers", type=int, default=None, help="processes for the runs (default: all cores)")
    report.add_argument("--root", default=".", metavar="DIR", help="the checkout holding README.md and docs/")
    report.add_argument("--figures", metavar="DIR", help="also draw the tables' figures (resolution) into DIR")
    report.add_argument("--quiet", action="store_true", help="print only what differs (--check) or nothing (--write)")


def execute(args: argparse.Namespace) -> int:
    from fosc_mj.experiments import report

    names = report.regenerate.check_names(args.names)
    if args.fast:
        names = [n for n in names or report.TABLES if not report.TABLES[n].slow]
    workers = (os.cpu_count() or 1) if args.workers is None else args.workers
    if args.list:
        pages = _pages(args.root, report)
        for name, table in report.TABLES.items():
            where = ", ".join(pages.get(name, [])) or "(no page)"
            print(f"{name:16s} {'slow ' if table.slow else ''}{table.description}; in {where}")
        return EXIT_OK

    def progress(n: int, total: int) -> None:
        if sys.stderr.isatty() and not args.quiet:
            sys.stderr.write(f"\rreport [{'#' * int(30 * n / total):30s}] {n}/{total} runs")
            sys.stderr.flush()
            if n == total:
                sys.stderr.write("\r" + " " * 60 + "\r")

    if args.write or args.check:
        if not report.documents(args.root):
            raise ConfigError(f"--root {args.root!r} holds no README.md or docs/*.md; allowed: the project's checkout")
        stale = report.refresh(
            args.root, write=args.write, names=names or None, workers=workers, on_run=progress, figures=args.figures
        )
        for line in stale:
            print(("rewritten: " if args.write else "differs: ") + line)
        if args.check and stale:
            print(
                f"fosc-mj: error: {len(stale)} block(s) differ from the runs; allowed: fosc-mj report --write",
                file=sys.stderr,
            )
            return EXIT_STALE
        if not args.quiet and not stale:
            print("every report block matches the runs")
        return EXIT_OK
    tables = report.generate(names or list(report.TABLES), workers=workers, on_run=progress, figures=args.figures)
    for i, (name, text) in enumerate(tables.items()):
        if len(tables) > 1:
            print(("\n" if i else "") + f"<!-- fosc-mj report: {name} -->")
        print(text)
        if len(tables) > 1:
            print("<!-- end -->")
    return EXIT_OK


def _pages(root: str, report) -> dict[str, list[str]]:
    pages: dict[str, list[str]] = {}
    for path in report.documents(root):
        for block in report.find_blocks(report.regenerate.read_page(path), str(path)):
            pages.setdefault(block.name, []).append(str(path))
    return pages
