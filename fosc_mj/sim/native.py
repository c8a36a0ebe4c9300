"""The compiled control loop: `native_loop.c` plus the sympy-generated ARC kernel, built with the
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
import numpy as np

from fosc_mj import cache
from fosc_mj.controllers import arc_derivation
from fosc_mj.controllers.arc import ArcController, signal_sources
from fosc_mj.controllers.diarc import KERNEL_SIGNALS as DIARC_KERNEL_SIGNALS
from fosc_mj.controllers.diarc import DiarcController
from fosc_mj.controllers.feedforward import CONSTANT_NAMES
from fosc_mj.controllers.linear import LqrController, PidController
from fosc_mj.errors import FoscError
from fosc_mj.sim import formula_c, native_layout
from fosc_mj.sim.native_layout import (
    DIARC_CART_CONSTS,
    KALMAN_STATES,
    MAX_ACTUATION_DELAY,
    MAX_CONSTS,
    MAX_DELAY,
    MAX_LOOP_STAGES,
    Context,
    Estimator,
    Kind,
    LoopStage,
)

SOURCE = Path(__file__).with_name("native_loop.c")
CFLAGS = ("-O2", "-std=c99", "-fPIC", "-shared", "-ffp-contract=off", "-fno-fast-math")
# what the fingerprint covers beside the generated text: the modules that generate it
_GENERATORS = (Path(__file__), Path(formula_c.__file__), Path(native_layout.__file__))

_P = ctypes.POINTER(ctypes.c_double)


class NativeUnavailable(FoscError):
    """The compiled loop cannot be built here (no C compiler, or it failed)."""


# Formula parameters that come from the context, by name: (field, index or None). `configure`
# fills the fields from the controller through the same table, so the two sides cannot disagree.
_ARC_CONTEXT = {
    "xi": ("xi", None),
    "period_s": ("period_s", None),
    "limit_v": ("design_limit_v", None),
    "aw_rate_per_s": ("aw_rate_per_s", None),
    "full": ("full_adaptation", None),
    "adapt": ("adapt", None),
    **{f"lo{i + 1}": ("lower", i) for i in range(6)},
    **{f"hi{i + 1}": ("upper", i) for i in range(6)},
}
# DIARC: diarc_cart's constants per cart (IndirectEstimator.cart_arguments), in est_const's order
DIARC_CART_CONSTANTS = (
    "mass", "width", "fa", "fb", "tau", "forget", "trace_max", "gate", "hold_s",
    "lo1", "lo2", "lo3", "hi1", "hi2", "hi3", "rmax1", "rmax2", "rmax3",
)  # fmt: skip
assert len(DIARC_CART_CONSTANTS) == DIARC_CART_CONSTS
_DIARC_CONTEXT = {
    "xi": ("xi", None),
    "period_s": ("period_s", None),
    "limit_v": ("design_limit_v", None),
    "aw_rate_per_s": ("aw_rate_per_s", None),
    "full": ("full_adaptation", None),
    **{n: ("dc_const", i) for i, n in enumerate(("gdc1", "gdc2", "dcmax1", "dcmax2", "dcrate1", "dcrate2", "hold_s"))},
    "dc1": ("dc", 0),
    "dc2": ("dc", 1),
    "moving1_s": ("est_moving", 0),
    "moving2_s": ("est_moving", 1),
}
_DIARC_RESULTS = {"xi_next": ("xi", None), "dc_next1": ("dc", 0), "dc_next2": ("dc", 1), "u_held": ("u_held", None)}
_LINEAR_CONTEXT = {
    **{name: ("ff", i) for i, name in enumerate(CONSTANT_NAMES)},
    **{name: ("gain", i) for i, name in enumerate(("kp", "ki", "kd"))},
    **{f"K{i + 1}": ("gain", i) for i in range(5)},
    "integral": ("integral", None),
    "period_s": ("period_s", None),
    "limit_v": ("design_limit_v", None),
    "anti_windup": ("anti_windup", None),
}
_ARC_RESULTS = {"xi_next": ("xi", None), **{f"th_next{i + 1}": ("theta", i) for i in range(6)}}
_LINEAR_RESULTS = {"integral_next": ("integral", None)}
_LINEAR_FORMULAS = {Kind.PID: ("pid_sample", PidController), Kind.LQR: ("lqr_sample", LqrController)}


def _field(where: tuple[str, int | None]) -> str:
    name, index = where
    return f"c->{name}" if index is None else f"c->{name}[{index}]"


def _linear_sample_c(formulas: dict[str, formula_c.Formula]) -> str:
    """`linear_sample`: the PID or LQR-I formula, bound to the context, the state and the reference."""

    def bind(name: str) -> str:
        if name in _LINEAR_CONTEXT:
            return _field(_LINEAR_CONTEXT[name])
        if name[0] in "rx" and name[1:].isdigit():  # r0..r4: y_d and derivatives; x1..x4
            return f"{name[0]}[{int(name[1:]) - (name[0] == 'x')}]"
        raise KeyError(f"no binding for the formula parameter {name!r}")

    lines = ["static double linear_sample(fosc_ctx *c, const double *x, const double *r, double *sig) {"]
    for kind, (name, controller) in _LINEAR_FORMULAS.items():
        f = formulas[name]
        lines += [f"  if (c->kind == KIND_{kind.name}) {{", f"    double s[{name}__COUNT];"]
        lines.append(f"    {formula_c.call(f, bind, 's')};")
        lines += [f"    sig[{j}] = s[{name}__{sig}];" for j, sig in enumerate(controller.signal_names)]
        lines += [f"    {_field(_LINEAR_RESULTS[n])} = s[{name}__{n}];" for n in f.outputs if n in _LINEAR_RESULTS]
        lines += [f"    return s[{name}__u];", "  }"]
    lines += ["  return NAN;", "}"]
    return "\n".join(lines) + "\n"


def _arc_sample_c(robust: str, formulas: dict[str, formula_c.Formula]) -> str:
    """`arc_sample`: the kernel's arguments, the kernel, then `formulas.arc_step` bound by name (a
    kernel output, else a kernel argument, else the context), the signals and the state updates."""
    names = arc_derivation.arguments(robust)
    varying = arc_derivation.STATE + arc_derivation.THETA + arc_derivation.REFERENCE
    x4 = formulas["arc_kernel_x4"]
    lines = [
        "static double arc_sample(fosc_ctx *c, const double *x_in, const double *r, double *sig) {",
        "  double a[A_COUNT], o[O_COUNT], s[arc_step__COUNT];",
    ]
    for i, name in enumerate(names):
        if name == "x4":
            value = formula_c.call(x4, {"x4": "x_in[3]", "xi": "c->xi"}.__getitem__)
        elif name in arc_derivation.STATE:
            value = f"x_in[{arc_derivation.STATE.index(name)}]"
        elif name in arc_derivation.THETA:
            value = f"c->theta[{arc_derivation.THETA.index(name)}]"
        elif name in arc_derivation.REFERENCE:
            value = f"r[{arc_derivation.REFERENCE.index(name)}]"
        else:
            value = f"c->consts[{i - len(varying)}]"
        lines.append(f"  a[A_{name}] = {value};")
    lines.append("  arc_kernel(a, o);")

    def bind(name: str) -> str:
        if name in arc_derivation.OUTPUTS:
            return f"o[O_{name}]"
        if name in names:
            return f"a[A_{name}]"
        return _field(_ARC_CONTEXT[name])

    step = formulas["arc_step"]
    lines.append(f"  {formula_c.call(step, bind, 's')};")
    sources = {"kernel": "o[O_{}]", "step": "s[arc_step__{}]", "theta": "a[A_{}]"}  # theta: before the update
    lines += [f"  sig[{j}] = {sources[kind].format(n)};" for j, (kind, n) in enumerate(signal_sources())]
    lines += [f"  {_field(_ARC_RESULTS[n])} = s[arc_step__{n}];" for n in step.outputs if n in _ARC_RESULTS]
    lines += ["  return s[arc_step__u_out];", "}", ""]
    lines.append("void fosc_kernel(const double *a, double *o) { arc_kernel(a, o); }")
    return "\n".join(lines) + "\n"


def _diarc_sample_c(robust: str, formulas: dict[str, formula_c.Formula]) -> str:
    """`diarc_sample`: the estimator (`diarc_known` now and at the last sample, `diarc_cart` per
    cart, bound to the context by name), then the kernel at theta_hat with d_c added to Delta_n
    (`offset`), then `formulas.diarc_step` bound like `arc_step`, the signals and the state updates;
    the order of `DiarcController.sample`."""
    names = arc_derivation.arguments(robust)
    varying = arc_derivation.STATE + arc_derivation.THETA + arc_derivation.REFERENCE
    known, cart, step = formulas["diarc_known"], formulas["diarc_cart"], formulas["diarc_step"]
    lines = [
        "static double diarc_sample(fosc_ctx *c, const double *x_in, const double *r, double *sig) {",
        "  double a[A_COUNT], o[O_COUNT], s[diarc_step__COUNT];",
        "  double kn[diarc_known__COUNT], kl[diarc_known__COUNT], e[2][diarc_cart__COUNT];",
    ]
    for out, x in (("kn", "x_in"), ("kl", "c->est_last_x")):
        bind = {"k": "c->est_model[0]", "a1": "c->est_model[1]", "a2": "c->est_model[2]", "u_held": "c->u_held"}
        bind.update(x1=f"{x}[0]", x3=f"{x}[2]", x4=f"{x}[3]")
        lines.append(f"  {formula_c.call(known, bind.__getitem__, out)};")
    states = ("w1v", "w2v", "w1s", "w2s", "w1k", "w2k")
    covariance = ("p11", "p12", "p13", "p22", "p23", "p33")
    for j in range(2):
        bind = {n: f"c->est_const[{DIARC_CART_CONSTS * j + i}]" for i, n in enumerate(DIARC_CART_CONSTANTS)}
        bind.update({n: f"c->est_filter[{6 * j + i}]" for i, n in enumerate(states)})
        bind.update({n: f"c->est_p[{6 * j + i}]" for i, n in enumerate(covariance)})
        bind.update({f"th{i + 1}": f"c->theta[{3 * j + i}]" for i in range(3)})
        bind.update(known=f"kn[diarc_known__known{j + 1}]", known_last=f"kl[diarc_known__known{j + 1}]")
        bind.update(v=f"x_in[{1 + 2 * j}]", v_last=f"c->est_last_x[{1 + 2 * j}]", order="c->est_order")
        bind.update(first="c->est_first", moving_s=f"c->est_moving[{j}]", period_s="c->period_s")
        lines.append(f"  {formula_c.call(cart, bind.__getitem__, f'e[{j}]')};")
    for j in range(2):
        outputs = cart.outputs
        lines += [f"  c->est_filter[{6 * j + i}] = e[{j}][diarc_cart__{outputs[i]}];" for i in range(6)]
        lines += [f"  c->est_p[{6 * j + i}] = e[{j}][diarc_cart__{outputs[6 + i]}];" for i in range(6)]
        lines += [f"  c->theta[{3 * j + i}] = e[{j}][diarc_cart__{outputs[12 + i]}];" for i in range(3)]
        lines.append(f"  c->est_moving[{j}] = e[{j}][diarc_cart__{outputs[15]}];")
    lines += ["  for (int i = 0; i < 4; i++) c->est_last_x[i] = x_in[i];", "  c->est_first = 0;"]
    x4, offset = formulas["arc_kernel_x4"], formulas["offset"]
    for i, name in enumerate(names):
        if name == "x4":
            value = formula_c.call(x4, {"x4": "x_in[3]", "xi": "c->xi"}.__getitem__)
        elif name in arc_derivation.STATE:
            value = f"x_in[{arc_derivation.STATE.index(name)}]"
        elif name in ("th3", "th6"):  # Delta_n plus d_c
            j = 0 if name == "th3" else 1
            bind = {"value": f"c->theta[{3 * j + 2}]", "extra": f"c->dc[{j}]"}
            value = formula_c.call(offset, bind.__getitem__)
        elif name in arc_derivation.THETA:
            value = f"c->theta[{arc_derivation.THETA.index(name)}]"
        elif name in arc_derivation.REFERENCE:
            value = f"r[{arc_derivation.REFERENCE.index(name)}]"
        else:
            value = f"c->consts[{i - len(varying)}]"
        lines.append(f"  a[A_{name}] = {value};")
    lines.append("  arc_kernel(a, o);")

    def bind(name: str) -> str:
        if name in arc_derivation.OUTPUTS:
            return f"o[O_{name}]"
        if name in names:
            return f"a[A_{name}]"
        return _field(_DIARC_CONTEXT[name])

    lines.append(f"  {formula_c.call(step, bind, 's')};")
    signals = [f"o[O_{n}]" for n in DIARC_KERNEL_SIGNALS] + ["s[diarc_step__v4]"]
    signals += [f"c->theta[{i}]" for i in range(6)] + ["c->dc[0]", "c->dc[1]"]  # d_c before its update
    signals += [f"e[{j}][diarc_cart__err]" for j in range(2)]
    lines += [f"  sig[{j}] = {v};" for j, v in enumerate(signals)]
    lines += [f"  {_field(_DIARC_RESULTS[n])} = s[diarc_step__{n}];" for n in step.outputs if n in _DIARC_RESULTS]
    lines += ["  return s[diarc_step__u_out];", "}"]
    return "\n".join(lines) + "\n"


# The sensor noise: a twin of fosc_mj.plant.sensing.Gaussian (integer arithmetic the formula printer
# does not print), held to it draw for draw by tests/test_sensing.py.
_GAUSSIAN_C = """
static double sensing_uniform(fosc_ctx *c) {
  uint64_t z = (c->rng_state += 0x9E3779B97F4A7C15ULL);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  z ^= z >> 31;
  return ((double)(z >> 11) + 0.5) * (1.0 / 9007199254740992.0);
}

