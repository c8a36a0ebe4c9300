"""The compiled control loop: `loop.c` plus the sympy-generated ARC kernel, built with the
system C compiler into a shared library that MuJoCo calls as `mjcb_control` (a ctypes function).

Why C and not numba: the generated expressions print directly as C99 (sympy's own printer), the
mujoco wheel ships the headers (`d->qpos`, `d->time` need no struct offsets), gcc is all it needs,
no dependency is added, and a cached library loads in milliseconds (numba alone takes ~0.5 s to
import). The callback never enters Python, so a closed-loop step costs about a bare `mj_step`.

Only the loop (clock, RK4 stages, zero-order hold, saturation, buffers) is hand-written C; the
context struct, the codes, the formulas around the kernel and their binding to the context are
generated here at build time (see docs/architecture-generated.md).

The library is built once per (controller, kernel, source) in a private temporary folder and kept
in the verified cache (`fosc_mj.cache`): it is loaded from the bytes whose digest was checked, so
a damaged entry is rebuilt and a planted or swapped file is never run. Where no compiler works,
`build` raises `NativeUnavailable` and the simulation falls back to the Python reference path
(`Simulation(native=None)` does so silently; `FOSC_MJ_NATIVE=0` forces Python). The Python path
also serves what C does not: a measurement or actuation stage without a compiled form (`native`;
every built-in one has it), plant forces other than the disturbance effect's, and any controller
other than ARC/DRC, PID and LQR-I. The measurement stage (`Scenario.sensing`: sensors, noise,
delay, estimators), the encoder, sensor_noise and delay effects and the disturbance force run in C
from the same formulas (the noise effect's standard normals drawn ahead by its own generator).
"""

from fosc_mj.sim.native.bind import (
    ACTUATION_KINDS,
    MEASUREMENT_KINDS,
    RESULT_BUFFERS,
    NativeSampler,
    bind_result,
    configure,
    configure_force,
    configure_loop,
    configure_sensing,
    enabled,
    loop_blocker,
    pointer,
    variant,
    write_back,
)
from fosc_mj.sim.native.codegen import DIARC_CART_CONSTANTS, SOURCE, source
from fosc_mj.sim.native.compiler import CFLAGS, NativeUnavailable, build, installed_fingerprint
from fosc_mj.sim.native.layout import Context

__all__ = [
    "ACTUATION_KINDS",
    "CFLAGS",
    "DIARC_CART_CONSTANTS",
    "MEASUREMENT_KINDS",
    "RESULT_BUFFERS",
    "SOURCE",
    "Context",
    "NativeSampler",
    "NativeUnavailable",
    "bind_result",
    "build",
    "configure",
    "configure_force",
    "configure_loop",
    "configure_sensing",
    "enabled",
    "installed_fingerprint",
    "loop_blocker",
    "pointer",
    "source",
    "variant",
    "write_back",
]
