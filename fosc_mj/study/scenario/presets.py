"""The registered scenarios: the paper's experiment, its variants and the Wie-Bernstein benchmark."""

from __future__ import annotations

from fosc_mj.controllers.reference import FilteredStep, MultiSine, PointToPoint, Setpoint, Sinusoid
from fosc_mj.errors import unknown_name
from fosc_mj.study.scenario.definition import Scenario
from fosc_mj.study.scenario.tuned import (
    WIE_BERNSTEIN_ARC,
    WIE_BERNSTEIN_BOUNDS,
    WIE_BERNSTEIN_LQR,
    WIE_BERNSTEIN_PID,
    WIE_BERNSTEIN_PLANT,
)

WIE_BERNSTEIN = Scenario(
    name="wie_bernstein",
    description="Wie-Bernstein benchmark: m1 = m2 = k = 1, |u| <= 1, unit impulse; settle to 0.1 m in 15 s",
    plant=WIE_BERNSTEIN_PLANT,
    reference=Setpoint(),
    arc=WIE_BERNSTEIN_ARC,
    theta_bounds=WIE_BERNSTEIN_BOUNDS,
    pid=WIE_BERNSTEIN_PID,
    lqr=WIE_BERNSTEIN_LQR,
    duration_s=30.0,
    initial_state=(0.0, 1.0, 0.0, 0.0),
    settling_band_m=0.1,
    settling_spec_s=15.0,
    divergence_limit_m=50.0,
)

SCENARIOS: dict[str, Scenario] = {
    s.name: s
    for s in (
        Scenario(),
        Scenario(
            name="sinusoid",
            description="A 20 mm, 0.5 Hz sinusoid faded in over 1 s: friction reverses at every peak",
            reference=Sinusoid(amplitude_m=0.02, frequency_hz=0.5, ramp_s=1.0),
        ),
        Scenario(
            name="multisine",
            description="Three sinusoids (0.25, 0.7, 1.6 Hz; 23 mm in all) faded in over 1 s",
            reference=MultiSine(ramp_s=1.0),
        ),
        Scenario(
            name="filtered_step",
            description="A 20 mm step at 0.5 s through a 5th-order low-pass (Remark 2: V4(0) = 0), 10 s",
            reference=FilteredStep(amplitude_m=0.02, step_time_s=0.5, cutoff_rad_per_s=8.0),
            duration_s=10.0,
        ),
        Scenario(
            name="p2p_slow",
            description="20 mm moves in 2 s with 1 s holds: long creeping approaches into stiction",
            reference=PointToPoint(distance_m=0.02, move_s=2.0, hold_s=1.0),
            duration_s=24.0,
        ),
        Scenario(
            name="p2p_fast",
            description="40 mm moves in 0.5 s with 0.5 s holds: near the 6 V limit",
            reference=PointToPoint(distance_m=0.04, move_s=0.5, hold_s=0.5),
        ),
        WIE_BERNSTEIN,
        WIE_BERNSTEIN.replace(
            name="wie_bernstein_soft",
            description="Wie-Bernstein with the true k = 0.5 (controllers assume k = 1)",
            mismatch={"spring_stiffness_n_per_m": 0.5},
        ),
        WIE_BERNSTEIN.replace(
            name="wie_bernstein_stiff",
            description="Wie-Bernstein with the true k = 2 (controllers assume k = 1)",
            mismatch={"spring_stiffness_n_per_m": 2.0},
        ),
    )
}


def get_scenario(name: str) -> Scenario:
    if name not in SCENARIOS:
        raise unknown_name("scenario", name, SCENARIOS)
    return SCENARIOS[name]
