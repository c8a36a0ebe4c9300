"""Read a fosc-mj recording back: its properties and its time series, exactly as written.

Uses rerun-sdk's catalog server on 127.0.0.1 only (a random free port, for the duration of the
read); nothing is served beyond this process.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from fosc_mj.errors import ConfigError

TIMELINE = "sim_time"


class Recording:
    """Properties (`group:key` -> value) and series (`entity` -> (t_s, values (n, k)))."""

    def __init__(self, properties: dict[str, object], series: dict[str, tuple[np.ndarray, np.ndarray]]):
        self.properties = properties
        self.series = series

    def scenario_json(self) -> dict:
        text = self.properties.get("scenario:json")
        if not isinstance(text, str):
            raise ConfigError(
                "the recording holds no fosc-mj scenario (not a fosc-mj recording, or from an incompatible version); "
                "allowed: a .rrd written by `fosc-mj run --save` of fosc-mj >= 0.1"
            )
        return json.loads(text)


def read(path: str | Path, entities: list[str] | None = None) -> Recording:
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"recording {str(path)!r} does not exist; allowed: a .rrd file")
    os.environ.setdefault("RERUN_ANALYTICS", "0")
    os.environ.setdefault("RUST_LOG", "error")  # the server's own warnings would break one-line errors
    from rerun.server import Server

    try:
        with Server(host="127.0.0.1", datasets={"runs": [str(path)]}) as server:
            dataset = server.client().get_dataset("runs")
            meta = dataset.segment_table().to_pandas()
            if meta.empty:
                raise ConfigError(f"recording {str(path)!r} is not a valid .rrd; allowed: a file written by Rerun")
            properties = {
                column.removeprefix("property:"): _scalar(meta.iloc[0][column])
                for column in meta.columns
                if column.startswith("property:")
            }
            series = {}
            for entity in entities or []:
                frame = dataset.filter_contents([entity]).reader(index=TIMELINE).to_pandas()
                column = f"{entity}:Scalars:scalars"
                if column not in frame:
                    continue
                frame = frame[frame[column].notna()].sort_values(TIMELINE)
                t = frame[TIMELINE].to_numpy().astype("timedelta64[ns]").astype(np.int64) / 1e9
                series[entity] = (t, np.stack(frame[column].to_numpy()))
    except ConfigError:
        raise
    except Exception as exc:  # a corrupt or foreign file
        raise ConfigError(f"cannot read recording {str(path)!r}: {type(exc).__name__}; allowed: a valid .rrd") from None
    return Recording(properties, series)


def _scalar(value: object) -> object:
    if isinstance(value, np.ndarray) and value.size == 1:
        item = value.reshape(-1)[0]
        return item.item() if hasattr(item, "item") else item
    if isinstance(value, np.ndarray):
        return value.tolist()
    return value
