"""An open-loop voltage a user plays on the rig to identify it, each part there for a stated reason.

The parts, in order (`Feature` says why each is there, `design` lays them out):

1. a hold at 0 V: the carts settle at rest, so the first window starts where the counts say;
2. voltage steps, + then - at two levels: steady velocities at two voltages separate the viscous
   terms (b1, and b2 + a2 together) from the Coulomb levels, and each start from rest breaks away;
3. a multisine (or a logarithmic chirp) from `F_LOW_HZ` to `F_HIGH_HZ` around the spring mode:
   its resonance and anti-resonance fix k and the masses' ratio, the response's size fixes a1
   against a known mass;
4. a final hold: the carts stop, and the Coulomb levels hold them.

Every level stays within the voltage limit (at most `AMPLITUDE_SHARE` of it), and the whole is
scaled down until the nominal plant's carts stay within `travel_m` of their start.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

import numpy as np

from fosc_mj.errors import ConfigError, require
from fosc_mj.plant.params import PlantParams

SIGNALS = ("multisine", "chirp")
F_LOW_HZ, F_HIGH_HZ = 0.3, 12.0  # the testbed's mode is near 2.2 Hz; 12 Hz is where the carts' motion is a few counts
AMPLITUDE_SHARE = 0.75  # of the voltage limit: a margin for the amplifier and for a user's own limit
STEP_S, STEP_HOLD_S = 0.6, 0.4  # a step lasts more than twice the velocity's time constant (~0.25 s on the testbed)
STEP_LEVELS = (0.35, 0.7)  # of the amplitude: two steady velocities, both above breakaway
MULTISINE_PERIOD_S = 10.0  # frequency resolution 0.1 Hz; repeated, so the carts drift no further per period
MIN_DURATION_S, MAX_DURATION_S = 10.0, 3600.0  # an hour is more than any rig's identification runs
LEVELS = tuple(float(v) for v in np.geomspace(1.0, 0.05, 24))  # candidate shares of the amplitude, largest first
# 300x the testbed's 6 V (fosc_mj.scenario.plausibility's factor): beyond, a slip of unit, no amplifier
MAX_VOLTAGE_LIMIT_V = 1800.0
# engine steps of one level per rollout call (~0.1 s): a signal is acted on between calls, and a
# call's states (a chunk, not the whole run) bound the memory
CHUNK_STEPS = 10_000


@dataclass(frozen=True)
class Feature:
    start_s: float
    end_s: float
    name: str
    reason: str


@dataclass(frozen=True)
class Excitation:
    """The voltage `u_v` (V) held from each sample `t_s` (s) to the next, and its `features`."""

    t_s: np.ndarray
    u_v: np.ndarray
    features: tuple[Feature, ...]
    signal: str
    travel_m: float
    peak_excursion_m: float

    def describe(self) -> list[str]:
        return [f"{f.start_s:g}-{f.end_s:g} s {f.name}: {f.reason}" for f in self.features]


def design(
    plant: PlantParams,
    *,
    duration_s: float = 60.0,
    period_s: float = 1e-3,
    signal: str = "multisine",
    hold_s: float = 1.0,
    travel_m: float = 0.3,
    seed: int = 0,
) -> Excitation:
    """The excitation for a rig like `plant` (its voltage limit, and its nominal dynamics for the
    travel check)."""
    if signal not in SIGNALS:
        raise ConfigError(f"--signal {signal!r} is unknown; allowed: one of {', '.join(SIGNALS)}")
    require(
        _finite(duration_s) and MIN_DURATION_S <= duration_s <= MAX_DURATION_S,
        "--duration-s",
        duration_s,
        f"a number in [{MIN_DURATION_S:g}, {MAX_DURATION_S:g}] s",
    )
    require(
        _finite(hold_s) and 0.1 <= hold_s <= duration_s / 5, "--hold-s", hold_s, "a number in [0.1, duration / 5] s"
    )
    require(_finite(travel_m) and 0.005 <= travel_m <= 0.9, "--travel-m", travel_m, "a number in [0.005, 0.9] m")
    require(_seed(seed), "--seed", seed, "an integer >= 0")
    require(
        _finite(plant.voltage_limit_v) and 0 < plant.voltage_limit_v <= MAX_VOLTAGE_LIMIT_V,
        "plant.voltage_limit_v",
        plant.voltage_limit_v,
        f"a voltage limit in (0, {MAX_VOLTAGE_LIMIT_V:g}] V, a rig's amplifier",
    )
    n = round(duration_s / period_s)
    t = np.arange(n) * period_s
    amplitude = AMPLITUDE_SHARE * plant.voltage_limit_v
    shape, features = _layout(t, hold_s, signal, seed)
    # the largest of LEVELS (shares of the full amplitude) whose excursion is within the travel:
    # friction makes the excursion no simple function of the level, so each is simulated
    found = _largest_within(plant, period_s, amplitude * shape, travel_m)
    if found is None:
        raise ConfigError(
            f"--travel-m {travel_m:g}: no excitation level keeps the carts within it; allowed: a wider travel"
        )
    scale, peak = found
    levels = f"{amplitude * scale:.3g} V peak ({100 * amplitude * scale / plant.voltage_limit_v:.0f} % of the limit)"
    features = (
        *features,
        Feature(0.0, float(t[-1] + period_s), "level", f"{levels}; the nominal carts move {1e3 * peak:.0f} mm at most"),
    )
    return Excitation(t, amplitude * scale * shape, features, signal, travel_m, peak)


def _finite(value: object) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _seed(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and value >= 0


def _layout(t: np.ndarray, hold_s: float, signal: str, seed: int) -> tuple[np.ndarray, tuple[Feature, ...]]:
    """The unit-peak shape over `t` and its features."""
    u = np.zeros_like(t)
    end = float(t[-1] + (t[1] - t[0]))
    features = [
        Feature(0.0, hold_s, "hold", "0 V: the carts settle at rest, so the first window starts where the counts say")
    ]
    clock = hold_s
    for level in STEP_LEVELS:
        for sign in (1.0, -1.0):
            u[(t >= clock) & (t < clock + STEP_S)] = sign * level
            clock += STEP_S + STEP_HOLD_S
    features.append(
        Feature(
            hold_s,
            clock,
            "steps",
            f"+ then - at {' and '.join(f'{x:g}' for x in STEP_LEVELS)} of the peak, {STEP_S:g} s each: "
            "steady velocities "
            "at two voltages separate b1 and b2 + a2 from the Coulomb levels; each start from rest breaks away",
        )
    )
    rich_end = end - hold_s
    span = (t >= clock) & (t < rich_end)
    local = t[span] - clock
    if signal == "multisine":
        u[span] = _multisine(local, seed)
        what = f"{F_LOW_HZ:g}-{F_HIGH_HZ:g} Hz in {1 / MULTISINE_PERIOD_S:g} Hz steps, Schroeder phases"
    else:
        u[span] = _chirp(local, float(local[-1]) if local.size else 1.0)
        what = f"logarithmic, {F_LOW_HZ:g} -> {F_HIGH_HZ:g} Hz"
    taper = np.clip(np.minimum(local, rich_end - clock - local) / 0.2, 0.0, 1.0)  # 0.2 s ramps: no step at its ends
    u[span] *= taper
    features.append(
        Feature(
            clock,
            rich_end,
            signal,
            f"{what}, amplitude falling as 1/sqrt(f): the spring mode's resonance and anti-resonance fix k and "
            "the masses' ratio, the response's size a1 against a known mass",
        )
    )
    features.append(Feature(rich_end, end, "hold", "0 V: the carts stop and the Coulomb levels hold them"))
    return u, tuple(features)


def _multisine(t: np.ndarray, seed: int) -> np.ndarray:
    freqs = (
        np.arange(math.ceil(F_LOW_HZ * MULTISINE_PERIOD_S), math.floor(F_HIGH_HZ * MULTISINE_PERIOD_S) + 1)
        / MULTISINE_PERIOD_S
    )
    k = np.arange(len(freqs))
    phases = (
        -math.pi * k * (k + 1) / len(freqs) + 2 * math.pi * np.random.default_rng(seed).random()
    )  # Schroeder: a low crest factor
    u = np.zeros_like(t)
    for f, p in zip(freqs, phases, strict=True):
        u += np.sin(2 * math.pi * f * t + p) / math.sqrt(f)
    return u / max(np.abs(u).max(), 1e-12)


def _chirp(t: np.ndarray, span_s: float) -> np.ndarray:
    rate = math.log(F_HIGH_HZ / F_LOW_HZ) / span_s
    phase = 2 * math.pi * F_LOW_HZ * (np.exp(rate * t) - 1) / rate
    frequency = F_LOW_HZ * np.exp(rate * t)
    return np.sin(phase) * np.sqrt(F_LOW_HZ / frequency)


def _largest_within(
    plant: PlantParams, period_s: float, voltage_v: np.ndarray, travel_m: float
) -> tuple[float, float] | None:
    """The largest of `LEVELS` whose carts, on the nominal plant (soft friction) playing
    `level * voltage_v`, stay within `travel_m` of the start over the whole run, and their peak
    |y| (m); None where none does.

    Lazily, in chunks of time carrying each level's state: a level is simulated only while every
    larger one that is still within the travel runs beside it (one per thread), and is dropped once
    its carts pass the travel. A level below the answer is therefore simulated only where a thread
    would otherwise idle, and the answer is the exhaustive search's."""
    import mujoco

    from fosc_mj.plant.model import EngineOptions, load

    model = load(plant, EngineOptions(timestep_s=period_s))
    threads = max(1, min(len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else 1, 8))
    datas = [mujoco.MjData(model) for _ in range(threads)]
    kind = mujoco.mjtState.mjSTATE_FULLPHYSICS
    start = np.zeros(mujoco.mj_stateSize(model, kind))
    mujoco.mj_getState(model, datas[0], start, kind)
    states = np.tile(start, (len(LEVELS), 1))
    done = np.zeros(len(LEVELS), dtype=int)  # samples simulated, per level
    peaks = np.zeros(len(LEVELS))
    n = len(voltage_v)
    while True:
        alive = [i for i in range(len(LEVELS)) if peaks[i] <= travel_m]
        if not alive:
            return None
        if done[alive[0]] == n:
            return LEVELS[alive[0]], float(peaks[alive[0]])
        active = [i for i in alive if done[i] < n][:threads]
        steps = min(CHUNK_STEPS, *(n - done[i] for i in active))
        _advance(model, datas, states, done, peaks, active, steps, voltage_v, period_s)


