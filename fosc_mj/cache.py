"""The on-disk cache of generated kernels and compiled loops: private, verified, self-healing.

Every entry is one file: a header line with a SHA-256 of the payload and its length, then the
payload. It is written to a temporary name in the cache folder and renamed into place, so the
digest and the payload are one atomic unit. An entry is used only when

- the cache folder is a real folder (not a symlink) owned by this user, not writable by group or
  others (it is created 0700), and
- the entry is a regular file (opened without following links) owned by this user, not writable
  by group or others, whose payload matches its recorded digest and length.

A damaged entry (truncated, empty, garbage, an interrupted write) is reported as missing, so the
caller rebuilds it. A folder that fails the ownership checks is never read: a private temporary
folder (for this process only) takes its place, with a one-line warning.

Payloads are handed to their users as verified bytes: Python source is compiled from them (no
bytecode is written or read beside the cache), and a shared library is loaded from an anonymous
memory file holding them, never re-opened by name after the check.
"""

from __future__ import annotations

import atexit
import contextlib
import ctypes
import fcntl
import functools
import hashlib
import os
import shutil
import stat
import tempfile
import warnings
from pathlib import Path

MAGIC = b"fosc-mj-cache 1"


class UntrustedCache(UserWarning):
    """The configured cache folder failed the ownership checks; a private one is used instead."""


def configured_dir() -> Path:
    """$FOSC_MJ_CACHE, else $XDG_CACHE_HOME/fosc-mj, else ~/.cache/fosc-mj. A relative
    XDG_CACHE_HOME is ignored, as the XDG base directory specification says."""
    env = os.environ.get("FOSC_MJ_CACHE")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME", "")
    return Path(base if os.path.isabs(base) else Path.home() / ".cache") / "fosc-mj"


def folder_problem(path: Path) -> str | None:
    """Why `path` cannot be trusted as a cache folder, or None when it can."""
    try:
        info = os.lstat(path)
    except OSError as exc:
        return f"cannot be read ({exc.strerror})"
    if stat.S_ISLNK(info.st_mode):
        return "is a symbolic link"
    if not stat.S_ISDIR(info.st_mode):
        return "is not a folder"
    if info.st_uid != os.getuid():
        return f"is owned by uid {info.st_uid}, not by this user (uid {os.getuid()})"
    if info.st_mode & (stat.S_IWGRP | stat.S_IWOTH):
        return f"is writable by others (mode {stat.S_IMODE(info.st_mode):o})"
    return None


@functools.cache
def _private_fallback() -> Path:
    folder = Path(tempfile.mkdtemp(prefix="fosc-mj-cache-"))  # mkdtemp creates it 0700
    atexit.register(shutil.rmtree, folder, True)  # this process's alone: nothing outlives it
    return folder


def directory() -> Path:
    """The cache folder to use: the configured one (created 0700) when it passes the checks,
    else a private temporary folder for this process, with a one-line warning."""
    path = configured_dir()
    if not os.environ.get("FOSC_MJ_CACHE") and not os.path.isabs(os.environ.get("XDG_CACHE_HOME", "")):
        home = Path.home()
        if not home.is_dir():  # HOME=/nonexistent: never create a home folder for a cache
            return _fallback(path, f"lies in the home folder {str(home)!r}, which does not exist")
    try:
        path.mkdir(mode=0o700, parents=True, exist_ok=True)
    except OSError as exc:
        return _fallback(path, f"cannot be created ({exc.strerror})")
    problem = folder_problem(path)
    if problem:
        return _fallback(path, problem)
    if not os.access(path, os.W_OK | os.X_OK):
        return _fallback(path, "is not writable")
    return path


def _fallback(path: Path, problem: str) -> Path:
    private = _private_fallback()
    _warn_once(f"cache folder {str(path)!r} {problem}; using a private temporary cache {str(private)!r}")
    return private


@functools.cache
def _warn_once(message: str) -> None:
    warnings.warn(message, UntrustedCache, stacklevel=3)


def _header(payload: bytes) -> bytes:
    return MAGIC + b" " + hashlib.sha256(payload).hexdigest().encode() + b" " + str(len(payload)).encode() + b"\n"


def store(name: str, payload: bytes) -> None:
    """Write one entry atomically (digest and payload together); a failure leaves no entry."""
    folder = directory()
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=f".{name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as out:
            out.write(_header(payload))
            out.write(payload)
        os.replace(tmp, folder / name)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def fetch(name: str) -> bytes | None:
    """The verified payload of an entry, or None when it is missing, damaged or not trusted."""
    folder = directory()
    try:
        fd = os.open(folder / name, os.O_RDONLY | os.O_NOFOLLOW | getattr(os, "O_CLOEXEC", 0))
    except OSError:
        return None
    with os.fdopen(fd, "rb") as entry:
        info = os.fstat(entry.fileno())
        trusted = (
            stat.S_ISREG(info.st_mode)
            and info.st_uid == os.getuid()
            and not info.st_mode & (stat.S_IWGRP | stat.S_IWOTH)
        )
        if not trusted:
            return None
        header = entry.readline(len(MAGIC) + 96)
        payload = entry.read()
    if header != _header(payload):
        return None
    return payload


def fetch_or_build(name: str, build) -> bytes:
    """The verified entry `name`, or `build()`'s bytes stored under that name (a damaged entry is
    rebuilt; an unwritable cache still returns the freshly built bytes)."""
    payload = fetch(name)
    if payload is None:
        payload = build()
        with contextlib.suppress(OSError):
            store(name, payload)
    return payload


def load_library(payload: bytes, name: str) -> ctypes.CDLL:
    """A shared library loaded from `payload` itself (an anonymous memory file), so what runs is
    exactly the bytes that were verified.

    The descriptor stays open for the life of the process: the dynamic loader knows a library by
    its path, and a closed descriptor's number (hence its /proc path) would be reused by the next
    library, which the loader would then take for the one already loaded."""
    fd = os.memfd_create(name, getattr(os, "MFD_CLOEXEC", 0) | getattr(os, "MFD_ALLOW_SEALING", 0))
    view = memoryview(payload)
    while view:
        view = view[os.write(fd, view) :]
    seals = sum(getattr(fcntl, s, 0) for s in ("F_SEAL_WRITE", "F_SEAL_SHRINK", "F_SEAL_GROW", "F_SEAL_SEAL"))
    if seals and hasattr(fcntl, "F_ADD_SEALS"):  # nothing can change the bytes once they are checked
        fcntl.fcntl(fd, fcntl.F_ADD_SEALS, seals)
    try:
        return ctypes.CDLL(f"/proc/self/fd/{fd}")
    except OSError:
        os.close(fd)  # nothing was loaded from it
        raise


def exec_python(source: bytes, name: str) -> dict[str, object]:
    """The namespace of Python `source` run from the verified bytes (no bytecode file involved)."""
    namespace: dict[str, object] = {"__name__": name}
    exec(compile(source, f"<fosc-mj cache {name}>", "exec"), namespace)
    return namespace

