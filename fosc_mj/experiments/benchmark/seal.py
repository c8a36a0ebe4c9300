"""The seal on a benchmark's results table: an HMAC-SHA256 of each row, under a key private to
this user, so that `--resume` keeps only rows this user's fosc-mj wrote for this setup.

The key is 32 random bytes in fosc-mj's private cache folder (0700, owned by the user, see
`fosc_mj.cache`), made on first use. The seals lie beside the table (`benchmark_results.seal`,
JSON: the row's case|stiction|controller -> its HMAC hex), written after the table: a kill between
the two leaves rows without a seal, which run again. A row whose seal differs from its text, or
whose text no longer matches the setup it was sealed under, was edited or planted: --resume
refuses the table. A folder brought from another machine or user carries no valid seal: its rows
run again.
"""

from __future__ import annotations

import hashlib
import hmac
import json
import secrets
from collections.abc import Iterable, Mapping
from pathlib import Path

from fosc_mj import cache, outputs

KEY_ENTRY = "benchmark-seal.key"
MAX_SEAL_BYTES = 16 << 20


def _key() -> bytes:
    key = cache.fetch(KEY_ENTRY)
    if key is None or len(key) != 32:
        key = secrets.token_bytes(32)
        cache.store(KEY_ENTRY, key)
    return key


def row_key(fields: Mapping[str, str]) -> str:
    return f"{fields['case']}|{fields['stiction']}|{fields['controller']}"


def row_seal(fields: Mapping[str, str], order: Iterable[str], setup: str, key: bytes) -> str:
    """The HMAC of one row as its CSV text holds it (`fields`: name -> text), bound to `setup`."""
    text = "\x1f".join([setup, *(fields[name] for name in order)])
    return hmac.new(key, text.encode(), hashlib.sha256).hexdigest()


def path_of(table: Path) -> Path:
    return table.with_suffix(".seal")


def write(table: Path, rows: list[Mapping[str, str]], order: tuple[str, ...], setup: str) -> None:
    key = _key()
    seals = {row_key(row): row_seal(row, order, setup, key) for row in rows}
    with outputs.atomic(path_of(table), label="results seal") as tmp:
        tmp.write_text(json.dumps(seals, sort_keys=True) + "\n", encoding="utf-8")


def read(table: Path) -> dict[str, str]:
    """The seals beside `table` (empty where there are none, or none readable)."""
    path = path_of(table)
    try:
        if not path.is_file() or path.stat().st_size > MAX_SEAL_BYTES:
            return {}
        seals = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    if not isinstance(seals, dict):
        return {}
    return {k: v for k, v in seals.items() if isinstance(k, str) and isinstance(v, str)}


def verdict(row: Mapping[str, str], order: tuple[str, ...], setup: str, seals: Mapping[str, str]) -> str:
    """"sealed", "unsealed" (no seal for this row: it runs again) or "forged" (a seal that differs)."""
    stored = seals.get(row_key(row))
    if stored is None:
        return "unsealed"
    return "sealed" if hmac.compare_digest(stored, row_seal(row, order, setup, _key())) else "forged"
