"""Small linear algebra that gives the same bits on every CPU: the operations blocks need on
3-vectors and 3x3 matrices, as compiled loops in a fixed order.

numpy hands ``A @ x``, ``a @ b``, ``np.dot``, ``np.linalg.norm`` and ``np.linalg.solve``/``inv`` to
BLAS and LAPACK (OpenBLAS in numpy's and scipy's wheels), even for a 3x3 matrix, and so does numba
for ``@`` and ``np.dot`` inside a kernel. OpenBLAS picks its kernels by CPU (``OPENBLAS_CORETYPE``
overrides the choice), and the kernels sum in different orders and with or without fused
multiply-adds, so the last bits of a result move from one machine to the next; over a closed loop
those bits grow into visible differences. The functions here do the same arithmetic as plain loops
(``njit`` without ``fastmath``: no reordering, no fused multiply-add), callable from Python and from
other kernels alike. docs/determinism.md says what else can move bits and how to keep a block
portable.

Every function takes float64 arrays (C- or F-ordered) and returns a new array or a float; the
accumulation runs over the index from 0 up.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def dot(a, b):
    """``a' b`` of two vectors of equal length, summed from index 0 up."""
    total = 0.0
    for i in range(a.shape[0]):
        total += a[i] * b[i]
    return total


@njit(cache=True)
def norm(a):
    """The Euclidean norm ``sqrt(a' a)`` of a vector (no scaling against overflow: for values of
    physical size)."""
    return math.sqrt(dot(a, a))


@njit(cache=True)
def matvec(A, x):
    """``A x`` of an (n, m) matrix and an m-vector."""
    n, m = A.shape
    y = np.empty(n)
    for i in range(n):
        total = 0.0
        for j in range(m):
            total += A[i, j] * x[j]
        y[i] = total
    return y


@njit(cache=True)
def matvec_transposed(A, x):
    """``A' x`` of an (n, m) matrix and an n-vector: ``matvec`` of the transposed view, no copy."""
    return matvec(A.T, x)


@njit(cache=True)
def matmul(A, B):
    """``A B`` of an (n, k) and a (k, m) matrix."""
    n, k = A.shape
    m = B.shape[1]
    C = np.empty((n, m))
    for i in range(n):
        for j in range(m):
            total = 0.0
            for p in range(k):
                total += A[i, p] * B[p, j]
            C[i, j] = total
    return C


@njit(cache=True)
def quadratic_form(x, A):
    """``x' A x`` of an n-vector and an (n, n) matrix, as ``x' (A x)``."""
    return dot(x, matvec(A, x))


@njit(cache=True)
def solve(A, b):
    """``A^-1 b`` by Gaussian elimination with partial pivoting (the first row of largest magnitude
    in each column), for a square ``A`` and a vector ``b``; ``ValueError`` for a singular ``A``."""
    n = A.shape[0]
    M = np.empty((n, n))
    y = np.empty(n)
    for i in range(n):
        y[i] = b[i]
        for j in range(n):
            M[i, j] = A[i, j]
    for col in range(n):
        pivot = col
        for row in range(col + 1, n):
            if abs(M[row, col]) > abs(M[pivot, col]):
                pivot = row
        if M[pivot, col] == 0.0 or not math.isfinite(M[pivot, col]):
            raise ValueError("solve: the matrix is singular or not finite")
        if pivot != col:
            for j in range(n):
                M[col, j], M[pivot, j] = M[pivot, j], M[col, j]
            y[col], y[pivot] = y[pivot], y[col]
        for row in range(col + 1, n):
            factor = M[row, col] / M[col, col]
            for j in range(col, n):
                M[row, j] -= factor * M[col, j]
            y[row] -= factor * y[col]
    x = np.empty(n)
    for i in range(n - 1, -1, -1):
        total = y[i]
        for j in range(i + 1, n):
            total -= M[i, j] * x[j]
        x[i] = total / M[i, i]
    return x


@njit(cache=True)
def inverse(A):
    """``A^-1`` of a square matrix, column by column through ``solve``."""
    n = A.shape[0]
    Ainv = np.empty((n, n))
    e = np.zeros(n)
    for j in range(n):
        e[j] = 1.0
        column = solve(A, e)
        e[j] = 0.0
        for i in range(n):
            Ainv[i, j] = column[i]
    return Ainv


# ----- elementary functions ------------------------------------------------------------------------
# The C library's sin, cos, exp, atan2 (what numba's kernels and Python's math call) differ between
# C libraries, and glibc has two variants of each, one for CPUs with FMA and one without, that round
# about 1 argument in 1000 differently. These are the same functions from + - * / and sqrt alone:
# argument reduction by constants split so that the products with the reduction's integer are
# exact (Cody and Waite), then the Taylor series on the reduced interval, Horner's rule, a fixed
# order. Accurate to about 1 unit in the last place (tests/test_portable.py measures it); the same
# bits on every IEEE 754 machine.

