"""What a run's numbers may depend on besides its inputs: the library versions, the BLAS that numpy
and scipy load and the kernels it picked for this CPU, and the CPU itself.

OpenBLAS (bundled with numpy and scipy as scipy-openblas, built DYNAMIC_ARCH) chooses its kernels
by CPU at load time, or by `OPENBLAS_CORETYPE` where that is set, and kernels round differently.
The project's gains are solved without BLAS (`controllers.portable_linalg`), so no shipped
number depends on it, but a user's own script may: every recording and metrics JSON says which
kernels were loaded (`versions()`), and the golden test stores the `fingerprint()` of the machine
that wrote its file, to know whether it may demand the same bits.
"""

from __future__ import annotations

import ctypes
import functools
import hashlib
import importlib.util
import os
import platform
import sys
from pathlib import Path

# the C functions scipy-openblas exports; numpy's build (64-bit integers) adds the suffix 64_
_OPENBLAS_SYMBOLS = {"": ("scipy_openblas_get_config", "scipy_openblas_get_corename")}
_OPENBLAS_SYMBOLS["64_"] = tuple(name + "64_" for name in _OPENBLAS_SYMBOLS[""])


def _bundled_openblas(package: str) -> Path | None:
    """The OpenBLAS library a wheel bundles (`numpy.libs/`, `scipy.libs/`), without importing the package."""
    spec = importlib.util.find_spec(package)
    if spec is None or not spec.submodule_search_locations:
        return None
    folder = Path(next(iter(spec.submodule_search_locations))).with_name(f"{package}.libs")
    found = sorted(folder.glob("libscipy_openblas*.so*")) if folder.is_dir() else []
    return found[0] if found else None


def blas(package: str, *, load: bool = False) -> str:
    """`OpenBLAS 0.3.31.188.0 (kernels: SkylakeX)` for the BLAS `package` (numpy or scipy) loads;
    `not loaded` where this process has not imported the package (unless `load`), `unknown` where
    it is not a bundled OpenBLAS (a system BLAS, MKL, Accelerate)."""
    if not load and package not in sys.modules:
        return "not loaded"
    return _openblas(package)


@functools.cache
def _openblas(package: str) -> str:
    path = _bundled_openblas(package)
    if path is None:
        return "unknown"
    try:
        library = ctypes.CDLL(str(path))  # the same handle where the package has loaded it already
    except OSError:
        return "unknown"
    for suffix, (config_name, core_name) in _OPENBLAS_SYMBOLS.items():
        config, core = getattr(library, config_name, None), getattr(library, core_name, None)
        if config is None or core is None:
            continue
        config.restype = core.restype = ctypes.c_char_p
        words = config().decode(errors="replace").split()
        version = " ".join(words[:2]) if words[:1] == ["OpenBLAS"] else "OpenBLAS"
        return f"{version} (kernels: {core().decode(errors='replace')}{', 64-bit integers' if suffix else ''})"
    return "unknown"


def _cpu_info() -> tuple[str, list[str]]:
    """The CPU's model name and feature flags (Linux's /proc/cpuinfo; elsewhere the platform's name)."""
    try:
        text = Path("/proc/cpuinfo").read_text(errors="replace")
    except OSError:
        return platform.processor() or platform.machine(), []
    model, flags = "", []
    for line in text.splitlines():
        key, _, value = line.partition(":")
        key = key.strip()
        if key in ("model name", "Model", "cpu model") and not model:
            model = value.strip()
        elif key in ("flags", "Features") and not flags:
            flags = sorted(value.split())
    return model or platform.machine(), flags


def _version(package: str) -> str:
    from importlib import metadata

    try:
        return metadata.version(package)
    except metadata.PackageNotFoundError:
        return "not installed"


def versions(*, load: bool = False) -> dict[str, str]:
    """The libraries a run's numbers pass through, with the BLAS kernels of this process (of
    scipy's only where it is imported, or with `load`)."""
    return {
        "fosc_mj": _version("fosc-mj"),
        "mujoco": _version("mujoco"),
        "rerun_sdk": _version("rerun-sdk"),
        "numpy": _version("numpy"),
        "scipy": _version("scipy"),
        "python": platform.python_version(),
        "blas_numpy": blas("numpy", load=load),
        "blas_scipy": blas("scipy", load=load),
    }


def fingerprint() -> dict[str, str]:
    """What makes two machines give the same bits: the CPU (model, a digest of its flags), the BLAS
    kernels, the libraries, the C library and the OpenBLAS/numpy settings of the environment."""
    model, flags = _cpu_info()
    libc = " ".join(platform.libc_ver()).strip()
    settings = {k: os.environ[k] for k in ("OPENBLAS_CORETYPE", "NPY_DISABLE_CPU_FEATURES") if k in os.environ}
    return {
        "cpu": model,
        "cpu_flags_sha256": hashlib.sha256(" ".join(flags).encode()).hexdigest()[:16],
        "architecture": platform.machine(),
        "libc": libc or "unknown",
        "environment": ", ".join(f"{k}={v}" for k, v in sorted(settings.items())) or "none",
        **versions(load=True),
    }
