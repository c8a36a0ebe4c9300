"""Tuned gains and bounds the presets use (docs/tuning.md, docs/results.md "Wie-Bernstein").

The gains of every controller on every scenario come from the shipped `fosc-mj tune` studies, all
run under one protocol (`studied`: one fragment per study, each with its provenance); the values
typed here are where those studies started (their trial 0).
"""

from __future__ import annotations

from fosc_mj.controllers.adrc import AdrcGains
from fosc_mj.controllers.arc import ArcGains, ThetaBounds
from fosc_mj.controllers.arc_derivation import KAPPA
from fosc_mj.controllers.diarc import DiarcGains
from fosc_mj.controllers.linear import LqrWeights, PidGains
from fosc_mj.plant.params import PlantParams
from fosc_mj.scenario.studied import studied

# Omega_theta of the experiment: b in [0, 6] N s/m, Ff in [0, 2] N (about 1.2 V), Delta_n in [-2, 2] N.
EXPERIMENT_BOUNDS = ThetaBounds(lower=(0.0, 0.0, -2.0, 0.0, 0.0, -2.0), upper=(6.0, 2.0, 2.0, 6.0, 2.0, 2.0))


def _tanh_robust(h2: float, h3: float, h4: float, small_signal_gain: float, w3: float, w4: float) -> dict:
    """eps_i of the kappa-tanh robust terms from the small-signal gain they should have near zero:
    KAPPA h^2 w / eps = gain (1/s), so each robust term acts like a linear gain until it saturates at h."""
    return dict(
        h2=h2,
        h3=h3,
        h4=h4,
        eps2=KAPPA * h2**2 / small_signal_gain,
        eps3=KAPPA * h3**2 * w3 / small_signal_gain,
        eps4=KAPPA * h4**2 * w4 / small_signal_gain,
    )


# The project's ARC (docs/controllers.md, departures from the paper): weighted V4, bounded tanh robust terms,
# desired compensation. Set by hand on `paper`'s engine plant, soft and hard stiction alike: where ARC's
# studies of the ideal-sensing scenarios started (docs/tuning.md).
PROJECT_ARC = ArcGains(
    k1=35.0,
    k2=40.0,
    k3=80.0,
    k4=50.0,
    w3=125.0,
    w4=1250.0,
    gamma=(1.0, 100.0, 50.0, 1.0, 300.0, 200.0),
    friction_sign_width_m_per_s=0.002,
    robust="tanh",
    compensation="desired",
    anti_windup_rate_per_s=10.0,
    **_tanh_robust(h2=3.0, h3=0.6, h4=2.0, small_signal_gain=80.0, w3=125.0, w4=1250.0),
)

# The paper's ARC as written: w3 = w4 = 1, state compensation, constant-gain robust terms; one
# untuned set, where its studies started (trial 0).
PAPER_ARC_UNTUNED = ArcGains(
    k1=25.0, k2=25.0, k3=25.0, k4=25.0, gamma=(10.0,) * 6, friction_sign_width_m_per_s=0.01, ks2=5.0, ks3=5.0, ks4=5.0
)

# Wie & Bernstein's benchmark (the paper's reference [1]) on the same MJCF: m1 = m2 = k = 1, a bare
# force actuator (a1 = 1 N/V, no back-EMF), |u| <= 1, no friction nor damping; a unit impulse on the
# free mass at t = 0 (y1'(0) = 1 m/s); settle within 0.1 m in about 15 s, for k in [0.5, 2] while the
# controllers assume k = 1 (docs/results.md). Every controller's gains come from its study of the
# three k under the protocol; the values below are where those studies started.
WIE_BERNSTEIN_PLANT = PlantParams(
    mass_cart1_kg=1.0,
    mass_cart2_kg=1.0,
    spring_stiffness_n_per_m=1.0,
    damping_cart1_n_s_per_m=0.0,
    damping_cart2_n_s_per_m=0.0,
    coulomb_cart1_n=0.0,
    coulomb_cart2_n=0.0,
    motor_force_per_volt_n_per_v=1.0,
    motor_back_emf_damping_n_s_per_m=0.0,
    voltage_limit_v=1.0,
)
# chosen by a small grid over the three k
_WIE_BERNSTEIN_ARC_START = ArcGains(
    k1=0.5,
    k2=0.5,
    k3=0.5,
    k4=0.5,
    w3=1.0,
    w4=1.0,
    gamma=(0.5,) * 6,
    friction_sign_width_m_per_s=0.05,
    robust="tanh",
    compensation="desired",
    anti_windup_rate_per_s=1.0,
    **_tanh_robust(h2=0.3, h3=0.3, h4=0.3, small_signal_gain=1.0, w3=1.0, w4=1.0),
)
WIE_BERNSTEIN_BOUNDS = ThetaBounds(lower=(0.0, 0.0, -0.2, 0.0, 0.0, -0.2), upper=(0.5, 0.2, 0.2, 0.5, 0.2, 0.2))
# where the Wie-Bernstein studies of the baselines started (their trial 0)
_WIE_BERNSTEIN_PID_START = PidGains(kp_v_per_m=0.1, ki_v_per_m_s=0.02, kd_v_s_per_m=0.5)
_WIE_BERNSTEIN_LQR_START = LqrWeights(q_state=(10.0, 1.0, 1.0, 1.0), q_integral=0.01, r=1.0)
# ADRC's bandwidths scaled to this plant's 1.4 rad/s mode (the testbed's is 11 rad/s): settles the
# impulse in 4.3 s from a coarse grid
_WIE_BERNSTEIN_ADRC_START = AdrcGains(omega_c_rad_per_s=2.0, omega_o_rad_per_s=10.0)

