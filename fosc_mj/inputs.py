"""Reading a file a user names: only a regular file, never blocking, never more than a cap.

A FIFO or a device opened for reading waits for a writer, or never ends: `open_regular` opens
without blocking (O_NONBLOCK) and refuses anything but a regular file; `read_bounded` then reads
at most `max_bytes` and refuses a larger file before decoding any of it.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

from fosc_mj.errors import ConfigError

# what a file that is no regular file is, by its type (the output rules name them the same way)
SPECIAL_FILES = {
    stat.S_IFCHR: "a character device",
    stat.S_IFBLK: "a block device",
    stat.S_IFIFO: "a FIFO",
    stat.S_IFSOCK: "a socket",
}


def open_regular(path: str | os.PathLike, *, what: str, allowed: str) -> int:
    """A file descriptor of `path` opened for reading, if it is a regular file; else a one-line
    `ConfigError` naming `what` ("scenario file") and `allowed`. The caller closes it."""
    text = os.fspath(path)
    try:
        fd = os.open(text, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except OSError as exc:
        raise ConfigError(f"cannot read {what} {text!r}: {exc.strerror}; {allowed}") from None
    mode = os.fstat(fd).st_mode
    if not stat.S_ISREG(mode):
        os.close(fd)
        kind = {stat.S_IFDIR: "a folder", **SPECIAL_FILES}.get(stat.S_IFMT(mode), "not a regular file")
        raise ConfigError(f"cannot read {what} {text!r}: it is {kind}, not a file; {allowed}")
    return fd


def read_bounded(path: str | os.PathLike, max_bytes: int, *, what: str, allowed: str) -> bytes:
    """The bytes of the regular file `path`, refused in one line beyond `max_bytes`."""
    fd = open_regular(path, what=what, allowed=allowed)
    with os.fdopen(fd, "rb") as f:
        data = f.read(max_bytes + 1)
    if len(data) > max_bytes:
        raise ConfigError(f"{what} {os.fspath(path)!r} is larger than {max_bytes} bytes; {allowed}")
    return data


def require_regular(path: str | os.PathLike, max_bytes: int, *, what: str, allowed: str) -> Path:
    """`path` if it is a regular file of at most `max_bytes` (for a reader that opens it itself)."""
    fd = open_regular(path, what=what, allowed=allowed)
    try:
        size = os.fstat(fd).st_size
    finally:
        os.close(fd)
    if size > max_bytes:
        raise ConfigError(f"{what} {os.fspath(path)!r} is larger than {max_bytes} bytes; {allowed}")
    return Path(path)
