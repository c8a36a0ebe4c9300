"""Where an output goes and how it is written, for every file fosc-mj writes.

`resolve` turns what a user typed after an output flag into the file that will be written, or a
one-line `ConfigError` before any work starts: a folder (existing, or typed with a trailing
separator, `.`, `~`) gets the default file name inside it; a missing folder is created; a special
file (a device, a FIFO), a wrong suffix or a place that cannot be written is refused.

`atomic` writes through a temporary file in the same folder and moves it into place with
`os.replace`: a reader never sees half a file, two writers leave one whole file, a symlink at the
target is replaced (its target untouched), and the file gets the user's umask. The temporary
is locked while its writer lives: one killed outright (kill -9) leaves it behind, and the next
write of the same name removes it (`remove_abandoned`).

`signals_deferred` holds SIGINT / SIGTERM while a block that must not be cut in half runs (one
chunk of a streamed recording), then acts on the signal.
"""

from __future__ import annotations

import fcntl
import os
import re
import shutil
import signal
import stat
import tempfile
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from fosc_mj.errors import ConfigError
from fosc_mj.inputs import SPECIAL_FILES

NAME_MAX = 255  # bytes in one file name on the usual file systems (ext4, xfs, btrfs, tmpfs)


def resolve(value: str | os.PathLike, *, flag: str, label: str, default_name: str, suffixes: tuple[str, ...]) -> Path:
    """The file that `flag VALUE` names, checked writable (its missing folders created).

    VALUE is a file path ending in one of `suffixes`, or a folder (one that exists, or any path
    typed with a trailing separator, `.`, `..`, `~`), which gets `default_name` inside it. `label`
    names the output in messages ("cannot write figure ...")."""
    text = os.fspath(value)
    allowed = f"allowed: PATH{' or PATH'.join(suffixes)}, or a folder (then {default_name} inside it)"
    if not text.strip() or "\0" in text:
        raise ConfigError(f"{flag} {text!r} is not a path; {allowed}")
    path = Path(os.path.expanduser(text))
    folder = text.endswith(("/", os.sep)) or path.name in ("", ".", "..") or _is_dir(path)
    if folder:
        path = path / default_name
        if _is_dir(path) and not path.is_symlink():
            raise ConfigError(f"cannot write {label} {text!r}: {str(path)!r} is a folder; {allowed}")
    kind = _special(path)
    if kind:
        raise ConfigError(f"cannot write {label} {text!r}: it is {kind}, not a file; {allowed}")
    if not folder and path.suffix.lower() not in suffixes:
        raise ConfigError(f"{flag} {text!r} does not end in {' or '.join(suffixes)}; {allowed}")
    # the file is first written under a hidden temporary name beside it (`temporary`), which is longer
    longest = NAME_MAX - len(_temporary_name_overhead(path))
    if len(path.name.encode()) > longest:
        raise ConfigError(f"cannot write {label} {text!r}: the name is longer than {longest} bytes; {allowed}")
    _require_folder(path.parent, f"cannot write {label} {text!r}", allowed)
    return path


def _is_dir(path: Path) -> bool:
    try:
        return stat.S_ISDIR(path.stat().st_mode)
    except (OSError, ValueError):  # missing, a name too long, ...: not a folder
        return False


def _special(path: Path) -> str:
    """What a non-regular file at `path` is ("a FIFO", ...), or "" (nothing there, a file, a symlink)."""
    try:
        mode = path.lstat().st_mode
    except OSError:  # nothing there (or a parent is not a folder: the folder check says so)
        return ""
    return SPECIAL_FILES.get(stat.S_IFMT(mode), "")


def _require_folder(folder: Path, prefix: str, allowed: str) -> None:
    """Create `folder` if missing and prove that a file can be created in it."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(dir=folder, prefix=".fosc-mj-probe.")
        os.close(fd)
        os.unlink(probe)
    except (FileExistsError, NotADirectoryError):
        blocker = next((p for p in (folder, *folder.parents) if p.exists() and not p.is_dir()), folder)
        raise ConfigError(f"{prefix}: {str(blocker)!r} is not a folder; {allowed}") from None
    except OSError as exc:
        reason = exc.strerror or type(exc).__name__
        raise ConfigError(f"{prefix}: {reason} in {str(folder)!r}; {allowed}") from None


def require_space(path: Path, needed_bytes: float, *, flag: str, what: str) -> None:
    """Refuse, before the work, an output whose estimated size exceeds the free space of its folder."""
    free = shutil.disk_usage(path.parent).free
    if needed_bytes > free:
        raise ConfigError(
            f"{flag} {str(path)!r}: {what} needs about {format_bytes(needed_bytes)} on disk, "
            f"{format_bytes(free)} are free there; allowed: a shorter run or a folder with more space"
        )


def format_bytes(n: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if n < 1024 or unit == "PiB":
            return f"{n:.3g} {unit}"
        n /= 1024
    return f"{n:.3g} PiB"  # not reached


def umask() -> int:
    """The process's umask, read without changing it where /proc says it (Linux), else by a set-and-restore."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _temporary_name_overhead(path: Path) -> bytes:
    """What `temporary` adds to a file name: a leading dot, 8 random characters, dots and ".tmp"."""
    return b"." + b"." + b"x" * 8 + b".tmp"


