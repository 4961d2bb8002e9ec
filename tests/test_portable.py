"""cosim.portable: the fixed-order linear algebra agrees with numpy to rounding, and its bits are
those of the plain loops it promises (so that they cannot depend on a BLAS kernel)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cosim import portable
from cosim.portable import dot, inverse, matmul, matvec, matvec_transposed, norm, quadratic_form, solve

rng = np.random.default_rng(7)


def loop_dot(a, b) -> float:
    """The promised order: from index 0 up, one product and one addition at a time."""
    total = 0.0
    for x, y in zip(a.tolist(), b.tolist()):
        total += x * y
    return total


@pytest.mark.parametrize("n", [1, 3, 4, 7, 64])
def test_dot_norm_matvec_and_matmul_are_the_sequential_sums(n):
    a, b = rng.standard_normal(n), rng.standard_normal(n)
    A, B = rng.standard_normal((n, n)), rng.standard_normal((n, 5))
    assert dot(a, b) == loop_dot(a, b)
    assert norm(a) == math.sqrt(loop_dot(a, a))
    assert matvec(A, b).tolist() == [loop_dot(row, b) for row in A]
    assert matvec_transposed(A, b).tolist() == [loop_dot(col, b) for col in A.T]
    assert matmul(A, B).tolist() == [[loop_dot(row, col) for col in B.T] for row in A]
    assert quadratic_form(a, A) == loop_dot(a, matvec(A, a))
    np.testing.assert_allclose(matmul(A, B), A @ B, rtol=1e-12, atol=1e-12 * n)
    np.testing.assert_allclose(matvec_transposed(A, b), A.T @ b, rtol=1e-12, atol=1e-12 * n)


def test_views_in_any_memory_order_give_the_same_bits_as_contiguous_copies():
    R = rng.standard_normal((3, 3))
    x = rng.standard_normal(3)
    assert matvec(R.T, x).tolist() == matvec_transposed(R, x).tolist()
    assert dot(R[:, 0], x) == dot(np.ascontiguousarray(R[:, 0]), x)


@pytest.mark.parametrize("n", [1, 2, 3, 6, 14])
def test_solve_and_inverse_agree_with_lapack_to_rounding(n):
    A = rng.standard_normal((n, n)) + n * np.eye(n)
    b = rng.standard_normal(n)
    np.testing.assert_allclose(solve(A, b), np.linalg.solve(A, b), rtol=1e-12, atol=1e-13)
    np.testing.assert_allclose(matmul(A, inverse(A)), np.eye(n), atol=1e-12)


def test_solve_pivots_on_a_zero_leading_entry_and_refuses_a_singular_matrix():
    A = np.array([[0.0, 2.0], [3.0, 1.0]])
    assert solve(A, np.array([4.0, 5.0])).tolist() == [1.0, 2.0]
    with pytest.raises(ValueError, match="singular"):
        solve(np.array([[1.0, 2.0], [2.0, 4.0]]), np.ones(2))
    with pytest.raises(ValueError, match="singular"):
        inverse(np.array([[np.nan, 0.0], [0.0, 1.0]]))


# ----- elementary functions ------------------------------------------------------------------------
def ulps(ours: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """|ours - reference| in units of the last place of the larger."""
    return np.abs(ours - reference) / np.spacing(np.maximum(np.abs(ours), np.abs(reference)))


@pytest.mark.parametrize(
    "name, low, high, limit",
    [
        ("sin", -1e-8, 1e-8, 0),
        ("sin", -7.0, 7.0, 1),
        ("sin", -1e3, 1e3, 1),
        ("sin", -1e5, 1e5, 2),
        ("cos", -7.0, 7.0, 1),
        ("cos", -1e5, 1e5, 2),
        ("exp", -1.0, 1.0, 1),
        ("exp", -700.0, 700.0, 1),
        ("exp", -745.0, -708.0, 1),  # subnormal results
        ("log", 0.5, 2.0, 2),  # near 1: the result is small, its unit in the last place too
        ("log", 1e-3, 1e3, 2),
        ("log", 1e300, 1.7e308, 1),
        ("log", 1e-310, 1e-300, 1),  # subnormal arguments
    ],
)
def test_sin_cos_exp_and_log_are_within_a_unit_or_two_in_the_last_place_of_the_c_library(name, low, high, limit):
    """The C library's are within about half a unit of the exact value, so this bounds ours."""
    ours, reference = getattr(portable, name), getattr(math, name)
    x = rng.uniform(low, high, 20000)
    assert ulps(np.array([ours(v) for v in x]), np.array([reference(v) for v in x])).max() <= limit


