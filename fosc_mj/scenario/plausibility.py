"""Values that are valid but unlikely to be meant: a number typed in the wrong unit (a mass in
grams, a distance in millimetres) runs, and only a warning says why its result looks odd.

Each check names the value, what makes it implausible and what was probably meant; the run goes
ahead. The plant is compared with the paper's testbed (PlantParams' defaults), the reference with
the divergence limit and the rail's end stops."""

from __future__ import annotations

import dataclasses

import numpy as np

from fosc_mj.plant.effects import validate as validate_effects
from fosc_mj.plant.params import PlantParams
from fosc_mj.scenario.definition import Scenario

# a plant value this many times the testbed's, or below 1/this, is implausible: a mass in grams is
# 1000x, while Wie and Bernstein's unit spring (130x below the testbed's) is a benchmark of its own
PLANT_FACTOR = 300.0
REFERENCE_SHARE = 0.5  # a reference reaching past this share of the divergence limit leaves no room
REFERENCE_SAMPLES = 2001  # where the reference's peak is looked for, evenly over the run


def implausible(scenario: Scenario) -> list[str]:
    """One line per implausible value of `scenario`, empty when every value is plausible."""
    return [*_plant(scenario.plant), *_reference(scenario)]


def _plant(plant: PlantParams) -> list[str]:
    testbed = PlantParams()
    lines = []
    for field in dataclasses.fields(PlantParams):
        value, usual = getattr(plant, field.name), getattr(testbed, field.name)
        if not value or not usual:  # zero friction or damping is a choice, not a slip
            continue
        ratio = value / usual
        if ratio > PLANT_FACTOR or ratio < 1 / PLANT_FACTOR:
            lines.append(
                f"plant.{field.name} = {value:g} is {ratio:.3g}x the testbed's {usual:g}: check its unit "
                f"(SI, as the name says)"
            )
    return lines


def _reference(scenario: Scenario) -> list[str]:
    t = np.linspace(0.0, float(scenario.duration_s), REFERENCE_SAMPLES)  # an int of any size is a float here
    peak = max(abs(scenario.reference(float(ti))[0]) for ti in t)
    lines = []
    limit = scenario.divergence_limit_m
    if peak > REFERENCE_SHARE * limit:
        lines.append(
            f"the reference reaches {peak:g} m, past half the divergence limit {limit:g} m: a length in mm? "
            f"(lengths are in m)"
        )
    stops = scenario.effects.get("end_stops")
    if stops is not None:
        range_m = validate_effects({"end_stops": stops})["end_stops"]["range_m"]
        if peak > range_m:
            lines.append(f"the reference reaches {peak:g} m, beyond the end stops at +-{range_m:g} m")
    return lines
