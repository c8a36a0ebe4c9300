"""A sweep's results: `Row` (one run, typed) and the table it is written to and resumed from (CSV
or Parquet, bounded on read)."""

from __future__ import annotations

import csv
import time
from dataclasses import dataclass, field
from pathlib import Path

from fosc_mj import outputs
from fosc_mj.errors import ConfigError, FoscError, unknown_name
from fosc_mj.experiments.stress.axes import Axis
from fosc_mj.sim.metrics import OUTCOMES
from fosc_mj.sim.metrics import SCALAR_METRIC_KEYS as METRIC_KEYS  # a table column holds one value

FIELDS = ("run", "controller", "axis_values", "error", *METRIC_KEYS)
BACKENDS = ("process", "ray")
TABLE_FORMATS = ("csv", "parquet")
BOOL_METRICS = ("theta_hat_in_bounds", "diverged")
INT_METRICS = ("steps",)
TEXT_METRICS = ("outcome",)  # one of OUTCOMES
FAILED_METRICS = {"diverged": True, "outcome": "diverged"}  # a run that raised: counted as the worst

MAX_TABLE_BYTES = 256 << 20  # a resumed table (MAX_RUNS rows of ~500 B fit in a tenth of it)


@dataclass(frozen=True)
class Row:
    """One run of a sweep, typed: what ran (`run`, the index of its point; `controller`; `point`,
    axis label -> value) and what came out (`metrics`, METRIC_KEYS -> value, only `diverged` and
    `outcome` for a run that raised; `error`, what broke, "" for a run that finished). `write_table` turns rows
    into the table's text; `row[column]` reads one column's value."""

    run: int
    controller: str
    point: dict  # axis label -> a number, or a name (engine.integrator)
    error: str = ""
    metrics: dict = field(default_factory=dict)

    @property
    def axis_values(self) -> str:
        """The point as the table's `axis_values` column holds it."""
        return repr(self.point)

    @property
    def diverged(self) -> bool:
        return self.metrics.get("diverged") is True

    @property
    def limit_cycle(self) -> bool:
        """Finished in a limit cycle (the run's computed outcome)."""
        return not self.failed and self.metrics.get("outcome") == "limit_cycle"

    @property
    def failed(self) -> bool:
        """Raised or diverged: drawn on the divergence line, counted as worst."""
        return bool(self.error) or self.diverged

    @property
    def e_final_max_m(self) -> float | None:
        return self.metrics.get("e_final_max_m")

    def __getitem__(self, column: str):
        if column in ("run", "controller", "error", "axis_values"):
            return getattr(self, column)
        if column in METRIC_KEYS:
            return self.metrics.get(column)
        raise KeyError(column)

    def columns(self, labels: tuple[str, ...] = ()) -> dict:
        """The table's columns of this row (FIELDS, then one per axis label), typed; None: empty."""
        return {**{k: self[k] for k in FIELDS}, **{label: self.point.get(label) for label in labels}}




def table_format(path: Path) -> str:
    fmt = path.suffix.lstrip(".").lower()
    if fmt not in TABLE_FORMATS:
        raise unknown_name("table format", fmt or str(path), TABLE_FORMATS)
    return fmt


def write_table(rows: list[Row], path: Path, axes: list[Axis] = ()) -> Path:
    """One row per run: the inputs (the point as text and one column per axis), Yao's indices, the
    diverged flag and wall time; CSV or Parquet by the file's suffix, written whole or not at all."""
    fmt = table_format(path)
    labels = tuple(a.label for a in axes)
    table = [r.columns(labels) for r in sorted(rows, key=lambda r: (r.run, r.controller))]
    with outputs.atomic(path, label="results") as tmp:
        if fmt == "parquet":
            import pyarrow as pa
            import pyarrow.parquet as pq

            pq.write_table(pa.Table.from_pylist([_parquet_row(row) for row in table]), tmp)
        else:
            with tmp.open("w", newline="") as f:
                writer = csv.DictWriter(f, fieldnames=[*FIELDS, *labels], extrasaction="ignore")
                writer.writeheader()
                writer.writerows(table)
    return path


