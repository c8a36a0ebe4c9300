"""What ARC's cart-2 estimates (b2, Ff2, Delta2n) do on the engine plant, measured from runs.

`python -m research.estimates_study [FIGURE.png]` prints the tables of docs/estimates.md and
draws the figure (default runs/estimates_cart2.png). Each row is one ARC run with the cart-2
adaptation rates Gamma_4..6 scaled by a factor, at the shipped gains (the scenario's, from its
tuning study) or, on `paper`, at the hand-set gains that study started from (`PROJECT_ARC`, whose
cart-2 rates Gamma_i w4 are 1250 x (1, 300, 200)).

What it measures, per run:
- the share of samples at which each estimate sits on a bound of Omega_theta;
- how long the observed adaptation rate would take to carry Ff2 and Delta2n across their whole
  range (width / |Gamma_i w4 z4 phi4_i|, the median over the samples where the regressor is not
  zero): a time far below the reference's 1 s phases means the estimate is a relay on the sign of
  z4 phi4_i, not an estimate;
- z4's RMS (m/s) and how well the regressor velocity of desired compensation, v2 = y_d' + m1
  y_d'''/k (the frictionless flat output), follows the measured cart-2 velocity x4 (correlation);
- the tracking metrics, so that what the estimates buy is visible.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fosc_mj.controllers.arc import ArcGains, ThetaBounds
from fosc_mj.run.single import Run, run_scenario
from fosc_mj.scenario import PROJECT_ARC, SCENARIOS, Scenario, apply_settings
from fosc_mj.scenario.variants import stiction_variants
from fosc_mj.theta import THETA_NAMES

# ARC on the plant where the design model is exact (Theorem 2's check in tests/controllers/test_theorems.py,
# DIARC's in tests/controllers/test_diarc.py): measured-state compensation, bounded tanh robust terms, S_f of
# width DESIGN_EXACT_WIDTH_M_PER_S in plant and controller alike.
DESIGN_EXACT_WIDTH_M_PER_S = 0.01
DESIGN_EXACT_ARC = ArcGains(
    k1=30, k2=40, k3=30, k4=20, w3=125.0, w4=125.0, gamma=(10, 300, 300, 10, 300, 300),
    friction_sign_width_m_per_s=DESIGN_EXACT_WIDTH_M_PER_S, robust="tanh", compensation="state",
    h2=2.0, h3=0.4, h4=3.0, eps2=0.01, eps3=0.07, eps4=3.9,
)  # fmt: skip
DESIGN_EXACT_BOUNDS = ThetaBounds(lower=(0, 0, -2, 0, 0, -2), upper=(6, 2, 2, 6, 2, 2))

SCALES = (1.0, 1e-2, 1e-4)  # factors on the cart-2 adaptation rates Gamma_4..6
GAINS = {"shipped": None, "hand-set": PROJECT_ARC}  # the [arc] gains a row runs: None keeps the scenario's
HOLD_SPEED_M_PER_S = 1e-9  # |v2 desired| below this: the reference holds still


@dataclass(frozen=True)
class Cart2Evidence:
    scenario: str
    gains: str  # a key of GAINS
    stiction: str  # "soft" or "hard"
    gamma_scale: float
    e_rms_m: float
    e_final_max_m: float
    saturation_fraction: float
    outcome: str
    on_bound: dict[str, float]  # share of samples on a bound, per estimate
    final: dict[str, float]  # theta_hat at the end of the run
    crossing_s: dict[str, float]  # median time the observed rate takes across the range (Ff2, Delta2n)
    z4_rms_m_per_s: float
    v2_correlation: float  # corr(v2 desired, x4)
    regressor_correlation: float  # corr(v2, Sf(v2)): how far b2 and Ff2 can be told apart
    x4_while_holding_m_per_s: float  # the largest |x4| while the reference holds still


def scaled(scenario: Scenario, gamma_scale: float, stiction: str = "soft") -> Scenario:
    """`scenario` with ARC's cart-2 adaptation rates times `gamma_scale`, under soft stiction (no
    `hard_stiction` effect, even where the scenario has it built in) or hard."""
    gamma = list(scenario.arc.gamma)
    gamma[3:] = [g * gamma_scale for g in gamma[3:]]
    return stiction_variants(apply_settings(scenario, [f"arc.gamma={gamma}"]))[stiction]


def desired_cart2_velocity(run: Run) -> np.ndarray:
    """v2 of desired compensation (controllers.arc_derivation): y_d' + m1 y_d''' / k, m/s."""
    dm, ref = run.scenario.design_model, run.result.ref
    return ref[:, 1] + dm.m1_kg * ref[:, 3] / dm.k_n_per_m


def evidence(
    name: str, gamma_scale: float = 1.0, stiction: str = "soft", gains: str = "shipped"
) -> tuple[Cart2Evidence, Run]:
    """One ARC run of the registered scenario `name` at `gains` (a key of GAINS) and what its
    cart-2 estimates did."""
    base = SCENARIOS[name] if GAINS[gains] is None else SCENARIOS[name].replace(arc=GAINS[gains])
    run = run_scenario(scaled(base, gamma_scale, stiction), "arc")
    r, s, m = run.result, run.scenario, run.metrics
    theta = r.signals[:, -6:]
    lower, upper = np.array(s.theta_bounds.lower), np.array(s.theta_bounds.upper)
    on = (theta <= lower) | (theta >= upper)
    g, dm = s.arc, s.design_model
    v2 = desired_cart2_velocity(run)
    z4 = r.signal("z4")  # the kernel's z4, from x4 - xi: what drives the adaptation
    sf = np.tanh(v2 / g.friction_sign_width_m_per_s)
    holding = np.abs(v2) < HOLD_SPEED_M_PER_S
    crossing = {}
    # |phi4_i| = |Sf(v2)| / m2 (Ff2: only while the reference moves, it is 0 while it holds) and 1 / m2
    for i, phi, where in ((4, sf, ~holding), (5, np.ones_like(sf), slice(None))):
        rate = np.abs(g.gamma[i] * g.w4 * z4 * phi / dm.m2_kg)[where]
        with np.errstate(divide="ignore"):
            crossing[THETA_NAMES[i]] = float(np.median((upper[i] - lower[i]) / rate))
    return (
        Cart2Evidence(
            scenario=name,
            gains=gains,
            stiction=stiction,
            gamma_scale=gamma_scale,
            e_rms_m=m.e_rms_m,
            e_final_max_m=m.e_final_max_m,
            saturation_fraction=m.saturation_fraction,
            outcome=m.outcome,
            on_bound={n: float(on[:, i].mean()) for i, n in enumerate(THETA_NAMES)},
            final={n: float(theta[-1, i]) for i, n in enumerate(THETA_NAMES)},
            crossing_s=crossing,
            z4_rms_m_per_s=float(np.sqrt(np.mean(z4**2))),
            v2_correlation=float(np.corrcoef(v2, r.x[:, 3])[0, 1]),
            regressor_correlation=float(np.corrcoef(v2, sf)[0, 1]),
            x4_while_holding_m_per_s=float(np.max(np.abs(r.x[holding, 3]))) if holding.any() else 0.0,
        ),
        run,
    )


def exact_plant_estimates(duration_s: float = 20.0) -> tuple[dict[str, float], dict[str, float]]:
    """theta_hat at the end of a run on the plant where the design model is exact (the Theorem 2
    check of tests/controllers/test_theorems.py: frictionloss off, Coulomb friction Ff tanh(v / 0.01) as a
    joint force, Delta_n = (0.3, -0.4) N), and the true theta, by name."""
    import math

    from fosc_mj import EngineOptions, Plant
    from fosc_mj.controllers.arc import ArcController
    from fosc_mj.controllers.reference import PointToPoint
    from fosc_mj.plant.params import PlantParams
    from fosc_mj.sim.simulation import Simulation

    p, width = PlantParams(), DESIGN_EXACT_WIDTH_M_PER_S
    gains, bounds = DESIGN_EXACT_ARC, DESIGN_EXACT_BOUNDS
    disturbance = (0.3, -0.4)
    plant = Plant(
        engine=EngineOptions(timestep_s=1e-3), coulomb_cart1_n=0.0, coulomb_cart2_n=0.0, voltage_limit_v=100.0,
        disturbance_cart1_n=disturbance[0], disturbance_cart2_n=disturbance[1],
    )  # fmt: skip

    def friction(t: float, x) -> tuple[float, float]:
        return (-p.coulomb_cart1_n * math.tanh(x[1] / width), -p.coulomb_cart2_n * math.tanh(x[3] / width))

    ctrl = ArcController(gains=gains, bounds=bounds)
    Simulation(plant, ctrl, PointToPoint(), duration_s=duration_s, plant_forces=friction).run()
    truth = (p.damping_cart1_n_s_per_m, p.coulomb_cart1_n, disturbance[0])
    truth += (p.damping_cart2_n_s_per_m, p.coulomb_cart2_n, disturbance[1])
    return dict(zip(THETA_NAMES, map(float, ctrl.theta_hat), strict=True)), dict(zip(THETA_NAMES, truth, strict=True))


def table(rows: list[Cart2Evidence]) -> str:
    """The rows as a Markdown table."""
    head = (
        "| scenario | gains | stiction | Gamma_4..6 x | RMS (mm) | e_F (mm) | sat (%) | outcome "
        "| on bound b2 / Ff2 / Delta2n (%) | final b2, Ff2, Delta2n | crossing Ff2 / Delta2n (ms) | z4 RMS (m/s) |"
    )
    lines = [head, "|" + "---|" * 12]
    for e in rows:
        b = " / ".join(f"{100 * e.on_bound[n]:.0f}" for n in THETA_NAMES[3:])
        f = ", ".join(f"{e.final[n]:.2f}" for n in THETA_NAMES[3:])
        c = " / ".join(f"{1e3 * e.crossing_s[n]:.3g}" for n in THETA_NAMES[4:])
        lines.append(
            f"| {e.scenario} | {e.gains} | {e.stiction} | {e.gamma_scale:g} | {1e3 * e.e_rms_m:.4f} "
            f"| {1e3 * e.e_final_max_m:.4f} "
            f"| {100 * e.saturation_fraction:.1f} | {e.outcome} | {b} | {f} | {c} | {e.z4_rms_m_per_s:.3f} |"
        )
    return "\n".join(lines)


def figure(run: Run, slow: Run, path: Path, gains: str, start_s: float = 8.0, span_s: float = 4.0) -> Path:
    """Two reference periods of `run` (at `gains`, a key of GAINS) with `slow` (its cart-2 rates scaled down):
    positions, the cart-2 velocity against its regressor velocity, the estimates, z4."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    r, t = run.result, run.result.t_s
    sel = (t >= start_s) & (t < start_s + span_s)
    fig, ax = plt.subplots(4, 1, figsize=(10, 11), sharex=True)
    ax[0].plot(t[sel], 1e3 * r.ref[sel, 0], label="y_d")
    ax[0].plot(t[sel], 1e3 * r.x[sel, 0], label="y1")
    ax[0].plot(t[sel], 1e3 * r.x[sel, 2], label="y2")
    ax[0].set_ylabel("position (mm)")
    ax[1].plot(t[sel], desired_cart2_velocity(run)[sel], label="v2 of the regressors (y_d' + m1 y_d'''/k)")
    ax[1].plot(t[sel], r.x[sel, 3], label="x4, cart 2's velocity")
    ax[1].set_ylabel("m/s")
    theta, slow_theta = r.signals[:, -6:], slow.result.signals[:, -6:]
    factor = slow.scenario.arc.gamma[5] / run.scenario.arc.gamma[5]
    for i in (3, 4, 5):
        line = ax[2].plot(t[sel], theta[sel, i], label=f"{THETA_NAMES[i]}")[0]
        ax[2].plot(
            t[sel], slow_theta[sel, i], "--", color=line.get_color(), label=f"{THETA_NAMES[i]}, Gamma x {factor:g}"
        )
    ax[2].set_ylabel("theta_hat (N s/m, N)")
    ax[3].plot(t[sel], r.signal("z4")[sel], label="z4")
    ax[3].set_ylabel("m/s")
    ax[3].set_xlabel("t (s)")
    for a in ax:
        a.legend(loc="upper right", fontsize=8)
        a.grid(alpha=0.3)
    fig.suptitle(f"ARC on {run.scenario.name}, {gains} gains: the cart-2 estimates")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    path = Path(args[0]) if args else Path("runs/estimates_cart2.png")
    rows, runs = [], {}
    for name, gain_sets in (("paper", ("hand-set", "shipped")), ("testbed", ("shipped",))):
        for gains in gain_sets:
            for stiction in ("soft", "hard"):
                for scale in SCALES:
                    e, run = evidence(name, scale, stiction, gains)
                    rows.append(e)
                    runs[(name, gains, stiction, scale)] = run
    print(table(rows))
    paper = runs[("paper", "hand-set", "soft", 1.0)]
    print()
    e = rows[0]
    print(
        f"paper, soft, hand-set gains: corr(v2 of the regressors, x4) = {e.v2_correlation:.3f}; "
        f"corr(v2, Sf(v2)) = {e.regressor_correlation:.3f}; "
        f"largest |x4| while the reference holds = {e.x4_while_holding_m_per_s:.3f} m/s"
    )
    estimate, truth = exact_plant_estimates()
    print("exact design-model plant, 20 s: theta_hat =", {n: round(v, 3) for n, v in estimate.items()})
    print("                               theta     =", {n: round(v, 3) for n, v in truth.items()})
    print("figure:", figure(paper, runs[("paper", "hand-set", "soft", SCALES[-1])], path, "hand-set"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
