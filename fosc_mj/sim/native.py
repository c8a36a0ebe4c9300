"""The compiled control loop: `native_loop.c` plus the sympy-generated ARC kernel, built with the
system C compiler into a shared library that MuJoCo calls as `mjcb_control` (a ctypes function).

Why C and not numba: the generated expressions print directly as C99 (sympy's own printer), the
mujoco wheel ships the headers (`d->qpos`, `d->time` need no struct offsets), gcc is all it needs,
no dependency is added, and a cached library loads in milliseconds (numba alone takes ~0.5 s to
import). The callback never enters Python, so a closed-loop step costs about a bare `mj_step`.

The library is built once per (controller, kernel, source) and cached beside the Python kernels
(`arc_generated.cache_dir`). Where no compiler works, `build` raises `NativeUnavailable` and the
simulation falls back to the Python reference path (`Simulation(native=None)` does so silently;
`FOSC_MJ_NATIVE=0` forces Python). The Python path also serves what C does not: loop effects
(sensors, delays, disturbance forces) and any controller other than ARC/DRC, PID and LQR-I.
"""

from __future__ import annotations

import ctypes
import functools
import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import mujoco
import numpy as np

from fosc_mj.controllers import arc_derivation
from fosc_mj.controllers.arc import ArcController
from fosc_mj.controllers.arc_generated import cache_dir
from fosc_mj.controllers.linear import LqrController, PidController
from fosc_mj.errors import FoscError

KIND_ARC, KIND_PID, KIND_LQR = 0, 1, 2
STOP_NONE, STOP_STATE, STOP_CONTROL, STOP_QACC = 0, 1, 2, 3
MAX_CONSTS = 64
SOURCE = Path(__file__).with_name("native_loop.c")
CFLAGS = ("-O2", "-std=c99", "-fPIC", "-shared", "-ffp-contract=off", "-fno-fast-math")

_P = ctypes.POINTER(ctypes.c_double)


class NativeUnavailable(FoscError):
    """The compiled loop cannot be built here (no C compiler, or it failed)."""


class Context(ctypes.Structure):
    """`fosc_ctx` of native_loop.c, field for field."""

    _fields_ = [
        ("data", ctypes.c_void_p),
        ("rows", ctypes.c_int64),
        ("row", ctypes.c_int64),
        ("qpos", ctypes.c_int64 * 2),
        ("qvel", ctypes.c_int64 * 2),
        ("motor", ctypes.c_int64),
        ("nsig", ctypes.c_int64),
        ("kind", ctypes.c_int64),
        ("adapt", ctypes.c_int64),
        ("full_adaptation", ctypes.c_int64),
        ("nconsts", ctypes.c_int64),
        ("stop", ctypes.c_int64),
        ("timestep_s", ctypes.c_double),
        ("period_s", ctypes.c_double),
        ("limit_v", ctypes.c_double),
        ("state_limit", ctypes.c_double * 4),
        ("last_call_s", ctypes.c_double),
        ("stop_time_s", ctypes.c_double),
        ("stop_x", ctypes.c_double * 4),
        ("times_s", _P),
        ("ref", _P),
        ("t_out", _P),
        ("x_out", _P),
        ("ucmd_out", _P),
        ("u_out", _P),
        ("sig_out", _P),
        ("consts", ctypes.c_double * MAX_CONSTS),
        ("theta", ctypes.c_double * 6),
        ("lower", ctypes.c_double * 6),
        ("upper", ctypes.c_double * 6),
        ("xi", ctypes.c_double),
        ("integral", ctypes.c_double),
        ("aw_rate_per_s", ctypes.c_double),
        ("design_limit_v", ctypes.c_double),
        ("ff", ctypes.c_double * 7),
        ("gain", ctypes.c_double * 5),
    ]


def enabled() -> bool:
    """False when the user turned the compiled loop off (FOSC_MJ_NATIVE=0)."""
    return os.environ.get("FOSC_MJ_NATIVE", "1").strip().lower() not in ("0", "false", "no", "off")


def variant(controller: object) -> tuple[str, ...] | None:
    """Which library serves `controller`: ("arc", robust, compensation), ("linear",), or None."""
    if type(controller) is ArcController:
        return ("arc", controller.gains.robust, controller.gains.compensation)
    if type(controller) in (PidController, LqrController):
        return ("linear",)
    return None


def source(kind: tuple[str, ...]) -> str:
    """The C source of one library: the loop, and for ARC the index enums and generated kernel."""
    loop = SOURCE.read_text()
    if kind[0] != "arc":
        return loop
    _, robust, compensation = kind
    names = arc_derivation.arguments(robust)
    enums = "enum { " + ", ".join(f"A_{n} = {i}" for i, n in enumerate(names)) + f", A_COUNT = {len(names)} }};\n"
    outputs = arc_derivation.OUTPUTS
    enums += "enum { " + ", ".join(f"O_{n} = {i}" for i, n in enumerate(outputs)) + f", O_COUNT = {len(outputs)} }};\n"
    kernel = arc_derivation.generate_c_source(robust, compensation)
    return "#define FOSC_ARC 1\n" + loop.replace("/*KERNEL*/", enums + kernel, 1)


def _compiler() -> str:
    cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc") or shutil.which("clang")
    if not cc:
        raise NativeUnavailable("no C compiler found (set CC, or install gcc)")
    return cc