def _parquet_row(row: dict) -> dict:
    """A row's columns as Parquet holds them: numbers as doubles (run and steps as integers),
    flags as booleans, names and text as strings, empty as null."""
    out = {}
    for key, value in row.items():
        if value is None or isinstance(value, (bool, str)):
            out[key] = value
        else:
            out[key] = int(value) if key in ("run", *INT_METRICS) else float(value)
    return out


class TableWriter:
    """The results table of a sweep in progress, rewritten whole as rows arrive (the first at
    once, then at most every `every_s` seconds, and never more than a tenth of the time), so that a
    sweep stopped by any means leaves the rows it finished; `write()` writes all of them."""

    def __init__(self, path: Path, axes: list[Axis], rows: list[Row] = (), *, every_s: float = 2.0):
        self.path, self.axes, self.rows, self.every_s = path, axes, list(rows), every_s
        self._next = 0.0

    def add(self, row: Row) -> None:
        self.rows.append(row)
        if time.monotonic() >= self._next:
            self.write()

    def write(self) -> Path:
        start = time.monotonic()
        write_table(self.rows, self.path, self.axes)
        now = time.monotonic()
        self._next = now + max(self.every_s, 10 * (now - start))
        return self.path


def read_rows(path: Path, points: list[dict], controllers: tuple[str, ...]) -> list[Row]:
    """The rows of an earlier run of this sweep (`points`, `controllers`) in the table at `path`,
    for --resume; none where there is no table. Each row is checked as the command line's input is:
    its run index names one of `points`, its controller is one of `controllers`, its
    `axis_values` is that point's text exactly, its metrics are numbers and flags, and no run
    appears twice. Anything else (a table of another sweep, edited or planted) is a one-line
    `ConfigError` and nothing runs."""
    if not path.is_file():
        return []
    size = path.stat().st_size
    if size > MAX_TABLE_BYTES:
        raise ConfigError(
            f"--resume: {str(path)!r} is {outputs.format_bytes(size)}; allowed: a results table of at most "
            f"{outputs.format_bytes(MAX_TABLE_BYTES)}"
        )
    limit = len(points) * len(controllers)
    records = _read_records(path, limit)
    rows, seen = [], set()
    for number, record in enumerate(records, start=1):
        row = _row_of(record, number, path, points, controllers)
        if (row.run, row.controller) in seen:
            raise ConfigError(f"--resume: {_where(path, number)} repeats run {row.run} of {row.controller}; {_SAME}")
        seen.add((row.run, row.controller))
        rows.append(row)
    return rows


_SAME = "allowed: a table this sweep wrote (same axes, seed and controllers; --samples no smaller)"


def _where(path: Path, number: int) -> str:
    return f"{str(path)!r} row {number}"


MAX_CELL_CHARS = 4096  # a results table's longest cell (axis_values of a few axes) is ~200 characters
MAX_ROW_BYTES = 16 * 1024  # a row is ~500 B


def _bounded_parquet(path: Path, limit: int, too_many: ConfigError):
    """The Parquet table at `path`, its size checked before it is decoded: at most `limit` rows, at
    most MAX_ROW_BYTES of pages per run of the sweep (from its metadata) and text cells of at most MAX_CELL_CHARS,
    measured on the dictionaries before any cell is expanded (a few KB of zstd can hold the same
    200 MiB string in every row)."""
    import pyarrow as pa
    import pyarrow.compute as pc
    import pyarrow.parquet as pq

    parquet = pq.ParquetFile(path)
    metadata = parquet.metadata
    if metadata.num_rows > limit:
        raise too_many
    decoded = sum(metadata.row_group(i).total_byte_size for i in range(metadata.num_row_groups))
    budget = min(MAX_TABLE_BYTES, max(limit, 1) * MAX_ROW_BYTES)
    if decoded > budget:
        raise ConfigError(
            f"--resume: {str(path)!r} decodes to {outputs.format_bytes(decoded)}; allowed: a results table "
            f"of this sweep's {limit} runs, at most {outputs.format_bytes(budget)}"
        )
    text = [f.name for f in parquet.schema_arrow if pa.types.is_string(f.type) or pa.types.is_binary(f.type)]
    table = pq.read_table(path, read_dictionary=text)
    for name in text:
        for chunk in table.column(name).chunks:
            values = chunk.dictionary if pa.types.is_dictionary(chunk.type) else chunk
            longest = pc.max(pc.binary_length(values)).as_py() or 0
            if longest > MAX_CELL_CHARS:
                raise ConfigError(
                    f"--resume: {str(path)!r} column {name!r} holds a cell of {longest} characters; allowed: a "
                    f"results table, cells of at most {MAX_CELL_CHARS}"
                )
    return table


