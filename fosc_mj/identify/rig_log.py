"""What a rig records: time, the commanded voltage and both carts' encoder counts (or positions).

One format, three containers (docs/identify.md):

- CSV: comment lines `# counts_per_m_cart1 = 43956.04` (and `_cart2`) above a header row
  `t_s,u_v,counts_cart1,counts_cart2`; a log of positions has `y1_m,y2_m` instead of counts;
- MATLAB .mat (scipy.io): one vector per column and the counts per metre as scalars, same names;
- Parquet: the same columns, the counts per metre in the schema's metadata.

A `columns` mapping reads other names (`{"t_s": "time", "counts_cart1": "enc1", ...}`). Every log
is checked on read: finite values, strictly increasing time at one rate with no gap, positions
within the rail. A failed check is one line naming the row and what is allowed.
"""

from __future__ import annotations

import hashlib
import itertools
import math
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from fosc_mj.errors import ConfigError

TIME, VOLTAGE = "t_s", "u_v"
COUNTS = ("counts_cart1", "counts_cart2")
POSITIONS = ("y1_m", "y2_m")
COUNTS_PER_M = ("counts_per_m_cart1", "counts_per_m_cart2")
COLUMNS = (TIME, VOLTAGE, *COUNTS, *POSITIONS)
SUFFIXES = (".csv", ".mat", ".parquet")
RAIL_M = 1.0  # |y| beyond this is off the rail: the testbed's rail is about 1 m (the runs' divergence limit)
RATE_TOLERANCE = 0.01  # a period may differ from the log's median period by this share (timer jitter)
MIN_SAMPLES = 100


@dataclass(frozen=True)
class RigLog:
    """A logged experiment: `t_s` (s), `u_v` the commanded voltage (V) held from each sample to the
    next, `readings` both carts' encoder counts (n x 2), or their positions in m where
    `counts_per_m` is None. `source` names where it came from."""

    t_s: np.ndarray
    u_v: np.ndarray
    readings: np.ndarray
    counts_per_m: tuple[float, float] | None = None
    source: str = ""
    notes: tuple[str, ...] = field(default=())

    @property
    def y_m(self) -> np.ndarray:
        """Both carts' measured positions (m, n x 2)."""
        return self.readings if self.counts_per_m is None else self.readings / np.asarray(self.counts_per_m)

    @property
    def samples(self) -> int:
        return len(self.t_s)

    @property
    def period_s(self) -> float:
        return float(np.median(np.diff(self.t_s[: MIN_SAMPLES + 1])))

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1] - self.t_s[0] + self.period_s)

    def counts(self) -> np.ndarray:
        """Both carts' readings in counts (n x 2); positions in m where the log has no encoder."""
        return self.readings

    def digest(self) -> str:
        """sha256 of the samples (time, voltage, readings), the log's identity in a twin's provenance."""
        h = hashlib.sha256()
        for a in (self.t_s, self.u_v, self.readings):
            h.update(np.ascontiguousarray(a, dtype="<f8").tobytes())
        return h.hexdigest()


def from_arrays(
    t_s, u_v, y_m, counts_per_m: tuple[float, float] | None = None, *, source: str = "", notes: tuple[str, ...] = ()
) -> RigLog:
    """A checked log from positions in m (counted at `counts_per_m` where given)."""
    y = np.asarray(y_m, dtype=float).reshape(-1, 2)
    scale = None if counts_per_m is None else (float(counts_per_m[0]), float(counts_per_m[1]))
    return from_readings(
        t_s, u_v, y if scale is None else whole(y * np.asarray(scale)), scale, source=source, notes=notes
    )


def from_readings(
    t_s, u_v, readings, counts_per_m: tuple[float, float] | None, *, source: str = "", notes: tuple[str, ...] = ()
) -> RigLog:
    """A checked log from readings: counts where `counts_per_m` is given, else positions in m."""
    log = RigLog(
        np.asarray(t_s, dtype=float),
        np.asarray(u_v, dtype=float),
        np.asarray(readings, dtype=float).reshape(-1, 2),
        counts_per_m,
        source,
        tuple(notes),
    )
    check(log)
    return log


def whole(counts: np.ndarray) -> np.ndarray:
    """Counts within 1e-6 of a whole number as that number: a noiseless encoder's readings, which
    the division and product by the counts per metre leave a rounding error off."""
    rounded = np.round(counts)
    return np.where(np.abs(counts - rounded) < 1e-6, rounded, counts)


