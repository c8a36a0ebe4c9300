"""`KEY=VALUE` items, as the commands take them: `--set section.key=value`, the parameters of
`--effect NAME:key=value,key=value` and the axes of `fosc-mj stress` (`SECTION.KEY=RANGE`).

`parse_assignment` splits one item at its first `=`; the value is read as a TOML literal
(`25`, `1e-3`, `true`, `[1, 2]`, `"text"`), and text that is no TOML literal is kept as the
word it is (`rk4`). A value too deeply nested or with too many digits for Python to read is a
one-line `ConfigError`, never a traceback.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass

from fosc_mj.errors import ConfigError


@dataclass(frozen=True)
class Assignment:
    key: str  # the text before the first "=", stripped ("arc.k1", "time_constant_s")
    text: str  # the text after it, as typed ("25", "0.001:0.05")
    value: object  # `text` as a TOML literal, or `text` itself where it is none (a bare word)


def literal(text: str, *, error: str) -> object:
    """`text` as a TOML literal value, or `text` itself where it is no TOML literal; `error`
    (with the reason appended) where it is one Python cannot hold (nested too deeply, an
    integer of thousands of digits)."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text
    except (RecursionError, ValueError):  # ValueError: an int beyond sys.get_int_max_str_digits()
        raise ConfigError(f"{error} (the value is nested too deeply or has too many digits)") from None


def parse_assignment(item: str, *, error: str, toml: bool = True) -> Assignment:
    """One `KEY=VALUE` item; `error` (a one-line message saying what is allowed) where it has no
    `=` or no key. `toml=False` keeps the value as text (`Assignment.value` is `text`), for
    values with a grammar of their own (a stress axis's LOW:HIGH or A,B,C)."""
    key, sep, text = item.partition("=")
    key = key.strip()
    if not sep or not key:
        raise ConfigError(error)
    return Assignment(key, text, literal(text, error=error) if toml else text)
