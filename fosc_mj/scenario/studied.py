"""The gains the shipped tuning studies found, read from the fragments `fosc-mj tune` wrote.

Each `studies/<controller>_<cases>.toml` is the best trial of one study, as `fosc-mj tune` wrote
it, with the study's provenance in its header comments (study, controller, cases, objective,
sampler and seed, trials, best trial, best value, versions). Every controller had the same
budget: the same objective, constraints, trial count and seed, on these cases (docs/tuning.md):

- `ideal`: paper, sinusoid, multisine, filtered_step, p2p_slow, p2p_fast (exact sensing), soft and
  hard stiction; these gains are every ideal-sensing scenario's;
- `testbed`: the testbed scenario (encoders, Kalman estimate), soft and hard stiction;
- `paper`: the paper scenario alone, soft and hard stiction: DIARC's gains for every
  ideal-sensing scenario, as ARC's own (hand-set) gains were tuned on `paper` and run on all of
  them. Every controller's `ideal` study under the protocol (with training cases) is kept
  unapplied, beside the applied one of the same name: those sets are applied together.

A fragment's gains table replaces the fields it names in the hand-set gains the study started
from (its trial 0), so a fragment that holds the shipped values changes no number. Studies whose
best trial is not applied are kept in `studies/unapplied/`, each saying why (`# not applied:`).
"""

from __future__ import annotations

import dataclasses
import tomllib
from pathlib import Path
from typing import TypeVar

STUDIES_DIR = Path(__file__).with_name("studies")
UNAPPLIED_DIR = STUDIES_DIR / "unapplied"
PROVENANCE_KEYS = ("study", "controller", "cases", "objective", "sampler", "trials", "best trial", "best value")

G = TypeVar("G")


def fragment_path(study: str, *, applied: bool | None = None) -> Path:
    """The fragment of `study`: the applied one (`applied` True), the one kept unapplied (False),
    or (None) the applied one where there is one. A study may have both: the applied fragment of
    an earlier run beside a later run of the same study not applied yet."""
    shipped = STUDIES_DIR / f"{study}.toml"
    if applied or (applied is None and shipped.exists()):
        return shipped
    return UNAPPLIED_DIR / f"{study}.toml"


def provenance(study: str, *, applied: bool | None = None) -> dict[str, str]:
    """The header comments of a shipped fragment (`# key: value`), key -> value (`applied`: as
    `fragment_path`)."""
    out: dict[str, str] = {}
    for line in fragment_path(study, applied=applied).read_text().splitlines():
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


def unapplied_studies() -> list[str]:
    """The names of the studies run with the same budget whose best trial is not applied, sorted."""
    return sorted(p.stem for p in UNAPPLIED_DIR.glob("*.toml"))
