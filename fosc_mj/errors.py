"""Errors raised by fosc-mj.

Every error a user can cause is a `FoscError` whose message is one line naming what is wrong
and what is allowed; the CLI prints that line and exits with `exit_code`.
"""

from __future__ import annotations

import difflib
import math
import re
from collections.abc import Iterable

MAX_MESSAGE_CHARS = 299  # shorter than 300: one line a person reads; a quoted value never makes it a page


_QUOTED = re.compile(r"'[^']{60,}'|\"[^\"]{60,}\"")
_DIGITS = re.compile(r"\d{60,}")


def bounded(message: str) -> str:
    """`message` within MAX_MESSAGE_CHARS: beyond, its long quoted values and numbers are cut, then,
    if need be, the part before its "; allowed: ..." (or "; valid: ..."), so that what is wrong
    and what is allowed still read."""
    if len(message) <= MAX_MESSAGE_CHARS:
        return message
    # first the quoted values and the long numbers, which say least per character
    message = _QUOTED.sub(lambda m: m.group(0)[:41] + "..." + m.group(0)[0], message)
    message = _DIGITS.sub(lambda m: f"{m.group(0)[:20]}...({len(m.group(0))} digits)", message)
    if len(message) <= MAX_MESSAGE_CHARS:
        return message
    cut = max(message.rfind("; allowed:"), message.rfind("; valid:"))
    tail = message[cut:] if cut > 0 else ""
    if len(tail) > MAX_MESSAGE_CHARS // 2:
        tail = tail[: MAX_MESSAGE_CHARS // 2 - 3] + "..."
    return message[: MAX_MESSAGE_CHARS - len(tail) - 3] + "..." + tail


class FoscError(Exception):
    """Base of all fosc-mj errors; `exit_code` is what the CLI returns for it. Its message is one
    line: `message` within MAX_MESSAGE_CHARS (`bounded`), then `whole`, never cut (a command the
    user is to type back, which a cut would break)."""

    exit_code = 2

    def __init__(self, message: object = "", *args: object, whole: str = ""):
        super().__init__(bounded(" ".join(str(message).split())) + " ".join(whole.split()), *args)


class ConfigError(FoscError, ValueError):
    """Bad input: a value, a name or a file that fosc-mj cannot use."""


class SimulationDiverged(FoscError):
    """The simulated state or control became non-finite (or left its sane range)."""

    exit_code = 3

    def __init__(self, message: str, *, time_s: float, state: tuple[float, ...]):
        super().__init__(message)
        self.time_s = time_s
        self.state = state


def unknown_name(kind: str, name: str, valid: Iterable[str]) -> ConfigError:
    """An error for an unknown name that lists the valid ones and suggests the closest."""
    valid = sorted(valid)
    same = [v for v in valid if v.lower() == name.lower()]  # `ARC` for `arc`
    close = same or difflib.get_close_matches(name, valid, n=1)
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    return ConfigError(f"unknown {kind} {name!r}{hint}; valid: {', '.join(valid)}")


def is_number(value: object) -> bool:
    """An int or float that is not a bool (True is an int to Python, not a gain)."""
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def is_finite_number(value: object) -> bool:
    """A number that is finite as a float too (an int of 400 digits is not: no float holds it)."""
    if not is_number(value):
        return False
    try:
        return math.isfinite(value)
    except OverflowError:
        return False


MAX_SHOWN_VALUE_CHARS = 80  # a value quoted in a message: a 200,000-element list would fill screens


def shown(value: object) -> str:
    """`repr(value)`, cut to MAX_SHOWN_VALUE_CHARS with its length said ("[0.0, 0.0, ... (1400000 characters)")."""
    text = repr(value)
    if len(text) <= MAX_SHOWN_VALUE_CHARS:
        return text
    return f"{text[: MAX_SHOWN_VALUE_CHARS - 20]}... ({len(text)} characters)"


def require(condition: bool, field: str, value: object, allowed: str) -> None:
    """Raise a `ConfigError` naming `field`, its bad `value` (`shown`) and what is `allowed`."""
    if not condition:
        raise ConfigError(f"{field} = {shown(value)} is invalid; allowed: {allowed}")
