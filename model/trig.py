"""sin and cos of the platform's angles as CasADi expressions, with no libm call (issue 14).

The generated kernels evaluate sin and cos of roll and pitch at every configuration: twelve angles
per control period. Through libm each is a call of 60 to 110 instructions, and each call makes
the compiler store every live floating-point value around it (the System V ABI preserves no XMM
register). Written out, the two functions of one angle share their argument reduction and take
about seventy operations, which the compiler schedules with the rest of the kernel.

The method is fdlibm's (Sun Microsystems 1993; the kernels of glibc's and musl's sin and cos):
- reduce x = n π/2 + r, |r| ≤ π/4 (to rounding), with n = round(x 2/π) and π/2 in two parts
  (Cody and Waite 1980): the first has 33 bits, so n·PIO2_1 is exact for |n| < 2²⁰, and
  |x| ≤ 823,550 rad keeps the reduction's error below 1e-16 absolute;
- sin r and cos r from fdlibm's minimax polynomials of __kernel_sin and __kernel_cos on
  [−π/4, π/4] (error below 1 ulp), cos in its compensated form;
- pick ±sin r or ±cos r by the quadrant n mod 4.
Angles beyond ``RANGE`` give NaN, which every kernel's finiteness checks report: no platform
turns that far, and a simulation that does has already failed.

``tests/test_trig.py`` checks both against NumPy's (glibc's) to 1 ulp over ±RANGE and at the
multiples of π/4, their NaN beyond, and their derivatives.
"""

from __future__ import annotations

import math
from typing import Any

import casadi as ca

RANGE = 823_550.0  # rad: |n| < 2^19, where n·PIO2_1 stays exact and the reduction accurate
ROUNDER = 6755399441055744.0  # 1.5·2⁵²: t + ROUNDER rounds t to an integer
INV_PIO2 = 6.36619772367581382433e-01  # 2/π
PIO2_1 = 1.57079632673412561417e00  # the first 33 bits of π/2
PIO2_1T = 6.07710050650619224932e-11  # π/2 − PIO2_1
SIN = (  # __kernel_sin: sin r = r + r³ (S1 + r² (S2 + ... + r² S6))
    -1.66666666666666324348e-01,
    8.33333333332248946124e-03,
    -1.98412698298579493134e-04,
    2.75573137070700676789e-06,
    -2.50507602534068634195e-08,
    1.58969099521155010221e-10,
)
COS = (  # __kernel_cos: cos r = 1 − r²/2 + r⁴ (C1 + r² (C2 + ... + r² C6))
    4.16666666666666019037e-02,
    -1.38888888888741095749e-03,
    2.48015872894767294178e-05,
    -2.75573143513906633035e-07,
    2.08757232129817482790e-09,
    -1.13596475577881948265e-11,
)


def _horner(z: ca.SX, coefficients: tuple[float, ...]) -> ca.SX:
    value: Any = coefficients[-1]
    for c in reversed(coefficients[:-1]):
        value = c + z * value
    return value


def _nearest_integer(t: ca.SX) -> ca.SX:
    """Round ``t`` to the nearest integer, for |t| < 2⁵¹.

    Adding and removing 1.5·2⁵² rounds to nearest (the IEEE default) in two additions, where floor
    takes about twenty instructions on baseline x86-64 (no SSE4.1). Written as a sum with
    −ROUNDER, which CasADi keeps; it simplifies (t + c) − c to t. Its derivative is that of t: use
    it on integers only.
    """
    return (t + ROUNDER) + (-ROUNDER)


def _bit(value: ca.SX) -> tuple[ca.SX, ca.SX]:
    """Split an integer-valued ``value`` into its lowest bit (0 or 1) and floor(value / 2), exactly.

    value/2 − 1/4 is never halfway between integers, and rounds to floor(value / 2).
    """
    half = _nearest_integer(0.5 * value - 0.25)
    return value - 2.0 * half, half


def sin_cos(x: ca.SX) -> tuple[ca.SX, ca.SX]:
    """Return sin x and cos x for |x| ≤ RANGE, NaN beyond.

    Both are within 1.2e-16 of the exact values, and within 1 ulp where they are at least 2⁻²⁰.
    """
    n = ca.floor(x * INV_PIO2 + 0.5)  # floor, not _nearest_integer: its derivative is 0 (Kane's AD)
    r = (x - n * PIO2_1) - n * PIO2_1T
    z = r * r
    sine = r + z * r * _horner(z, SIN)
    half = 0.5 * z
    w = 1.0 - half
    cosine = w + (((1.0 - w) - half) + z * z * _horner(z, COS))
    # the quadrant n mod 4 = 2 b1 + b0: sin x = ±(sin r or cos r), − in quadrants 2 and 3, cos r
    # in the odd ones; cos x likewise, − in quadrants 1 and 2. Products with 0 and ±1 and sums
    # with 0 are exact, so the choice costs no rounding.
    b0, n_half = _bit(n)
    b1, _ = _bit(n_half)
    guard = ca.if_else(ca.fabs(x) <= RANGE, 1.0, math.nan)
    sin_scale = (1.0 - 2.0 * b1) * guard
    cos_scale = (1.0 - 2.0 * (b0 + b1 - 2.0 * b0 * b1)) * guard
    b0_not = 1.0 - b0
    return sin_scale * (sine * b0_not + cosine * b0), cos_scale * (cosine * b0_not + sine * b0)


NEAR = 0.05  # rad: the largest step ``near`` takes
SERIES_REMAINDER = 1e-19  # what ``near``'s series of sin δ and cos δ may leave out: 1e-3 ulp of 1


def near(sine: ca.SX, cosine: ca.SX, delta: ca.SX, bound: float = NEAR) -> tuple[ca.SX, ca.SX]:
    """Return sin and cos of a + δ from sin a and cos a, for |δ| ≤ ``bound`` ≤ NEAR.

    Angle addition, with the series of sin δ and cos δ taken until their remainder at ``bound``
    is below SERIES_REMAINDER, far below an ulp: the result is as accurate as sin a and cos a.
    Twelve operations for steps up to 1e-3 rad (the series to δ⁵/5! and δ⁴/4!), twenty up to NEAR
    (to δ⁹/9! and δ⁸/8!), against about seventy for ``sin_cos``. The caller checks |δ| ≤ bound.
    """
    if not 0 < bound <= NEAR:
        raise ValueError(f"near: bound must be in (0, {NEAR}] rad, got {bound!r}")
    terms = 1  # sin δ to δ^(2 terms + 1), cos δ to δ^(2 terms)
    while bound ** (2 * terms + 2) / math.factorial(2 * terms + 2) > SERIES_REMAINDER:
        terms += 1
    d2 = delta * delta
    sin_delta: Any = 1.0
    cos_delta: Any = 1.0
    for k in range(terms, 0, -1):  # nested: 1 − d2/(2·3) (1 − d2/(4·5) (...)), 1 − d2/(1·2) (...)
        sin_delta = 1.0 - d2 / float((2 * k) * (2 * k + 1)) * sin_delta
        cos_delta = 1.0 - d2 / float((2 * k - 1) * (2 * k)) * cos_delta
    sin_delta = delta * sin_delta
    return sine * cos_delta + cosine * sin_delta, cosine * cos_delta - sine * sin_delta


def sin(x: ca.SX) -> ca.SX:
    """The sine of ``sin_cos``; CSE shares the reduction with ``cos`` of the same angle."""
    return sin_cos(x)[0]


def cos(x: ca.SX) -> ca.SX:
    """The cosine of ``sin_cos``."""
    return sin_cos(x)[1]
