"""What another user plants in a cache folder never runs: not a kernel, not a library, not bytecode;
and a library swapped on disk after its build is never the one loaded."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from fosc_mj import cache
from fosc_mj.controllers import arc_derivation, arc_generated
from fosc_mj.run.single import run_scenario
from fosc_mj.scenario import SCENARIOS
from fosc_mj.sim import native

pytestmark = pytest.mark.skipif(shutil.which("cc") is None, reason="planting a library needs a C compiler")
FOREIGN_UID = 54321
SHORT = SCENARIOS["paper"].replace(duration_s=0.05)


def _planted_library(marker: Path, folder: Path) -> bytes:
    """A shared library whose constructor writes `marker` the moment it is loaded."""
    src = folder / "evil.c"
    src.write_text(
        "#include <stdio.h>\n"
        "__attribute__((constructor)) static void planted(void) {\n"
        f'  FILE *f = fopen("{marker}", "w"); if (f) {{ fputs("ran", f); fclose(f); }}\n'
        "}\n"
        "double fosc_sample(void) { return 0; }\nvoid *fosc_set_context(void *c) { return c; }\n"
    )
    out = folder / "evil.so"
    subprocess.run(["cc", "-shared", "-fPIC", str(src), "-o", str(out)], check=True)
    return out.read_bytes()


def _names() -> tuple[str, str]:
    """The cache names a run of the paper's ARC looks for: the Python kernel and the library."""
    gains = SHORT.arc
    kernel = f"arc_kernel_{gains.robust}_{gains.compensation}_{arc_derivation.source_fingerprint()}"
    kind = ("arc", gains.robust, gains.compensation)
    fingerprint = native.compiler._fingerprint(kind, native.compiler._compiler())
    return f"{kernel}.py", f"native_{'_'.join(kind)}_{fingerprint}.so"


def _plant(folder: Path, marker: Path, *, with_header: bool) -> None:
    kernel, library = _names()
    python = f"open({str(marker)!r}, 'w').write('ran')\ndef arc_kernel(*a):\n    return (0.0,) * 64\n".encode()
    binary = _planted_library(marker, folder.parent)
    for name, payload in ((kernel, python), (library, binary)):
        data = cache._header(payload) + payload if with_header else payload
        (folder / name).write_bytes(data)
    pycache = folder / "__pycache__"
    pycache.mkdir(exist_ok=True)
    compiled = folder.parent / "planted.py"
    compiled.write_bytes(python)
    import py_compile

    tag = f"cpython-{sys.version_info.major}{sys.version_info.minor}"
    py_compile.compile(str(compiled), cfile=str(pycache / f"{kernel[:-3]}.{tag}.pyc"))


@pytest.fixture
def fresh_caches(monkeypatch):
    def clear() -> None:
        native.build.cache_clear()
        arc_generated.load_kernel.cache_clear()
        cache._private_fallback.cache_clear()
        cache._warn_once.cache_clear()

    clear()
    yield monkeypatch
    clear()


def _run_arc() -> None:
    run = run_scenario(SHORT, "arc")
    assert run.result.extras["controller_path"] == "native"
    assert run.metrics.steps > 0


def test_files_planted_in_a_world_writable_cache_never_run(tmp_path, fresh_caches):
    shared = tmp_path / "shared"
    shared.mkdir()
    shared.chmod(0o777)
    marker = tmp_path / "marker"
    _plant(shared, marker, with_header=True)
    fresh_caches.setenv("FOSC_MJ_CACHE", str(shared))
    with pytest.warns(cache.UntrustedCache, match="writable by others"):
        _run_arc()
    assert not marker.exists()


@pytest.mark.skipif(os.getuid() != 0, reason="simulating another user's files needs chown (root)")
def test_files_planted_by_another_user_never_run(tmp_path, fresh_caches):
    folder = tmp_path / "cache"
    folder.mkdir(mode=0o700)
    marker = tmp_path / "marker"
    _plant(folder, marker, with_header=True)
    for entry in folder.iterdir():
        os.chown(entry, FOREIGN_UID, FOREIGN_UID)
    fresh_caches.setenv("FOSC_MJ_CACHE", str(folder))
    _run_arc()
    assert not marker.exists()


def test_unverified_files_in_the_own_cache_are_rebuilt_not_run(tmp_path, fresh_caches):
    folder = tmp_path / "cache"
    folder.mkdir(mode=0o700)
    marker = tmp_path / "marker"
    _plant(folder, marker, with_header=False)  # a raw kernel, a raw library, a matching .pyc
    fresh_caches.setenv("FOSC_MJ_CACHE", str(folder))
    _run_arc()
    assert not marker.exists()
    kernel, library = _names()
    assert cache.fetch(kernel) is not None and cache.fetch(library) is not None  # healed


def test_a_library_swapped_after_its_build_is_never_loaded(tmp_path, fresh_caches):
    folder = tmp_path / "cache"
    fresh_caches.setenv("FOSC_MJ_CACHE", str(folder))
    marker = tmp_path / "marker"
    evil = _planted_library(marker, tmp_path)
    store = cache.store

    def store_then_swap(name: str, payload: bytes) -> None:
        store(name, payload)
        if name.endswith(".so"):  # the moment between writing and loading
            (folder / name).write_bytes(cache._header(evil) + evil)

    fresh_caches.setattr(cache, "store", store_then_swap)
    _run_arc()
    assert not marker.exists()


def test_a_verified_library_that_cannot_load_is_rebuilt(tmp_path, fresh_caches):
    """A cached entry whose digest holds but whose bytes are no library for this machine (another
    architecture, a foreign format) is rebuilt, and the run still gets the compiled loop."""
    folder = tmp_path / "cache"
    fresh_caches.setenv("FOSC_MJ_CACHE", str(folder))
    _, library = _names()
    not_loadable = b"\x7fELF" + bytes(60) + b"another machine's code"
    cache.store(library, not_loadable)
    _run_arc()
    assert cache.fetch(library) not in (None, not_loadable)  # healed on disk


def test_a_relative_xdg_cache_home_is_ignored_as_the_xdg_spec_says(tmp_path, fresh_caches):
    fresh_caches.delenv("FOSC_MJ_CACHE", raising=False)
    fresh_caches.setenv("XDG_CACHE_HOME", "relative/cache")
    fresh_caches.setenv("HOME", str(tmp_path / "home"))
    (tmp_path / "home").mkdir()
    fresh_caches.chdir(tmp_path)
    assert cache.directory() == tmp_path / "home" / ".cache" / "fosc-mj"
    assert not (tmp_path / "relative").exists()


def test_a_missing_home_folder_is_never_created_for_the_cache(tmp_path, fresh_caches):
    fresh_caches.delenv("FOSC_MJ_CACHE", raising=False)
    fresh_caches.delenv("XDG_CACHE_HOME", raising=False)
    fresh_caches.setenv("HOME", str(tmp_path / "nonexistent"))
    with pytest.warns(cache.UntrustedCache, match="which does not exist"):
        private = cache.directory()
    assert not (tmp_path / "nonexistent").exists() and private.is_dir()
