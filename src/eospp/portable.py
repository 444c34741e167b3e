"""Transcendental functions that give the same float64 results on every CPU.

numpy sends exp, log, log1p, arctan2, arcsin and others to SIMD kernels chosen at run time by
the CPU (its AVX-512 kernels and its AVX2 or scalar ones differ in the last bit), and the C
library picks FMA variants of exp, log, sin and cos by the CPU too. A last-bit difference in
the ES's self-adaptation or in a displacement changes a later choice of the ES, and a run's
trajectory then depends on the machine it ran on. The functions here are computed with
+, −, ×, ÷, sqrt, floor, frexp and exact powers of two only: IEEE 754 operations that
round the same way on every machine, which numba never fuses into FMAs (no fastmath). So a
seed gives the same trajectory on any CPU, with the same package versions
(docs/reproduction.md).

Each is a numpy ufunc (broadcasting, scalars, `out=`) compiled by numba, and callable from
numba-compiled code on scalars. Accuracy: within a few ulp of the correctly rounded result
(tests/test_portable.py holds them to numpy's within 4e-16 relative); sin and cos reduce
their argument by π/2 in three parts, accurate for |x| < 2**19 · π/2; beyond, by 2π rounded
to a float, so far beyond (|x| ≫ 1e6) the result is not the sine's (still the same on every
machine; the planner's headings are wrapped into [0, 2π)).

numba's on-disk cache does not follow calls into other files: after changing this module,
delete the cached `*.nbi`/`*.nbc` files under `src/eospp/**/__pycache__` (the kernels and the
guidance inline these functions), or their old arithmetic is loaded.
"""

from __future__ import annotations

import math
from decimal import Decimal, localcontext

import numpy as np
from numba import njit, vectorize

# Digits of π (more than the 3 × 53 bits the reductions below need).
_PI = Decimal("3.14159265358979323846264338327950288419716939937510582097494459230781640628"
              "62089986280348253421170679821480865132823066470938446095505822317253594081")


def _split(value: Decimal, parts: int, bits: int) -> tuple[float, ...]:
    """value as a sum of `parts` float64s, each but the last keeping only its leading
    `bits` significant bits, so k × part is exact for |k| < 2**(53 − bits)."""
    out = []
    rest = value
    with localcontext() as ctx:
        ctx.prec = 120
        for i in range(parts):
            f = float(rest)
            if i < parts - 1 and f != 0.0:
                m, e = math.frexp(f)
                f = math.ldexp(math.floor(m * 2.0**bits), e - bits)
            out.append(f)
            rest = rest - Decimal(f)
    return tuple(out)


with localcontext() as _ctx:  # every constant from 120 significant digits
    _ctx.prec = 120
    PIO2_1, PIO2_2, PIO2_3 = _split(_PI / 2, 3, 33)  # π/2, exact for |k| < 2**20 a part
    LN2_HI, LN2_LO = _split(Decimal(2).ln(), 2, 32)
    PIO4_HI, PIO4_LO = _split(_PI / 4, 2, 53)
    PIO2_HI, PIO2_LO = _split(_PI / 2, 2, 53)
    PI_HI, PI_LO = _split(_PI, 2, 53)
    TWO_OVER_PI = float(2 / _PI)
    INV_LN2 = float(1 / Decimal(2).ln())
    SQRT_HALF = float(Decimal("0.5").sqrt())
    TAN_PI_8 = float(Decimal(2).sqrt() - 1)  # tan(π/8)
TWO_PI = 2.0 * math.pi
REDUCTION_LIMIT = 2.0**19 * math.pi / 2  # |x| beyond: the three-part reduction is inexact

with localcontext() as _ctx:
    _ctx.prec = 120
    EXP_SCALE = float(32 / Decimal(2).ln())
    LN2_32_HI, LN2_32_LO = _split(Decimal(2).ln() / 32, 2, 32)


