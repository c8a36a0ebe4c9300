"""Golden numbers that pin the project's behaviour bit for bit across refactors.

`collect()` runs every registered scenario with every controller under soft and hard stiction,
every effect at its defaults on the paper's experiment, and one recording; it returns the metrics
(without the wall time) and the SHA-256 of every recorded series. `tests/golden/behaviour.json`
holds what it returned when the file was written; `test_golden.py` compares them. Floats go
through JSON's repr, which round-trips every bit.

Regenerate (only when a change of behaviour is intended, and say why in the commit):
    .venv/bin/python -m tests.golden
"""

from __future__ import annotations

import hashlib
import json
import tempfile
from pathlib import Path

import numpy as np

from fosc_mj.errors import FoscError

GOLDEN_FILE = Path(__file__).with_name("golden") / "behaviour.json"
# the recorded run: the paper's experiment, shortened so that the file stays small and fast to read
RECORDED_DURATION_S = 4.0
EFFECT_DURATION_S = 5.0


def _metrics(run) -> dict:
    values = dict(run.metrics)
    values.pop("wall_time_s")  # the one metric that measures the machine, not the behaviour
    values["stop_reason"] = run.result.stop_reason or "completed"
    return values


def _run(scenario, controller: str) -> dict:
    from fosc_mj.study.runner import run_scenario

    try:
        return _metrics(run_scenario(scenario, controller))
    except FoscError as exc:  # a controller fault: its message is behaviour too
        return {"error": str(exc)}


def runs() -> dict[str, dict]:
    from fosc_mj.plant.effects import EFFECTS
    from fosc_mj.study.scenario import CONTROLLERS, SCENARIOS

    out: dict[str, dict] = {}
    for name, scenario in SCENARIOS.items():
        for stiction in ("soft", "hard"):
            soft = {k: v for k, v in scenario.effects.items() if k != "hard_stiction"}  # testbed has it
            s = scenario.replace(effects=soft if stiction == "soft" else {**soft, "hard_stiction": {}})
            for controller in CONTROLLERS:
                out[f"{name}/{controller}/{stiction}"] = _run(s, controller)
    paper = SCENARIOS["paper"].replace(duration_s=EFFECT_DURATION_S)
    for effect in EFFECTS:
        out[f"paper/arc/effect={effect}"] = _run(paper.replace(effects={effect: {}}), "arc")
    return out


def recording_digests() -> dict[str, dict]:
    """SHA-256 of the times and the values of every series in one recording, and its row counts."""
    from fosc_mj.study.runner import run_scenario
    from fosc_mj.study.scenario import SCENARIOS
    from fosc_mj.viz import readback

    run = run_scenario(SCENARIOS["paper"].replace(duration_s=RECORDED_DURATION_S))
    with tempfile.TemporaryDirectory() as folder:
        path = run.save_recording(Path(folder) / "golden.rrd")
        entities = _series_entities(path)
        back = readback.read(path, entities)
    out = {}
    for entity in sorted(back.series):
        t, values = back.series[entity]
        out[entity] = {
            "rows": int(t.size),
            "t_sha256": hashlib.sha256(np.ascontiguousarray(t, dtype=np.float64).tobytes()).hexdigest(),
            "values_sha256": hashlib.sha256(np.ascontiguousarray(values, dtype=np.float64).tobytes()).hexdigest(),
        }
    return out


def _series_entities(path: Path) -> list[str]:
    """Every non-static entity of the file that carries scalars."""
    from rerun.chunk import RrdReader

    reader = RrdReader(path)
    store = reader.recordings()[0]
    return sorted({c.entity_path for c in reader.stream(store=store) if not c.is_static})


def collect() -> dict:
    return {"runs": runs(), "recording": recording_digests()}


def main() -> None:
    GOLDEN_FILE.parent.mkdir(exist_ok=True)
    GOLDEN_FILE.write_text(json.dumps(collect(), indent=1, sort_keys=True) + "\n")
    print(f"golden behaviour written to {GOLDEN_FILE}")


if __name__ == "__main__":
    main()
