"""sin and cos of one float64 together, branch-free, so that a numba loop calling it is vectorised.

Why. The right-hand side of Eqs. (4) (mot1) and (5) (motn) takes one sin and one cos per oscillator
per evaluation (the mean field R exp(i Theta) of Eq. (3) (Z), expanded with the angle-difference
identity, needs sin theta_n and cos theta_n). libm's sin and cos are scalar calls with branches on the
argument's size; this function is straight-line arithmetic, which LLVM turns into SIMD code when a loop
calls it (:func:`sincos_array`). The phases theta_n are not wrapped (``|theta|`` grows like tau), so the
range reduction must hold for large arguments.

Algorithm, for x with ``|x|`` <= :data:`LIMIT`:

1. k = round(x 2/pi), by adding and subtracting :data:`ROUND_SHIFT` = 1.5 2^52 (round to nearest,
   ties to even, without a rounding instruction); ``|k|`` <= 8276057 < 2^23.
2. r = x - k pi/2 as an unevaluated sum r + r_t (Cody-Waite in four pieces, with an error-free sum).
   pi/2 = PIO2_1 + PIO2_2 + PIO2_3 + PIO2_4 + 2e-43: PIO2_1 has 30 significant bits, PIO2_2 is a
   multiple of 2^-53 below 2^-30, PIO2_3 has 30 significant bits, so k PIO2_1, k PIO2_2, k PIO2_3 are
   exact for ``|k|`` <= 2^23, and (x - k PIO2_1) - k PIO2_2 is exact too (a multiple of 2^-53 below 1);
   subtracting k PIO2_3 is Knuth's TwoSum (exact); only k PIO2_4 (< 1.4e-19) and the sum of the low
   parts are rounded, and with pi/2's own remainder the error of r + r_t is below 2^-114 + 2^-106 ``|r|``.
   The doubles hardest to reduce (a scan of every k, tests/test_sincos.py) are x = 45.553093477052,
   the closest to a multiple of pi/2 (``|x - 29 pi/2|`` = 6.2e-19), and x = 7666483.53042661, the
   smallest ``|x - k pi/2|`` / k (2.0e-16 at k = 4880635): r keeps a relative accuracy of 2^-61 there.
3. Minimax polynomials on ``|r|`` <= R_MAX = 0.7854 (pi/4 plus a margin for step 1's rounding), z = r^2:
   sin r = r + (r z S(z) + r_t (1 - z/2)), cos r = w + (((1 - w) - z/2) + (z^2 C(z) - r r_t)) with
   w = 1 - z/2 (the bracket recovers the rounding of w exactly, as in FreeBSD's k_cos.c); S and C have
   six coefficients each (sin of degree 13, cos of degree 14 in r); the polynomials' own relative
   errors are 3.7e-18 (2^-58) and 5.7e-20.
4. The quadrant q = k mod 4 (computed in floating point: k - 4 floor(k/4)) swaps and negates the two
   kernels; each choice is a scalar ternary on floats, which LLVM turns into a vector select.

Edge cases: sin(+-0) = +-0 (selected, since the sums of step 2 lose the sign of zero), cos(+-0) = 1;
subnormal and tiny x give sin x = x; nan and +-inf give nan for both (inf - inf in step 2).
Beyond the limit, ``|x|`` > LIMIT = 1.3e7, both results are **nan**, on purpose: there k PIO2_1 is no
longer exact and the reduction would lose accuracy silently; a model kernel that sees nan forces
stops its integration, and a caller whose phases may pass 1.3e7 (tau beyond ~1.3e7 at unit
frequency) must wrap them first (theta mod 2 pi changes no force).

Provenance of the constants. tools/fit_sincos.py derives all of them with mpmath: the pi/2 split
(pi/2 and its remainders rounded to 30 significant bits, to a multiple of 2^-53, to 30 significant
bits and to a double), and S, C by Remez's exchange algorithm
minimising the relative error of sin r and cos r on (0, R_MAX], then rounded to doubles one at a
time with the rest refitted; tests/test_sincos.py re-runs it and requires these values bit for bit.

Accuracy measured (tests/test_sincos.py, in ulps of the exact value): sin 0.761, cos 0.755 on 10^6
arguments uniform in [-1e7, 1e7]; sin 0.724, cos 0.742 on 10^6 log-uniform magnitudes from 1e-300
(both signs); sin 0.787 (x = 1453871.746015428), cos 0.790 (x = 12775658.019154184) on the doubles
nearest k pi/4 and their neighbours for every k up to the limit; 0.50 on the hardest reduction
cases; exact (sin x = x, cos x = 1) below 2^-27. So every result is one of the two doubles around
the exact value; on the uniform set 3.2% of them are not the correctly rounded one.

Determinism. Only IEEE-754 additions, multiplications and comparisons in double precision, each
correctly rounded, with no fast-math flags: LLVM may neither reassociate nor contract a*b + c into a
fused multiply-add, so the scalar path and every lane of the vector loop (of any width: SSE2, AVX2,
AVX-512, and the loop's scalar remainder) compute the same operations and give bitwise the same
numbers, on every x86-64 CPU alike. What could differ: a caller compiled with ``fastmath=True``
(contraction into FMA changes last bits; reassociation *breaks* the rounding trick of step 1 and the
exact sums of step 2, so never call this from a fastmath function); and the speed, which depends on
the vector width the CPU offers and LLVM chooses.
"""