# temporary file -> the descriptor that holds its lock while this process writes it
_WRITING: dict[str, int] = {}
# a temporary younger than this is never taken for abandoned: its writer may not have locked it yet
ABANDONED_AFTER_S = 2.0


def temporary(path: Path) -> Path:
    """A new empty file beside `path` (same folder, hidden, same suffix) with the user's umask,
    locked (flock) until `commit` or `discard`: a writer killed outright (kill -9, a power cut)
    releases the lock with its life, and the next `temporary` of the same `path` removes the
    file it left (`remove_abandoned`)."""
    remove_abandoned(path)
    fd, name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=f".tmp{path.suffix}")
    try:
        os.fchmod(fd, 0o666 & ~umask())
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:  # a file system without locks: the file is written all the same, never cleaned
        pass
    _WRITING[name] = fd
    return Path(name)


def remove_abandoned(path: Path) -> list[Path]:
    """Remove the temporaries of `path` that no living writer holds (returned): its own pattern
    only, regular files only, older than ABANDONED_AFTER_S, and only where the lock can be taken."""
    pattern = re.compile(rf"\.{re.escape(path.stem)}\.[a-z0-9_]{{8}}\.tmp{re.escape(path.suffix)}")
    removed = []
    try:
        entries = list(os.scandir(path.parent))
    except OSError:
        return removed
    now = time.time()
    for entry in entries:
        if not pattern.fullmatch(entry.name) or entry.path in _WRITING:
            continue
        try:
            if (
                not entry.is_file(follow_symlinks=False)
                or now - entry.stat(follow_symlinks=False).st_mtime < ABANDONED_AFTER_S
            ):
                continue
            fd = os.open(entry.path, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK)
        except OSError:
            continue
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)  # taken: its writer is gone
            os.unlink(entry.path)
            removed.append(Path(entry.path))
        except OSError:  # held by a living writer, or a file system without locks
            pass
        finally:
            os.close(fd)
    return removed


def _release(tmp: Path) -> None:
    fd = _WRITING.pop(str(tmp), None)
    if fd is not None:
        os.close(fd)


def commit(tmp: Path, path: Path) -> Path:
    """Move a finished temporary file onto `path` (atomic; a symlink there is replaced, not followed)."""
    try:
        os.replace(tmp, path)
    finally:
        _release(tmp)
    return path


def discard(tmp: Path) -> None:
    """Remove an unfinished temporary file and release its lock."""
    try:
        tmp.unlink(missing_ok=True)
    finally:
        _release(tmp)


@contextmanager
def atomic(path: str | os.PathLike, *, label: str = "file") -> Iterator[Path]:
    """`with atomic(path) as tmp:` write the whole file to `tmp`; it becomes `path` when the block
    ends without an error, and disappears otherwise. An OSError is one line naming `label`."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = temporary(path)
    except OSError as exc:
        raise ConfigError(f"cannot write {label} {str(path)!r}: {exc.strerror}; allowed: a writable path") from None
    try:
        yield tmp
        commit(tmp, path)
    except Exception as exc:
        discard(tmp)
        # a writer's own cleanup may fail after the disk did (matplotlib's PDF stream raises
        # AttributeError once a write hit ENOSPC): the OSError underneath is what the user needs
        cause = os_error_in(exc)
        if cause is None:
            raise
        raise ConfigError(f"cannot write {label} {str(path)!r}: {cause.strerror}; allowed: a writable path") from None
    except BaseException:
        discard(tmp)
        raise


def os_error_in(exc: BaseException) -> OSError | None:
    """`exc` if it is an OSError, else the first OSError it was raised while handling (its
    __cause__ / __context__ chain), else None."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, OSError):
            return exc
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return None


def write_text(path: str | os.PathLike, text: str, *, label: str = "file") -> Path:
    with atomic(path, label=label) as tmp:
        tmp.write_text(text)
    return Path(path)


def written(path: str | os.PathLike | None) -> bool:
    """True when `path` is a regular file under its final name (what a "written to" line may claim)."""
    if not path:
        return False
    try:
        return stat.S_ISREG(Path(path).lstat().st_mode)
    except OSError:
        return False


def folder(value: str | os.PathLike, *, flag: str) -> Path:
    """The folder `flag VALUE` names (`~` expanded), created if missing and checked writable."""
    text = os.fspath(value)
    if not text.strip() or "\0" in text:
        raise ConfigError(f"{flag} {text!r} is not a path; allowed: a folder")
    path = Path(os.path.expanduser(text))
    _require_folder(path, f"cannot write into {flag} {text!r}", "allowed: a writable folder")
    return path


@contextmanager
def signals_deferred(*, redeliver: bool = True) -> Iterator[list[int]]:
    """Run the block whole: SIGINT and SIGTERM received meanwhile are held (the list yielded),
    then handed to the handlers that were installed before, unless `redeliver` is False (the
    caller acts on the list). Outside the main thread: a no-op."""
    received: list[int] = []
    if threading.current_thread() is not threading.main_thread():
        yield received
        return
    wanted = (signal.SIGINT, signal.SIGTERM)
    previous = {s: signal.getsignal(s) for s in wanted}
    for s in wanted:
        signal.signal(s, lambda signum, frame: received.append(signum))
    try:
        yield received
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
        if received and redeliver:
            signum = received[-1]
            handler = previous[signum]
            if callable(handler):
                handler(signum, None)
            elif handler == signal.SIG_DFL:
                os.kill(os.getpid(), signum)
