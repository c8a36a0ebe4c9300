"""Golden numbers that pin the project's behaviour across refactors and machines.

`collect()` runs every registered scenario with every controller under soft and hard stiction,
every effect at its defaults on the paper's experiment, and one recording; it returns the metrics
(without the wall time) and the SHA-256 of every recorded series. In tests/golden/,
`behaviour.json` holds what it returned when the files were written, `recording.npz` the decoded
series (every SERIES_STRIDE-th row), and `machine.json` the `fosc_mj.machine.fingerprint()` of
the machine that wrote them. Floats go through JSON's repr, which round-trips every bit.

On that machine `test_golden.py` demands every bit. On another CPU, BLAS or library version it
compares within RELATIVE plus a floor per unit (`floor`): below what a changed gain moves (a
gain changed in its sixth digit moves RMS z1 by 2e-6 for ARC's k1 and by 9e-10 for LQR-I's
position weight, and `test_golden.py` shows both failing it), far above the rounding of one
operation. The gains are solved without BLAS (`controllers.portable_linalg`), so under
other BLAS kernels every bit holds (`test_golden.py` runs `--out` in a child process with
OPENBLAS_CORETYPE=Prescott and compares); what may still differ elsewhere is the C library's
sin and exp, in the last bits.

Regenerate (only when a change of behaviour is intended, and say why in the commit):
    .venv/bin/python -m tests.golden
Compare with the pinned files bit for bit, whatever the machine (exit 1 and a list where not):
    .venv/bin/python -m tests.golden --check
Write what this process collects, with its machine's fingerprint:
    OPENBLAS_CORETYPE=Prescott .venv/bin/python -m tests.golden --out other.json
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import sys
import tempfile
from pathlib import Path

import numpy as np

from fosc_mj.errors import FoscError

GOLDEN_FILE = Path(__file__).with_name("golden") / "behaviour.json"
MACHINE_FILE = GOLDEN_FILE.with_name("machine.json")
SERIES_FILE = GOLDEN_FILE.with_name("recording.npz")
# the cross-machine tolerance: |a - b| <= RELATIVE * max(|a|, |b|) + floor(key)
RELATIVE = 1e-10
FLOORS = (("_m", 1e-15), ("_m_per_s", 1e-15), ("_v", 1e-12))  # by the key's unit: m, m/s, V
FLOOR = 1e-12  # dimensionless keys (c_u, fractions, theta_hat in SI units of each parameter)
# recording.npz keeps every SERIES_STRIDE-th row (a behaviour change anywhere reaches later rows)
SERIES_STRIDE = 10
# the recorded run: the paper's experiment, shortened so that the file stays small and fast to read
RECORDED_DURATION_S = 4.0
EFFECT_DURATION_S = 5.0


def _metrics(run) -> dict:
    values = run.metrics.to_dict()
    values.pop("wall_time_s")  # the one metric that measures the machine, not the behaviour
    values["stop_reason"] = run.result.stop_reason or "completed"
    return values


def _run(scenario, controller: str) -> dict:
    from fosc_mj.run.single import run_scenario

    try:
        return _metrics(run_scenario(scenario, controller))
    except FoscError as exc:  # a controller fault: its message is behaviour too
        return {"error": str(exc)}


def runs() -> dict[str, dict]:
    from fosc_mj.plant.effects import EFFECTS
    from fosc_mj.scenario import CONTROLLERS, SCENARIOS
    from fosc_mj.scenario.variants import STICTIONS, with_stiction

    out: dict[str, dict] = {}
    for name, scenario in SCENARIOS.items():
        for stiction in STICTIONS:
            s = with_stiction(scenario, stiction)
            for controller in CONTROLLERS:
                out[f"{name}/{controller}/{stiction}"] = _run(s, controller)
    paper = SCENARIOS["paper"].replace(duration_s=EFFECT_DURATION_S)
    for effect in EFFECTS:
        out[f"paper/arc/effect={effect}"] = _run(paper.replace(effects={effect: {}}), "arc")
    return out


def recording_series() -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """entity -> (times in s, values (rows, columns)) of every series of one recording, as read back."""
    from fosc_mj.run.single import run_scenario
    from fosc_mj.scenario import SCENARIOS
    from fosc_mj.viz import readback

    run = run_scenario(SCENARIOS["paper"].replace(duration_s=RECORDED_DURATION_S))
    with tempfile.TemporaryDirectory() as folder:
        path = run.save_recording(Path(folder) / "golden.rrd")
        back = readback.read(path, _series_entities(path))
    return {
        entity: (
            np.ascontiguousarray(t, dtype=np.float64),
            np.ascontiguousarray(values, dtype=np.float64).reshape(t.size, -1),
        )
        for entity, (t, values) in sorted(back.series.items())
    }


def digests(series: dict[str, tuple[np.ndarray, np.ndarray]]) -> dict[str, dict]:
    """SHA-256 of the times and the values of every series, and its row counts."""
    return {
        entity: {
            "rows": int(t.size),
            "t_sha256": hashlib.sha256(t.tobytes()).hexdigest(),
            "values_sha256": hashlib.sha256(values.tobytes()).hexdigest(),
        }
        for entity, (t, values) in series.items()
    }


def _series_entities(path: Path) -> list[str]:
    """Every non-static entity of the file that carries scalars."""
    from rerun.chunk import RrdReader

    reader = RrdReader(path)
    store = reader.recordings()[0]
    return sorted({c.entity_path for c in reader.stream(store=store) if not c.is_static})


def collect(series: dict | None = None) -> dict:
    return {"runs": runs(), "recording": digests(recording_series() if series is None else series)}


# --- comparing ---------------------------------------------------------------------------------


def floor(key: str) -> float:
    """The absolute part of the tolerance for a metric, by its unit."""
    for suffix, value in FLOORS:
        if key.endswith(suffix):
            return value
    return FLOOR


def close(a: object, b: object, key: str) -> bool:
    """Equal within the tolerance: floats (and lists of them) by RELATIVE and `floor(key)`,
    everything else (outcomes, counts, flags, error messages) exactly."""
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(close(x, y, key) for x, y in zip(a, b, strict=True))
    if isinstance(a, float) and isinstance(b, float):
        if math.isnan(a) or math.isnan(b):
            return math.isnan(a) and math.isnan(b)
        return a == b or abs(a - b) <= RELATIVE * max(abs(a), abs(b)) + floor(key)
    return type(a) is type(b) and a == b


def identical(a: object, b: object) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return type(a) is type(b) and a == b


def run_differences(pinned: dict, current: dict, *, exact: bool) -> list[str]:
    """`run.key: pinned -> current` for every metric that differs (bit for bit, or beyond the tolerance)."""
    if sorted(current) != sorted(pinned):
        return [f"runs: pinned {sorted(set(pinned) - set(current))} missing, {sorted(set(current) - set(pinned))} new"]
    out = []
    for run, values in sorted(current.items()):
        for key in sorted(set(values) | set(pinned[run])):
            a, b = pinned[run].get(key), values.get(key)
            if not (identical(a, b) if exact else close(a, b, key)):
                out.append(f"{run}.{key}: {a!r} -> {b!r}")
    return out


def series_differences(pinned: dict[str, tuple[np.ndarray, np.ndarray]], current: dict) -> list[str]:
    """Every recorded series whose times differ or whose values differ beyond the tolerance."""
    if sorted(pinned) != sorted(current):
        return [f"recording: entities {sorted(pinned)} -> {sorted(current)}"]
    out = []
    for entity, (t, values) in pinned.items():
        t_now, values_now = current[entity]
        if t.shape != t_now.shape or values.shape != values_now.shape:
            out.append(f"{entity}: shape {values.shape} -> {values_now.shape}")
            continue
        if not np.array_equal(t, t_now):  # the clock is a count of periods: it never moves
            out.append(f"{entity}: times differ")
        bound = RELATIVE * np.maximum(np.abs(values), np.abs(values_now)) + FLOOR * 1e-3
        far = ~(np.abs(values - values_now) <= bound) & ~(np.isnan(values) & np.isnan(values_now))
        if far.any():
            row = int(np.argwhere(far)[0][0])
            out.append(f"{entity}: {int(far.sum())} values beyond the tolerance, first at t = {t[row]:.3f} s")
    return out


def thinned(series: dict[str, tuple[np.ndarray, np.ndarray]]) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Every SERIES_STRIDE-th row of every series, as recording.npz holds them."""
    return {e: (t[::SERIES_STRIDE], v[::SERIES_STRIDE]) for e, (t, v) in series.items()}


