"""Read a fosc-mj recording back: its properties and its time series, exactly as written.

Reads the file's chunks with rerun-sdk's `RrdReader` (no server, no dataframe engine): the
properties are the static chunks under `/__properties/<group>`, a series is the `Scalars` column of
an entity's chunks on the `sim_time` timeline.
"""

from __future__ import annotations

import json
import os
import warnings
from pathlib import Path

import numpy as np

from fosc_mj.errors import ConfigError
from fosc_mj.inputs import require_regular

TIMELINE = "sim_time"
PROPERTIES = "/__properties"
SCALARS = "Scalars:scalars"
NAMES = "SeriesLines:names"
EXPLANATION, TEXT = "/explanation", "TextDocument:text"
POSITION, VOLTAGE = "/tracking/position", "/control/voltage"


class Recording:
    """Properties (`group:key` -> value), series (`entity` -> (t_s, values (n, k)), each time
    once, in order) and the legend names written for each series read (`entity` -> names)."""

    def __init__(
        self,
        properties: dict[str, object],
        series: dict[str, tuple[np.ndarray, np.ndarray]],
        names: dict[str, list[str]] | None = None,
    ):
        self.properties = properties
        self.series = series
        self.names = names or {}
        self.explanation: str | None = None  # a demo's note (its /explanation document)

    def runs(self) -> list[str]:
        """The runs it holds (with a position and a voltage series), by entity prefix: [""] for a
        `run --save` recording, ["/arc", "/drc", ...] for one of `compare --save` or a demo (each
        run under /<name>/), in the order they were read."""
        found = [
            e.removesuffix(POSITION)
            for e in self.series
            if e.endswith(POSITION) and self.series[e][0].size and e.removesuffix(POSITION) + VOLTAGE in self.series
        ]
        return sorted(found, key=lambda prefix: list(self.series).index(prefix + POSITION))

    def run_properties(self, prefix: str, group: str) -> dict[str, object]:
        """One property group of the run under `prefix` (its groups are tagged `<name>_<group>`)."""
        tag = prefix.strip("/").replace("/", "_")
        head = f"{tag}_{group}:" if tag else f"{group}:"
        return {k.removeprefix(head): v for k, v in self.properties.items() if k.startswith(head)}

    def scenario_json(self) -> dict:
        text = self.properties.get("scenario:json")
        if not isinstance(text, str):
            raise ConfigError(
                "the recording holds no fosc-mj scenario (not a fosc-mj recording, or from an incompatible version); "
                "allowed: a .rrd written by `fosc-mj run --save` of fosc-mj >= 0.1"
            )
        return json.loads(text)


# ~330 B per sample (fosc_mj.cli.common): 4 GiB holds a run of hours; a larger file is no recording of ours
MAX_RECORDING_BYTES = 4 * 1024**3


