"""The generated blocks of a Markdown page: `<!-- fosc-mj report: NAME -->` ... `<!-- end -->` (and
any other start marker with a NAME group, e.g. `make bench`'s)."""

from __future__ import annotations

import re
from dataclasses import dataclass

from fosc_mj.errors import ConfigError

START = re.compile(r"^<!-- fosc-mj report: ([a-z0-9_]+) -->$")
END = "<!-- end -->"


@dataclass(frozen=True)
class Block:
    name: str
    start: int  # the index of the start marker's line
    end: int  # the index of the end marker's line
    body: str  # the lines between the markers, joined, without the last newline


def find_blocks(text: str, where: str = "the page", start: re.Pattern = START) -> list[Block]:
    """Every block of `text` opened by `start`, in order; an unclosed or nested block is a one-line error."""
    lines = text.split("\n")
    blocks, open_at, name = [], None, ""
    for i, line in enumerate(lines):
        match = start.match(line.strip())
        if match:
            if open_at is not None:
                raise ConfigError(f"{where} line {i + 1}: a report block opens inside {name!r}; allowed: {END} first")
            open_at, name = i, match.group(1)
        elif line.strip() == END and open_at is not None:
            blocks.append(Block(name, open_at, i, "\n".join(lines[open_at + 1 : i])))
            open_at = None
    if open_at is not None:
        raise ConfigError(f"{where} line {open_at + 1}: report block {name!r} has no {END}; allowed: one after it")
    return blocks


def replace_blocks(text: str, bodies: dict[str, str], where: str = "the page", start: re.Pattern = START) -> str:
    """`text` with the body of every block whose name is in `bodies` replaced (others kept)."""
    lines = text.split("\n")
    for block in reversed(find_blocks(text, where, start)):
        if block.name in bodies:
            lines[block.start + 1 : block.end] = bodies[block.name].split("\n")
    return "\n".join(lines)