def load_series(path: Path = SERIES_FILE) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    with np.load(path) as data:
        entities = sorted({name.rsplit("|", 1)[0] for name in data.files})
        return {e: (data[f"{e}|t"], data[f"{e}|values"]) for e in entities}


def machine_differences(pinned: dict[str, str], here: dict[str, str]) -> list[str]:
    """The fingerprint's entries in which this machine differs from the one that wrote the file."""
    return [
        f"{k} {pinned.get(k)!r} -> {here.get(k)!r}"
        for k in sorted(set(pinned) | set(here))
        if pinned.get(k) != here.get(k)
    ]


def main(argv: list[str] | None = None) -> int:
    from fosc_mj.machine import fingerprint

    parser = argparse.ArgumentParser(prog="python -m tests.golden", description=__doc__.split("\n")[0])
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument("--check", action="store_true", help="compare with the pinned files bit for bit")
    mode.add_argument("--out", metavar="PATH.json", help="write what this process collects (and its machine) to PATH")
    args = parser.parse_args(argv)
    series = recording_series()
    current = json.loads(json.dumps(collect(series)))  # the same JSON round trip as the pinned file
    if args.out:
        Path(args.out).write_text(json.dumps({**current, "machine": fingerprint()}, sort_keys=True))
        return 0
    if args.check:
        pinned = json.loads(GOLDEN_FILE.read_text())
        changed = run_differences(pinned["runs"], current["runs"], exact=True)
        changed += [
            f"recording {e}: hash differs"
            for e in pinned["recording"]
            if pinned["recording"][e] != current["recording"].get(e)
        ]
        for line in changed:
            print(line)
        print(f"golden: {len(changed)} difference(s), bit for bit, on {fingerprint()['blas_numpy']}")
        return 1 if changed else 0
    GOLDEN_FILE.parent.mkdir(exist_ok=True)
    GOLDEN_FILE.write_text(json.dumps(current, indent=1, sort_keys=True) + "\n")
    MACHINE_FILE.write_text(json.dumps(fingerprint(), indent=1, sort_keys=True) + "\n")
    arrays = {f"{e}|{part}": a for e, (t, v) in thinned(series).items() for part, a in (("t", t), ("values", v))}
    np.savez_compressed(SERIES_FILE, **arrays)
    print(f"golden behaviour written to {GOLDEN_FILE}, {SERIES_FILE.name} and {MACHINE_FILE.name}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
