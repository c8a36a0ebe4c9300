"""A wheel built from the repo installs into a fresh venv and works from outside the checkout."""

from __future__ import annotations

import subprocess
import sys
import sysconfig
import venv
import zipfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("wheel")
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w", str(out), str(REPO)],
        check=True,
        capture_output=True,
    )
    (path,) = out.glob("fosc_mj-*.whl")
    return path


@pytest.mark.slow
def test_wheel_maps_controllers_and_viz_under_the_package(wheel):
    names = zipfile.ZipFile(wheel).namelist()
    top_level = {n.split("/")[0] for n in names}
    assert "controllers" not in top_level and "viz" not in top_level
    assert "fosc_mj/controllers/__init__.py" in names
    assert "fosc_mj/viz/__init__.py" in names
    assert "fosc_mj/models/floating_oscillator.xml" in names
    assert "fosc_mj/sim/native/loop.c" in names  # the compiled loop's source, built on first use
    assert not top_level & {"benchmarks", "research", "tests"}  # what the repo runs, not what users import
    # every package of the source tree is in the wheel (setuptools lists them by hand)
    for init in [*REPO.glob("fosc_mj/**/__init__.py"), *REPO.glob("controllers/**/__init__.py")]:
        relative = init.relative_to(REPO).as_posix()
        shipped = relative if relative.startswith("fosc_mj/") else f"fosc_mj/{relative}"
        assert shipped in names, f"{relative} is not in the wheel: list its package in pyproject.toml"
    for init in REPO.glob("viz/**/__init__.py"):
        assert f"fosc_mj/{init.relative_to(REPO).as_posix()}" in names
    assert "fosc_mj/scenario/studies/pid_ideal.toml" in names  # the shipped studies' gains


@pytest.mark.slow
def test_wheel_installs_into_a_fresh_venv_and_loads_the_model(wheel, tmp_path):
    env_dir = tmp_path / "venv"
    venv.EnvBuilder(with_pip=False).create(env_dir)
    python = env_dir / "bin" / "python"
    site = Path(
        subprocess.run(
            [str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
            check=True,
            capture_output=True,
            text=True,
        ).stdout.strip()
    )
    # The fresh venv gets fosc-mj from the wheel alone; its dependencies (mujoco, numpy, ...) are taken
    # from this interpreter's site-packages, which a plain path entry adds without its .pth files (so
    # the editable install of the checkout is not visible).
    with zipfile.ZipFile(wheel) as zf:
        zf.extractall(site)
    (site / "deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    probe = (
        "import fosc_mj, fosc_mj.controllers, fosc_mj.viz, importlib.util;"
        "from fosc_mj import load, Plant;"
        "m = load(); print(fosc_mj.__file__); print(m.nu, m.nq);"
        "print(importlib.util.find_spec('controllers'), importlib.util.find_spec('viz'));"
        "from fosc_mj.run.single import run_scenario; from fosc_mj.scenario import Scenario;"
        "print(run_scenario(Scenario(duration_s=0.1), 'lqr').result.extras['controller_path'])"
    )
    result = subprocess.run([str(python), "-c", probe], cwd=tmp_path, capture_output=True, text=True, check=True)
    module_file, counts, specs, path = result.stdout.strip().splitlines()
    assert module_file.startswith(str(site))
    assert counts == "1 2"
    assert specs == "None None"
    assert path == "native"  # the installed package builds its compiled loop from the shipped source
