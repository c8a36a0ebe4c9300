"""Symbolic derivation of the ARC backstepping design (Section III), compiled to Python source.

The virtual controls alpha2 (eq. 9, 11), alpha3 (eq. 17, 18) and the control u (eq. 24, 26) are
built as sympy expressions; every partial derivative that eqs. (16) and (23) need is taken by
`sympy.diff` (never typed by hand, never `simplify`d), and the whole set is flattened with common
subexpression elimination into one straight-line Python function. Generating it takes seconds, so
`arc_generated.load_kernel` caches the source on first use; a run never pays for sympy.

Weights: V4 = z1^2/2 + z2^2/2 + w3 z3^2/2 + w4 z4^2/2. The paper uses w3 = w4 = 1, which adds
quantities of different units and makes the cross-term cancellations huge on this plant
((k/m1) z2 = 125 z2 enters alpha3); weights rescale them. Cancelling the cross terms then gives
alpha3a = alpha2c_dot - k/(m1 w3) z2, ua = ... - (m2/a1)(w3/w4) z3 and tau = z2 phi2 + w4 z4 phi4;
the rigorous robust terms carry w3, w4 so that conditions i still bound V4_dot. Theorem 1 keeps
lambda_V = 2 min(k1..k4) for the weighted V4.

Robust terms (conditions i and ii of each step):
- "linear": alpha2s2 = -(m1/k) ks2 z2, alpha3s2 = -ks3 z3, us2 = -(m2/a1) ks4 z4. Condition ii
  holds everywhere; condition i holds wherever |z_i| >= h_i / ks_i (outside a ball whose radius
  shrinks as ks grows). This is what runs at 1 ms on the plant: it adds no high gain near zero.
- "tanh": alpha2s2 = -(m1/k) h2 tanh(kappa h2 z2 / eps2), alpha3s2 = -h3 tanh(kappa h3 w3 z3 / eps3),
  us2 = -(m2/a1) h4 tanh(kappa h4 w4 z4 / eps4), kappa = 0.2785, with constant h_i (m/s^2, m/s,
  m/s^2). Condition ii holds everywhere and condition i wherever the uncertainty of the step is
  below h_i (h |y| - h y tanh(kappa h y / eps) <= eps). Unlike the linear and rigorous forms
  these terms are bounded: a stuck cart cannot drive a virtual control beyond what the physics
  needs, which is what keeps ARC out of the saturation limit cycle under hard stiction.
- "rigorous": -h_i^2 z_i / (4 eps_i) with h_i computed from Omega_theta (theta_M = theta_max -
  theta_min) and the bounds delta_i of Assumption 1, so that both conditions hold everywhere
  (z (-h^2 z / (4 eps)) + h |z| <= eps). Smooth upper bounds of h^2 are used where the term is
  differentiated later ((a + b)^2 <= 2 a^2 + 2 b^2, Cauchy-Schwarz). theta_hat_dot is bounded by
  |Gamma_i tau_i| componentwise (the projection only zeroes components); in step 2 this needs no
  z4 because alpha2 depends on theta_hat_1..3 only and phi4 is zero there.
"""

from __future__ import annotations

import hashlib
from pathlib import Path
from types import SimpleNamespace

ROBUST_FORMS = ("linear", "tanh", "rigorous")
COMPENSATIONS = ("state", "desired")
KAPPA = 0.2785  # |y| - y tanh(y / e) <= KAPPA e for all y (Polycarpou & Ioannou)

STATE = ("x1", "x2", "x3", "x4")
THETA = ("th1", "th2", "th3", "th4", "th5", "th6")
REFERENCE = ("r0", "r1", "r2", "r3", "r4")  # y_d and its derivatives 1..4
MODEL = ("m1", "m2", "k", "a1", "a2")
GAINS = ("k1", "k2", "k3", "k4", "w3", "w4", "c_phi2", "c_phi4", "g1", "g2", "g3", "g4", "g5", "g6", "v_s")
ROBUST = {
    "linear": ("ks2", "ks3", "ks4"),
    "tanh": ("eps2", "eps3", "eps4", "h2", "h3", "h4"),
    "rigorous": ("eps2", "eps3", "eps4", "thM1", "thM2", "thM3", "thM4", "thM5", "thM6", "delta1", "delta2"),
}

