"""Building the compiled loop: the system C compiler, into a shared library kept in the verified
cache (`fosc_mj.cache`) under a fingerprint of everything its bits depend on."""

from __future__ import annotations

import ctypes
import functools
import hashlib
import os
import shlex
import shutil
import subprocess
import tempfile
from pathlib import Path

import mujoco

from fosc_mj import cache
from fosc_mj.controllers import arc_derivation
from fosc_mj.errors import FoscError
from fosc_mj.sim.native import codegen, formula_c, layout
from fosc_mj.sim.native.codegen import HAND_WRITTEN, SOURCE, source
from fosc_mj.sim.native.layout import Context

CFLAGS = ("-O2", "-std=c99", "-fPIC", "-shared", "-ffp-contract=off", "-fno-fast-math")
# what the fingerprint covers beside the generated text: the modules that generate it
_GENERATORS = (Path(codegen.__file__), Path(formula_c.__file__), Path(layout.__file__))

_P = ctypes.POINTER(ctypes.c_double)


class NativeUnavailable(FoscError):
    """The compiled loop cannot be built here (no C compiler, or it failed)."""


def _compiler() -> list[str]:
    """The C compiler command: $CC split like a shell word list (e.g. "ccache gcc"), else cc/gcc/clang."""
    env = os.environ.get("CC", "").strip()
    if env:
        try:
            words = shlex.split(env)
        except ValueError as exc:
            raise NativeUnavailable(f"CC={env!r} is not a valid command line ({exc})") from None
        return words
    cc = shutil.which("cc") or shutil.which("gcc") or shutil.which("clang")
    if not cc:
        raise NativeUnavailable("no C compiler found (set CC, or install gcc)")
    return [cc]


def _compile(kind: tuple[str, ...], cc: list[str]) -> bytes:
    """The shared library's bytes, compiled in a private temporary folder."""
    include = Path(mujoco.__file__).parent / "include"
    if not (include / "mujoco" / "mujoco.h").is_file():
        raise NativeUnavailable(f"the mujoco package has no C headers at {include}")
    try:
        with tempfile.TemporaryDirectory(prefix="fosc-mj-build-") as tmp:
            src = Path(tmp) / "loop.c"
            src.write_text(source(kind))
            out = Path(tmp) / "loop.so"
            done = subprocess.run(
                [*cc, *CFLAGS, f"-I{include}", str(src), "-o", str(out), "-lm"],
                capture_output=True,
                text=True,
                timeout=300,
            )
            if done.returncode != 0:
                first = (done.stderr.strip().splitlines() or ["(no output)"])[0]
                raise NativeUnavailable(f"{cc[0]} failed to build the native loop: {first}")
            return out.read_bytes()
    except (OSError, subprocess.SubprocessError) as exc:
        raise NativeUnavailable(f"could not build the native loop: {exc}") from None


def _fingerprint(kind: tuple[str, ...], cc: list[str]) -> str:
    """Changes with the loop, the derivation (hence the kernel), the compiler and MuJoCo's headers."""
    for path in (SOURCE, *HAND_WRITTEN):
        if not path.is_file():
            raise NativeUnavailable(f"the native loop's source {path} is missing from the installation")
    h = hashlib.sha256(SOURCE.read_bytes())
    h.update(codegen.generated(kind, "/*kernel*/").encode())  # all but the kernel, with the hand-written files
    for path in _GENERATORS:
        h.update(path.read_bytes())
    h.update(repr((kind, cc, CFLAGS, mujoco.__version__)).encode())
    if kind[0] == "arc":
        h.update(arc_derivation.source_fingerprint().encode())
    return h.hexdigest()[:16]


def installed_fingerprint() -> str:
    """One digest of what every compiled library of this installation depends on (the loop, the
    generators, the ARC derivation, the compiler command, MuJoCo's version), or why none builds
    here: two machines with the same value run the same C."""
    try:
        cc = _compiler()
        kinds = [("linear",), *(("arc", robust, "state") for robust in arc_derivation.ROBUST_FORMS)]
        return hashlib.sha256(" ".join(_fingerprint(kind, cc) for kind in kinds).encode()).hexdigest()[:16]
    except NativeUnavailable as exc:
        return f"none ({exc})"


@functools.cache
def build(kind: tuple[str, ...]) -> ctypes.CDLL:
    """The compiled library for `kind`, built on first use and kept in the verified cache."""
    cc = _compiler()
    name = f"native_{'_'.join(kind)}_{_fingerprint(kind, cc)}.so"
    try:
        lib = cache.load_library(cache.fetch_or_build(name, lambda: _compile(kind, cc)), name)
    except OSError:  # a verified entry that still cannot load (another machine's library): rebuild it
        payload = _compile(kind, cc)
        try:
            lib = cache.load_library(payload, name)
        except OSError as exc:
            raise NativeUnavailable(f"the native loop built by {cc[0]} does not load: {exc}") from None
        try:
            cache.store(name, payload)
        except OSError:
            pass  # this process has its library; the next one rebuilds
    lib.fosc_set_context.restype = ctypes.c_void_p
    lib.fosc_set_context.argtypes = [ctypes.c_void_p]
    lib.fosc_sample.restype = ctypes.c_double
    lib.fosc_sample.argtypes = [ctypes.POINTER(Context), _P, _P, _P]
    return lib


