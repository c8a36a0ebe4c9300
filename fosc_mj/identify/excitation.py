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
    n = round(duration_s / period_s)
    t = np.arange(n) * period_s
    amplitude = AMPLITUDE_SHARE * plant.voltage_limit_v
    shape, features = _layout(t, hold_s, signal, seed)
    # the largest of LEVELS (shares of the full amplitude) whose excursion is within the travel,
    # all simulated in one batch: friction makes the excursion no simple function of the level
    excursions = _excursions_m(plant, period_s, [amplitude * level * shape for level in LEVELS])
    within = [(level, peak) for level, peak in zip(LEVELS, excursions, strict=True) if peak <= travel_m]
    if not within:
        raise ConfigError(
            f"--travel-m {travel_m:g}: no excitation level keeps the carts within it; allowed: a wider travel"
        )
    scale, peak = within[0]
    levels = f"{amplitude * scale:.3g} V peak ({100 * amplitude * scale / plant.voltage_limit_v:.0f} % of the limit)"
    features = (
        *features,
        Feature(0.0, float(t[-1] + period_s), "level", f"{levels}; the nominal carts move {1e3 * peak:.0f} mm at most"),
    )
    return Excitation(t, amplitude * scale * shape, features, signal, travel_m, peak)


def _finite(value: object) -> bool:
    return isinstance(value, (int, float)) and math.isfinite(value)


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


def _excursions_m(plant: PlantParams, period_s: float, voltages: list[np.ndarray]) -> list[float]:
    """The largest |y| of either cart on the nominal plant (soft friction) playing each voltage."""
    import mujoco
    from mujoco import rollout

    from fosc_mj.plant.model import EngineOptions, load

    model = load(plant, EngineOptions(timestep_s=period_s))
    data = mujoco.MjData(model)
    kind = mujoco.mjtState.mjSTATE_FULLPHYSICS
    start = np.zeros(mujoco.mj_stateSize(model, kind))
    mujoco.mj_getState(model, data, start, kind)
    states, _ = rollout.rollout(model, data, start[None], np.stack(voltages)[:, :, None])
    return [float(v) for v in np.abs(states[:, :, 1:3]).max(axis=(1, 2))]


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
            lines.append("t_s,u_v")
            lines += [f"{t:.6f},{u:.6f}" for t, u in zip(excitation.t_s, excitation.u_v, strict=True)]
            tmp.write_text("\n".join(lines) + "\n")
    return path
