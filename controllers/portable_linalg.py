"""Small dense linear algebra in plain Python floats: the same bits on every CPU.

The linear baselines' gains need a matrix exponential (zero-order hold) and a discrete algebraic
Riccati equation (LQR, steady-state Kalman filter). Through scipy these go to LAPACK, and
OpenBLAS picks its kernels by CPU: the same inputs give gains that differ from one machine to
another, by 1e-12 in the LQR gain and by up to 1e-5 in the Kalman gain's small cross-coupling
entries (`OPENBLAS_CORETYPE` emulates other CPUs). A run on hard stiction or encoder counts
turns such differences into visibly different numbers.

Here every operation is IEEE double arithmetic in a fixed order, and every dot product is
`math.fsum` (correctly rounded), so the result depends on the inputs only. The matrices are at
most 8 x 8, so plain loops cost milliseconds. Matrices are lists of rows (lists of floats).

- `expm`: scaling and squaring of a Taylor series (the exponent scaled by a power of two, exact).
- `solve_dare`: the structure-preserving doubling algorithm (Chu, Fan & Lin, "A structure-preserving
  doubling algorithm for discrete-time algebraic Riccati equations", 2005), which converges
  quadratically from the fixed start (A, B R^-1 B', Q): no dependence on a starting guess.
- `solve`: Gaussian elimination with partial pivoting.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

Matrix = list[list[float]]

MAX_DOUBLINGS = 200  # each doubles the horizon; 60 would already cover 2^60 periods
TAYLOR_NORM = 0.5  # the exponent is scaled by a power of two until its 1-norm is at most this
TAYLOR_TERMS = 30  # 0.5^30 / 30! is far below one ulp: the series stops at its own tolerance first


def matrix(rows: Sequence[Sequence[float]]) -> Matrix:
    """A copy as plain floats (accepts numpy arrays)."""
    return [[float(v) for v in row] for row in rows]


def identity(n: int) -> Matrix:
    return [[1.0 if i == j else 0.0 for j in range(n)] for i in range(n)]


def transpose(a: Matrix) -> Matrix:
    return [list(col) for col in zip(*a, strict=True)]


def matmul(a: Matrix, b: Matrix) -> Matrix:
    """a @ b, each entry a correctly rounded sum (math.fsum)."""
    cols = transpose(b)
    return [[math.fsum(x * y for x, y in zip(row, col, strict=True)) for col in cols] for row in a]


def add(a: Matrix, b: Matrix) -> Matrix:
    return [[x + y for x, y in zip(ra, rb, strict=True)] for ra, rb in zip(a, b, strict=True)]


def scale(a: Matrix, factor: float) -> Matrix:
    return [[x * factor for x in row] for row in a]


def symmetric(a: Matrix) -> Matrix:
    """(a + a') / 2: keeps an iterate symmetric that rounding alone would not."""
    n = len(a)
    return [[0.5 * (a[i][j] + a[j][i]) for j in range(n)] for i in range(n)]


def norm1(a: Matrix) -> float:
    """The largest column sum of |a|."""
    return max(math.fsum(abs(v) for v in col) for col in zip(*a, strict=True))


def solve(a: Matrix, b: Matrix) -> Matrix:
    """x with a x = b (a square, b with any number of columns); ValueError if a is singular."""
    n = len(a)
    m = [list(ra) + list(rb) for ra, rb in zip(a, b, strict=True)]
    for k in range(n):
        pivot = max(range(k, n), key=lambda i: abs(m[i][k]))  # the first of equal magnitudes: fixed
        if m[pivot][k] == 0.0:
            raise ValueError("singular matrix")
        m[k], m[pivot] = m[pivot], m[k]
        for i in range(k + 1, n):
            f = m[i][k] / m[k][k]
            if f != 0.0:
                m[i] = [x - f * y for x, y in zip(m[i], m[k], strict=True)]
    width = len(b[0])
    x = [[0.0] * width for _ in range(n)]
    for i in reversed(range(n)):
        for j in range(width):
            known = math.fsum(m[i][k] * x[k][j] for k in range(i + 1, n))
            x[i][j] = (m[i][n + j] - known) / m[i][i]
    return x


def expm(a: Matrix) -> Matrix:
    """exp(a): Taylor series of a / 2^s (1-norm <= TAYLOR_NORM), then squared s times."""
    n = len(a)
    norm = norm1(a)
    s = 0 if norm <= TAYLOR_NORM else math.frexp(norm / TAYLOR_NORM)[1]
    x = scale(a, math.ldexp(1.0, -s))  # a power of two: exact
    total, term = identity(n), identity(n)
    for k in range(1, TAYLOR_TERMS + 1):
        term = scale(matmul(term, x), 1.0 / k)
        before = total
        total = add(total, term)
        if total == before:  # the term no longer changes any entry
            break
    for _ in range(s):
        total = matmul(total, total)
    return total


def solve_dare(a: Matrix, b: Matrix, q: Matrix, r: Matrix) -> Matrix:
    """X with X = A'XA - A'XB (R + B'XB)^-1 B'XA + Q (the stabilising solution; as
    scipy.linalg.solve_discrete_are(a, b, q, r)), by structure-preserving doubling:
    A_0 = A, G_0 = B R^-1 B', H_0 = Q;  W = I + G_k H_k;
    A_k+1 = A_k W^-1 A_k,  G_k+1 = G_k + A_k W^-1 G_k A_k',  H_k+1 = H_k + A_k' H_k W^-1 A_k  ->  X."""
    n = len(a)
    ak = matrix(a)
    g = symmetric(matmul(b, solve(matrix(r), transpose(matrix(b)))))
    h = symmetric(matrix(q))
    for _ in range(MAX_DOUBLINGS):
        w = add(identity(n), matmul(g, h))
        w_a, w_g = solve(w, ak), solve(w, g)
        at = transpose(ak)
        h_next = symmetric(add(h, matmul(matmul(at, h), w_a)))
        g = symmetric(add(g, matmul(matmul(ak, w_g), at)))
        ak = matmul(ak, w_a)
        settled = h_next == h  # A_k shrinks quadratically: its term vanishes to the last bit
        h = h_next
        if settled:
            break
    # a problem without a stabilising solution never settles, or settles on infinities
    if not _residual_small(a, b, q, r, h):
        raise ValueError("the Riccati equation has no stabilising solution (the doubling did not converge)")
    return h


def _residual_small(a: Matrix, b: Matrix, q: Matrix, r: Matrix, x: Matrix) -> bool:
    at, bt = transpose(matrix(a)), transpose(matrix(b))
    xa, xb = matmul(x, a), matmul(x, b)
    gain = solve(add(matrix(r), matmul(bt, xb)), matmul(bt, xa))
    rhs = add(add(matmul(at, xa), scale(matmul(matmul(at, xb), gain), -1.0)), matrix(q))
    residual = max(abs(u - v) for ru, rv in zip(rhs, x, strict=True) for u, v in zip(ru, rv, strict=True))
    size = max(abs(v) for row in x for v in row)
    return math.isfinite(size) and math.isfinite(residual) and residual <= 1e-9 * max(size, 1e-300)
