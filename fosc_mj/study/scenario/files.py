"""Scenarios as documents: a plain dict (`to_dict` / `from_dict`), TOML files, `--set` overrides.

The tables of a document are the scenario's sections (`sections()`): plant, engine, theta_bounds,
the gains of every registered controller ([arc], [arc_paper], [pid], [lqr]), plus [reference] and
[effects.NAME]. Unknown or bad fields raise a one-line `ConfigError`.
"""

from __future__ import annotations

import dataclasses

from fosc_mj.controllers.arc import ThetaBounds
from fosc_mj.errors import ConfigError, unknown_name
from fosc_mj.plant.model import EngineOptions
from fosc_mj.plant.params import PlantParams
from fosc_mj.plant.sensing import Sensing
from fosc_mj.study import controller_registry
from fosc_mj.study.scenario.definition import REFERENCES, Scenario
from fosc_mj.study.scenario.presets import get_scenario


def to_dict(scenario: Scenario) -> dict:
    """A plain, JSON-able description of the scenario (the inverse of `from_dict`)."""
    data = dataclasses.asdict(scenario)
    data["reference"] = {"type": _reference_name(scenario.reference), **dataclasses.asdict(scenario.reference)}
    return data


def sections() -> dict[str, type]:
    """The scenario's tables (TOML sections, `--set` prefixes): the plant, the engine, the theta
    bounds and the gains field of every registered controller."""
    return {
        "plant": PlantParams,
        "engine": EngineOptions,
        "theta_bounds": ThetaBounds,
        "sensing": Sensing,
        **controller_registry.sections(),
    }


def from_dict(data: dict, base: Scenario | None = None) -> Scenario:
    """Rebuild a scenario from `to_dict` output, or from a partial document laid over `base`
    (default: the paper's experiment; a document may name one with `base = "NAME"`). Unknown or
    bad fields raise a one-line `ConfigError`."""
    data = dict(data)
    if "base" in data:
        base = get_scenario(str(data.pop("base")))
    base = base or Scenario()
    kwargs: dict = {}
    if "reference" in data:
        reference = dict(data.pop("reference"))
        kind = reference.pop("type", _reference_name(base.reference))
        if kind not in REFERENCES:
            raise unknown_name("reference type", str(kind), REFERENCES)
        start = base.reference if type(base.reference) is REFERENCES[kind] else REFERENCES[kind]()
        kwargs["reference"] = _build(start, reference, f"reference ({kind})")
    top_level = {f.name for f in dataclasses.fields(Scenario)}
    tables = sections()
    for key, value in data.items():
        if key in tables:
            if not isinstance(value, dict):
                raise ConfigError(f"{key} = {value!r} is invalid; allowed: a table of {tables[key].__name__} fields")
            kwargs[key] = _build(getattr(base, key), value, key)
        elif key in top_level and key != "reference":
            kwargs[key] = tuple(value) if isinstance(value, list) else value
        else:
            raise unknown_name("scenario field", key, sorted(top_level | {"base"}))
    return dataclasses.replace(base, **kwargs)


def _build(start, values: dict, section: str):
    names = {f.name for f in dataclasses.fields(start)}
    for key in values:
        if key not in names:
            raise unknown_name(f"field of [{section}]", key, names)
    converted = {k: tuple(v) if isinstance(v, list) else v for k, v in values.items()}
    try:
        return dataclasses.replace(start, **converted)
    except TypeError as exc:  # e.g. a list where a number belongs, caught by a comparison
        raise ConfigError(f"[{section}] has a value of the wrong type ({exc}); allowed: see `fosc-mj show`") from None


def _reference_name(reference: object) -> str:
    for name, cls in REFERENCES.items():
        if type(reference) is cls:
            return name
    raise unknown_name("reference type", type(reference).__name__, REFERENCES)


def load_toml(path: str) -> Scenario:
    """A scenario from a TOML file: any subset of `to_dict`'s fields, over `base` (default: paper)."""
    import tomllib
    from pathlib import Path

    file = Path(path)
    try:
        text = file.read_text()
    except OSError as exc:
        raise ConfigError(
            f"cannot read scenario file {path!r}: {exc.strerror}; allowed: a readable TOML file"
        ) from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"scenario file {path!r} is not valid TOML: {exc}") from None
    data.setdefault("name", file.stem)
    return from_dict(data)


def to_toml(scenario: Scenario) -> str:
    import tomli_w

    return tomli_w.dumps(to_dict(scenario))


def resolve(name_or_path: str) -> Scenario:
    """A registered scenario by name, or a TOML file by path."""
    if name_or_path.endswith(".toml"):
        return load_toml(name_or_path)
    return get_scenario(name_or_path)


def apply_settings(scenario: Scenario, settings: list[str]) -> Scenario:
    """`--set section.key=value` (or `key=value` for top-level fields); values are TOML literals,
    and a bare word is taken as a string."""
    import tomllib

    data = to_dict(scenario)
    for item in settings:
        if "=" not in item:
            raise ConfigError(f"--set {item!r} is invalid; allowed: section.key=value, e.g. arc.k1=25")
        dotted, raw = item.split("=", 1)
        try:
            value = tomllib.loads(f"v = {raw}")["v"]
        except tomllib.TOMLDecodeError:
            value = raw
        parts = dotted.strip().split(".")
        if len(parts) == 1:
            data[parts[0]] = value
        elif len(parts) == 2:
            section, key = parts
            if section not in data or not isinstance(data[section], dict):
                raise unknown_name("section", section, [*sections(), "reference"])
            data[section][key] = value
        else:
            raise ConfigError(f"--set {item!r} is invalid; allowed: section.key=value with one dot")
    return from_dict(data, base=scenario)
