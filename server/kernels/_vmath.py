"""Branch-free exp, expm1, log, sin and cos for compiled loops over lanes.

Why: LLVM does not vectorise calls into libm and the llvmlite wheels have no SVML, so
``math.exp`` in a loop over independent lanes stays scalar (~10-19 ns a call here);
arithmetic written in the loop body is vectorised 4 doubles wide (~3 ns an exp,
/work/shared/notes/vector-math.md). Every function here is straight-line arithmetic,
integer bit operations and selects, so a loop that inlines them can be vectorised.

Method (textbook range reduction, coefficients are Taylor coefficients, no tables):

- exp: x = k ln2 + r, |r| <= ln2/2 (Cody-Waite: ln2 split into a high part with 11
  trailing zero bits and a low part), exp(r) by the degree-13 Taylor polynomial
  (truncation < 5e-18), 2^k written into the exponent bits in two factors so that
  results down to the subnormal range and the underflow to 0 come out as libm's;
- expm1: the same reduction, ``2^k expm1(r) + (2^k - 1)``: exact for k = 0 (the small
  arguments where exp(x) - 1 would cancel);
- log: x = 2^e m, m in [sqrt(1/2), sqrt(2)), f = m - 1 (exact), s = f/(2 + f),
  ``log(1 + f) = f - s (f - R)``, R = sum 2 s^(2n)/(2n + 1) to n = 10 (truncation
  < 1e-17); -inf at 0, NaN below 0 and for NaN, inf at inf; subnormals rescaled;
- sin, cos: x = k pi/2 + r, |r| <= pi/4 (pi/2 in three parts, accurate for |x| up to
  ~1e6 rad), Taylor polynomials of degree 19 and 18, the quadrant selected from k.

Accuracy against ``math``: a few 1e-16 relative (tests/kernels/test_vmath.py).
"""

from __future__ import annotations

import math

from llvmlite import ir
from numba import types
from numba.extending import intrinsic, register_jitable


@intrinsic
def f64_from_bits(typingctx, bits):  # type: ignore[no-untyped-def]
    """The float64 whose IEEE bits are the int64 ``bits`` (a register bitcast)."""
    if bits != types.int64:
        return None

    def codegen(context, builder, sig, args):  # type: ignore[no-untyped-def]
        return builder.bitcast(args[0], ir.DoubleType())

    return types.float64(types.int64), codegen


@intrinsic
def bits_of_f64(typingctx, x):  # type: ignore[no-untyped-def]
    """The IEEE bits of the float64 ``x`` as an int64 (a register bitcast)."""
    if x != types.float64:
        return None

    def codegen(context, builder, sig, args):  # type: ignore[no-untyped-def]
        return builder.bitcast(args[0], ir.IntType(64))

    return types.int64(types.float64), codegen


_LOG2E = 1.4426950408889634
_LN2_HI = 6.93147180369123816490e-01  # ln 2 with 11 trailing zero bits: k * hi is exact
_LN2_LO = 1.90821492927058770002e-10
_ROUND = 6755399441055744.0  # 1.5 * 2^52: adding it rounds to the nearest integer
_EXP_OVERFLOW = 709.782712893384  # exp(x) = inf above
_X_MAX = 1400.0  # beyond +-1400 exp over/underflows anyway; keeps k in the int range
_TWO_OVER_PI = 0.6366197723675814
_PIO2_1 = 1.57079632673412561417e00  # pi/2 in three parts (33 + 33 + 53 bits)
_PIO2_2 = 6.07710050650619224932e-11
_PIO2_3 = 2.02226624879595063154e-21
_SQRT2 = 1.4142135623730951
_TINY = 2.2250738585072014e-308  # smallest normal float64
_MANT = (1 << 52) - 1
_ROUND_BITS = 0x4338000000000000  # the bits of _ROUND


# Each function is flat (no calls but the bitcasts) and inlined into its caller's numba
# IR: one inline per call site (nested helpers made the training kernel take minutes
# to compile).


@register_jitable(inline="always")
def vexp(x):
    """exp(x), branch-free (see the module docstring)."""
    x = min(x, _X_MAX)
    x = max(x, -_X_MAX)
    k = (x * _LOG2E + _ROUND) - _ROUND  # nearest integer to x / ln 2
    r = (x - k * _LN2_HI) - k * _LN2_LO
    k1 = (0.5 * k + _ROUND) - _ROUND
    # int64 of an integer-valued float by the magic-number trick: AVX2 has no vector
    # float64 -> int64 conversion, the integer subtraction vectorises
    a = f64_from_bits((bits_of_f64(k1 + _ROUND) - _ROUND_BITS + 1023) << 52)
    b = f64_from_bits((bits_of_f64((k - k1) + _ROUND) - _ROUND_BITS + 1023) << 52)
    # expm1(r), Taylor to r^13 (Horner)
    p = 1.0 / 6227020800.0
    p = p * r + 1.0 / 479001600.0
    p = p * r + 1.0 / 39916800.0
    p = p * r + 1.0 / 3628800.0
    p = p * r + 1.0 / 362880.0
    p = p * r + 1.0 / 40320.0
    p = p * r + 1.0 / 5040.0
    p = p * r + 1.0 / 720.0
    p = p * r + 1.0 / 120.0
    p = p * r + 1.0 / 24.0
    p = p * r + 1.0 / 6.0
    p = p * r + 0.5
    em = r + r * r * p
    return ((1.0 + em) * a) * b


