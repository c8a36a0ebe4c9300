"""The seeded local search that tuned ARC (and the Kalman filter's process noise) for `testbed`.

Objective: the worst, over soft and hard stiction, of the four targets as ratios (RMS z1 / 0.25 mm,
e_F / 0.5 mm, c_u / 0.5, saturated share / 3 %), plus a tenth of their mean to break ties; below 1
every target is met on both plants. A diverged run scores infinity.

`--robust` and `--coarse` add the friction and resolution targets (`evaluate`).

Search: from a fixed start point (`presets.TESTBED_SEARCH_START`), each step multiplies a random
subset of the searched quantities by exp(N(0, sigma^2)), keeps the candidate if it scores lower,
and halves sigma after `patience` steps without gain. Seeded (`--seed`), so the same command finds
the same gains. Candidates run `--duration-s` (default 10 s: 5 moves); the best is rerun on the
full 20 s. The preset's command (docs/sensing.md, about two minutes):

    python -m research.testbed_search --steps 200 --robust --coarse --wide --duration-s 20 --seed 0

It prints every improvement and the gains to put in `fosc_mj.scenario.presets.TESTBED_ARC`.
"""

from __future__ import annotations

import argparse
import dataclasses
import math

import numpy as np

from fosc_mj.controllers.arc_derivation import KAPPA
from fosc_mj.scenario import Scenario
from fosc_mj.scenario.presets import TESTBED, TESTBED_SEARCH_START
from fosc_mj.scenario.variants import COARSE_RESOLUTION_M, FRICTION_FACTOR, coarser, rougher, stiction_variants
from fosc_mj.scenario.variants import TESTBED_TARGETS as TARGETS

# the searched quantities: ARC gains, the robust terms' bounds h and small-signal gain, the
# Kalman filter's acceleration noise and the random walk of its disturbance states (which acts only
# with kalman_friction = "disturbance": with the sign term a step on it changes no run, and the
# scenario keeps its own value)
SEARCHED = ("k1", "k2", "k3", "k4", "w3", "w4", "h2", "h3", "h4", "small_signal_gain", "accel_std", "force_std")
# `--wide` also searches the cart-1 adaptation rates of Ff1 and Delta1n and S_f's width: the levers
# on how fast the friction compensation builds when a stuck cart must break away
WIDE = (*SEARCHED, "gamma_Ff1", "gamma_Delta1n", "friction_sign_width")
GAMMA_INDEX = {"gamma_Ff1": 1, "gamma_Delta1n": 2}  # positions in theta's order


def point_of(scenario: Scenario) -> dict[str, float]:
    a = scenario.arc
    return {
        "k1": a.k1,
        "k2": a.k2,
        "k3": a.k3,
        "k4": a.k4,
        "w3": a.w3,
        "w4": a.w4,
        "h2": a.h2,
        "h3": a.h3,
        "h4": a.h4,
        "small_signal_gain": KAPPA * a.h2**2 / a.eps2,
        "accel_std": scenario.sensing.kalman_accel_std_m_per_s2,
        "force_std": scenario.sensing.kalman_force_std_n_per_sqrt_s,
        **{k: a.gamma[i] for k, i in GAMMA_INDEX.items()},
        "friction_sign_width": a.friction_sign_width_m_per_s,
    }


def scenario_with_gains(base: Scenario, x: dict[str, float]) -> Scenario:
    """`base` with the searched quantities of `x` (SEARCHED, WIDE) as its ARC gains and filter noises."""
    g = x["small_signal_gain"]
    gamma = list(base.arc.gamma)
    for k, i in GAMMA_INDEX.items():
        gamma[i] = x.get(k, gamma[i])
    arc = dataclasses.replace(
        base.arc,
        **{k: x[k] for k in ("k1", "k2", "k3", "k4", "w3", "w4", "h2", "h3", "h4")},
        eps2=KAPPA * x["h2"] ** 2 / g,
        eps3=KAPPA * x["h3"] ** 2 * x["w3"] / g,
        eps4=KAPPA * x["h4"] ** 2 * x["w4"] / g,
        gamma=tuple(gamma),
        friction_sign_width_m_per_s=x.get("friction_sign_width", base.arc.friction_sign_width_m_per_s),
    )
    noises = {"kalman_accel_std_m_per_s2": x["accel_std"]}
    if base.sensing.kalman_friction == "disturbance":  # the only filter with disturbance states
        noises["kalman_force_std_n_per_sqrt_s"] = x["force_std"]
    sensing = dataclasses.replace(base.sensing, **noises)
    return base.replace(arc=arc, sensing=sensing)