@pytest.mark.parametrize("scale", [1e-3, 1.0, 1e3])
def test_atan2_and_hypot_are_within_two_units_in_the_last_place_of_the_c_library(scale):
    x, y = rng.standard_normal(20000) * scale, rng.standard_normal(20000) * scale
    angles = np.array([portable.atan2(b, a) for a, b in zip(x, y)])
    assert ulps(angles, np.array([math.atan2(b, a) for a, b in zip(x, y)])).max() <= 2
    lengths = np.array([portable.hypot(a, b) for a, b in zip(x, y)])
    assert ulps(lengths, np.array([math.hypot(a, b) for a, b in zip(x, y)])).max() <= 1


SPECIAL = [0.0, -0.0, 1.0, -1.0, 1e-310, math.inf, -math.inf, math.nan]


def same_value(a: float, b: float) -> bool:
    """Equal with the same sign of zero, or both NaN."""
    return (math.isnan(a) and math.isnan(b)) or (a == b and math.copysign(1.0, a) == math.copysign(1.0, b))


@pytest.mark.parametrize("y", SPECIAL)
@pytest.mark.parametrize("x", SPECIAL)
def test_atan2_and_hypot_follow_c99_at_zeros_infinities_and_nans(y, x):
    assert same_value(portable.atan2(y, x), math.atan2(y, x))
    assert same_value(portable.hypot(x, y), math.hypot(x, y))


def test_special_values_of_sin_cos_and_exp():
    for x in (0.0, -0.0, 1e-310):
        assert same_value(portable.sin(x), x) and portable.cos(x) == 1.0
    for x in (math.inf, -math.inf, math.nan):
        assert math.isnan(portable.sin(x)) and math.isnan(portable.cos(x))
    assert portable.exp(0.0) == 1.0 and portable.exp(-math.inf) == 0.0 and portable.exp(math.inf) == math.inf
    assert portable.exp(710.0) == math.inf and portable.exp(-746.0) == 0.0 and math.isnan(portable.exp(math.nan))
    assert portable.exp(709.78) == pytest.approx(math.exp(709.78), rel=1e-15)


def test_special_values_of_log():
    assert portable.log(1.0) == 0.0 and portable.log(0.0) == -math.inf and portable.log(math.inf) == math.inf
    assert math.isnan(portable.log(-1.0)) and math.isnan(portable.log(math.nan))
    assert portable.log(2.0) == math.log(2.0) and portable.log(math.e) == pytest.approx(1.0, rel=2e-16)


def test_sincos_is_sin_and_cos_bit_for_bit():
    """One reduction for both: the same bits as the two apart, signed zero and the fallback included."""
    x = np.concatenate([rng.uniform(-10.0, 10.0, 2000), [0.0, -0.0, 1e-310, 3.0 * portable.REDUCIBLE]])
    for v in x:
        s, c = portable.sincos(v)
        assert same_value(s, portable.sin(v)) and same_value(c, portable.cos(v))


def test_sin_and_cos_of_huge_arguments_fall_back_to_the_c_library():
    x = 2.0 * portable.REDUCIBLE
    assert portable.sin(x) == math.sin(x) and portable.cos(x) == math.cos(x)


def test_the_reduction_constants_are_the_digits_of_pi_and_ln_2():
    """pi/2 and ln 2 from 60-digit arithmetic: the parts sum to them, and the leading parts have the
    trailing zero bits that make their products with the reduction's integer exact."""
    from decimal import Decimal, getcontext

    getcontext().prec = 60
    pi = Decimal("3.14159265358979323846264338327950288419716939937510582097494459")
    ln2 = Decimal("0.693147180559945309417232121458176568075500134360255254120680009")
    pio2 = sum(Decimal(c) for c in (portable.PIO2_1, portable.PIO2_2, portable.PIO2_3))
    assert abs(pio2 - pi / 2) < Decimal("1e-36")
    assert abs(Decimal(portable.LN2_HI) + Decimal(portable.LN2_LO) - ln2) < Decimal("1e-29")
    assert math.frexp(portable.PIO2_1)[0] * 2**33 % 1 == 0 and math.frexp(portable.PIO2_2)[0] * 2**33 % 1 == 0
    assert math.frexp(portable.LN2_HI)[0] * 2**42 % 1 == 0
    for hi, lo, exact in [(portable.PI_HI, portable.PI_LO, pi), (portable.PIO6_HI, portable.PIO6_LO, pi / 6)]:
        assert abs(Decimal(hi) + Decimal(lo) - exact) < Decimal("1e-32")
