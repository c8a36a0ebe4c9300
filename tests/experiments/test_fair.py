"""Comparisons on equal terms: the shipped gains of every controller come from `fosc-mj tune`
studies with one budget, and with them no integrating baseline limit-cycles or diverges on any
registered scenario, under soft or hard stiction."""

from __future__ import annotations

import pytest

from fosc_mj.catalog.controllers import CONTROLLERS
from fosc_mj.run.single import run_scenario
from fosc_mj.scenario import SCENARIOS
from fosc_mj.scenario.studied import provenance, shipped_studies, studied
from fosc_mj.scenario.variants import stiction_variants as plants

BASELINES = ("pid", "lqr", "adrc")


def _cases():
    for name, scenario in SCENARIOS.items():
        frictionless = scenario.plant.coulomb_cart1_n == 0 and scenario.plant.coulomb_cart2_n == 0
        for plant, variant in plants(scenario).items():
            if frictionless and plant == "hard":
                continue  # no friction: hard stiction changes nothing
            yield pytest.param(variant, id=f"{name}-{plant}")


@pytest.mark.parametrize("controller", BASELINES)
@pytest.mark.parametrize("scenario", list(_cases()))
def test_no_baseline_limit_cycles_or_diverges_on_a_registered_scenario(scenario, controller):
    m = run_scenario(scenario, controller).metrics
    assert m.outcome == "tracking", (m.outcome, m.saturation_fraction)


def test_every_shipped_study_had_the_same_budget_and_objective():
    studies = [provenance(name) for name in shipped_studies()]
    assert len({p["trials"] for p in studies}) == 1 and {p["objective"] for p in studies} == {studies[0]["objective"]}
    assert len({p["sampler"] for p in studies}) == 1
    for name in shipped_studies():
        assert provenance(name)["study"] == name


SCENARIO_OF_SET = {"ideal": "paper", "testbed": "testbed", "wie_bernstein": "wie_bernstein"}


@pytest.mark.parametrize("study", shipped_studies())
def test_the_shipped_gains_are_the_studies_best_trials(study):
    """Each preset's gains equal its study's fragment field for field (none retyped)."""
    p = provenance(study)
    spec = CONTROLLERS[p["controller"]]
    kind = study[len(p["controller"]) + 1 :]
    gains = spec.gains(SCENARIOS[SCENARIO_OF_SET[kind]])
    assert studied(study, spec.gains_field, gains) == gains


FAMILIES = {"ideal": 6, "testbed": 1, "wie_bernstein": 3}  # scenarios per set family
PLANTS = {"ideal": 2, "testbed": 2, "wie_bernstein": 1}  # soft and hard, or soft alone (no friction)


@pytest.mark.parametrize("study", shipped_studies())
def test_every_shipped_study_ran_the_one_protocol_on_its_training_set(study):
    """The same counted budget for every controller and every set: the protocol's trials, sampler,
    seed, objective and training set, each read back from the fragment the study wrote, and a
    `# rerun:` line that repeats it from its start."""
    from fosc_mj.experiments.tune.objective import Objective
    from fosc_mj.experiments.tune.study import PROTOCOL
    from fosc_mj.scenario.cases import TRAINING_SEED

    p = provenance(study)
    family = study[len(p["controller"]) + 1 :]
    assert p["trials"] == f"{PROTOCOL.trials} finished"
    assert p["sampler"] == f"{PROTOCOL.sampler} (seed {PROTOCOL.seed})"
    assert p["objective"] == Objective(PROTOCOL.objective).description
    assert p["training"] == f"{PROTOCOL.training} cases per scenario (seed {TRAINING_SEED})"
    assert len(p["cases"].split(", ")) == FAMILIES[family] * PLANTS[family] * (1 + PROTOCOL.training)
    budget = f"--trials {PROTOCOL.trials} --workers {PROTOCOL.workers} --seed {PROTOCOL.seed}"
    tail = f"{budget} --study {study} --from-start"
    assert p["rerun"].startswith(f"fosc-mj tune {p['controller']} ") and p["rerun"].endswith(tail)
    assert "not shipped" in p["storage"]


def test_every_controller_has_a_study_of_every_set():
    studies = {(provenance(n)["controller"], n[len(provenance(n)["controller"]) + 1 :]) for n in shipped_studies()}
    controllers = {"arc", "pid", "lqr", "adrc", "arc_paper", "diarc"}  # drc runs arc's gains
    assert {(c, "ideal") for c in controllers} | {(c, "testbed") for c in controllers} <= studies
    assert {(c, "wie_bernstein") for c in controllers - {"arc_paper"}} <= studies
