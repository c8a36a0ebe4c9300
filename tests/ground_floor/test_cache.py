"""The cache trusts only what this user wrote, whole: damaged entries are rebuilt, foreign or
loosely-permissioned folders and entries are never read, libraries load from verified bytes."""

from __future__ import annotations

import ctypes
import os
import shutil
import subprocess
import warnings
from pathlib import Path

import pytest

from fosc_mj import cache

FOREIGN_UID = 54321


@pytest.fixture
def cache_dir(tmp_path, monkeypatch) -> Path:
    folder = tmp_path / "cache"
    monkeypatch.setenv("FOSC_MJ_CACHE", str(folder))
    cache._private_fallback.cache_clear()
    cache._warn_once.cache_clear()
    return folder


def test_an_entry_round_trips_and_the_folder_is_private(cache_dir):
    cache.store("entry", b"payload bytes")
    assert cache.fetch("entry") == b"payload bytes"
    assert (cache_dir.stat().st_mode & 0o777) == 0o700
    assert [p.name for p in cache_dir.iterdir()] == ["entry"]  # no temporary file left behind


@pytest.mark.parametrize(
    "damage",
    [
        lambda data: data[: len(data) // 2],  # truncated: an interrupted write or a full disk
        lambda data: b"",  # empty
        lambda data: os.urandom(len(data)),  # garbage
        lambda data: data + b"tail",  # something appended
        lambda data: data[:-1] + bytes([data[-1] ^ 1]),  # one flipped bit
    ],
    ids=["truncated", "empty", "garbage", "appended", "bit-flip"],
)
def test_a_damaged_entry_reads_as_missing_and_is_rebuilt(cache_dir, damage):
    cache.store("entry", b"the real payload")
    path = cache_dir / "entry"
    path.write_bytes(damage(path.read_bytes()))
    assert cache.fetch("entry") is None
    built = []
    assert cache.fetch_or_build("entry", lambda: built.append(1) or b"the real payload") == b"the real payload"
    assert built == [1]
    assert cache.fetch("entry") == b"the real payload"  # healed on disk


def test_a_payload_without_a_header_is_not_trusted(cache_dir):
    cache_dir.mkdir(mode=0o700)
    (cache_dir / "entry").write_bytes(b"print('planted')\n")
    assert cache.fetch("entry") is None


@pytest.mark.skipif(os.getuid() != 0, reason="simulating another user's files needs chown (root)")
def test_a_foreign_folder_is_never_read_and_a_private_one_takes_its_place(cache_dir):
    cache_dir.mkdir(mode=0o700)
    cache.store("entry", b"planted")
    os.chown(cache_dir, FOREIGN_UID, FOREIGN_UID)
    with pytest.warns(cache.UntrustedCache, match="owned by uid 54321"):
        assert cache.fetch("entry") is None
    assert cache.directory() != cache_dir


@pytest.mark.skipif(os.getuid() != 0, reason="simulating another user's files needs chown (root)")
def test_a_foreign_entry_is_never_read(cache_dir):
    cache.store("entry", b"planted")
    os.chown(cache_dir / "entry", FOREIGN_UID, FOREIGN_UID)
    assert cache.fetch("entry") is None


def test_a_world_writable_folder_is_refused(cache_dir):
    cache_dir.mkdir()
    cache_dir.chmod(0o777)
    with pytest.warns(cache.UntrustedCache, match="writable by others"):
        folder = cache.directory()
    assert folder != cache_dir
    assert (folder.stat().st_mode & 0o777) == 0o700


def test_a_group_writable_entry_is_refused(cache_dir):
    cache.store("entry", b"payload")
    (cache_dir / "entry").chmod(0o664)
    assert cache.fetch("entry") is None


def test_symbolic_links_are_never_followed(cache_dir, tmp_path):
    real = tmp_path / "elsewhere"
    real.mkdir(mode=0o700)
    cache_dir.symlink_to(real)
    with pytest.warns(cache.UntrustedCache, match="symbolic link"):
        assert cache.directory() != cache_dir
    cache_dir.unlink()
    cache.store("target", b"payload")
    (cache_dir / "entry").symlink_to(cache_dir / "target")
    assert cache.fetch("entry") is None


def test_python_runs_from_the_verified_bytes_without_bytecode(cache_dir):
    cache.store("kernel.py", b"def f(x):\n    return 2 * x\n")
    namespace = cache.exec_python(cache.fetch("kernel.py"), "kernel")
    assert namespace["f"](21) == 42
    assert not any(p.name == "__pycache__" for p in cache_dir.rglob("*"))


@pytest.mark.skipif(shutil.which("cc") is None, reason="needs a C compiler")
def test_a_library_runs_from_the_verified_bytes_even_if_the_file_is_swapped(cache_dir, tmp_path):
    def compile_library(value: int) -> bytes:
        src = tmp_path / f"lib{value}.c"
        src.write_text(f"int answer(void) {{ return {value}; }}\n")
        out = tmp_path / f"lib{value}.so"
        subprocess.run(["cc", "-shared", "-fPIC", str(src), "-o", str(out)], check=True)
        return out.read_bytes()

    cache.store("lib.so", compile_library(42))
    verified = cache.fetch("lib.so")
    (cache_dir / "lib.so").write_bytes(compile_library(666))  # swapped after the check
    lib = cache.load_library(verified, "lib")
    lib.answer.restype = ctypes.c_int
    assert lib.answer() == 42


def test_an_unwritable_cache_still_returns_what_was_built(cache_dir, monkeypatch):
    def refuse(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(cache, "store", refuse)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert cache.fetch_or_build("entry", lambda: b"built") == b"built"


@pytest.mark.skipif(shutil.which("cc") is None, reason="needs a C compiler")
def test_two_libraries_loaded_one_after_the_other_stay_distinct(tmp_path):
    def library(value: int) -> ctypes.CDLL:
        src = tmp_path / f"v{value}.c"
        src.write_text(f"int value{value}(void) {{ return {value}; }}\n")
        out = tmp_path / f"v{value}.so"
        subprocess.run(["cc", "-shared", "-fPIC", str(src), "-o", str(out)], check=True)
        return cache.load_library(out.read_bytes(), f"v{value}")

    first, second = library(1), library(2)
    assert first.value1() == 1 and second.value2() == 2