def _advance(model, datas, states, done, peaks, active, steps, voltage_v, period_s) -> None:
    """Advance the `active` levels by `steps` samples from their states, raising their peaks."""
    from mujoco import rollout

    control = np.stack([LEVELS[i] * voltage_v[done[i] : done[i] + steps] for i in active])[:, :, None]
    out, _ = rollout.rollout(model, datas, states[active], control)
    for row, i in enumerate(active):
        # the engine holds a rollout's state once it warns (unstable): the clock stops there
        stalled = not math.isclose(out[row, -1, 0], states[i, 0] + steps * period_s, abs_tol=0.5 * period_s)
        peak = float(np.abs(out[row, :, 1:3]).max())
        peaks[i] = math.inf if stalled or not math.isfinite(peak) else max(peaks[i], peak)
        states[i] = out[row, -1]
        done[i] += steps


def write(path, excitation: Excitation):
    """The excitation as a rig's input file: .csv (t_s, u_v, each feature and its reason in a
    comment line above) or .mat (t_s, u_v vectors)."""
    from pathlib import Path

    from fosc_mj import outputs

    path = Path(path)
    with outputs.atomic(path, label="excitation") as tmp:
        if path.suffix.lower() == ".mat":
            from scipy.io import savemat

            savemat(str(tmp), {"t_s": excitation.t_s, "u_v": excitation.u_v}, oned_as="column")
        else:
            lines = ["# fosc-mj excitation: play u_v (V) open loop, held from each t_s (s) to the next"]
            lines += [f"# {line}" for line in excitation.describe()]
            with open(tmp, "w") as f:  # row by row: an hour's table is never one string in memory
                f.write("\n".join(lines) + "\n")
                np.savetxt(
                    f,
                    np.column_stack([excitation.t_s, excitation.u_v]),
                    fmt="%.6f",
                    delimiter=",",
                    header="t_s,u_v",
                    comments="",
                )
    return path
