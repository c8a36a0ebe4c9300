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


def test_every_testbed_study_ran_the_one_protocol_on_its_training_set():
    """Same counted budget for every controller on `testbed`: the protocol's trials, sampler, seed,
    objective and training set, each read back from the fragment the study wrote."""
    from fosc_mj.experiments.tune.objective import Objective
    from fosc_mj.experiments.tune.study import PROTOCOL
    from fosc_mj.scenario.cases import TRAINING_SEED

    studies = [name for name in shipped_studies() if name.endswith("_testbed")]
    controllers = {provenance(name)["controller"] for name in studies}
    assert controllers == {"arc", "pid", "lqr", "adrc", "arc_paper", "diarc"}  # drc runs arc's gains
    for name in studies:
        p = provenance(name)
        assert p["trials"] == f"{PROTOCOL.trials} finished", name
        assert p["sampler"] == f"{PROTOCOL.sampler} (seed {PROTOCOL.seed})", name
        assert p["objective"] == Objective(PROTOCOL.objective).description, name
        assert p["training"] == f"{PROTOCOL.training} cases per scenario (seed {TRAINING_SEED})", name
        assert len(p["cases"].split(", ")) == 2 * (1 + PROTOCOL.training), name  # soft and hard each
        assert p["rerun"].endswith(f"--workers {PROTOCOL.workers} --seed {PROTOCOL.seed} --study {name} --from-start")


def test_every_controller_has_an_ideal_study_under_the_one_protocol():
    """The six exact-sensing scenarios, each with its training set, for every controller: the same
    counted budget as on `testbed`, read back from the fragment each study wrote."""
    from fosc_mj.experiments.tune.objective import Objective
    from fosc_mj.experiments.tune.study import PROTOCOL
    from fosc_mj.scenario.cases import TRAINING_SEED

    protocol = {provenance(n)["controller"]: provenance(n) for n in shipped_studies() if n.endswith("_ideal")}
    assert set(protocol) == {"arc", "pid", "lqr", "adrc", "arc_paper", "diarc"}
    for controller, p in protocol.items():
        assert p["trials"] == f"{PROTOCOL.trials} finished", controller
        assert p["sampler"] == f"{PROTOCOL.sampler} (seed {PROTOCOL.seed})", controller
        assert p["objective"] == Objective(PROTOCOL.objective).description, controller
        assert p["training"] == f"{PROTOCOL.training} cases per scenario (seed {TRAINING_SEED})", controller
        assert len(p["cases"].split(", ")) == 6 * 2 * (1 + PROTOCOL.training), controller


def test_every_shipped_study_has_its_start():
    """`--from-start` puts back where each shipped study started, so every `# rerun:` line can run."""
    from fosc_mj.scenario.tuned import STUDY_STARTS

    assert set(shipped_studies()) <= set(STUDY_STARTS)