OUTPUTS = (
    "z1", "z2", "z3", "z4",
    "alpha1", "alpha2a", "alpha2s", "alpha2", "alpha3a", "alpha3s", "alpha3",
    "ua", "us", "u",
    "phi2_1", "phi2_2", "phi2_3", "phi4_4", "phi4_5", "phi4_6",
    "da2_dx1", "da2_dx2", "da2_dt",
    "da2_dth1", "da2_dth2", "da2_dth3", "da2_dth4", "da2_dth5", "da2_dth6",
    "da3_dx1", "da3_dx2", "da3_dx3", "da3_dt",
    "da3_dth1", "da3_dth2", "da3_dth3", "da3_dth4", "da3_dth5", "da3_dth6",
)  # fmt: skip

# The kernel's outputs by name: out[OUT.u] is u (the C kernel's twin is the O_u enum, generated too).
OUT = SimpleNamespace(**{name: i for i, name in enumerate(OUTPUTS)})


def arguments(robust: str) -> tuple[str, ...]:
    """The generated kernel's positional arguments, in order."""
    return STATE + THETA + REFERENCE + MODEL + GAINS + ROBUST[robust]


def source_fingerprint() -> str:
    """Changes whenever this derivation changes, so a stale cache is never used. Reads sympy's
    version from its installed metadata: importing sympy costs 0.2 s of every cold run."""
    from importlib.metadata import version

    text = Path(__file__).read_bytes() + version("sympy").encode()
    return hashlib.sha256(text).hexdigest()[:16]


