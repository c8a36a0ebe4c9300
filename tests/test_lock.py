"""The environment holds exactly the versions uv.lock pins: `make install` reproduces it anywhere."""

from __future__ import annotations

import re
import tomllib
from importlib import metadata
from pathlib import Path

import pytest

LOCK = Path(__file__).resolve().parents[1] / "uv.lock"


def _normal(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


@pytest.fixture(scope="module")
def locked() -> dict[str, set[str]]:
    versions: dict[str, set[str]] = {}
    for package in tomllib.loads(LOCK.read_text())["package"]:
        if "version" in package:
            versions.setdefault(_normal(package["name"]), set()).add(package["version"])
    return versions


def test_every_installed_distribution_is_the_locked_version(locked):
    installed = {_normal(d.metadata["Name"]): d.version for d in metadata.distributions()}
    installed.pop("fosc-mj")
    off = {name: version for name, version in installed.items() if version not in locked.get(name, set())}
    assert not off, f"installed but not as locked (run `make install`, or `make lock` after a range change): {off}"


def test_the_lock_covers_the_declared_dependencies(locked):
    project = tomllib.loads((LOCK.parent / "pyproject.toml").read_text())["project"]
    declared = [*project["dependencies"], *(d for group in project["optional-dependencies"].values() for d in group)]
    names = {_normal(re.split(r"[<>=!~\[; ]", requirement, maxsplit=1)[0]) for requirement in declared}
    assert names <= set(locked), f"declared but not locked (run `make lock`): {sorted(names - set(locked))}"
