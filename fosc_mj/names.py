"""Names that become parts of file names: scenarios and controllers.

A scenario's or a controller's name is part of the default name of every output
(`runs/<scenario>_<controller>.json`, `runs/<scenario>_compare.csv`, `worst_<controller>.rrd`), and
a name can come from a file a user did not write (a scenario TOML file, a recording's scenario).
So a name is one plain file-name component: letters, digits, `_`, `.` and `-`, starting with a
letter or a digit, without `..`, at most `NAME_MAX_CHARS` characters. No separator, no parent
folder, no hidden file, nothing a shell or a flag parser reads specially.
"""

from __future__ import annotations

import re
from pathlib import Path

from fosc_mj.errors import ConfigError

NAME_MAX_CHARS = 64
NAME_RULE = f"1 to {NAME_MAX_CHARS} letters, digits, _, . or -, starting with a letter or a digit, without '..'"
_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]*")


def is_safe_name(name: object) -> bool:
    """True for a name that is one plain file-name component (see the module doc)."""
    return (
        isinstance(name, str)
        and 0 < len(name) <= NAME_MAX_CHARS
        and _NAME.fullmatch(name) is not None
        and ".." not in name
    )


def require_name(kind: str, name: object) -> str:
    """`name` if it is safe (`is_safe_name`), else a one-line `ConfigError` naming `kind`."""
    if not is_safe_name(name):
        long = isinstance(name, str) and len(name) > 2 * NAME_MAX_CHARS
        shown = name[: 2 * NAME_MAX_CHARS] + "..." if long else name
        raise ConfigError(f"{kind} name {shown!r} is invalid; allowed: {NAME_RULE}")
    return name


def default_file_name(stem: str, suffix: str) -> str:
    """`<stem><suffix>`: the file an output flag given without a file name writes inside its
    folder; a one-line `ConfigError` unless it is one plain file-name component (no separator,
    no `..`), so that the file stays inside that folder."""
    name = f"{stem}{suffix}"
    plain = _NAME.fullmatch(name) is not None and ".." not in name and len(name.encode()) <= 255
    if not plain or Path(name).name != name:
        raise ConfigError(f"output file name {name!r} is invalid; allowed: {NAME_RULE}, then a suffix")
    return name
