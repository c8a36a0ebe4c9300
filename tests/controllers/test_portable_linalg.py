"""The linear baselines' gains (matrix exponential, Riccati equation) are solved in plain floats:
checked against 40-digit references computed independently (mpmath), and shown to give the same
bits whatever BLAS kernels the process loads (OPENBLAS_CORETYPE emulates another CPU)."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import mpmath
import numpy as np
import pytest
import scipy.linalg

from fosc_mj.controllers import portable_linalg as linalg
from fosc_mj.controllers.estimators import kalman_design
from fosc_mj.controllers.linear import LqrWeights, lqr_gain
from fosc_mj.scenario import SCENARIOS
from fosc_mj.sim.sensing import nominal_model

DIGITS = 40


def _mp(a) -> mpmath.matrix:
    return mpmath.matrix(np.asarray(a, dtype=float).tolist())


def _floats(m: mpmath.matrix) -> np.ndarray:
    return np.array([[float(m[i, j]) for j in range(m.cols)] for i in range(m.rows)])


def _newton_dare(a, b, q, r, start) -> np.ndarray:
    """The stabilising DARE solution to DIGITS digits by Newton's method (Hewer's iteration: each
    step a Stein equation solved as one linear system in vec(X)), from `start`: another algorithm
    than the doubling under test, at another precision."""
    with mpmath.workdps(DIGITS):
        a, b, q, r, x = _mp(a), _mp(b), _mp(q), _mp(r), _mp(start)
        n = a.rows
        for _ in range(8):
            k = mpmath.inverse(r + b.T * x * b) * (b.T * x * a)
            acl = a - b * k
            rhs = q + k.T * r * k
            # X = acl' X acl + rhs  <=>  (I - kron(acl', acl')) vec(X) = vec(rhs)
            big = mpmath.matrix(n * n, n * n)
            for i in range(n):
                for j in range(n):
                    for p in range(n):
                        for s in range(n):
                            big[i * n + j, p * n + s] = (1 if (i, j) == (p, s) else 0) - acl[p, i] * acl[s, j]
            vec = mpmath.lu_solve(big, mpmath.matrix([rhs[i, j] for i in range(n) for j in range(n)]))
            x = mpmath.matrix([[vec[i * n + j] for j in range(n)] for i in range(n)])
        return _floats(x)


def _lqr_problem(name: str):
    s = SCENARIOS[name]
    dm, p, w = s.design_model, s.plant, s.lqr
    m1, m2, k, a1, a2 = dm.m1_kg, dm.m2_kg, dm.k_n_per_m, dm.a1_n_per_v, dm.a2_n_s_per_m
    b1, b2 = p.damping_cart1_n_s_per_m, p.damping_cart2_n_s_per_m
    a = np.array(
        [
            [0, 1, 0, 0, 0],
            [-k / m1, -b1 / m1, k / m1, 0, 0],
            [0, 0, 0, 1, 0],
            [k / m2, 0, -k / m2, -(a2 + b2) / m2, 0],
            [1, 0, 0, 0, 0],
        ],
        dtype=float,
    )
    block = np.zeros((6, 6))
    block[:5, :5], block[3, 5] = a, a1 / m2
    e = np.array(linalg.expm(linalg.matrix(block * s.control_period_s)))
    return e[:5, :5], e[:5, 5:], np.diag([*w.q_state, w.q_integral]), np.array([[w.r]])


def _kalman_problem(friction: str):
    s = SCENARIOS["testbed"]
    d = kalman_design(
        nominal_model(s.plant),
        s.control_period_s,
        friction=friction,
        accel_std_m_per_s2=s.sensing.kalman_accel_std_m_per_s2,
        force_std_n_per_sqrt_s=s.sensing.kalman_force_std_n_per_sqrt_s,
        measurement_std_m=(6.57e-6, 6.57e-6),
    )
    n, t = d.ad.shape[0], s.control_period_s
    q, g = np.zeros((n, n)), np.array([0.5 * t * t, t])
    for i in (0, 2):
        q[i : i + 2, i : i + 2] = np.outer(g, g) * s.sensing.kalman_accel_std_m_per_s2**2
    if n == 6:
        q[4, 4] = q[5, 5] = s.sensing.kalman_force_std_n_per_sqrt_s**2 * t
    return d.ad.T, d.c.T, q, np.diag([6.57e-6**2] * 2), d


@pytest.mark.parametrize(
    "exponent",
    [
        pytest.param(lambda: _lqr_problem("paper")[0] - np.eye(5), id="small"),  # no squaring
        pytest.param(lambda: np.array([[-3.0, 40.0, 0.5], [-40.0, -3.0, 2.0], [1.0, 0.0, -0.1]]), id="large"),
    ],
)
def test_expm_agrees_with_a_40_digit_matrix_exponential(exponent):
    a = exponent()
    mine = np.array(linalg.expm(linalg.matrix(a)))
    with mpmath.workdps(DIGITS):
        reference = _floats(mpmath.expm(_mp(a)))
    scale = np.abs(reference).max()
    # entry by entry within a few units of the largest entry's last place (squaring spreads rounding)
    np.testing.assert_allclose(mine, reference, rtol=0, atol=256 * np.finfo(float).eps * scale)
    np.testing.assert_allclose(mine, scipy.linalg.expm(a), rtol=0, atol=1e3 * np.finfo(float).eps * scale)


@pytest.mark.parametrize(
    "problem",
    [
        pytest.param(lambda: _lqr_problem("paper"), id="lqr-paper"),
        pytest.param(lambda: _lqr_problem("wie_bernstein"), id="lqr-wie-bernstein"),
        pytest.param(lambda: _kalman_problem("sign")[:4], id="kalman-sign"),
        pytest.param(lambda: _kalman_problem("disturbance")[:4], id="kalman-disturbance"),
    ],
)
def test_the_doubling_solves_the_riccati_equation_to_the_last_digits(problem):
    a, b, q, r = problem()
    mine = np.array(linalg.solve_dare(linalg.matrix(a), linalg.matrix(b), linalg.matrix(q), linalg.matrix(r)))
    lapack = scipy.linalg.solve_discrete_are(a, b, q, r)
    reference = _newton_dare(a, b, q, r, lapack)
    # every entry, the smallest cross-couplings included, to 1e-12 of itself (LAPACK's move by 1e-5)
    np.testing.assert_allclose(mine, reference, rtol=1e-12, atol=1e-13 * np.abs(reference).min(initial=1.0))
    np.testing.assert_allclose(mine, mine.T, rtol=0, atol=0)
    # the stabilising solution: the closed loop's eigenvalues lie inside the unit circle
    k = np.linalg.solve(r + b.T @ mine @ b, b.T @ mine @ a)
    assert max(abs(np.linalg.eigvals(a - b @ k))) < 1


def test_a_riccati_equation_without_a_stabilising_solution_is_an_error():
    with pytest.raises(ValueError, match="no stabilising solution"):
        linalg.solve_dare([[2.0]], [[0.0]], [[1.0]], [[1.0]])  # unstable, not controllable
    assert linalg.solve_dare([[0.5]], [[0.0]], [[1.0]], [[1.0]]) == [[1.0 / (1.0 - 0.25)]]
    with pytest.raises(ValueError, match="singular"):
        linalg.solve([[1.0, 2.0], [2.0, 4.0]], [[1.0], [0.0]])


_GAINS_SCRIPT = """
import json, sys
from fosc_mj.controllers.linear import LqrWeights, lqr_gain
from fosc_mj.controllers.estimators import kalman_design
from fosc_mj.sim.sensing import nominal_model
from fosc_mj.scenario import SCENARIOS
s = SCENARIOS["testbed"]
def gain(model, weights):
    return [repr(float(v)) for v in lqr_gain(model, 2.0, 3.0, weights, 1e-3).ravel()]