def _hi_lo(values: list[Decimal]) -> tuple[np.ndarray, np.ndarray]:
    """Each value as the nearest float and the float nearest what that leaves."""
    pairs = [_split(v, 2, 53) for v in values]
    return np.array([p[0] for p in pairs]), np.array([p[1] for p in pairs])


with localcontext() as _ctx:
    _ctx.prec = 120
    EXP2_HI, EXP2_LO = _hi_lo([Decimal(2) ** (Decimal(j) / 32) for j in range(32)])  # 2**(j/32)
    LOG_TABLE_OFFSET = 19  # j from −19 to 27: the c = 1 + j/64 nearest m in [√½, √2)
    LOG_C_HI, LOG_C_LO = _hi_lo([(1 + Decimal(j) / 64).ln() for j in range(-19, 28)])

POW2_OFFSET = 540  # POW2[k + POW2_OFFSET] = 2**k, k from −540 to 540
POW2 = np.array([math.ldexp(1.0, k) for k in range(-POW2_OFFSET, POW2_OFFSET + 1)])
TINY = 2.2250738585072014e-308  # the smallest normal float64
MANTISSA_MASK = (1 << 52) - 1
ONE_BITS = 1023 << 52  # the exponent bits of 1.0

# Taylor coefficients (each the float nearest the exact rational).
_E = tuple(1.0 / math.factorial(n) for n in range(7))  # exp(r), |r| ≤ ln2 / 64
_S = tuple((-1.0) ** n / math.factorial(2 * n + 1) for n in range(12))  # sin, |r| ≤ π/4
_C = tuple((-1.0) ** n / math.factorial(2 * n) for n in range(12))  # cos, |r| ≤ π/4
_A = tuple((-1.0) ** n / (2 * n + 1) for n in range(14))  # atan(v), |v| ≤ tan(π/16)
_L = tuple(2.0 / (2 * n + 1) for n in range(5))  # 2 atanh(s), |s| ≤ 0.0056

_, _, E2, E3, E4, E5, E6 = _E
_, S1, S2, S3, S4, S5, S6, S7, S8, S9, S10, S11 = _S
_, C1, C2, C3, C4, C5, C6, C7, C8, C9, C10, C11 = _C
_, A1, A2, A3, A4, A5, A6, A7, A8, A9, A10, A11, A12, A13 = _A
_, L1, L2, L3, L4 = _L


def _compiled(function):
    """numba's nopython compilation with numpy's error model, cached on disk (compiled per
    process where no cache location is writable, as eospp.kernels.compiled)."""
    try:
        return njit(cache=True, error_model="numpy")(function)
    except RuntimeError:
        return njit(error_model="numpy")(function)


def _inlined(function):
    """`_compiled`, inlined into its numba callers (a helper of their loops)."""
    try:
        return njit(cache=True, error_model="numpy", inline="always")(function)
    except RuntimeError:
        return njit(error_model="numpy", inline="always")(function)


def _ufunc(signature):
    """The function as a numpy ufunc of that signature (scalars, arrays, `out=`)."""
    def make(function):
        try:
            return vectorize([signature], cache=True)(function)
        except RuntimeError:
            return vectorize([signature])(function)
    return make


@_compiled
def exp_scalar(x: float) -> float:
    # Branch-free, so that a loop over it vectorises (the same operations in every lane).
    # x = (32 m + j) ln2 / 32 + r, |r| ≤ ln2 / 64; exp(x) = 2**m · 2**(j/32) · exp(r), the
    # 2**m applied as two exact powers of two (one rounding, as ldexp, where the result is
    # subnormal). Beyond [−746, 710] the result is 0 or inf whatever x; nan stays nan.
    xc = min(max(x, -746.0), 710.0) if x == x else 0.0
    k = math.floor(xc * EXP_SCALE + 0.5)
    r = (xc - k * LN2_32_HI) - k * LN2_32_LO
    n = int(k)
    j = n & 31
    m = n >> 5
    half = m >> 1
    q = r + r * r * (E2 + r * (E3 + r * (E4 + r * (E5 + r * E6))))  # exp(r) − 1
    t = EXP2_HI[j]
    y = (t + (EXP2_LO[j] + t * q)) * POW2[half + POW2_OFFSET] * POW2[m - half + POW2_OFFSET]
    return x if x != x else y