# Where ARC's testbed study started: the project's structure (weighted V4, tanh robust terms,
# desired compensation, anti-windup) with the gains of an earlier seeded local search on the
# testbed's targets (k1 about 1.6x the project's, k2..k4 about half, a small-signal gain of 27.8 /s
# for the robust terms, a slower Delta1n adaptation, a wider S_f). Under the protocol they are
# infeasible: c_u above 0.3 in some training cases.
TESTBED_ARC_START = ArcGains(
    k1=55.25,
    k2=24.54,
    k3=22.95,
    k4=46.69,
    w3=241.0,
    w4=1066.0,
    gamma=(1.0, 99.52, 35.54, 1.0, 300.0, 200.0),
    friction_sign_width_m_per_s=0.003184,
    robust="tanh",
    compensation="desired",
    anti_windup_rate_per_s=10.0,
    **_tanh_robust(h2=0.9666, h3=0.4258, h4=3.091, small_signal_gain=27.78, w3=241.0, w4=1066.0),
)

# --- the shipped studies' gains (fosc_mj/scenario/studies/*.toml) ------------------------------
# where each shipped study started (its trial 0 and the centre of its search): `fosc-mj tune
# --from-start` puts these back, so that a fragment's `# rerun:` line repeats its study
STUDY_STARTS = {
    "arc_testbed": TESTBED_ARC_START,
    "arc_paper_ideal": PAPER_ARC_UNTUNED,
    "arc_paper_testbed": PAPER_ARC_UNTUNED,
    "pid_ideal": PidGains(),
    "adrc_ideal": AdrcGains(),
    "adrc_testbed": AdrcGains(),
    "pid_testbed": PidGains(),
    "lqr_ideal": LqrWeights(),
    "lqr_testbed": LqrWeights(),
    "diarc_testbed": DiarcGains(),
    "arc_ideal": PROJECT_ARC,
    # DIARC's studies ran on the [arc] gains of ARC's study of the same cases, applied first
    "diarc_ideal": DiarcGains(),
    "pid_wie_bernstein": _WIE_BERNSTEIN_PID_START,
    "lqr_wie_bernstein": _WIE_BERNSTEIN_LQR_START,
    "adrc_wie_bernstein": _WIE_BERNSTEIN_ADRC_START,
    "arc_wie_bernstein": _WIE_BERNSTEIN_ARC_START,
    # DIARC's defaults, not the benchmark's dc_gain = 0, which a log-range search cannot leave
    "diarc_wie_bernstein": DiarcGains(),
}


def _shipped(study: str, section: str):
    return studied(study, section, STUDY_STARTS[study])


PAPER_ARC = _shipped("arc_paper_ideal", "arc_paper")
TESTBED_PAPER_ARC = _shipped("arc_paper_testbed", "arc_paper")
TESTBED_ARC = _shipped("arc_testbed", "arc")
IDEAL_PID = _shipped("pid_ideal", "pid")
IDEAL_ADRC = _shipped("adrc_ideal", "adrc")
WIE_BERNSTEIN_ADRC = _shipped("adrc_wie_bernstein", "adrc")
TESTBED_ADRC = _shipped("adrc_testbed", "adrc")
TESTBED_PID = _shipped("pid_testbed", "pid")
IDEAL_LQR = _shipped("lqr_ideal", "lqr")
TESTBED_LQR = _shipped("lqr_testbed", "lqr")
TESTBED_DIARC = _shipped("diarc_testbed", "diarc")
IDEAL_ARC = _shipped("arc_ideal", "arc")
IDEAL_DIARC = _shipped("diarc_ideal", "diarc")
WIE_BERNSTEIN_ARC = _shipped("arc_wie_bernstein", "arc")
WIE_BERNSTEIN_DIARC = _shipped("diarc_wie_bernstein", "diarc")
WIE_BERNSTEIN_PID = _shipped("pid_wie_bernstein", "pid")
WIE_BERNSTEIN_LQR = _shipped("lqr_wie_bernstein", "lqr")