def check(log: RigLog) -> None:
    """Refuse (one line) a log the identification cannot read as one experiment."""
    where = f"log {log.source!r}" if log.source else "the log"
    n = len(log.t_s)
    if not (len(log.u_v) == n == len(log.y_m)):
        raise ConfigError(f"{where}: its columns differ in length; allowed: one value per column per row")
    if n < MIN_SAMPLES:
        raise ConfigError(f"{where} has {n} rows; allowed: at least {MIN_SAMPLES} samples")
    if log.counts_per_m is not None:
        for name, value in zip(COUNTS_PER_M, log.counts_per_m, strict=True):
            if not (math.isfinite(value) and value > 0):
                raise ConfigError(f"{where}: {name} = {value!r}; allowed: a finite number > 0 (counts per metre)")
    for name, column in ((TIME, log.t_s), (VOLTAGE, log.u_v), ("positions", log.y_m)):
        bad = np.flatnonzero(~np.isfinite(column).reshape(n, -1).all(axis=1))
        if bad.size:
            raise ConfigError(f"{where}: {name} is not finite at row {bad[0] + 1}; allowed: finite numbers")
    step = np.diff(log.t_s)
    if (step <= 0).any():
        row = int(np.flatnonzero(step <= 0)[0]) + 2
        raise ConfigError(
            f"{where}: time does not increase at row {row} (t = {log.t_s[row - 1]:g} s); allowed: increasing time"
        )
    period = float(np.median(step[:MIN_SAMPLES]))  # the rate the log starts at
    off = np.abs(step - period) > RATE_TOLERANCE * period
    if off.any():
        row = int(np.flatnonzero(off)[0]) + 2
        kind = "a gap" if step[row - 2] > period else "a second rate"
        raise ConfigError(
            f"{where}: {kind} at row {row} (t = {log.t_s[row - 1]:g} s, a step of {step[row - 2]:g} s, the log's "
            f"period {period:g} s); allowed: one rate with no gap (within {100 * RATE_TOLERANCE:g} %)"
        )
    outside = np.abs(log.y_m) > RAIL_M
    if outside.any():
        row, cart = (int(v) for v in np.argwhere(outside)[0])
        raise ConfigError(
            f"{where}: cart {cart + 1} is at {log.y_m[row, cart]:g} m at row {row + 1}, off the rail; allowed: "
            f"|y| <= {RAIL_M:g} m (check the counts per metre)"
        )


# --- reading -----------------------------------------------------------------------------------------

# Caps on what a log may be, each checked before the file is decoded (compressed containers expand):
# a 15-minute log at 1 kHz is 900,000 rows of 4 columns (29 MB decoded), well within every cap.
MAX_FILE_BYTES = 512 * 2**20  # on disk: a CSV of MAX_ROWS rows of 4 columns is about 100 to 250 MB
MAX_ROWS = 4_000_000  # samples per log: over an hour at 1 kHz
MAX_COLUMNS = 64  # columns (or variables) a file may hold
MAX_DECODED_BYTES = 256 * 2**20  # the columns read, as 8-byte floats: MAX_ROWS rows of 8 columns
MAX_HEADER_BYTES = 2**20  # a CSV's comment lines and header row together
MAT_NUMERIC = ("double", "single", "logical", *(f"{s}int{b}" for s in ("", "u") for b in (8, 16, 32, 64)))
CAPS = (
    f"at most {MAX_FILE_BYTES // 2**20} MiB on disk, {MAX_ROWS} rows, {MAX_COLUMNS} columns and "
    f"{MAX_DECODED_BYTES // 2**20} MiB of columns read (docs/identify.md)"
)


def parse_columns(text: str) -> dict[str, str]:
    """`t_s=time,counts_cart1=enc1` -> {"t_s": "time", ...}; names outside `COLUMNS` are refused."""
    mapping: dict[str, str] = {}
    for item in filter(None, (part.strip() for part in text.split(","))):
        name, sep, theirs = item.partition("=")
        if not sep or not theirs.strip() or name.strip() not in (*COLUMNS, *COUNTS_PER_M):
            raise ConfigError(
                f"--columns {item!r} is invalid; allowed: NAME=THEIR_NAME pairs, NAME one of "
                f"{', '.join((*COLUMNS, *COUNTS_PER_M))}"
            )
        mapping[name.strip()] = theirs.strip()
    return mapping


