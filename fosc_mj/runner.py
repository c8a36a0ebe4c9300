"""Run a scenario end to end: build the plant and controller, simulate, compute the metrics."""

from __future__ import annotations

from dataclasses import dataclass

from fosc_mj import metrics
from fosc_mj.plant import Plant
from fosc_mj.scenario import Scenario, build_controller
from fosc_mj.simulation import Simulation, SimulationResult


@dataclass
class Run:
    scenario: Scenario
    result: SimulationResult
    metrics: dict


def run_scenario(scenario: Scenario, controller: str | None = None) -> Run:
    plant = Plant(scenario.plant, scenario.engine)  # compiled before any callback is installed
    ctrl = build_controller(scenario, controller)
    sim = Simulation(
        plant, ctrl, scenario.reference, duration_s=scenario.duration_s, control_period_s=scenario.control_period_s
    )
    result = sim.run()
    bounds = scenario.theta_bounds
    values = metrics.compute(result, final_window_s=scenario.final_window_s, theta_bounds=(bounds.lower, bounds.upper))
    return Run(scenario, result, values)