def read(path: str | Path, entities: list[str] | None = None, *, suffixes: tuple[str, ...] = ()) -> Recording:
    """The properties, and the series of the `entities` named or ending in one of `suffixes`
    (e.g. "/tracking/error" reads that series of every run a comparison holds)."""
    path = Path(path)
    if not path.exists():
        raise ConfigError(f"recording {str(path)!r} does not exist; allowed: a .rrd file")
    # a FIFO or a device would block the reader or never end: a regular file, of a sane size
    require_regular(path, MAX_RECORDING_BYTES, what="recording", allowed="allowed: a .rrd file written by fosc-mj")
    os.environ.setdefault("RERUN_ANALYTICS", "0")
    from rerun.chunk import RrdReader

    wanted = set(entities or [])
    properties: dict[str, object] = {}
    pieces: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {}
    names: dict[str, list[str]] = {}
    explanation = None

    def is_wanted(entity: str) -> bool:
        return entity in wanted or any(entity.endswith(suffix) for suffix in suffixes)

    try:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="RRD file has no footer")  # a full scan reads it anyway
            reader = RrdReader(path)
        stores = reader.recordings()
        if not stores:
            raise ConfigError(f"recording {str(path)!r} holds no recording; allowed: a .rrd written by fosc-mj")
        for chunk in reader.stream(store=stores[0]):
            entity = chunk.entity_path
            if entity == PROPERTIES or entity.startswith(PROPERTIES + "/"):
                group = entity.removeprefix(PROPERTIES).strip("/")
                batch = chunk.to_record_batch()
                for field, column in zip(batch.schema, batch.columns, strict=True):
                    if field.metadata and field.metadata.get(b"rerun:kind") == b"data":
                        properties[f"{group}:{field.name}" if group else field.name] = _value(column[-1].as_py())
            elif entity == EXPLANATION:
                batch = chunk.to_record_batch()
                if TEXT in batch.schema.names and len(batch):
                    explanation = str(batch.column(TEXT)[len(batch) - 1].as_py())
            elif is_wanted(entity):
                batch = chunk.to_record_batch()
                if chunk.is_static:
                    if NAMES in batch.schema.names and len(batch):
                        names[entity] = [str(n) for n in batch.column(NAMES)[len(batch) - 1].as_py() or []]
                elif SCALARS in batch.schema.names and TIMELINE in batch.schema.names:
                    pieces.setdefault(entity, []).append(_rows(batch))
    except ConfigError:
        raise
    except Exception as exc:  # a corrupt, truncated or foreign file: the SDK says which, in one line
        reason = " ".join(str(exc).split()).split(f"{path}: ", 1)[-1] or type(exc).__name__
        message = f"recording {str(path)!r} is not a valid .rrd ({reason}); allowed: a file written by Rerun"
        raise ConfigError(message) from None
    series = {}
    for entity, parts in pieces.items():
        _check_width(path, entity, {p[1].shape[1] for p in parts}, names.get(entity))
        t = np.concatenate([p[0] for p in parts])
        values = np.concatenate([p[1] for p in parts])
        order = np.argsort(t, kind="stable")
        t, values = t[order], values[order]
        first = np.concatenate([[True], np.diff(t) != 0]) if t.size else np.zeros(0, bool)
        if not first.all():  # a time sent twice (a file from an older, interruptible writer): keep the first
            t, values = t[first], values[first]
        series[entity] = (t, values)
    recording = Recording(properties, series, names)
    recording.explanation = explanation
    return recording


def _check_width(path: Path, entity: str, widths: set[int], names: list[str] | None) -> None:
    """One width for all of an entity's rows, the one its legend names declare, and for the
    entities of fixed layout (`recording.SERIES`) the one fosc-mj writes; else a one-line error."""
    from .recording import SERIES  # here, not at import: read() sets rerun's environment first

    problem = ""
    fixed = next((len(n) for e, (n, _) in SERIES.items() if entity == e or entity.endswith(e)), None)
    if len(widths) > 1:
        problem = f"rows of {' and '.join(map(str, sorted(widths)))} columns"
    elif names and len(names) not in widths:
        problem = f"{widths.pop()} columns under {len(names)} names"
    elif fixed is not None and fixed not in widths:
        problem = f"{widths.pop()} columns where fosc-mj writes {fixed}"
    if problem:
        raise ConfigError(
            f"recording {str(path)!r}: series {entity} has {problem}; allowed: a recording written by fosc-mj"
        )


def _rows(batch) -> tuple[np.ndarray, np.ndarray]:
    """(t_s, values (n, k)) of one chunk's scalar rows that hold data."""
    column, time = batch.column(SCALARS), batch.column(TIMELINE)
    keep = column.is_valid().to_numpy(zero_copy_only=False)
    t_ns = time.cast("int64").to_numpy(zero_copy_only=False)[keep]
    rows = column.filter(keep)
    values = rows.flatten().to_numpy(zero_copy_only=False).reshape(len(rows), -1)
    return t_ns / 1e9, values


def _value(items: object) -> object:
    """A property as written: one value, or a list of them."""
    if isinstance(items, list) and len(items) == 1:
        return items[0]
    return items