def derive(robust: str, compensation: str = "state"):
    """The ARC expressions for one robust form: returns (symbols by name, {output: expression}).

    compensation = "state" is the paper: regressors and model compensation use the measured
    velocities x2, x4. "desired" evaluates them on desired velocities instead (v1 = y_d' for cart 1,
    v2 = y_d' + m1 y_d^(3) / k for cart 2, from the flatness of the frictionless model), in the
    spirit of Yao's desired-compensation ARC: S_f no longer switches when a stuck cart breaks away,
    so no virtual control jumps by Ff/k there; phi(x) - phi(x_d) is left to the robust terms.
    """
    import sympy as sp

    if robust not in ROBUST_FORMS:
        raise ValueError(f"robust form {robust!r} unknown; valid: {', '.join(ROBUST_FORMS)}")
    if compensation not in COMPENSATIONS:
        raise ValueError(f"compensation {compensation!r} unknown; valid: {', '.join(COMPENSATIONS)}")
    s = {name: sp.Symbol(name, real=True) for name in arguments(robust)}
    x1, x2, x3, x4 = (s[n] for n in STATE)
    th = [s[n] for n in THETA]
    r = [s[n] for n in REFERENCE]
    m1, m2, k, a1, a2 = (s[n] for n in MODEL)
    k1, k2, k3, k4, w3, w4, c_phi2, c_phi4 = (s[n] for n in GAINS[:8])
    gamma = [s[n] for n in GAINS[8:14]]
    v_s = s["v_s"]

    def Sf(v):  # smooth sign of eq. (4): tanh with width v_s (m/s)
        return sp.tanh(v / v_s)

    def d_dt(expr):  # time enters only through the reference: d/dt = sum_j d/dr_j * r_{j+1}
        return sum(sp.diff(expr, r[j]) * r[j + 1] for j in range(4))

    # Velocities in the regressors: measured (the paper) or desired (desired compensation).
    if compensation == "state":
        v1, v2 = x2, x4
    else:
        v1, v2 = r[1], r[1] + m1 * r[3] / k

    # Step 1, eqs. (7)-(11).
    z1 = x1 - r[0]
    alpha1 = r[1] - k1 * z1
    z2 = x2 - alpha1
    alpha1_dot = r[2] - k1 * (x2 - r[1])  # exact: z1_dot = x2 - y_d_dot
    phi2 = [-v1 / m1, -Sf(v1) / m1, -1 / m1]
    k2s1 = k2 + c_phi2 * sum((gamma[i] * phi2[i]) ** 2 for i in range(3))  # eq. (11): squared norm
    alpha2a = x1 + (v1 * th[0] + Sf(v1) * th[1] + th[2]) / k + m1 / k * alpha1_dot - m1 / k * z1
    alpha2s1 = -m1 / k * k2s1 * z2
    theta_m = [s[f"thM{i}"] for i in range(1, 7)] if robust == "rigorous" else None
    if robust == "linear":
        alpha2s2 = -m1 / k * s["ks2"] * z2
    elif robust == "tanh":
        alpha2s2 = -m1 / k * s["h2"] * sp.tanh(KAPPA * s["h2"] * z2 / s["eps2"])
    else:
        # |theta_tilde' phi2 + Delta1_tilde| <= ||theta_M|| ||phi2|| + delta1 =: h2.
        h2_sq = 2 * sum(t**2 for t in theta_m[:3]) * sum(p**2 for p in phi2) + 2 * s["delta1"] ** 2
        alpha2s2 = -m1 / k * h2_sq / (4 * s["eps2"]) * z2
    alpha2s = alpha2s1 + alpha2s2
    alpha2 = alpha2a + alpha2s

    # Step 2, eqs. (15)-(18); x2hat_dot is model (4) evaluated with theta_hat.
    x2hat_dot = k / m1 * (x3 - x1) - th[0] / m1 * v1 - th[1] / m1 * Sf(v1) - th[2] / m1
    da2 = {
        "x1": sp.diff(alpha2, x1),
        "x2": sp.diff(alpha2, x2),
        "t": d_dt(alpha2),
        **{f"th{i + 1}": sp.diff(alpha2, th[i]) for i in range(6)},
    }
    alpha2c_dot = da2["x1"] * x2 + da2["x2"] * x2hat_dot + da2["t"]
    z3 = x3 - alpha2
    alpha3a = alpha2c_dot - k / (m1 * w3) * z2  # paper: w3 = 1
    if robust == "linear":
        alpha3s2 = -s["ks3"] * z3
    elif robust == "tanh":
        alpha3s2 = -s["h3"] * sp.tanh(KAPPA * s["h3"] * w3 * z3 / s["eps3"])
    else:
        # |alpha2u_dot| <= |da2/dx2| h2 + sum_i |da2/dth_i| |gamma_i phi2_i| |z2| =: h3.
        h2_sq_for_3 = h2_sq
        adapt_sq = 3 * sum((da2[f"th{i + 1}"] * gamma[i] * phi2[i]) ** 2 for i in range(3)) * z2**2
        h3_sq = 2 * da2["x2"] ** 2 * h2_sq_for_3 + 2 * adapt_sq
        alpha3s2 = -w3 * h3_sq / (4 * s["eps3"]) * z3
    alpha3s = -k3 * z3 + alpha3s2
    alpha3 = alpha3a + alpha3s

    # Step 3, eqs. (22)-(26).
    da3 = {
        "x1": sp.diff(alpha3, x1),
        "x2": sp.diff(alpha3, x2),
        "x3": sp.diff(alpha3, x3),
        "t": d_dt(alpha3),
        **{f"th{i + 1}": sp.diff(alpha3, th[i]) for i in range(6)},
    }
    alpha3c_dot = da3["x1"] * x2 + da3["x2"] * x2hat_dot + da3["x3"] * x4 + da3["t"]
    z4 = x4 - alpha3
    phi4 = [-v2 / m2, -Sf(v2) / m2, -1 / m2]
    model_comp = -k * (x1 - x3) + a2 * x4 + th[3] * v2 + th[4] * Sf(v2) + th[5] + m2 * alpha3c_dot
    ua = model_comp / a1 - m2 / a1 * (w3 / w4) * z3  # paper: w3 = w4 = 1
    k4s1 = k4 + c_phi4 * sp.sqrt(sum((gamma[3 + i] * phi4[i]) ** 2 for i in range(3)))  # eq. (26): norm
    us1 = -m2 / a1 * k4s1 * z4
    if robust == "linear":
        us2 = -m2 / a1 * s["ks4"] * z4
    elif robust == "tanh":
        us2 = -m2 / a1 * s["h4"] * sp.tanh(KAPPA * s["h4"] * w4 * z4 / s["eps4"])
    else:
        # |theta_tilde' phi4 + Delta2_tilde + alpha3u_dot| <= h4, with theta_hat_dot_i <= |gamma_i tau_i|.
        tau = [z2 * p for p in phi2] + [w4 * z4 * p for p in phi4]
        h4 = (
            sp.sqrt(sum(t**2 for t in theta_m[3:]) * sum(p**2 for p in phi4))
            + s["delta2"]
            + sp.Abs(da3["x2"], evaluate=False) * sp.sqrt(h2_sq)
            + sum(sp.Abs(da3[f"th{i + 1}"] * gamma[i] * tau[i], evaluate=False) for i in range(6))
        )
        us2 = -m2 / a1 * w4 * h4**2 / (4 * s["eps4"]) * z4
    us = us1 + us2
    u = ua + us

    out = {
        "z1": z1, "z2": z2, "z3": z3, "z4": z4,
        "alpha1": alpha1, "alpha2a": alpha2a, "alpha2s": alpha2s, "alpha2": alpha2,
        "alpha3a": alpha3a, "alpha3s": alpha3s, "alpha3": alpha3,
        "ua": ua, "us": us, "u": u,
        "phi2_1": phi2[0], "phi2_2": phi2[1], "phi2_3": phi2[2],
        "phi4_4": phi4[0], "phi4_5": phi4[1], "phi4_6": phi4[2],
    }  # fmt: skip
    out.update({f"da2_d{key}": value for key, value in da2.items()})
    out.update({f"da3_d{key}": value for key, value in da3.items()})
    return s, {name: out[name] for name in OUTPUTS}