def read(
    path: str | Path, *, columns: Mapping[str, str] | None = None, counts_per_m: tuple[float, float] | None = None
) -> RigLog:
    """The checked log in `path` (.csv, .mat or .parquet); `columns` maps our names to the file's,
    `counts_per_m` stands in for counts per metre the file does not hold (one that differs from
    the file's own is refused). Every cap (`CAPS`) is checked before the file is decoded."""
    from fosc_mj import inputs

    path = Path(path)
    if path.suffix.lower() not in SUFFIXES:
        raise ConfigError(f"log {str(path)!r} has an unknown type; allowed: a {', '.join(SUFFIXES)} file")
    if not path.exists():
        raise ConfigError(f"log {str(path)!r} does not exist; allowed: a readable log file")
    inputs.require_regular(path, MAX_FILE_BYTES, what="log", allowed=f"allowed: a log file of {CAPS}")
    columns = dict(columns or {})
    wanted = {columns.get(name, name) for name in (*COLUMNS, *COUNTS_PER_M)}
    try:
        table, meta = _READERS[path.suffix.lower()](path, wanted)
    except ConfigError:
        raise
    except Exception as exc:  # a truncated or foreign file: the readers' own errors, as one line
        first = " ".join(str(exc).split())[:120]
        raise ConfigError(
            f"log {str(path)!r} cannot be read ({type(exc).__name__}: {first}); allowed: {_FORMAT}"
        ) from None
    return _assemble(str(path), table, meta, columns, counts_per_m)


_FORMAT = "columns t_s, u_v and counts_cart1, counts_cart2 (with counts_per_m_cart1/2) or y1_m, y2_m (docs/identify.md)"


def _assemble(source, table: dict, meta: dict, columns: dict, counts_per_m) -> RigLog:
    notes = tuple(filter(None, str(meta.get("notes", "")).split("\n")))

    def column(name: str):
        return table.get(columns.get(name, name))

    where = f"log {source!r}"
    t, u = column(TIME), column(VOLTAGE)
    for name, values in ((TIME, t), (VOLTAGE, u)):
        if values is None:
            raise ConfigError(f"{where} has no column {columns.get(name, name)!r}; allowed: {_FORMAT}")
    counts = [column(name) for name in COUNTS]
    positions = [column(name) for name in POSITIONS]
    if all(c is not None for c in counts):
        scale = _scale(meta, columns, counts_per_m, where)
        return from_readings(t, u, np.column_stack(counts), scale, source=source, notes=notes)
    if all(p is not None for p in positions):
        return from_readings(t, u, np.column_stack(positions), None, source=source, notes=notes)
    raise ConfigError(f"{where} has neither counts nor positions of both carts; allowed: {_FORMAT}")


def _scale(meta: dict, columns: dict, given: tuple[float, float] | None, where: str) -> tuple[float, float]:
    """Both encoders' counts per metre: the file's own, else the given ones. A given value that
    differs from the file's is refused: a silent override would scale every position, a1 and the
    Coulomb levels by the ratio."""
    scale = []
    for cart, name in enumerate(COUNTS_PER_M):
        key = columns.get(name, name)
        if key not in meta and given is None:
            raise ConfigError(f"{where} holds counts but no {key}; allowed: it in the file, or --counts-per-m N[,N]")
        own = _number(meta, key, where) if key in meta else None
        if own is not None and given is not None and not math.isclose(own, given[cart], rel_tol=1e-9):
            raise ConfigError(
                f"--counts-per-m {given[cart]:g} differs from the log's own {key} = {own:g}; allowed: no "
                "--counts-per-m for a log that holds its counts per metre, or the same value"
            )
        scale.append(own if own is not None else float(given[cart]))
    return scale[0], scale[1]


def _number(meta: dict, name: str, where: str) -> float:
    try:
        return float(np.asarray(meta[name]).ravel()[0])
    except (TypeError, ValueError, IndexError):
        raise ConfigError(f"{where}: {name} = {meta[name]!r} is not a number; allowed: counts per metre") from None


def _too_many_rows(path: Path, rows: int, allowed_rows: int) -> ConfigError:
    return ConfigError(f"log {str(path)!r} has {rows} rows or more; allowed: {CAPS}, here at most {allowed_rows} rows")