static double sensing_gaussian(fosc_ctx *c) {
  if (c->rng_has_spare) {
    c->rng_has_spare = 0;
    return c->rng_spare;
  }
  const double u1 = sensing_uniform(c), u2 = sensing_uniform(c);
  const double radius = sqrt(-2.0 * log(u1));
  const double angle = (2.0 * 3.141592653589793) * u2;
  c->rng_spare = radius * sin(angle);
  c->rng_has_spare = 1;
  return radius * cos(angle);
}
"""


def _sensing_c(formulas: dict[str, formula_c.Formula]) -> str:
    """`sensing_sample` (sensors, then the estimator: SensingStage.measure) and `sensing_after` (the
    applied voltage to the estimator, the buffers), the formulas bound to the context by name."""
    n = KALMAN_STATES
    lines = [f"#define SENSING_MAX_DELAY {MAX_DELAY}", _GAUSSIAN_C]
    lines += [
        "static double sensing_one(fosc_ctx *c, int cart, double y) {",
        "  double q = "
        + formula_c.call(formulas["quantise"], {"y": "y", "resolution": "c->resolution_m[cart]"}.__getitem__)
        + ";",
        "  if (c->noise_std_m[cart] > 0.0) q = "
        + formula_c.call(
            formulas["noisy"], {"value": "q", "std": "c->noise_std_m[cart]", "draw": "sensing_gaussian(c)"}.__getitem__
        )
        + ";",
        "  const int64_t d = c->delay_periods[cart];",
        "  if (d == 0) return q;",
        "  double *buf = c->delay_buffer + SENSING_MAX_DELAY * cart;",
        "  if (c->sense_first)",
        "    for (int64_t i = 0; i < d; i++) buf[i] = q;",
        "  const int64_t h = c->delay_head[cart];",
        "  const double out = buf[h];",
        "  buf[h] = q;",
        "  c->delay_head[cart] = (h + 1) % d;",
        "  return out;",
        "}",
        "",
        "static void sensing_sample(fosc_ctx *c, const double *x, double *out) {",
        "  const double q[2] = {sensing_one(c, 0, x[0]), sensing_one(c, 1, x[2])};",
        "  c->measured_m[0] = q[0];",
        "  c->measured_m[1] = q[1];",
        "  const int64_t first = c->sense_first;",
        "  c->sense_first = 0;",
        "  if (c->estimator == ESTIMATOR_KALMAN) {",
        "    double *kx = c->kf_x;",
        "    if (first) {",
        f"      for (int i = 0; i < {n}; i++) kx[i] = 0.0;",
        "      kx[0] = q[0];",
        "      kx[2] = q[1];",
        "      out[0] = q[0], out[1] = 0.0, out[2] = q[1], out[3] = 0.0;",
        "      return;",
        "    }",
    ]
    friction = formulas["sign_friction"]
    for cart, v in ((0, 1), (1, 3)):
        bind = {"coulomb": f"c->kf_coulomb[{cart}]", "v": f"kx[{v}]", "width": "c->kf_width", "on": "c->kf_sign"}
        lines.append(f"    const double f{cart + 1} = {formula_c.call(friction, bind.__getitem__)};")
    lines.append(f"    double pred[{n}];")
    row = formulas["kalman_row"]
    for i in range(n):
        bind = {f"a{j + 1}": f"c->kf_a[{n * i + j}]" for j in range(n)}
        bind.update({f"x{j + 1}": f"kx[{j}]" for j in range(n)})
        bind.update(b=f"c->kf_b[{i}]", u="c->kf_u", f1="f1", f2="f2")
        bind.update(c1=f"c->kf_f[{2 * i}]", c2=f"c->kf_f[{2 * i + 1}]")
        lines.append(f"    pred[{i}] = {formula_c.call(row, bind.__getitem__)};")
    lines += ["    const double r1 = q[0] - pred[0];", "    const double r2 = q[1] - pred[2];"]
    correct = formulas["kalman_correct"]
    for i in range(n):
        bind = {"p": f"pred[{i}]", "l1": f"c->kf_l[{2 * i}]", "r1": "r1", "l2": f"c->kf_l[{2 * i + 1}]", "r2": "r2"}
        lines.append(f"    kx[{i}] = {formula_c.call(correct, bind.__getitem__)};")
    lines += ["    for (int i = 0; i < 4; i++) out[i] = kx[i];", "    return;", "  }"]
    diff, lowpass = formulas["backward_difference"], formulas["lowpass4"]
    lines += ["  if (c->estimator == ESTIMATOR_DIFFERENCE) {", "    for (int i = 0; i < 2; i++) {"]
    lines.append(
        "      const double raw = "
        + formula_c.call(
            diff, {"q": "q[i]", "last": "c->last_m[i]", "period_s": "c->period_s", "first": "first"}.__getitem__
        )
        + ";"
    )
    lines.append("      c->last_m[i] = q[i];")
    lines.append("      double *z = c->lp_z + 4 * i;")
    bind = {f"b{j}": f"c->lp_b[{j}]" for j in range(5)}
    bind.update({f"a{j + 1}": f"c->lp_a[{j}]" for j in range(4)})
    bind.update({f"z{j + 1}": f"z[{j}]" for j in range(4)})
    bind["x"] = "raw"
    lines += ["      double s[lowpass4__COUNT];", f"      {formula_c.call(lowpass, bind.__getitem__, 's')};"]
    lines += [f"      z[{j}] = s[lowpass4__n{j + 1}];" for j in range(4)]
    lines += ["      out[2 * i] = q[i];", "      out[2 * i + 1] = s[lowpass4__y];", "    }", "    return;", "  }"]
    lines += ["  out[0] = q[0], out[1] = x[1], out[2] = q[1], out[3] = x[3];", "}", ""]
    lines += [
        "static void sensing_after(fosc_ctx *c, int64_t row, double applied) {",
        "  c->kf_u = applied;",
        "  for (int i = 0; i < 2; i++) c->ymeas_out[2 * row + i] = c->measured_m[i];",
        "}",
    ]
    return "\n".join(lines) + "\n"


def _loop_c(formulas: dict[str, formula_c.Formula]) -> str:
    """`loop_measure` (LoopEffects.measure: the measurement effects in registry order) and
    `loop_actuate` (LoopEffects.actuate: the delay effect's FIFO), the formulas bound by name."""

    def call(name: str, **bind: str) -> str:
        return formula_c.call(formulas[name], bind.__getitem__)

    quantise = {i: call("quantise", y=f"s[{i}]", resolution="p[0]") for i in (0, 2)}
    lines = [
        "static void loop_measure(fosc_ctx *c, int64_t row, const double *x, double *s) {",
        "  for (int i = 0; i < 4; i++) s[i] = x[i];",
        "  const int64_t first = c->loop_first;",
        "  c->loop_first = 0;",
        "  for (int64_t k = 0; k < c->loop_stages; k++) {",
        "    const double *p = c->loop_param + 2 * k;",
        "    if (c->loop_kind[k] == LOOPSTAGE_ENCODER) {",
        "      double *last = c->loop_last + 2 * k;",
        f"      const double q1 = {quantise[0]};",
        f"      const double q2 = {quantise[2]};",
        "      if (first) last[0] = q1, last[1] = q2;",
        f"      s[1] = {call('backward_difference', q='q1', last='last[0]', period_s='p[1]', first='first')};",
        f"      s[3] = {call('backward_difference', q='q2', last='last[1]', period_s='p[1]', first='first')};",
        "      s[0] = q1, s[2] = q2;",
        "      last[0] = q1, last[1] = q2;",
        "    } else if (c->loop_kind[k] == LOOPSTAGE_NOISE) {",
        "      const double *e = c->loop_draws + 4 * row;",
        f"      s[0] = {call('noisy', value='s[0]', std='p[0]', draw='e[0]')};",
        f"      s[2] = {call('noisy', value='s[2]', std='p[0]', draw='e[1]')};",
        f"      s[1] = {call('noisy', value='s[1]', std='p[1]', draw='e[2]')};",
        f"      s[3] = {call('noisy', value='s[3]', std='p[1]', draw='e[3]')};",
        "    }",
        "  }",
        "}",
        "",
        "static double loop_actuate(fosc_ctx *c, double u) {",
        "  const int64_t h = c->act_head;",
        "  const double out = c->act_buffer[h];",
        "  c->act_buffer[h] = u;",
        "  c->act_head = (h + 1) % c->act_delay;",
        "  return out;",
        "}",
    ]
    return "\n".join(lines) + "\n"


MEASUREMENT_KINDS = {"encoder": LoopStage.ENCODER, "noise": LoopStage.NOISE}  # what loop_measure runs
ACTUATION_KINDS = ("delay",)  # what loop_actuate runs


def loop_blocker(loop) -> str:
    """Why the compiled loop cannot run `loop`'s measurement and actuation effects ("" if it can):
    every stage declares a compiled form (`native`) of a kind the loop knows, at most one draws
    from the run's generator (its draws are taken ahead), and one actuation stage at most."""
    stages = (*loop.measurements, *loop.actuations)
    missing = sorted({type(s).__name__ for s in stages if getattr(s, "native", None) is None})
    if missing:
        return f"loop stages without a compiled form run in Python ({', '.join(missing)})"
    kinds = [s.native[0] for s in loop.measurements]
    unknown = [k for k in kinds if k not in MEASUREMENT_KINDS]
    unknown += [s.native[0] for s in loop.actuations if s.native[0] not in ACTUATION_KINDS]
    if unknown:
        return f"loop stages of kinds the compiled loop does not know run in Python ({', '.join(unknown)})"
    if len(loop.measurements) > MAX_LOOP_STAGES or len(loop.actuations) > 1 or kinds.count("noise") > 1:
        return "more loop stages than the compiled loop holds run in Python"
    return ""


def configure_loop(ctx: Context, loop, samples: int) -> np.ndarray | None:
    """Copy `loop`'s (just reset) measurement and actuation effects into the context. Returns the
    noise draws the context points at (the caller keeps them alive for the run), or None."""
    draws = None
    ctx.loop_stages, ctx.loop_first = len(loop.measurements), 1
    for k, stage in enumerate(loop.measurements):
        kind, params = stage.native
        ctx.loop_kind[k] = int(MEASUREMENT_KINDS[kind])
        ctx.loop_param[2 * k : 2 * k + 2] = params
        ctx.loop_last[2 * k : 2 * k + 2] = (0.0, 0.0)
        if kind == "noise":
            draws = np.ascontiguousarray(stage.draws(samples), dtype=float)
            ctx.loop_draws = pointer(draws)
    ctx.act_delay, ctx.act_head = 0, 0
    for stage in loop.actuations:
        (periods,) = stage.native[1]
        if not 1 <= periods <= MAX_ACTUATION_DELAY:
            raise FoscError(f"a delay of {periods} periods: the compiled loop holds 1 to {MAX_ACTUATION_DELAY}")
        ctx.act_delay = periods
        ctx.act_buffer[:MAX_ACTUATION_DELAY] = [0.0] * MAX_ACTUATION_DELAY
    return draws


def _force_c(formulas: dict[str, formula_c.Formula]) -> str:
    """`plant_force`: Plant.apply_disturbances with the disturbance effect's force, at every callback
    (LoopEffects.forces sums from 0.0; the applied force is -Delta_n plus that sum)."""
    names = ("amplitude", "frequency", "start", "begin", "end")
    bind = {"t": "d->time", **{n: f"c->force_args[{i}]" for i, n in enumerate(names)}}
    return (
        "\n".join(
            [
                "static void plant_force(fosc_ctx *c, mjData *d) {",
                f"  const double f = 0.0 + {formula_c.call(formulas['disturbance_force'], bind.__getitem__)};",
                "  d->qfrc_applied[c->qvel[0]] = c->force_base[0] + (c->force_cart == 1 ? f : 0.0);",
                "  d->qfrc_applied[c->qvel[1]] = c->force_base[1] + (c->force_cart == 2 ? f : 0.0);",
                "}",
            ]
        )
        + "\n"
    )


def configure_force(ctx: Context, native_args: tuple, disturbance_n: tuple[float, float]) -> None:
    """The disturbance effect's force (`LoopEffects.forces().native`) and the plant's Delta_n."""
    cart, *args = native_args
    ctx.force_on, ctx.force_cart = 1, int(cart)
    ctx.force_args[:] = args
    ctx.force_base[:] = (-disturbance_n[0], -disturbance_n[1])


def configure_sensing(ctx: Context, stage) -> None:
    """Copy a `fosc_mj.sim.sensing.SensingStage` (just reset) into the context: the C side runs the
    same sensors and estimator from the same constants and seed."""
    from fosc_mj.plant.sensing import Gaussian

    ctx.sense, ctx.sense_first = 1, 1
    ctx.resolution_m[:] = stage.resolution_m
    ctx.noise_std_m[:] = stage.noise_std_m
    ctx.delay_periods[:] = stage.delays
    ctx.delay_head[:] = (0, 0)
    ctx.rng_state, ctx.rng_has_spare, ctx.rng_spare = Gaussian(stage.seed).state, 0, 0.0
    if stage.kalman is not None:
        k = stage.kalman
        ctx.estimator = int(Estimator.KALMAN)
        ctx.kf_a[:] = [v for row in k.ad for v in row]
        ctx.kf_b[:] = k.bd
        ctx.kf_f[:] = [v for row in k.fd for v in row]
        ctx.kf_l[:] = [v for row in k.gain for v in row]
        ctx.kf_x[:] = [0.0] * KALMAN_STATES
        ctx.kf_u = 0.0
        ctx.kf_coulomb[:] = k.design.coulomb_n
        ctx.kf_width, ctx.kf_sign = k.design.sign_width_m_per_s, k.sign
    elif stage.filters is not None:
        f = stage.filters[0]
        ctx.estimator = int(Estimator.DIFFERENCE)
        ctx.lp_b[:], ctx.lp_a[:] = f.b4, f.a4
        ctx.lp_z[:] = [0.0] * 8
        ctx.last_m[:] = (0.0, 0.0)
    else:
        ctx.estimator = int(Estimator.IDEAL)


def _generated(kind: tuple[str, ...], kernel: str) -> str:
    """The generated part of one library; `kernel` stands in for the sympy kernel's C."""
    formulas = formula_c.parse()
    parts = [native_layout.c_declarations(), formula_c.c_source(), formula_c.c_exports()]
    parts += [_sensing_c(formulas), _loop_c(formulas), _force_c(formulas)]
    if kind[0] == "arc":
        enums = "".join(
            "enum { " + ", ".join(f"{p}_{n} = {i}" for i, n in enumerate(names)) + f", {p}_COUNT = {len(names)} }};\n"
            for p, names in (("A", arc_derivation.arguments(kind[1])), ("O", arc_derivation.OUTPUTS))
        )
        parts += ["#define FOSC_ARC 1\n", enums, kernel, _arc_sample_c(kind[1], formulas)]
        parts.append(_diarc_sample_c(kind[1], formulas))
    parts.append(_linear_sample_c(formulas))
    return "\n".join(parts)


def enabled() -> bool:
    """False when the user turned the compiled loop off (FOSC_MJ_NATIVE=0)."""
    return os.environ.get("FOSC_MJ_NATIVE", "1").strip().lower() not in ("0", "false", "no", "off")


def variant(controller: object) -> tuple[str, ...] | None:
    """Which library serves `controller`: ("arc", robust, compensation), ("linear",), or None."""
    if type(controller) is ArcController:
        return ("arc", controller.gains.robust, controller.gains.compensation)
    if type(controller) is DiarcController:  # the ARC library serves DIARC too (`diarc_sample`)
        return ("arc", controller.arc.robust, controller.arc.compensation)
    if type(controller) in (PidController, LqrController):
        return ("linear",)
    return None


def source(kind: tuple[str, ...]) -> str:
    """The C source of one library: the hand-written loop with the generated code put in."""
    kernel = arc_derivation.generate_c_source(kind[1], kind[2]) if kind[0] == "arc" else ""
    return SOURCE.read_text().replace("/*GENERATED*/", _generated(kind, kernel), 1)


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
    if not SOURCE.is_file():
        raise NativeUnavailable(f"the native loop's source {SOURCE} is missing from the installation")
    h = hashlib.sha256(SOURCE.read_bytes())
    h.update(_generated(kind, "/*kernel*/").encode())  # all but the kernel, which needs sympy
    for path in _GENERATORS:
        h.update(path.read_bytes())
    h.update(repr((kind, cc, CFLAGS, mujoco.__version__)).encode())
    if kind[0] == "arc":
        h.update(arc_derivation.source_fingerprint().encode())
    return h.hexdigest()[:16]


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


def _set(ctx: Context, where: tuple[str, int | None], value: float) -> None:
    name, index = where
    if index is None:
        setattr(ctx, name, value)
    else:
        getattr(ctx, name)[index] = value


def configure(ctx: Context, controller: object, period_s: float) -> None:
    """Copy the controller's constants and state into the context (the C side starts from them),
    through the tables the generated C reads them by."""
    ctx.nsig = len(controller.signal_names)
    if isinstance(controller, DiarcController):
        _configure_diarc(ctx, controller, period_s)
        return
    if isinstance(controller, ArcController):
        consts = controller._consts
        if len(consts) > MAX_CONSTS:
            raise NativeUnavailable(f"{len(consts)} kernel constants, the native loop holds {MAX_CONSTS}")
        ctx.kind = int(Kind.ARC)
        ctx.nconsts = len(consts)
        ctx.consts[: len(consts)] = consts
        ctx.theta[:] = controller.theta_hat
        values = {**controller.step_constants(), "xi": controller.xi, "period_s": period_s}
        table = _ARC_CONTEXT
    else:
        values = dict(zip(CONSTANT_NAMES, controller._ff.constants, strict=True))
        if isinstance(controller, PidController):
            ctx.kind = int(Kind.PID)
            g = controller.gains
            values.update(kp=g.kp_v_per_m, ki=g.ki_v_per_m_s, kd=g.kd_v_s_per_m, anti_windup=int(g.anti_windup))
        else:
            ctx.kind = int(Kind.LQR)
            values.update((f"K{i + 1}", v) for i, v in enumerate(controller.gain))
            values.update(anti_windup=int(controller.weights.anti_windup))
        limit = controller.model.voltage_limit_v
        values.update(integral=controller.integral, period_s=period_s, limit_v=limit)
        table = _LINEAR_CONTEXT
    for name, value in values.items():
        _set(ctx, table[name], value)


def _configure_diarc(ctx: Context, controller: DiarcController, period_s: float) -> None:
    law, est, m = controller.law, controller.estimator, controller.model
    consts = law._consts
    if len(consts) > MAX_CONSTS:
        raise NativeUnavailable(f"{len(consts)} kernel constants, the native loop holds {MAX_CONSTS}")
    ctx.kind, ctx.nconsts = int(Kind.DIARC), len(consts)
    ctx.consts[: len(consts)] = consts
    ctx.theta[:] = est.theta_hat
    ctx.est_filter[:] = [v for cart in est.filters for v in cart]
    ctx.est_p[:] = [v for cart in est.covariance for v in cart]
    ctx.est_moving[:] = est.moving_s
    ctx.est_last_x[:] = est.last_x
    ctx.est_first, ctx.est_order = est.first, est.gains.filter_order
    for j in range(2):
        values = est.cart_arguments(j, period_s)
        ctx.est_const[DIARC_CART_CONSTS * j : DIARC_CART_CONSTS * (j + 1)] = [values[n] for n in DIARC_CART_CONSTANTS]
    ctx.est_model[:] = (m.k_n_per_m, m.a1_n_per_v, m.a2_n_s_per_m)
    values = {**controller.step_constants, "xi": controller.xi, "period_s": period_s}
    values.update(dc1=controller.dc[0], dc2=controller.dc[1], moving1_s=est.moving_s[0], moving2_s=est.moving_s[1])
    for name, value in values.items():
        _set(ctx, _DIARC_CONTEXT[name], value)
    ctx.u_held = controller.u_held


def write_back(ctx: Context, controller: object) -> None:
    """Leave the Python controller in the state the C side advanced it to."""
    if isinstance(controller, DiarcController):
        est = controller.estimator
        est.theta_hat[:] = list(ctx.theta)
        est.filters = [list(ctx.est_filter[6 * j : 6 * j + 6]) for j in range(2)]
        est.covariance = [list(ctx.est_p[6 * j : 6 * j + 6]) for j in range(2)]
        est.moving_s, est.last_x, est.first = list(ctx.est_moving), tuple(ctx.est_last_x), int(ctx.est_first)
        controller.xi, controller.dc, controller.u_held = ctx.xi, list(ctx.dc), ctx.u_held
        return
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
