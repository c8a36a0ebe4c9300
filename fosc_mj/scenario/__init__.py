"""Scenarios: everything one run needs, as data.

- `definition`: the `Scenario` dataclass (validated on creation) and the reference types;
- `tuned`: the tuned gains and bounds the presets use;
- `presets`: the registered scenarios (`SCENARIOS`, `get_scenario`);
- `files`: scenario documents (dict, TOML, `--set`, a recording's JSON).

Controllers come from `fosc_mj.catalog.controllers` (re-exported here: `CONTROLLERS`,
`build_controller`), effects from `fosc_mj.plant.effects`.
"""

from fosc_mj.catalog.controllers import CONTROLLERS, build_controller
from fosc_mj.scenario.definition import REFERENCES, Scenario
from fosc_mj.scenario.files import (
    apply_settings,
    from_dict,
    from_recorded,
    load_toml,
    resolve,
    sections,
    to_dict,
    to_toml,
)
from fosc_mj.scenario.presets import SCENARIOS, WIE_BERNSTEIN, get_scenario
from fosc_mj.scenario.tuned import EXPERIMENT_BOUNDS, IDEAL_ARC, PAPER_ARC, PROJECT_ARC

__all__ = [
    "CONTROLLERS",
    "EXPERIMENT_BOUNDS",
    "IDEAL_ARC",
    "PAPER_ARC",
    "PROJECT_ARC",
    "REFERENCES",
    "SCENARIOS",
    "WIE_BERNSTEIN",
    "Scenario",
    "apply_settings",
    "build_controller",
    "from_dict",
    "from_recorded",
    "get_scenario",
    "load_toml",
    "resolve",
    "sections",
    "to_dict",
    "to_toml",
]