@register_jitable(inline="always")
def vexpm1(x):
    """expm1(x) = exp(x) - 1, branch-free, accurate near 0."""
    xc = min(x, _X_MAX)
    xc = max(xc, -_X_MAX)
    k = (xc * _LOG2E + _ROUND) - _ROUND
    r = (xc - k * _LN2_HI) - k * _LN2_LO
    k1 = (0.5 * k + _ROUND) - _ROUND
    a = f64_from_bits((bits_of_f64(k1 + _ROUND) - _ROUND_BITS + 1023) << 52)
    b = f64_from_bits((bits_of_f64((k - k1) + _ROUND) - _ROUND_BITS + 1023) << 52)
    p = 1.0 / 6227020800.0
    p = p * r + 1.0 / 479001600.0
    p = p * r + 1.0 / 39916800.0
    p = p * r + 1.0 / 3628800.0
    p = p * r + 1.0 / 362880.0
    p = p * r + 1.0 / 40320.0
    p = p * r + 1.0 / 5040.0
    p = p * r + 1.0 / 720.0
    p = p * r + 1.0 / 120.0
    p = p * r + 1.0 / 24.0
    p = p * r + 1.0 / 6.0
    p = p * r + 0.5
    em = r + r * r * p
    s = a * b
    res = s * em + (s - 1.0)  # exactly em for k = 0
    return math.inf if x > _EXP_OVERFLOW else res


@register_jitable(inline="always")
def vlog(x):
    """log(x), branch-free: -inf at 0, NaN for x < 0 or NaN, inf at inf."""
    small = x < _TINY
    y = x * 18014398509481984.0 if small else x  # 2^54: subnormals become normal
    bits = bits_of_f64(y)
    # the biased exponent as a float without an int -> float conversion: the exponent
    # bits (sign 0) shifted right by 52 are OR-ed into the mantissa of _ROUND
    eb = f64_from_bits(((bits & 0x7FF0000000000000) >> 52) | _ROUND_BITS) - _ROUND
    m = f64_from_bits((bits & _MANT) | (1023 << 52))  # in [1, 2)
    big = m > _SQRT2
    m = 0.5 * m if big else m
    ef = eb - (1077.0 if small else 1023.0) + (1.0 if big else 0.0)
    f = m - 1.0
    s = f / (2.0 + f)
    z = s * s
    q = 2.0 / 21.0
    q = q * z + 2.0 / 19.0
    q = q * z + 2.0 / 17.0
    q = q * z + 2.0 / 15.0
    q = q * z + 2.0 / 13.0
    q = q * z + 2.0 / 11.0
    q = q * z + 2.0 / 9.0
    q = q * z + 2.0 / 7.0
    q = q * z + 2.0 / 5.0
    q = q * z + 2.0 / 3.0
    lm = f - s * (f - z * q)
    res = ef * _LN2_HI + (lm + ef * _LN2_LO)
    res = -math.inf if x == 0.0 else res
    res = math.inf if x == math.inf else res
    return math.nan if not (x >= 0.0) else res


@register_jitable(inline="always")
def vsincos(x):
    """(sin x, cos x), branch-free; accurate to a few ulp for |x| < ~1e6 rad."""
    xc = min(max(x, -1e9), 1e9)
    k = (xc * _TWO_OVER_PI + _ROUND) - _ROUND
    r = ((xc - k * _PIO2_1) - k * _PIO2_2) - k * _PIO2_3
    z = r * r
    # sin(r), Taylor to r^19
    p = -1.0 / 121645100408832000.0
    p = p * z + 1.0 / 355687428096000.0
    p = p * z - 1.0 / 1307674368000.0
    p = p * z + 1.0 / 6227020800.0
    p = p * z - 1.0 / 39916800.0
    p = p * z + 1.0 / 362880.0
    p = p * z - 1.0 / 5040.0
    p = p * z + 1.0 / 120.0
    p = p * z - 1.0 / 6.0
    s = r + r * z * p
    # cos(r), Taylor to r^18
    p = -1.0 / 6402373705728000.0
    p = p * z + 1.0 / 20922789888000.0
    p = p * z - 1.0 / 87178291200.0
    p = p * z + 1.0 / 479001600.0
    p = p * z - 1.0 / 3628800.0
    p = p * z + 1.0 / 40320.0
    p = p * z - 1.0 / 720.0
    p = p * z + 1.0 / 24.0
    c = 1.0 - 0.5 * z + z * z * p
    # quadrant q = k mod 4: (sin, cos) = (s, c), (c, -s), (-s, -c), (-c, s); written
    # as one swap and two sign selects (a chain of selects on q is not vectorised)
    q = (bits_of_f64(k + _ROUND) - _ROUND_BITS) & 3
    odd = (q & 1) != 0
    sn = (c if odd else s) * (-1.0 if (q & 2) != 0 else 1.0)
    cs = (s if odd else c) * (-1.0 if ((q + 1) & 2) != 0 else 1.0)
    nan = x != x
    return (math.nan if nan else sn), (math.nan if nan else cs)


@register_jitable
def vsin(x):
    """sin(x) (``vsincos``)."""
    return vsincos(x)[0]


@register_jitable
def vcos(x):
    """cos(x) (``vsincos``)."""
    return vsincos(x)[1]