# pi/2 in three parts of 33, 33 and 53 bits: k * PIO2_1 and k * PIO2_2 are exact for |k| < 2^20.
PIO2_1 = float.fromhex("0x1.921fb54400000p+0")
PIO2_2 = float.fromhex("0x1.0b4611a600000p-34")
PIO2_3 = float.fromhex("0x1.3198a2e037073p-69")
TWO_OVER_PI = float.fromhex("0x1.45f306dc9c883p-1")
REDUCIBLE = 2.0**19 * PIO2_1
"""|x| [rad] up to which sin and cos reduce exactly; beyond it they call the C library (no joint
angle or phase of a run gets there: 8e5 rad)."""

# ln 2 in parts of 42 and 53 bits: k * LN2_HI is exact for |k| < 2^11.
LN2_HI = float.fromhex("0x1.62e42fefa3800p-1")
LN2_LO = float.fromhex("0x1.ef35793c76730p-45")
INV_LN2 = float.fromhex("0x1.71547652b82fep+0")
EXP_OVERFLOW = 709.782712893384
EXP_UNDERFLOW = -745.1332191019412

# pi, pi/2, pi/6 as a double and its remainder; sqrt(3); tan(pi/12).
PI_HI, PI_LO = float.fromhex("0x1.921fb54442d18p+1"), float.fromhex("0x1.1a62633145c07p-53")
PIO2_HI, PIO2_LO = float.fromhex("0x1.921fb54442d18p+0"), float.fromhex("0x1.1a62633145c07p-54")
PIO6_HI, PIO6_LO = float.fromhex("0x1.0c152382d7366p-1"), float.fromhex("-0x1.ee6913347c2a6p-55")
SQRT3 = float.fromhex("0x1.bb67ae8584caap+0")
TAN_PI_12 = float.fromhex("0x1.126145e9ecd56p-2")


def _factorial(n: int) -> float:
    return float(math.factorial(n))  # exact up to 18!


SIN_COEFFICIENTS = tuple((1.0 if n % 2 == 0 else -1.0) / _factorial(2 * n + 1) for n in range(8, 0, -1))
"""(-1)^n / (2n+1)! for n = 8 .. 1, innermost first: sin r = r + r^3 (...) through r^17."""
COS_COEFFICIENTS = tuple((1.0 if n % 2 == 0 else -1.0) / _factorial(2 * n) for n in range(9, 1, -1))
"""(-1)^n / (2n)! for n = 9 .. 2: cos r = 1 - r^2/2 + r^4 (...) through r^18."""
EXP_COEFFICIENTS = tuple(1.0 / _factorial(n) for n in range(14, 2, -1))
"""1/n! for n = 14 .. 3: e^r = 1 + (r + (r^2/2 + r^3 (...))) through r^14."""
LOG_COEFFICIENTS = tuple(1.0 / (2 * n + 1) for n in range(11, 0, -1))
"""1/(2n+1) for n = 11 .. 1: log m = 2 atanh z = 2 (z + z^3 (...)) through z^23, z = (m-1)/(m+1)."""
SQRT_HALF = float.fromhex("0x1.6a09e667f3bcdp-1")
ATAN_COEFFICIENTS = tuple((1.0 if n % 2 == 0 else -1.0) / (2 * n + 1) for n in range(13, 0, -1))
"""(-1)^n / (2n+1) for n = 13 .. 1: atan u = u + u^3 (...) through u^27."""


@njit(cache=True)
def _horner(coefficients, s):
    """c_0 s^(n-1) + ... + c_(n-1), innermost (first) coefficient first."""
    p = coefficients[0]
    for i in range(1, len(coefficients)):
        p = coefficients[i] + s * p
    return p


@njit(cache=True)
def _sin_reduced(r):
    """sin r for |r| <= pi/4 (truncation below 2^-55 r)."""
    s = r * r
    return r + (r * s) * _horner(SIN_COEFFICIENTS, s)


@njit(cache=True)
def _cos_reduced(r):
    """cos r for |r| <= pi/4, as 1 - (r^2/2 - r^4 (...))."""
    s = r * r
    return 1.0 - (0.5 * s - (s * s) * _horner(COS_COEFFICIENTS, s))


@njit(cache=True)
def _quadrant(x):
    """(k mod 4, r) with x = k pi/2 + r, |r| <= pi/4 (to rounding)."""
    k = math.floor(x * TWO_OVER_PI + 0.5)
    r = ((x - k * PIO2_1) - k * PIO2_2) - k * PIO2_3
    return int(k) & 3, r


