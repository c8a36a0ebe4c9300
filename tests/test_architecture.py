"""The house: rooms along the flow, none of them most of the code, and the import rules that keep
them pointing down (importlinter.ini, checked by `make lint`) cover every module."""

from __future__ import annotations

import configparser
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
MAX_ROOM_SHARE = 0.25  # no room holds more than a quarter of the package's lines
# packages of several modules inside fosc_mj, each with a layers contract of its own
PACKAGES_WITH_ROOMS = (
    "scenario",
    "experiments",
    "experiments/stress",
    "experiments/tune",
    "experiments/report",
    "teaching",
    "sim/native",
)


def _lines(path: Path) -> int:
    return sum(1 for _ in path.open(encoding="utf-8"))


def rooms() -> dict[str, int]:
    """Lines of Python and C per room: each folder of fosc_mj/, controllers/, viz/, and the
    ground-floor modules of fosc_mj/ together."""
    out: dict[str, int] = {}
    roots = ("fosc_mj", "controllers", "viz")
    files = [p for root in roots for p in (REPO / root).rglob("*") if p.suffix in (".py", ".c", ".h")]
    for path in files:
        parts = path.relative_to(REPO).parts
        room = parts[0] if parts[0] != "fosc_mj" else ("fosc_mj/" + parts[1] if len(parts) > 2 else "fosc_mj/*.py")
        out[room] = out.get(room, 0) + _lines(path)
    return out


def test_no_room_holds_more_than_a_quarter_of_the_lines():
    lines = rooms()
    total = sum(lines.values())
    assert total > 10_000 and len(lines) >= 10  # the count is of the real tree
    crowded = {room: f"{n / total:.0%}" for room, n in lines.items() if n > MAX_ROOM_SHARE * total}
    assert not crowded, crowded


def _contracts() -> dict[str, dict[str, str]]:
    config = configparser.ConfigParser()
    config.read(REPO / "importlinter.ini")
    return {name: dict(config[name]) for name in config.sections() if name.startswith("importlinter:contract:")}


def _layer_names(contract: dict[str, str]) -> set[str]:
    return {name.strip() for line in contract["layers"].splitlines() for name in line.split("|") if name.strip()}


def test_the_layers_name_every_room_of_the_package():
    """The top contract is exhaustive (import-linter refuses an unlisted module); these are its
    layers, and every room of the source tree is one of them."""
    top = _contracts()["importlinter:contract:layers"]
    assert top["containers"].strip() == "fosc_mj" and top.get("exhaustive") == "true"
    layered = _layer_names(top)
    children = {p.name for p in (REPO / "fosc_mj").iterdir() if (p / "__init__.py").is_file()}
    children |= {p.stem for p in (REPO / "fosc_mj").glob("*.py") if p.stem != "__init__"}
    children |= {"controllers", "viz", "models"}  # mapped under fosc_mj by the wheel
    assert children == layered


def test_every_package_with_rooms_of_its_own_has_a_layers_contract():
    """A package of several modules inside fosc_mj keeps its own inside pointing down."""
    layered = {c["containers"].strip(): c for c in _contracts().values() if c["type"] == "layers"}
    for package in PACKAGES_WITH_ROOMS:
        contract = layered.get("fosc_mj." + package.replace("/", "."))
        assert contract is not None, package
        modules = {p.stem for p in (REPO / "fosc_mj" / package).glob("*.py") if p.stem != "__init__"}
        modules |= {p.name for p in (REPO / "fosc_mj" / package).iterdir() if (p / "__init__.py").is_file()}
        assert contract.get("exhaustive") == "true" and _layer_names(contract) == modules, package


# test folders that are no room of fosc_mj: the top-level environment module and the ground floor,
# and the repo's own benchmark and research scripts
TEST_FOLDERS_BESIDE_ROOMS = {"env", "ground_floor", "benchmarks", "research"}


def test_the_test_folders_follow_the_rooms():
    rooms = {p.name for p in (REPO / "fosc_mj").iterdir() if (p / "__init__.py").is_file()} | {"controllers", "viz"}
    folders = {p.name for p in (REPO / "tests").iterdir() if p.is_dir() and any(p.glob("test_*.py"))}
    assert folders - rooms <= TEST_FOLDERS_BESIDE_ROOMS, folders - rooms - TEST_FOLDERS_BESIDE_ROOMS
    untested = rooms - folders - {"models"}
    assert not untested, f"rooms without a test folder: {sorted(untested)}"