@_compiled
def exp_contiguous(x: np.ndarray, out: np.ndarray) -> None:
    """out[i] = exp_scalar(x[i]) for 1-D contiguous x and out (out may be x), in loops that
    vectorise: 2**m written as its bits where the result is a normal number; the other
    arguments (nan, |x| > 700) by exp_scalar after, in a loop run only when there are any (a
    conditional call keeps a loop from vectorising)."""
    n = x.size
    special = False
    for i in range(n):
        special |= not (-700.0 <= x[i] <= 700.0)
    saved = x.copy() if special else np.empty(0)  # the arguments, where out is x
    scale_bits = np.empty(n, dtype=np.int64)
    y = np.empty(n)
    for i in range(n):
        xi = x[i]
        xc = min(max(xi, -746.0), 710.0) if xi == xi else 0.0
        k = math.floor(xc * EXP_SCALE + 0.5)
        r = (xc - k * LN2_32_HI) - k * LN2_32_LO
        nk = int(k)
        j = nk & 31
        q = r + r * r * (E2 + r * (E3 + r * (E4 + r * (E5 + r * E6))))
        t = EXP2_HI[j]
        y[i] = t + (EXP2_LO[j] + t * q)
        scale_bits[i] = (min(max(nk >> 5, -1021), 1022) + 1023) << 52
    scale = scale_bits.view(np.float64)
    for i in range(n):
        out[i] = y[i] * scale[i]
    if special:
        for i in range(n):
            if not (-700.0 <= saved[i] <= 700.0):
                out[i] = exp_scalar(saved[i])


@_compiled
def _log_reduced(m: float, e: float) -> float:
    """log(m 2**e) for m in [√½, √2): log c + 2 atanh(s), c = 1 + j/64 the nearest, s =
    (m − c) / (m + c)."""
    j = math.floor((m - 1.0) * 64.0 + 0.5)  # an int in numba
    c = 1.0 + j * (1.0 / 64.0)
    s = (m - c) / (m + c)  # m − c exact (Sterbenz); |s| < 0.0056
    z = s * s
    tail = s * z * (L1 + z * (L2 + z * (L3 + z * L4)))
    i = j + LOG_TABLE_OFFSET
    return (e * LN2_HI + LOG_C_HI[i]) + (2.0 * s + ((e * LN2_LO + LOG_C_LO[i]) + tail))


@_compiled
def log_scalar(x: float) -> float:
    if x != x or x == math.inf:
        return x
    if x < 0.0:
        return math.nan
    if x == 0.0:
        return -math.inf
    m, e = math.frexp(x)  # x = m 2**e, m in [0.5, 1)
    if m < SQRT_HALF:
        m *= 2.0
        e -= 1
    return _log_reduced(m, float(e))


@_compiled
def log1p_scalar(x: float) -> float:
    if x != x or x == math.inf:
        return x
    u = 1.0 + x
    if u == 1.0:
        return x  # |x| below half an ulp of 1: log1p(x) = x to working precision
    if u <= 0.0:
        return -math.inf if u == 0.0 else math.nan
    return log_scalar(u) * (x / (u - 1.0))  # Goldberg's correction of the rounding in 1 + x