def _read_records(path: Path, limit: int) -> list[dict[str, str]]:
    """The table's rows as text (as a CSV holds them), at most `limit` of them."""
    too_many = ConfigError(f"--resume: {str(path)!r} has more than {limit} rows, the runs of this sweep; {_SAME}")
    try:
        if table_format(path) == "parquet":
            table = _bounded_parquet(path, limit, too_many)
            return [{k: ("" if v is None else str(v)) for k, v in r.items()} for r in table.to_pylist()]
        records = []
        with path.open(newline="", encoding="utf-8") as f:
            reader = csv.DictReader(f)
            missing = [k for k in FIELDS if k not in (reader.fieldnames or ())]
            if missing:
                raise ConfigError(f"--resume: {str(path)!r} has no column {missing[0]!r}; {_SAME}")
            for record in reader:
                if len(records) == limit:
                    raise too_many
                records.append(record)
        return records
    except FoscError:
        raise
    except (OSError, ValueError, csv.Error) as exc:  # unreadable, not UTF-8, a field over csv's limit
        reason = getattr(exc, "strerror", None) or (str(exc).splitlines() or [type(exc).__name__])[0]
        raise ConfigError(f"--resume: cannot read {str(path)!r} ({reason}); {_SAME}") from None
    except Exception as exc:  # pyarrow's errors for a file that is no Parquet
        raise ConfigError(f"--resume: cannot read {str(path)!r} ({type(exc).__name__}); {_SAME}") from None


def _row_of(record: dict, number: int, path: Path, points: list[dict], controllers: tuple[str, ...]) -> Row:
    where = _where(path, number)
    for key in FIELDS:
        if record.get(key) is None:
            raise ConfigError(f"--resume: {where} has no {key!r}; {_SAME}")
    run_text, controller = record["run"], record["controller"]
    if not (run_text.isascii() and run_text.isdecimal() and len(run_text) <= 12 and int(run_text) < len(points)):
        raise ConfigError(
            f"--resume: {where}: run {run_text[:40]!r} is not one of this sweep's {len(points)} points; {_SAME}"
        )
    run = int(run_text)
    if controller not in controllers:
        raise ConfigError(
            f"--resume: {where}: controller {controller[:40]!r} is not one of {', '.join(controllers)}; {_SAME}"
        )
    if record["axis_values"] != repr(points[run]):
        raise ConfigError(f"--resume: {where}: run {run} is not at this sweep's point {run}; {_SAME}")
    metrics = {}
    for key in METRIC_KEYS:
        text = record[key]
        if text == "":
            continue
        try:
            if key in BOOL_METRICS:
                if text not in ("True", "False"):
                    raise ValueError(text)
                metrics[key] = text == "True"
            elif key in TEXT_METRICS:
                if text not in OUTCOMES:
                    raise ValueError(text)
                metrics[key] = text
            elif key in INT_METRICS:
                metrics[key] = int(text)
            else:
                metrics[key] = float(text)
        except ValueError:
            if key in BOOL_METRICS:
                kind = "True or False"
            else:
                kind = f"one of {', '.join(OUTCOMES)}" if key in TEXT_METRICS else "a number"
            raise ConfigError(f"--resume: {where}: {key} = {text[:40]!r} is invalid; allowed: {kind}") from None
    return Row(run, controller, dict(points[run]), record["error"], metrics)


