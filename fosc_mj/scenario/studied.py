"""The gains the shipped tuning studies found, read from the fragments `fosc-mj tune` wrote.

Each `studies/<controller>_<cases>.toml` is the best trial of one study, as `fosc-mj tune` wrote
it, with the study's provenance in its header comments (study, controller, cases, training set,
objective, sampler and seed, trials, best trial, best value, versions). Every study ran the one
tuning protocol (`fosc_mj.experiments.tune.study.PROTOCOL`, docs/tuning.md): the same budget,
objective and constraints, over its scenarios' nominal cases and their training cases:

- `ideal`: paper, sinusoid, multisine, filtered_step, p2p_slow, p2p_fast (exact sensing), soft and
  hard stiction; these gains are every ideal-sensing scenario's;
- `testbed`: the testbed scenario (encoders, Kalman estimate), soft and hard stiction;
- `wie_bernstein`: the Wie-Bernstein benchmark at k = 1, 0.5 and 2 (no friction).

A fragment's gains table replaces the fields it names in the gains the study started from (its
trial 0, `fosc_mj.scenario.tuned.STUDY_STARTS`).
"""

from __future__ import annotations

import dataclasses
import tomllib
from pathlib import Path
from typing import TypeVar

STUDIES_DIR = Path(__file__).with_name("studies")
PROVENANCE_KEYS = ("study", "controller", "cases", "objective", "sampler", "trials", "best trial", "best value")

G = TypeVar("G")


def fragment_path(study: str) -> Path:
    """The fragment the shipped study `study` wrote."""
    return STUDIES_DIR / f"{study}.toml"


def provenance(study: str) -> dict[str, str]:
    """The header comments of a shipped fragment (`# key: value`), key -> value."""
    out: dict[str, str] = {}
    for line in fragment_path(study).read_text().splitlines():
        if not line.startswith("# ") or ": " not in line:
            continue
        key, value = line[2:].split(": ", 1)
        out[key.strip()] = value.strip()
    return out


def studied(study: str, section: str, start: G) -> G:
    """`start` with the fields of table `[section]` of the shipped fragment `study` put in."""
    table = tomllib.loads(fragment_path(study).read_text())[section]
    names = {f.name for f in dataclasses.fields(start)}
    unknown = sorted(set(table) - names)
    if unknown:  # a fragment of another version of the gains: fail loudly at import, not later
        raise ValueError(f"{fragment_path(study)}: [{section}] has unknown fields {unknown}")
    return dataclasses.replace(start, **{k: tuple(v) if isinstance(v, list) else v for k, v in table.items()})


def shipped_studies() -> list[str]:
    """The names of the studies whose best trial the presets apply, sorted."""
    return sorted(p.stem for p in STUDIES_DIR.glob("*.toml"))