@_compiled
def log1p_contiguous(x: np.ndarray, out: np.ndarray) -> None:
    """out[i] = log1p_scalar(x[i]) for 1-D contiguous x and out (out may be x), in loops that
    vectorise: the exponent and mantissa of 1 + x read from their bits instead of frexp;
    the arguments that need a special case (1 + x not a positive normal number) by log1p_scalar
    after, in a loop run only when there are any."""
    n = x.size
    u = np.empty(n)
    special = False
    for i in range(n):
        u[i] = 1.0 + x[i]
    for i in range(n):
        special |= not (TINY <= u[i] < math.inf)
    saved = x.copy() if special else np.empty(0)  # the arguments, where out is x
    bits = u.view(np.int64)
    mantissa_bits = np.empty(n, dtype=np.int64)
    for i in range(n):
        mantissa_bits[i] = (bits[i] & MANTISSA_MASK) | ONE_BITS
    mantissa = mantissa_bits.view(np.float64)  # in [1, 2)
    for i in range(n):
        e = float(((bits[i] >> 52) & 0x7FF) - 1023)
        m = mantissa[i]
        big = m >= 2.0 * SQRT_HALF
        m = m * 0.5 if big else m
        e = e + 1.0 if big else e
        d = u[i] - 1.0
        value = _log_reduced(m, e) * (x[i] / d)
        out[i] = x[i] if d == 0.0 else value
    if special:
        for i in range(n):
            if not (TINY <= u[i] < math.inf):
                out[i] = log1p_scalar(saved[i])


@_inlined
def sincos(x: float) -> tuple[float, float]:
    """(sin x, cos x): x = k π/2 + r, |r| ≤ π/4, the kernels at r swapped and negated by
    k mod 4; branch-free, so that loops over it vectorise."""
    finite = x - x == 0.0  # false for nan and ±inf
    y = x if abs(x) <= REDUCTION_LIMIT else x % TWO_PI  # fmod (exact) and one addition
    y = y if finite else 0.0
    k = math.floor(y * TWO_OVER_PI + 0.5)
    r = ((y - k * PIO2_1) - k * PIO2_2) - k * PIO2_3
    q = int(k) & 3
    z = r * r
    ps = S11
    for c in (S10, S9, S8, S7, S6, S5, S4, S3, S2, S1):
        ps = ps * z + c
    pc = C11
    for c in (C10, C9, C8, C7, C6, C5, C4, C3, C2):
        pc = pc * z + c
    sr = r + r * z * ps if r != 0.0 else r
    cr = 1.0 + z * (C1 + z * pc)
    sine = sr if q == 0 else (cr if q == 1 else (-sr if q == 2 else -cr))
    cosine = cr if q == 0 else (-sr if q == 1 else (-cr if q == 2 else sr))
    return (sine, cosine) if finite else (math.nan, math.nan)


@_compiled
def sin_scalar(x: float) -> float:
    return sincos(x)[0]


@_compiled
def cos_scalar(x: float) -> float:
    return sincos(x)[1]


@_compiled
def _atan_unit(t: float) -> float:
    """atan(t) for t in [0, 1]."""
    if t < 1e-8:
        return t  # t³/3 is below half an ulp of t
    offset_hi, offset_lo = 0.0, 0.0
    if t > TAN_PI_8:  # atan(t) = π/4 + atan((t − 1) / (t + 1))
        t = (t - 1.0) / (t + 1.0)
        offset_hi, offset_lo = PIO4_HI, PIO4_LO
    # atan(t) = 2 atan(v), v = t / (1 + √(1 + t²)), |v| ≤ tan(π/16)
    v = t / (1.0 + math.sqrt(1.0 + t * t))
    z = v * v
    p = A13
    for c in (A12, A11, A10, A9, A8, A7, A6, A5, A4, A3, A2, A1):
        p = p * z + c
    return offset_hi + (offset_lo + 2.0 * (v + v * z * p))