def evaluate(
    scenario: Scenario, controller: str = "arc", *, robust: bool = False, coarse: bool = False
) -> tuple[float, dict[str, dict]]:
    """(score, metrics per plant) of `controller` on `scenario` (module doc); `robust` adds, per
    plant, e_F with FRICTION_FACTOR times the Coulomb friction over twice the nominal e_F, and
    `coarse` e_F at COARSE_RESOLUTION_M over twice the nominal e_F."""
    from fosc_mj.run.single import run_scenario

    ratios, out = [], {}
    for name, s in stiction_variants(scenario).items():
        m = run_scenario(s, controller).metrics
        out[name] = m
        if m.diverged:
            return math.inf, out
        ratios += [getattr(m, k) / v for k, v in TARGETS.items()]
        variants = {}  # the e_F-at-most-doubles targets, each against this plant's nominal e_F
        if robust:
            variants[f"{name} x{FRICTION_FACTOR:g} friction"] = rougher(s)
        if coarse:
            variants[f"{name} at {COARSE_RESOLUTION_M * 1e6:g} um"] = coarser(s)
        for label, variant in variants.items():
            out[label] = changed = run_scenario(variant, controller).metrics
            if changed.diverged:
                return math.inf, out
            ratios.append(changed.e_final_max_m / (2 * m.e_final_max_m))
    return max(ratios) + 0.1 * float(np.mean(ratios)), out


def search(
    base: Scenario,
    *,
    steps: int,
    seed: int,
    sigma: float = 0.3,
    patience: int = 6,
    duration_s: float = 10.0,
    robust: bool = False,
    coarse: bool = False,
    searched: tuple[str, ...] = SEARCHED,
) -> tuple[dict[str, float], float]:
    rng = np.random.default_rng(seed)
    short = base.replace(duration_s=duration_s)
    best = {k: v for k, v in point_of(base).items() if k in searched}
    best_score, _ = evaluate(scenario_with_gains(short, best), robust=robust, coarse=coarse)
    print(f"start: score {best_score:.3f}")
    stale = 0
    for step in range(steps):
        candidate = dict(best)
        chosen = rng.random(len(searched)) < 0.4
        if not chosen.any():
            chosen[rng.integers(len(searched))] = True
        for key, pick in zip(searched, chosen, strict=True):
            if pick:
                candidate[key] = best[key] * math.exp(sigma * rng.standard_normal())
        try:
            score, metrics = evaluate(scenario_with_gains(short, candidate), robust=robust, coarse=coarse)
        except Exception as exc:  # a candidate outside a gain's allowed range: skip it
            print(f"step {step}: skipped ({exc})")
            continue
        if score < best_score:
            best, best_score, stale = candidate, score, 0
            summary = "; ".join(
                f"{p}: rms {m.e_rms_m * 1e3:.3f} mm, e_F {m.e_final_max_m * 1e3:.3f} mm, "
                f"c_u {m.c_u:.3f}, sat {100 * m.saturation_fraction:.1f} %"
                for p, m in metrics.items()
            )
            print(f"step {step}: score {score:.3f} ({summary})")
        else:
            stale += 1
            if stale >= patience:
                sigma, stale = sigma / 2, 0
    return best, best_score


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=40)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--duration-s", type=float, default=10.0)
    parser.add_argument("--robust", action="store_true", help="also hold e_F under 1.5x Coulomb friction to 2x")
    parser.add_argument("--coarse", action="store_true", help="also hold e_F at 45.5 um per count to 2x")
    parser.add_argument("--wide", action="store_true", help="also search gamma of Ff1, Delta1n and S_f's width")
    parser.add_argument("--friction", choices=("sign", "disturbance"), default=None, help="the Kalman friction mode")
    parser.add_argument("--force-std", type=float, default=None, help="start value of kalman_force_std_n_per_sqrt_s")
    args = parser.parse_args(argv)
    start_arc, start_sensing = TESTBED_SEARCH_START
    base = TESTBED.replace(arc=start_arc, sensing=start_sensing)
    if args.friction or args.force_std:
        changes = {"kalman_friction": args.friction or base.sensing.kalman_friction}
        if args.force_std:
            changes["kalman_force_std_n_per_sqrt_s"] = args.force_std
        base = base.replace(sensing=dataclasses.replace(base.sensing, **changes))
    best, _ = search(
        base,
        steps=args.steps,
        seed=args.seed,
        duration_s=args.duration_s,
        robust=args.robust,
        coarse=args.coarse,
        searched=WIDE if args.wide else SEARCHED,
    )
    score, metrics = evaluate(scenario_with_gains(base, best), robust=args.robust, coarse=args.coarse)
    print(f"full {TESTBED.duration_s:g} s: score {score:.3f}")
    for p, m in metrics.items():
        print(
            f"  {p}: rms {m.e_rms_m * 1e3:.4f} mm, e_F {m.e_final_max_m * 1e3:.4f} mm, c_u {m.c_u:.4f}, "
            f"sat {100 * m.saturation_fraction:.2f} %"
        )
    print("best point:", {k: float(f"{v:.6g}") for k, v in best.items()})
    s = scenario_with_gains(base, best)
    print("arc:", {k: getattr(s.arc, k) for k in ("k1", "k2", "k3", "k4", "w3", "w4", "h2", "h3", "h4")})
    print("eps:", s.arc.eps2, s.arc.eps3, s.arc.eps4)
    print("gamma:", s.arc.gamma, "friction_sign_width_m_per_s:", s.arc.friction_sign_width_m_per_s)


if __name__ == "__main__":
    main()
