"""The generated kernel assembles the paper's equations (7)-(26): each quantity recomputed here by hand
from the paper's formulas, using only the kernel's partial derivatives (checked elsewhere by FD)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fosc_mj.controllers.arc import ArcController, ArcGains
from fosc_mj.controllers.base import DesignModel
from fosc_mj.controllers.reference import MultiSine


@pytest.mark.parametrize(("w3", "w4"), [(1.0, 1.0), (125.0, 1250.0)])
def test_kernel_outputs_follow_eqs_7_to_26(w3, w4):
    model = DesignModel()
    m1, m2, k, a1, a2 = model.m1_kg, model.m2_kg, model.k_n_per_m, model.a1_n_per_v, model.a2_n_s_per_m
    g = ArcGains(k1=20, k2=15, k3=25, k4=30, w3=w3, w4=w4, c_phi2=2e-4, c_phi4=3e-3, ks2=4, ks3=6, ks4=8)
    ctrl = ArcController(model, g)
    rng = np.random.default_rng(3)
    for _ in range(10):
        x1, x2, x3, x4 = rng.uniform(-0.02, 0.02, 4)
        th = tuple(rng.uniform(0, 2, 6))
        ref = MultiSine()(rng.uniform(0, 10))
        yd, yd1, yd2 = ref[:3]
        o = ctrl.evaluate((x1, x2, x3, x4), ref, th)

        def S(v):
            return math.tanh(v / g.friction_sign_width_m_per_s)

        z1 = x1 - yd  # eq. (7)
        alpha1 = yd1 - g.k1 * z1
        z2 = x2 - alpha1
        alpha1_dot = yd2 - g.k1 * (x2 - yd1)
        phi2 = np.array([-x2 / m1, -S(x2) / m1, -1 / m1])  # eq. (10)
        gamma = np.array(g.gamma)
        k2s1 = g.k2 + g.c_phi2 * float(np.sum((gamma[:3] * phi2) ** 2))  # eq. (11)
        alpha2a = x1 + (x2 * th[0] + S(x2) * th[1] + th[2]) / k + m1 / k * alpha1_dot - m1 / k * z1  # eq. (9)
        alpha2 = alpha2a - m1 / k * k2s1 * z2 - m1 / k * g.ks2 * z2
        z3 = x3 - alpha2
        x2hat_dot = k / m1 * (x3 - x1) - th[0] / m1 * x2 - th[1] / m1 * S(x2) - th[2] / m1  # model (4)
        alpha2c_dot = o["da2_dx1"] * x2 + o["da2_dx2"] * x2hat_dot + o["da2_dt"]  # eq. (16)
        alpha3a = alpha2c_dot - k / (m1 * w3) * z2  # eq. (17), weighted
        alpha3 = alpha3a - g.k3 * z3 - g.ks3 * z3  # eq. (18)
        z4 = x4 - alpha3
        alpha3c_dot = o["da3_dx1"] * x2 + o["da3_dx2"] * x2hat_dot + o["da3_dx3"] * x4 + o["da3_dt"]  # eq. (23)
        ua = (-k * (x1 - x3) + a2 * x4 + th[3] * x4 + th[4] * S(x4) + th[5] + m2 * alpha3c_dot) / a1
        ua -= m2 / a1 * (w3 / w4) * z3  # eq. (24), weighted
        phi4 = np.array([-x4 / m2, -S(x4) / m2, -1 / m2])  # eq. (25)
        k4s1 = g.k4 + g.c_phi4 * float(np.linalg.norm(gamma[3:] * phi4))  # eq. (26)
        us = -m2 / a1 * (k4s1 + g.ks4) * z4
        expected = dict(z1=z1, z2=z2, alpha2a=alpha2a, alpha2=alpha2, z3=z3, alpha3a=alpha3a, alpha3=alpha3, z4=z4)
        expected.update(ua=ua, us=us, u=ua + us, phi2_1=phi2[0], phi2_2=phi2[1], phi4_6=phi4[2])
        for name, value in expected.items():
            assert o[name] == pytest.approx(value, rel=1e-9, abs=1e-12), name


def test_exact_model_gives_z_dynamics_of_eq_12_19_27():
    """With theta_hat = theta and no Delta, the closed loop obeys eq. (12), (19), (27) exactly:
    z2_dot = (k/m1) z3 - z1 - (k2s1 + ks2) z2, computed here from the plant equations."""
    model = DesignModel()
    m1, m2, k, a1, a2 = model.m1_kg, model.m2_kg, model.k_n_per_m, model.a1_n_per_v, model.a2_n_s_per_m
    theta = (2.0, 0.5, 0.1, 3.0, 0.7, -0.2)
    g = ArcGains(w3=125.0, w4=1250.0)
    ctrl = ArcController(model, g)
    ref_fn = MultiSine()
    x = np.array([0.004, -0.01, 0.006, 0.02])
    t = 1.3

    def f(xs):  # eq. (4) with Sf friction: the design model itself
        S = math.tanh
        u = ctrl.evaluate(tuple(xs), ref_fn(t), theta)["u"]
        x1, x2, x3, x4 = xs
        vs = g.friction_sign_width_m_per_s
        return np.array(
            [
                x2,
                (k * (x3 - x1) - theta[0] * x2 - theta[1] * S(x2 / vs) - theta[2]) / m1,
                x4,
                (a1 * u + k * (x1 - x3) - a2 * x4 - theta[3] * x4 - theta[4] * S(x4 / vs) - theta[5]) / m2,
            ]
        )

    h = 1e-6

    def z(xs, s):
        o = ctrl.evaluate(tuple(xs), ref_fn(s), theta)
        return np.array([o["z1"], o["z2"], o["z3"], o["z4"]])

    xdot = f(x)
    zdot = (z(x + h * xdot, t + h) - z(x - h * xdot, t - h)) / (2 * h)
    z1, z2, z3, z4 = z(x, t)
    assert zdot[0] == pytest.approx(z2 - g.k1 * z1, rel=1e-6)
    assert zdot[1] == pytest.approx(k / m1 * z3 - z1 - (g.k2 + g.ks2) * z2, rel=1e-5)
    assert zdot[2] == pytest.approx(-(g.k3 + g.ks3) * z3 + z4 - k / (m1 * g.w3) * z2, rel=1e-5)
    assert zdot[3] == pytest.approx(-(g.w3 / g.w4) * z3 - (g.k4 + g.ks4) * z4, rel=1e-4)


@pytest.mark.parametrize("robust", ["linear", "tanh", "rigorous"])
def test_every_kernel_constant_reaches_the_kernel_under_its_own_name(robust):
    from fosc_mj.controllers import arc_derivation
    from fosc_mj.controllers.arc import ThetaBounds

    model = DesignModel(m1_kg=1.1, m2_kg=2.2, k_n_per_m=133.0, a1_n_per_v=1.7, a2_n_s_per_m=7.7)
    g = ArcGains(robust=robust, k1=21, k2=22, k3=23, k4=24, w3=2.5, w4=3.5, c_phi2=0.01, c_phi4=0.02,
                 gamma=(101.0, 102.0, 103.0, 104.0, 105.0, 106.0), friction_sign_width_m_per_s=0.004,
                 ks2=11, ks3=12, ks4=13, eps2=0.1, eps3=0.2, eps4=0.3, h2=2.1, h3=0.11, h4=5.1,
                 delta1=1.5, delta2=1.6)  # fmt: skip
    bounds = ThetaBounds(upper=(9.0, 3.1, 3.2, 9.5, 3.3, 3.4))
    ctrl = ArcController(model, g, bounds)
    names = arc_derivation.arguments(robust)[15:]
    got = dict(zip(names, ctrl._consts, strict=True))
    expected = {"m1": 1.1, "m2": 2.2, "k": 133.0, "a1": 1.7, "a2": 7.7, "k1": 21, "k2": 22, "k3": 23, "k4": 24,
                "w3": 2.5, "w4": 3.5, "c_phi2": 0.01, "c_phi4": 0.02, "v_s": 0.004, "ks2": 11, "ks3": 12, "ks4": 13,
                "eps2": 0.1, "eps3": 0.2, "eps4": 0.3, "h2": 2.1, "h3": 0.11, "h4": 5.1,
                "delta1": 1.5, "delta2": 1.6}  # fmt: skip
    expected.update({f"g{i + 1}": 101.0 + i for i in range(6)})
    expected.update({f"thM{i + 1}": w for i, w in enumerate(bounds.width)})
    assert got == {n: expected[n] for n in names}