@_compiled
def atan2_scalar(y: float, x: float) -> float:
    if x != x or y != y:
        return math.nan
    ay, ax = abs(y), abs(x)
    if math.isinf(ax) or math.isinf(ay):
        if math.isinf(ax) and math.isinf(ay):
            a = PIO4_HI if x > 0.0 else 3.0 * PIO4_HI
        elif math.isinf(ax):
            a = 0.0 if x > 0.0 else PI_HI
        else:
            a = PIO2_HI
        return math.copysign(a, y)
    if ay == 0.0:
        a = 0.0 if math.copysign(1.0, x) > 0.0 else PI_HI
    elif ax == 0.0:
        a = PIO2_HI
    elif ay <= ax:
        a = _atan_unit(ay / ax)
        if x < 0.0:
            a = PI_HI - (a - PI_LO)
    else:
        b = _atan_unit(ax / ay)  # a = π/2 − b
        a = PIO2_HI - (b - PIO2_LO) if x > 0.0 else PIO2_HI + (b + PIO2_LO)
    return math.copysign(a, y)


@_ufunc("float64(float64)")
def _exp_ufunc(x):
    return exp_scalar(x)


def _contiguous(x, out) -> bool:
    """Whether x (and out) are C-contiguous float64 arrays of one shape, for the loops that
    vectorise."""
    return (isinstance(x, np.ndarray) and x.dtype == np.float64 and x.flags.c_contiguous
            and x.ndim > 0 and (out is None or (isinstance(out, np.ndarray)
                                                and out.dtype == np.float64
                                                and out.flags.c_contiguous
                                                and out.shape == x.shape)))


def _vectorised(kernel, ufunc, x, out):
    """kernel(x, out) over a C-contiguous float array (and `out`), else the ufunc: the same
    values either way (tests/test_portable.py)."""
    if _contiguous(x, out):
        result = np.empty_like(x) if out is None else out
        kernel(x.reshape(-1), result.reshape(-1))
        return result
    return ufunc(x) if out is None else ufunc(x, out=out)


def exp(x, out=None):
    """e**x; as a ufunc (scalars, arrays, `out=`), with a vectorised path for a
    C-contiguous float array and `out`."""
    return _vectorised(exp_contiguous, _exp_ufunc, x, out)


@_ufunc("float64(float64)")
def log(x):
    """The natural logarithm."""
    return log_scalar(x)


@_ufunc("float64(float64)")
def _log1p_ufunc(x):
    return log1p_scalar(x)


def log1p(x, out=None):
    """log(1 + x), accurate for small x; as a ufunc (scalars, arrays, `out=`), with a
    vectorised path for a C-contiguous float array and `out`."""
    return _vectorised(log1p_contiguous, _log1p_ufunc, x, out)


@_ufunc("float64(float64)")
def sin(x):
    """The sine of x (radians)."""
    return sin_scalar(x)


@_ufunc("float64(float64)")
def cos(x):
    """The cosine of x (radians)."""
    return cos_scalar(x)


@_ufunc("float64(float64, float64)")
def arctan2(y, x):
    """The angle of (x, y) in [−π, π], as numpy.arctan2 (signed zeros and infinities)."""
    return atan2_scalar(y, x)


@_compiled
def asin_scalar(x: float) -> float:
    if not abs(x) <= 1.0:
        return math.nan
    return atan2_scalar(x, math.sqrt((1.0 - x) * (1.0 + x)))


@_compiled
def acos_scalar(x: float) -> float:
    if not abs(x) <= 1.0:
        return math.nan
    return atan2_scalar(math.sqrt((1.0 - x) * (1.0 + x)), x)


@_ufunc("float64(float64)")
def arcsin(x):
    """The arcsine, in [−π/2, π/2]; nan outside [−1, 1]."""
    return asin_scalar(x)


@_ufunc("float64(float64)")
def arccos(x):
    """The arccosine, in [0, π]; nan outside [−1, 1]."""
    return acos_scalar(x)


@_ufunc("float64(float64, float64)")
def logaddexp(a, b):
    """log(exp(a) + exp(b)) without overflow, as numpy.logaddexp."""
    if a == b:
        return a + LN2_HI + LN2_LO
    d = a - b
    if d > 0.0:
        return a + log1p_scalar(exp_scalar(-d))
    if d <= 0.0:
        return b + log1p_scalar(exp_scalar(d))
    return d  # nan
