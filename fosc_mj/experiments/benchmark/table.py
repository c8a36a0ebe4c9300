"""The benchmark's results table (`benchmark_results.csv`): one row per run, rewritten as runs
finish, read back for `--resume` with every row checked against the benchmark it claims to be and
against its seal (`seal`): an edited or planted row is refused, a row without a seal runs again."""

from __future__ import annotations

import csv
import math
import warnings
from pathlib import Path

from fosc_mj import outputs
from fosc_mj.errors import ConfigError, FoscError
from fosc_mj.experiments.benchmark import seal
from fosc_mj.experiments.benchmark.jobs import Result
from fosc_mj.sim.metrics import OUTCOMES
from fosc_mj.sim.metrics import SCALAR_METRIC_KEYS as METRIC_KEYS

FIELDS = ("case", "stiction", "controller", "error", *METRIC_KEYS)
BOOL_METRICS = ("theta_hat_in_bounds", "diverged")
INT_METRICS = ("steps",)
MAX_TABLE_BYTES = 64 << 20  # MAX_CASES x 2 x a dozen controllers of ~600 B rows fit in a fifth of it
_SAME = "allowed: a table this benchmark wrote (same scenario, case seed, cases and controllers)"


def write_results(results: list[Result], path: Path, *, setup: str = "") -> Path:
    """Every result as a CSV row, in the order given, written whole or not at all; then the rows'
    seals under `setup` (what the runs depend on, as text)."""
    rows = [_row(r) for r in results]
    with outputs.atomic(path, label="results") as tmp:
        with tmp.open("w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=FIELDS)
            writer.writeheader()
            writer.writerows(rows)
    seal.write(path, [{k: _text(v) for k, v in row.items()} for row in rows], FIELDS, setup)
    return path


def _row(r: Result) -> dict:
    return {"case": r.case, "stiction": r.stiction, "controller": r.controller, "error": r.error,
            **{k: r.metrics.get(k, "") for k in METRIC_KEYS}}  # fmt: skip


def _text(value: object) -> str:
    """A value as csv writes it and reads it back."""
    return "" if value is None else str(value)


def read_results(path: Path, expected: set[tuple[str, str, str]], *, setup: str = "") -> list[Result]:
    """The results of an earlier run of this benchmark, for --resume (none where there is no table).
    A row must be one of `expected` (case, stiction, controller) and appear once, its metrics
    numbers, flags and an outcome, and its seal (under `setup`) must match it; anything else is a
    one-line `ConfigError` and nothing runs. Rows without a seal are left out (they run again),
    with one warning."""
    if not path.is_file():
        return []
    size = path.stat().st_size
    if size > MAX_TABLE_BYTES:
        raise ConfigError(f"--resume: {str(path)!r} is {outputs.format_bytes(size)}; {_SAME}")
    results, seen, unsealed = [], set(), 0
    seals = seal.read(path)
    try:
        with path.open(newline="", encoding="utf-8") as f:
            reader = csv.DictReader(f)
            if tuple(reader.fieldnames or ()) != FIELDS:
                raise ConfigError(f"--resume: {str(path)!r} does not have the benchmark's columns; {_SAME}")
            for number, record in enumerate(reader, start=1):
                if number > len(expected):
                    raise ConfigError(f"--resume: {str(path)!r} has more rows than this benchmark's runs; {_SAME}")
                result = _result_of(record, f"{str(path)!r} row {number}", expected)
                if result.key in seen:
                    raise ConfigError(f"--resume: {str(path)!r} row {number} repeats {result.key}; {_SAME}")
                seen.add(result.key)
                verdict = seal.verdict(record, FIELDS, setup, seals)
                if verdict == "forged":
                    raise ConfigError(
                        f"--resume: {str(path)!r} row {number} {result.key} is not what this benchmark wrote there "
                        f"(its seal differs: edited, or planted); {_SAME}, unedited"
                    )
                if verdict == "unsealed":
                    unsealed += 1
                    continue
                results.append(result)
    except FoscError:
        raise
    except (OSError, ValueError, csv.Error) as exc:  # unreadable, not UTF-8, a field over csv's limit
        reason = getattr(exc, "strerror", None) or (str(exc).splitlines() or [type(exc).__name__])[0]
        raise ConfigError(f"--resume: cannot read {str(path)!r} ({reason}); {_SAME}") from None
    if unsealed:
        warnings.warn(
            f"--resume: {unsealed} row(s) of {str(path)!r} carry no seal of this user's fosc-mj (another machine's "
            "table, or a write cut short): they run again",
            stacklevel=2,
        )
    return results


def _result_of(record: dict, where: str, expected: set[tuple[str, str, str]]) -> Result:
    if any(value is None for value in record.values()) or None in record:
        raise ConfigError(f"--resume: {where} does not have the benchmark's columns; {_SAME}")
    key = (record["case"], record["stiction"], record["controller"])
    if key not in expected:
        raise ConfigError(f"--resume: {where}: {tuple(v[:40] for v in key)} is not a run of this benchmark; {_SAME}")
    metrics: dict = {}
    for name in METRIC_KEYS:
        text = record[name]
        if text == "":
            continue
        if name in BOOL_METRICS:
            if text not in ("True", "False"):
                raise ConfigError(f"--resume: {where}: {name} = {text[:40]!r} is not True or False; {_SAME}")
            metrics[name] = text == "True"
        elif name == "outcome":
            if text not in OUTCOMES:
                raise ConfigError(f"--resume: {where}: outcome {text[:40]!r} is not one of {OUTCOMES}; {_SAME}")
            metrics[name] = text
        else:
            try:
                value = int(text) if name in INT_METRICS else float(text)
            except ValueError:
                raise ConfigError(f"--resume: {where}: {name} = {text[:40]!r} is not a number; {_SAME}") from None
            if isinstance(value, float) and math.isinf(value):
                raise ConfigError(f"--resume: {where}: {name} = {text[:40]!r} is not finite; {_SAME}")
            metrics[name] = value
    if not record["error"] and "outcome" not in metrics:
        raise ConfigError(f"--resume: {where} has neither an error nor an outcome; {_SAME}")
    return Result(*key, record["error"], metrics)