from __future__ import annotations

import math

import numba
import numpy as np

__all__ = ["sincos", "sincos_array", "LIMIT"]

#: Largest ``|x|`` handled: k = round(x 2/pi) stays <= 8276057, below the 2^23 up to which k PIO2_1,
#: k PIO2_2 and k PIO2_3 are exact. Beyond it both results are nan (module docstring).
LIMIT = 1.3e7
#: 1.5 2^52: adding and subtracting it rounds ``|t|`` < 2^51 to the nearest integer (ties to even).
ROUND_SHIFT = 6755399441055744.0

# Derived by tools/fit_sincos.py (module docstring); the test re-derives them bit for bit.
TWO_OVER_PI = 0.6366197723675814
PIO2_1 = 1.5707963276654482
PIO2_2 = -8.705515197604541e-10
PIO2_3 = -4.978996252159425e-17
PIO2_4 = 1.6446256936324258e-26
S0 = -0.1666666666666663
S1 = 0.00833333333332184
S2 = -0.00019841269829358528
S3 = 2.7557313538514234e-06
S4 = -2.5050734389257543e-08
S5 = 1.5895433289345236e-10
C0 = 0.041666666666666595
C1 = -0.0013888888888873342
C2 = 2.480158728900208e-05
C3 = -2.755731421703886e-07
C4 = 2.087570539602921e-09
C5 = -1.1358749239936804e-11


@numba.njit(cache=True)
def sincos(x):
    """sin(x) and cos(x) of one float64, branch-free (module docstring: algorithm, limit, accuracy).

    Parameters
    ----------
    x : float
        The angle; ``|x|`` <= :data:`LIMIT` = 1.3e7 (beyond it, and for nan or inf, both results are nan).

    Returns
    -------
    s, c : float
        sin(x) and cos(x), each within 1 ulp of the exact value (0.79 ulp at most, measured).
    """
    t = x * TWO_OVER_PI
    k = (t + ROUND_SHIFT) - ROUND_SHIFT
    # exact, by the choice of PIO2_1 and PIO2_2 (tools/fit_sincos.py)
    a = (x - k * PIO2_1) - k * PIO2_2
    # TwoSum: hi + lo = a - k PIO2_3 exactly
    b = k * PIO2_3
    hi = a - b
    v = hi - a
    lo = (a - (hi - v)) - (b + v)
    tail = lo - k * PIO2_4
    # Fast2Sum, exact since |tail| < |hi|: |lo| <= ulp(hi)/2 and, for k != 0, |k PIO2_4| < 4e-4 |hi|
    # (|x - k pi/2| >= 4.1e-23 k over the range, module docstring)
    r = hi + tail
    rt = (hi - r) + tail

    z = r * r
    hz = 0.5 * z
    ps = S0 + z * (S1 + z * (S2 + z * (S3 + z * (S4 + z * S5))))
    sr = r + (r * z * ps + rt * (1.0 - hz))
    pc = C0 + z * (C1 + z * (C2 + z * (C3 + z * (C4 + z * C5))))
    w = 1.0 - hz
    cr = w + (((1.0 - w) - hz) + (z * z * pc - r * rt))

    q = k - 4.0 * np.floor(k * 0.25)
    swap = (q == 1.0) | (q == 3.0)
    s = cr if swap else sr
    co = sr if swap else cr
    s = -s if q >= 2.0 else s
    co = -co if (q == 1.0) | (q == 2.0) else co
    s = x if x == 0.0 else s
    out = abs(x) > LIMIT
    s = math.nan if out else s
    co = math.nan if out else co
    return s, co


@numba.njit(cache=True)
def sincos_array(x, s, c):
    """Fill s, c with sin and cos of x, element by element (:func:`sincos`, vectorised by LLVM).

    Parameters
    ----------
    x : ndarray of float64, shape (n,)
        Angles, ``|x|`` <= :data:`LIMIT` (else nan out).
    s, c : ndarray of float64, shape (n,)
        Outputs, overwritten; bitwise the values :func:`sincos` returns for each element.

    Returns
    -------
    None
    """
    n = x.shape[0]
    if s.shape[0] != n or c.shape[0] != n:
        raise ValueError("sincos_array: x, s and c must have the same length")
    for i in range(n):
        s[i], c[i] = sincos(x[i])