def _exact_floats(printer_class):
    """The printer, made to write the same arithmetic in Python and in C: each float constant as
    the shortest repr of its double (sympy's own digits could differ by an ulp), and small integer
    powers as products (C compilers turn pow(x, 2) into x*x, Python calls pow: not always the same
    bits). The two kernels then agree bit for bit."""

    class Printer(printer_class):
        def _print_Float(self, expr):
            return repr(float(expr))

        def _print_Pow(self, expr, **kwargs):
            base, exp = expr.as_base_exp()
            if exp.is_Integer and 2 <= abs(int(exp)) <= 4:
                product = "*".join([self.parenthesize(base, 1000)] * abs(int(exp)))
                return f"({product})" if exp > 0 else f"(1.0/({product}))"
            return super()._print_Pow(expr, **kwargs)

    return Printer


def generate_source(robust: str, compensation: str = "state") -> str:
    """Python source of `arc_kernel(*arguments(robust)) -> tuple` in the order of `OUTPUTS`."""
    import sympy as sp
    from sympy.printing.pycode import PythonCodePrinter

    symbols, exprs = derive(robust, compensation)
    replacements, reduced = sp.cse(list(exprs.values()), symbols=sp.numbered_symbols("c"), optimizations=None)
    printer = _exact_floats(PythonCodePrinter)({"standard": "python3", "fully_qualified_modules": False})
    lines = [
        f'"""Generated by fosc_mj.controllers.arc_derivation ({robust} robust terms, {compensation} compensation)."""',
        "from math import *  # noqa: F403",
        "",
        "OUTPUTS = " + repr(OUTPUTS),
        "",
        f"def arc_kernel({', '.join(arguments(robust))}):",
    ]
    for sym, expr in replacements:
        lines.append(f"    {sym} = {printer.doprint(expr)}")
    lines.append("    return (")
    for name, expr in zip(OUTPUTS, reduced, strict=True):
        lines.append(f"        {printer.doprint(expr)},  # {name}")
    lines.append("    )")
    return "\n".join(lines) + "\n"


def generate_c_source(robust: str, compensation: str = "state") -> str:
    """C99 source of `static void arc_kernel(const double *a, double *o)`: the same expressions and
    the same common subexpressions as `generate_source`, `a` in the order of `arguments(robust)`,
    `o` in the order of `OUTPUTS`. Compiled by `fosc_mj.sim.native` into the native control callback."""
    import sympy as sp
    from sympy.printing.c import C99CodePrinter

    symbols, exprs = derive(robust, compensation)
    replacements, reduced = sp.cse(list(exprs.values()), symbols=sp.numbered_symbols("c"), optimizations=None)
    printer = _exact_floats(C99CodePrinter)()
    lines = [
        f"/* Generated by fosc_mj.controllers.arc_derivation ({robust} robust terms, {compensation} compensation). */",
        "static void arc_kernel(const double *a, double *o) {",
    ]
    lines += [f"  const double {name} = a[{i}];" for i, name in enumerate(arguments(robust))]
    for sym, expr in replacements:
        lines.append(f"  const double {sym} = {printer.doprint(expr)};")
    for i, (name, expr) in enumerate(zip(OUTPUTS, reduced, strict=True)):
        lines.append(f"  o[{i}] = {printer.doprint(expr)};  /* {name} */")
    lines.append("}")
    return "\n".join(lines) + "\n"
