/* tanh without a libm call, for the kernels of mb_kernels_v3.c (docs/performance.md).
 *
 * The kernels' Coulomb laws take tanh(v / v_s) of the leg and actuator rates (v_s = 1 mm/s): 20
 * calls a period. A call makes the compiler store every live floating-point value around it (the
 * System V ABI preserves no XMM register), and most of the calls return +-1. Here:
 *   |x| > 22:        +-1, what libm's tanh rounds to there (fdlibm's, glibc's, musl's return it);
 *   |x| < 0.55:      the 8th convergent of Lambert's continued fraction tanh x = x / (1 + x^2 /
 *                    (3 + x^2 / (5 + ...))), x P(x^2) / Q(x^2), within 8.5e-19 of tanh x relatively
 *                    up to 0.55; written x - x^3 S(x^2) / Q(x^2), S = (Q - P) / x^2, so that its
 *                    rounding falls on the small correction;
 *   otherwise:       1 - 2 / (e^2|x| + 1), with e^y as fdlibm's exp computes it (Sun
 *                    Microsystems 1993: y = k ln 2 + r, e^r by its minimax rational, 2^k into the
 *                    exponent), within 1 ulp.
 * NaN gives NaN and the sign of zero is kept. tests/test_libmb.c checks it against libm's tanh
 * over the whole range, as compiled here and in mb_kernels_v3.c: within 3 ulp, libm's own error
 * included (2 ulp at most, found near 1). */
#ifndef MB_TANH_H
#define MB_TANH_H

#include <math.h>
#include <stdint.h>
#include <string.h>

#ifdef __cplusplus
extern "C" {
#endif

static inline double mb_exp_fdlibm(double y) { /* e^y for 1 <= y <= 44 */
    static const double LN2_HI = 6.93147180369123816490e-01, LN2_LO = 1.90821492927058770002e-10,
                        INV_LN2 = 1.44269504088896338700e+00, P1 = 1.66666666666666019037e-01,
                        P2 = -2.77777777770155933842e-03, P3 = 6.61375632143793436117e-05,
                        P4 = -1.65339022054652515390e-06, P5 = 4.13813679705723846039e-08;
    const int k = (int)(INV_LN2 * y + 0.5);
    const double hi = y - k * LN2_HI, lo = k * LN2_LO, r = hi - lo, t = r * r; /* k LN2_HI is exact */
    const double c = r - t * (P1 + t * (P2 + t * (P3 + t * (P4 + t * P5))));
    double e = 1.0 - ((lo - (r * c) / (2.0 - c)) - hi);
    uint64_t bits;
    memcpy(&bits, &e, sizeof bits);
    bits += (uint64_t)k << 52; /* times 2^k */
    memcpy(&e, &bits, sizeof e);
    return e;
}

/* |x| <= 22 and NaN; out of line, so that the kernels keep the common case short (GCC then
 * also knows which registers it uses, and saves no others around the call) */
#if defined(__GNUC__)
__attribute__((noinline))
#endif
static double mb_tanh_within_22(double x) {
    const double a = fabs(x);
    if (!(a <= 22.0)) return x; /* NaN */
    double t;
    if (a < 0.55) {
        const double z = a * a;
        t = a - a * z * (675675.0 + z * (45045.0 + z * (594.0 + z))) /
                    (2027025.0 + z * (945945.0 + z * (51975.0 + z * (630.0 + z))));
    } else {
        t = 1.0 - 2.0 / (mb_exp_fdlibm(2.0 * a) + 1.0);
    }
    return copysign(t, x);
}

static inline double mb_tanh(double x) { return fabs(x) > 22.0 ? copysign(1.0, x) : mb_tanh_within_22(x); }

#ifdef __cplusplus
}
#endif

#endif /* MB_TANH_H */
