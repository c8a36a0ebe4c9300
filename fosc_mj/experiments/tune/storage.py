"""Where a `fosc-mj tune` study lives: an RDB URL or `journal:FILE`, opened as Optuna storage.

A storage is an output the study writes to for as long as it lives, so its file follows the
output rules before Optuna touches it: a `journal:` file or an SQLite database is either new or
already one of Optuna's (a notes file is never appended to), it is not reached through a
symbolic link (which would write where the user did not point) and it is a regular file (not
/dev/null, a FIFO, a device); `sqlite:///:memory:` is refused, a study there would end with the
command. Messages, files and fragments show a URL without its credentials (`shown_storage`).
"""

from __future__ import annotations

import json
import os
import shlex
import stat
import time
import warnings
from pathlib import Path
from urllib.parse import unquote, unquote_plus

from fosc_mj.errors import ConfigError

SQLITE_TIMEOUT_S = 60.0
# A running trial beats every HEARTBEAT_S; one silent for STALE_AFTER_S (a worker killed, a machine
# lost) is marked failed by the next optimize on the study, rather than staying "running" forever.
HEARTBEAT_S, STALE_AFTER_S = 30, 120
ALLOWED = "allowed: an RDB URL (sqlite:///FILE.db, postgresql://..., mysql://...) or journal:FILE"
SQLITE_MAGIC = b"SQLite format 3\x00"
_PROBE_BYTES = 64 * 1024  # what is read of an existing file to tell whose it is
_FULL = ("disk is full", "No space left on device", "disk I/O error")  # what SQLite and the OS say of a full disk
_CUT_LINE_WAIT_S = 0.5  # a journal ending mid-line is looked at again after this: a write may be under way


def open_storage(url: str):
    """The Optuna storage `url` names; a one-line `ConfigError` for one it cannot open."""
    import optuna

    if not isinstance(url, str) or not url.strip():
        raise ConfigError(f"--storage {url!r} is invalid; {ALLOWED}")
    shown = shown_storage(url)
    try:
        if url.startswith("journal:"):
            from optuna.storages.journal import JournalFileBackend

            path = url.removeprefix("journal:").removeprefix("//")
            if not path:
                raise ValueError("no file")
            require_storage_file(path, shown, "an Optuna journal", _is_journal)
            _require_whole_last_line(Path(os.path.expanduser(path)), shown)
            return optuna.storages.JournalStorage(JournalFileBackend(path))
        if "://" not in url:
            raise ValueError("not a URL")
        if url.startswith("sqlite"):
            require_storage_file(_sqlite_path(url, shown), shown, "an Optuna SQLite database", _is_optuna_sqlite)
        engine = {"connect_args": {"timeout": SQLITE_TIMEOUT_S}} if url.startswith("sqlite") else {}
        with warnings.catch_warnings():  # the heartbeat is marked experimental; it is what fails stale trials
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
            return optuna.storages.RDBStorage(
                url, engine_kwargs=engine, heartbeat_interval=HEARTBEAT_S, grace_period=STALE_AFTER_S
            )
    except ConfigError:
        raise
    except Exception as exc:  # SQLAlchemy's and Optuna's errors for a bad URL, a missing driver, a bad path
        reason = redacted(str(exc).splitlines()[0][:160] if str(exc) else type(exc).__name__, url)
        if any(words in reason for words in _FULL):  # a good URL on a full disk: say what to free
            raise ConfigError(f"--storage {shown!r}: cannot write there ({reason}); allowed: free space") from None
        raise ConfigError(f"--storage {shown!r} is invalid ({reason}); {ALLOWED}") from None


# query parameters that carry a credential, or name the file that holds one (libpq's password,
# passfile, sslpassword, sslkey; MySQL drivers' passwd, ssl_key; tokens); compared case-folded, - as _
SECRET_PARAMETERS = frozenset({
    "password", "passwd", "pwd", "pass", "passfile", "sslpassword", "sslkey", "ssl_key", "sslcert_password",
    "secret", "token", "access_token", "auth_token", "api_key", "apikey", "private_key", "key",
})  # fmt: skip
HIDDEN = "***"


def _secret_parameter(name: str) -> bool:
    return name.strip().casefold().replace("-", "_") in SECRET_PARAMETERS


def _secrets(url: str) -> list[str]:
    """Every credential `url` holds as typed and as decoded: its user-info password and the values
    of its secret query parameters, longest first."""
    found = []
    rest = url.split("://", 1)[1] if "://" in url else ""
    authority, _, _ = rest.partition("/")
    authority = authority.partition("?")[0]
    if "@" in authority:
        userinfo = authority.rsplit("@", 1)[0]
        if ":" in userinfo:
            found.append(userinfo.split(":", 1)[1])
    query = url.partition("?")[2].partition("#")[0]
    for pair in query.split("&"):
        name, equals, value = pair.partition("=")
        if equals and value and _secret_parameter(unquote_plus(name)):
            found.append(value)
    decoded = {form for secret in found for form in (secret, unquote(secret), unquote_plus(secret)) if form}
    return sorted(decoded, key=len, reverse=True)