@njit(cache=True)
def sincos(x):
    """(sin x, cos x) [x in rad] from one reduction, the same bits on every machine for
    |x| <= ``REDUCIBLE``."""
    if not abs(x) <= REDUCIBLE:
        return math.sin(x), math.cos(x)  # NaN, inf, or beyond the exact reduction
    if x == 0.0:
        return x, 1.0  # keeps the sign of zero
    q, r = _quadrant(x)
    s, c = _sin_reduced(r), _cos_reduced(r)
    if q == 0:
        return s, c
    if q == 1:
        return c, -s
    if q == 2:
        return -s, -c
    return -c, s


@njit(cache=True)
def sin(x):
    """sin x [x in rad]: ``sincos``'s first value."""
    return sincos(x)[0]


@njit(cache=True)
def cos(x):
    """cos x [x in rad]: ``sincos``'s second value."""
    return sincos(x)[1]


@njit(cache=True)
def exp(x):
    """e^x: x = k ln 2 + r, |r| <= ln(2)/2, the series of e^r through r^14, times 2^k (exact)."""
    if x != x:
        return x
    if x > EXP_OVERFLOW:
        return math.inf
    if x < EXP_UNDERFLOW:
        return 0.0
    k = math.floor(x * INV_LN2 + 0.5)
    r = (x - k * LN2_HI) - k * LN2_LO
    s = r * r
    return math.ldexp(1.0 + (r + (0.5 * s + (r * s) * _horner(EXP_COEFFICIENTS, r))), int(k))


@njit(cache=True)
def log(x):
    """The natural logarithm: x = m 2^k with m in [sqrt(1/2), sqrt(2)), log m from the series of
    2 atanh((m - 1)/(m + 1)) (|z| <= 0.172, truncation below 2^-60 z), plus k ln 2 in two parts."""
    if x != x or x < 0.0:
        return math.nan
    if x == 0.0:
        return -math.inf
    if math.isinf(x):
        return x
    m, k = math.frexp(x)  # m in [0.5, 1), exact
    if m < SQRT_HALF:
        m, k = 2.0 * m, k - 1
    z = (m - 1.0) / (m + 1.0)
    s = z * z
    series = 2.0 * z + (2.0 * z * s) * _horner(LOG_COEFFICIENTS, s)
    return k * LN2_HI + (series + k * LN2_LO)


@njit(cache=True)
def _atan_reduced(u):
    """atan u for |u| <= tan(pi/12) (truncation below 2^-54 u)."""
    s = u * u
    return u + (u * s) * _horner(ATAN_COEFFICIENTS, s)


@njit(cache=True)
def atan2(y, x):
    """The angle [rad] of the point (x, y), in [-pi, pi], with C99's signed zeros and infinities."""
    if x != x or y != y:
        return x + y
    ax, ay = abs(x), abs(y)
    x_negative = math.copysign(1.0, x) < 0.0
    if ay == 0.0 and ax == 0.0:
        return math.copysign(PI_HI if x_negative else 0.0, y)
    if math.isinf(ax) and math.isinf(ay):
        return math.copysign(3.0 * PIO2_HI / 2.0 if x_negative else PIO2_HI / 2.0, y)
    swapped = ay > ax
    small, large = (ax, ay) if swapped else (ay, ax)
    if large > 2.0**500 or large < 2.0**-500:  # scaled by an exact power of 2: no overflow, no subnormals
        factor = 2.0**-600 if large > 2.0**500 else 2.0**600
        small, large = small * factor, large * factor
    t = small / large  # in [0, 1]
    if t <= TAN_PI_12:
        a = _atan_reduced(t)
    else:  # atan t = pi/6 + atan((t sqrt 3 - 1) / (t + sqrt 3)), without rounding t first
        a = PIO6_HI + (_atan_reduced((small * SQRT3 - large) / (small + large * SQRT3)) + PIO6_LO)
    if swapped:  # pi/2 -+ a, the remainders of the constants added to a first
        a = PIO2_HI + (a + PIO2_LO) if x_negative else PIO2_HI - (a - PIO2_LO)
    elif x_negative:
        a = PI_HI - (a - PI_LO)
    return math.copysign(a, y)


@njit(cache=True)
def hypot(x, y):
    """sqrt(x^2 + y^2) without overflow or underflow in between (scaled by an exact power of 2)."""
    a, b = abs(x), abs(y)
    if math.isinf(a) or math.isinf(b):
        return math.inf
    if a != a or b != b:
        return a + b
    big = max(a, b)
    scale = 1.0
    if big > 2.0**500:
        scale = 2.0**600
    elif big < 2.0**-500:
        scale = 2.0**-600
    a, b = a / scale, b / scale  # exact: a power of 2
    return math.sqrt(a * a + b * b) * scale