out = {name: gain(sc.design_model, sc.lqr) for name, sc in SCENARIOS.items()}
out["default"] = gain(s.design_model, LqrWeights())
for friction in ("sign", "disturbance"):
    d = kalman_design(nominal_model(s.plant), 1e-3, friction=friction, accel_std_m_per_s2=0.5,
                      force_std_n_per_sqrt_s=5.0, measurement_std_m=(6.57e-6, 6.57e-6))
    out[friction] = [repr(float(v)) for m in (d.ad, d.bd, d.fd, d.gain, d.covariance) for v in m.ravel()]
json.dump(out, sys.stdout)
"""


def _gains_under(environment: dict[str, str]) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_CORETYPE", "NPY_DISABLE_CPU_FEATURES")}
    out = subprocess.run(
        [sys.executable, "-c", _GAINS_SCRIPT], env={**env, **environment}, capture_output=True, text=True, check=True
    )
    return json.loads(out.stdout)


def test_lqr_and_kalman_gains_have_the_same_bits_under_other_blas_kernels():
    here = _gains_under({})
    for other in ({"OPENBLAS_CORETYPE": "Prescott"}, {"OPENBLAS_CORETYPE": "Sandybridge"}):
        assert _gains_under(other) == here, other
    assert len(here["default"]) == 5 and len(here["disturbance"]) == 36 + 6 + 12 + 12 + 36
    testbed = SCENARIOS["testbed"].design_model
    assert here["default"] == [repr(float(v)) for v in lqr_gain(testbed, 2.0, 3.0, LqrWeights(), 1e-3).ravel()]