def shown_storage(url: str) -> str:
    """`url` with every credential replaced by ***: the user-info password (`bob:***@host`) and the
    value of each secret query parameter (`?password=***`, `passfile=***`, `sslpassword=***`, ...).
    What is shown goes into messages, files and fragments; the rest stays as typed."""
    if not isinstance(url, str) or "://" not in url or url.startswith("journal:"):
        return url
    scheme, rest = url.split("://", 1)
    cut = min((i for i in (rest.find("/"), rest.find("?"), rest.find("#")) if i >= 0), default=len(rest))
    authority, tail = rest[:cut], rest[cut:]
    if "@" in authority:
        userinfo, host = authority.rsplit("@", 1)
        if ":" in userinfo:
            authority = f"{userinfo.split(':', 1)[0]}:{HIDDEN}@{host}"
    path, question, query = tail.partition("?")
    if question:
        query, hash_mark, fragment = query.partition("#")
        pairs = [f"{name}={HIDDEN}" if equals and value and _secret_parameter(unquote_plus(name)) else pair
                 for pair in query.split("&") for name, equals, value in [pair.partition("=")]]  # fmt: skip
        path = f"{path}?{'&'.join(pairs)}{hash_mark}{fragment}"
    return f"{scheme}://{authority}{path}"


def redacted(text: str, url: str) -> str:
    """`text` (a driver's message, say) with every credential of `url` replaced by ***, wherever
    and however (as typed or decoded) it appears."""
    text = text.replace(url, shown_storage(url))
    for secret in _secrets(url):
        text = text.replace(secret, HIDDEN)
    return text


def _sqlite_path(url: str, shown: str) -> str:
    from sqlalchemy.engine import make_url

    database = make_url(url).database
    if not database or database == ":memory:" or database.startswith("file::memory:"):
        raise ConfigError(f"--storage {shown!r} keeps the study in memory, lost when the command ends; {ALLOWED}")
    return database


def require_storage_file(text: str, shown: str, kind: str, holds_kind) -> None:
    """A storage file is new, or a regular file that `holds_kind` recognises, never reached
    through a symbolic link; else a one-line `ConfigError`. `kind` names what it must hold."""
    allowed = f"allowed: a new file or {kind}, not through a symbolic link"
    path = Path(os.path.expanduser(text))
    try:
        info = path.lstat()
    except FileNotFoundError:
        return
    except OSError as exc:
        raise ConfigError(f"--storage {shown!r}: cannot read {text!r} ({exc.strerror}); {allowed}") from None
    if stat.S_ISLNK(info.st_mode):
        raise ConfigError(f"--storage {shown!r}: {text!r} is a symbolic link; {allowed}")
    if not stat.S_ISREG(info.st_mode):
        raise ConfigError(f"--storage {shown!r}: {text!r} is not a regular file; {allowed}")
    if info.st_size == 0:
        return
    with open(path, "rb") as f:
        head = f.read(_PROBE_BYTES)
    if not holds_kind(path, head):
        raise ConfigError(f"--storage {shown!r}: {text!r} holds something else than {kind}; {allowed}")


def _is_journal(path: Path, head: bytes) -> bool:
    """Optuna's journal: one JSON object per line, each with an `op_code`."""
    first = head.split(b"\n", 1)[0]
    try:
        entry = json.loads(first)
    except ValueError:
        return False
    return isinstance(entry, dict) and "op_code" in entry


def _require_whole_last_line(path: Path, shown: str) -> None:
    """Refuse (one line, with the command that mends it) a journal whose last line was cut, by a
    full disk or a kill in the middle of a write: Optuna would fail on it with a traceback. A line
    another process is writing right now is given a moment to end."""
    for attempt in range(2):
        try:
            size = path.stat().st_size
        except FileNotFoundError:
            return
        whole = _end_of_last_line(path, size)
        if whole == size:
            return
        if attempt == 0:
            time.sleep(_CUT_LINE_WAIT_S)
    mend = f"truncate -s {whole} {shlex.quote(str(path))}"
    raise ConfigError(
        f"--storage {shown!r}: its last line is cut ({size - whole} bytes after the last whole line: a write "
        f"stopped by a full disk or a kill); allowed: the journal without it (`{mend}` "
        "keeps every whole line, and the study continues with --resume)"
    )


def _end_of_last_line(path: Path, size: int) -> int:
    """The size of `path` up to and including its last newline (0 if it has none)."""
    with open(path, "rb") as f:
        end = size
        while end > 0:
            start = max(0, end - _PROBE_BYTES)
            f.seek(start)
            at = f.read(end - start).rfind(b"\n")
            if at >= 0:
                return start + at + 1
            end = start
    return 0


def _is_optuna_sqlite(path: Path, head: bytes) -> bool:
    """An SQLite file whose schema holds Optuna's `studies` table (read-only: nothing is written)."""
    if not head.startswith(SQLITE_MAGIC):
        return False
    import sqlite3
    from contextlib import closing

    try:
        with closing(sqlite3.connect(f"{path.resolve().as_uri()}?mode=ro", uri=True)) as connection:
            rows = connection.execute("SELECT name FROM sqlite_master WHERE type = 'table'").fetchall()
    except sqlite3.Error:
        return False
    return "studies" in {name for (name,) in rows}