def _require_shape(path: Path, rows: int, names: int) -> None:
    """Refuse, before decoding, columns beyond the caps: `names` columns of `rows` values each."""
    if names > MAX_COLUMNS:
        raise ConfigError(f"log {str(path)!r} has {names} columns; allowed: {CAPS}")
    allowed = min(MAX_ROWS, MAX_DECODED_BYTES // (8 * max(names, 1)))
    if rows > allowed:
        raise _too_many_rows(path, rows, allowed)


def _read_csv(path: Path, wanted: set[str]) -> tuple[dict, dict]:
    """The comment lines and header row line by line, then the body by numpy's parser (8 bytes a
    value, never a Python object per cell) into an array sized by the file's line count, which is
    refused beyond the caps before any value is parsed."""
    with open(path, encoding="utf-8", errors="replace") as f:
        meta, notes, header, line = _csv_header(path, f)
        _require_shape(path, 0, len(header))
        allowed = min(MAX_ROWS, MAX_DECODED_BYTES // (8 * len(header)))
        body = _lines(path) - line
        if body > allowed:
            raise ConfigError(
                f"log {str(path)!r} has {body} lines below its header; allowed: {CAPS}, here at most {allowed} rows"
            )
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)  # blank lines and an empty body: checked below
                data = np.loadtxt(f, delimiter=",", comments="#", ndmin=2, max_rows=max(body, 1), dtype=float)
        except ValueError:
            _csv_fault(path, line, len(header))
            raise
    if data.size and data.shape[1] != len(header):
        _csv_fault(path, line, len(header))
    data = data.reshape(-1, len(header))
    return {name: data[:, i] for i, name in enumerate(header)}, {**meta, "notes": "\n".join(notes)}


def _lines(path: Path) -> int:
    """The file's lines (\n, \r\n or \r ended), counted in 1 MiB blocks."""
    newlines = returns = 0
    last = b""
    with open(path, "rb") as f:
        while block := f.read(2**20):
            newlines, returns, last = newlines + block.count(b"\n"), returns + block.count(b"\r"), block[-1:]
    return max(newlines, returns) + (last not in (b"", b"\n", b"\r"))


def _csv_header(path: Path, f) -> tuple[dict, list[str], list[str], int]:
    """(the `# key = value` lines, the other comment lines, the header's cells, its line number)."""
    meta: dict = {}
    notes: list[str] = []
    read = 0
    for number in itertools.count(1):
        line = f.readline(MAX_HEADER_BYTES + 1 - read)
        read += len(line)
        if read > MAX_HEADER_BYTES:
            raise ConfigError(
                f"log {str(path)!r}: its comment lines and header row exceed {MAX_HEADER_BYTES} bytes; allowed: {CAPS}"
            )
        if not line:
            raise ConfigError(f"log {str(path)!r} has no header row; allowed: {_FORMAT}")
        text = line.strip()
        if not text:
            continue
        if not text.startswith("#"):
            return meta, notes, [c.strip() for c in text.split(",")], number
        key, sep, value = text[1:].partition("=")
        if sep and key.strip().isidentifier():
            meta[key.strip()] = value.strip()
        else:
            notes.append(text[1:].strip())
    raise AssertionError("unreachable")


def _csv_fault(path: Path, header_line: int, width: int) -> None:
    """Name the first row the fast parser refused (read again line by line, an error's path only)."""
    with open(path, encoding="utf-8", errors="replace") as f:
        for number, line in enumerate(f, 1):
            text = line.split("#", 1)[0].strip()
            if number <= header_line or not text:
                continue
            cells = text.split(",")
            if len(cells) != width:
                raise ConfigError(
                    f"log {str(path)!r}: row {number} has {len(cells)} values, the header {width}; "
                    "allowed: one value per column"
                )
            try:
                [float(c) for c in cells]
            except ValueError:
                raise ConfigError(
                    f"log {str(path)!r}: row {number} holds a value that is not a number; allowed: numbers below "
                    "the header"
                ) from None


def _read_mat(path: Path, wanted: set[str]) -> tuple[dict, dict]:
    """Only the numeric variables named like a column, each shape (as `whosmat` declares it) within
    the caps before `loadmat` decompresses any."""
    from scipy.io import loadmat, whosmat

    listed = whosmat(str(path))
    if len(listed) > MAX_COLUMNS:
        raise ConfigError(f"log {str(path)!r} holds {len(listed)} variables; allowed: {CAPS}")
    names = [(name, math.prod(shape)) for name, shape, kind in listed if name in wanted and kind in MAT_NUMERIC]
    _require_shape(path, max((size for _, size in names), default=0), len(names))
    raw = loadmat(str(path), variable_names=[name for name, _ in names]) if names else {}
    numeric = {k: v for k, v in raw.items() if not k.startswith("__") and np.asarray(v).dtype.kind in "fiub"}
    table = {k: np.asarray(v, dtype=float).ravel() for k, v in numeric.items() if np.size(v) > 1}
    meta = {k: v for k, v in numeric.items() if np.size(v) == 1}
    return table, meta


def _read_parquet(path: Path, wanted: set[str]) -> tuple[dict, dict]:
    """Only the columns named like ours, their row count, types and decoded size read from the
    file's metadata before any page is decompressed."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    file = pq.ParquetFile(str(path))
    schema, info = file.schema_arrow, file.metadata
    if len(schema.names) > MAX_COLUMNS:
        raise ConfigError(f"log {str(path)!r} has {len(schema.names)} columns; allowed: {CAPS}")
    names = [name for name in schema.names if name in wanted]
    for name in names:
        kind = schema.field(name).type
        if not (pa.types.is_integer(kind) or pa.types.is_floating(kind)):
            raise ConfigError(
                f"log {str(path)!r}: column {name!r} is {kind}; allowed: numbers (t_s in s, u_v in V, counts, m)"
            )
    _require_shape(path, info.num_rows, len(names))
    _require_pages(path, info, names)
    meta = {k.decode(): v.decode() for k, v in (schema.metadata or {}).items() if not k.startswith(b"pandas")}
    table = file.read(columns=names)
    return {name: table.column(name).to_numpy().astype(float) for name in names}, meta


def _require_pages(path: Path, info, names: list[str]) -> None:
    """The columns' pages as the metadata declares them, uncompressed, within the decoded cap."""
    paths = set(names)
    size = sum(
        chunk.total_uncompressed_size
        for group in range(info.num_row_groups)
        for chunk in (info.row_group(group).column(c) for c in range(info.num_columns))
        if chunk.path_in_schema in paths
    )
    if size > MAX_DECODED_BYTES:
        raise ConfigError(f"log {str(path)!r} decodes to {size} bytes; allowed: {CAPS}")


_READERS = {".csv": _read_csv, ".mat": _read_mat, ".parquet": _read_parquet}


# --- writing -----------------------------------------------------------------------------------------


def columns_of(log: RigLog) -> dict[str, np.ndarray]:
    if log.counts_per_m is None:
        return {TIME: log.t_s, VOLTAGE: log.u_v, POSITIONS[0]: log.y_m[:, 0], POSITIONS[1]: log.y_m[:, 1]}
    counts = log.counts()
    return {TIME: log.t_s, VOLTAGE: log.u_v, COUNTS[0]: counts[:, 0], COUNTS[1]: counts[:, 1]}


def metadata_of(log: RigLog) -> dict[str, str]:
    meta = {"format": "fosc-mj rig log 1"}
    if log.counts_per_m is not None:
        meta.update({name: repr(v) for name, v in zip(COUNTS_PER_M, log.counts_per_m, strict=True)})
    if log.notes:
        meta["notes"] = "\n".join(log.notes)
    return meta


def write(path: str | Path, log: RigLog) -> Path:
    """Write `log` as .csv, .mat or .parquet (by the suffix), atomically."""
    from fosc_mj import outputs

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in SUFFIXES:
        raise ConfigError(f"--log {str(path)!r} has an unknown type; allowed: a {', '.join(SUFFIXES)} file")
    columns, meta = columns_of(log), metadata_of(log)
    with outputs.atomic(path, label="log") as tmp:
        if suffix == ".csv":
            lines = [f"# {k} = {v}" for k, v in meta.items() if k != "notes"] + [f"# {note}" for note in log.notes]
            lines.append(",".join(columns))
            table = np.column_stack(list(columns.values()))
            body = "\n".join(
                ",".join(repr(float(v)) if not float(v).is_integer() else f"{v:.0f}" for v in row) for row in table
            )
            tmp.write_text("\n".join(lines) + "\n" + body + "\n")
        elif suffix == ".mat":
            from scipy.io import savemat

            scalars = {k: float(v) for k, v in meta.items() if k in COUNTS_PER_M}
            savemat(str(tmp), {**{k: np.asarray(v) for k, v in columns.items()}, **scalars}, oned_as="column")
        else:
            import pyarrow as pa
            import pyarrow.parquet as pq

            table = pa.table({k: pa.array(v) for k, v in columns.items()})
            pq.write_table(table.replace_schema_metadata(meta), str(tmp))
    return path