def _fingerprint(kind: tuple[str, ...], cc: str) -> str:
    """Changes with the loop, the derivation (hence the kernel), the compiler and MuJoCo's headers."""
    if not SOURCE.is_file():
        raise NativeUnavailable(f"the native loop's source {SOURCE} is missing from the installation")
    h = hashlib.sha256(SOURCE.read_bytes())
    h.update(repr((kind, cc, CFLAGS, mujoco.__version__)).encode())
    if kind[0] == "arc":
        h.update(arc_derivation.source_fingerprint().encode())
    return h.hexdigest()[:16]


@functools.cache
def build(kind: tuple[str, ...]) -> ctypes.CDLL:
    """The compiled library for `kind`, built on first use and cached on disk."""
    cc = _compiler()
    name = f"native_{'_'.join(kind)}_{_fingerprint(kind, cc)}.so"
    path = cache_dir() / name
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError:  # a read-only home: build for this process only
        path = Path(tempfile.mkdtemp(prefix="fosc-mj-native-")) / name
    if not path.is_file():
        include = Path(mujoco.__file__).parent / "include"
        if not (include / "mujoco" / "mujoco.h").is_file():
            raise NativeUnavailable(f"the mujoco package has no C headers at {include}")
        try:
            with tempfile.TemporaryDirectory(dir=path.parent) as tmp:
                src = Path(tmp) / "loop.c"
                src.write_text(source(kind))
                out = Path(tmp) / "loop.so"
                done = subprocess.run(
                    [cc, *CFLAGS, f"-I{include}", str(src), "-o", str(out), "-lm"],
                    capture_output=True,
                    text=True,
                    timeout=300,
                )
                if done.returncode != 0:
                    first = (done.stderr.strip().splitlines() or ["(no output)"])[0]
                    raise NativeUnavailable(f"{cc} failed to build the native loop: {first}")
                os.replace(out, path)  # atomic: a sweep's workers never load half a file
        except (OSError, subprocess.SubprocessError) as exc:
            raise NativeUnavailable(f"could not build the native loop: {exc}") from exc
    lib = ctypes.CDLL(str(path))
    lib.fosc_set_context.restype = ctypes.c_void_p
    lib.fosc_set_context.argtypes = [ctypes.c_void_p]
    lib.fosc_sample.restype = ctypes.c_double
    lib.fosc_sample.argtypes = [ctypes.POINTER(Context), _P, _P, _P]
    return lib


def configure(ctx: Context, controller: object, period_s: float) -> None:
    """Copy the controller's constants and state into the context (the C side starts from them)."""
    if isinstance(controller, ArcController):
        consts = controller._consts
        if len(consts) > MAX_CONSTS:
            raise NativeUnavailable(f"{len(consts)} kernel constants, the native loop holds {MAX_CONSTS}")
        ctx.kind, ctx.nsig = KIND_ARC, len(controller.signal_names)
        ctx.adapt = int(controller.adapt)
        ctx.full_adaptation = int(controller.gains.adaptation == "full")
        ctx.nconsts = len(consts)
        ctx.consts[: len(consts)] = consts
        ctx.theta[:] = controller.theta_hat
        ctx.lower[:] = controller.bounds.lower
        ctx.upper[:] = controller.bounds.upper
        ctx.xi = controller.xi
        ctx.aw_rate_per_s = controller.gains.anti_windup_rate_per_s
        ctx.design_limit_v = controller.model.voltage_limit_v
    else:
        m = controller.model
        ctx.kind = KIND_PID if isinstance(controller, PidController) else KIND_LQR
        ctx.nsig = len(controller.signal_names)
        ctx.ff[:] = (
            m.m1_kg,
            m.m2_kg,
            m.k_n_per_m,
            m.a1_n_per_v,
            m.a2_n_s_per_m,
            controller.b1_n_s_per_m,
            controller.b2_n_s_per_m,
        )
        if ctx.kind == KIND_PID:
            g = controller.gains
            ctx.gain[:3] = (g.kp_v_per_m, g.ki_v_per_m_s, g.kd_v_s_per_m)
        else:
            ctx.gain[:] = controller.gain
        ctx.integral = controller.integral
    ctx.period_s = period_s


def write_back(ctx: Context, controller: object) -> None:
    """Leave the Python controller in the state the C side advanced it to."""
    if isinstance(controller, ArcController):
        controller.theta_hat = list(ctx.theta)
        controller.xi = ctx.xi
    else:
        controller.integral = ctx.integral


class NativeSampler:
    """`controller.sample` through the compiled library (tests compare it with the Python one)."""

    def __init__(self, controller: object, period_s: float):
        kind = variant(controller)
        if kind is None:
            raise NativeUnavailable(f"no native version of {type(controller).__name__}")
        self.lib, self.controller, self.ctx = build(kind), controller, Context()
        configure(self.ctx, controller, period_s)
        self._sig = np.zeros(self.ctx.nsig)

    def sample(self, x, ref) -> tuple[float, tuple[float, ...]]:
        xs, rs = np.ascontiguousarray(x, dtype=float), np.ascontiguousarray(ref, dtype=float)
        u = self.lib.fosc_sample(ctypes.byref(self.ctx), pointer(xs), pointer(rs), pointer(self._sig))
        write_back(self.ctx, self.controller)
        return u, tuple(float(v) for v in self._sig)


def pointer(array: np.ndarray):
    """A C double* into a C-contiguous float64 array (the caller keeps the array alive)."""
    assert array.dtype == np.float64 and array.flags.c_contiguous
    return array.ctypes.data_as(_P)
