/* C tests of the motion laws (src/libmb/mb_motion.h, mb_motion.c), without Python: those the binding does not
 * expose (the jerk window, the braking law, the clamp), and the braking law's closed loop through the cubic.
 *
 *   cc -std=c99 -pedantic -Wall -Wextra -Werror -Isrc/libmb -Itests tests/test_mb_motion.c src/libmb/mb_motion.c -lm
 *
 * tests/test_motion_laws.py builds and runs it (under ASan and UBSan with SANITIZE_CFLAGS). Ends with
 * "N passed, N failed". */
#include <math.h>
#include <stdio.h>

#include "mb_check.h"
#include "mb_motion.h"

/* the jerk window: each end is the jerk bound or lands the acceleration on its bound; empty exactly where the
 * jerk bound cannot bring the acceleration back within its bound in one step */
static void test_jerk_window(void) {
    const double h = 0.05, J = 40.0, A = 3.0; /* J h = 2 */
    for (int k = -60; k <= 60; ++k) {
        const double a = 0.1 * k; /* -6 .. 6: inside A, between A and A + J h, beyond */
        double low, high;
        mb_jerk_window(a, h, J, A, &low, &high);
        CHECK(low >= -J && high <= J, "a %g: [%g, %g] within the jerk bound", a, low, high);
        CHECK(low == -J || fabs(a + low * h + A) <= 1e-12, "a %g: low %g ends the step at -A", a, low);
        CHECK(high == J || fabs(a + high * h - A) <= 1e-12, "a %g: high %g ends the step at A", a, high);
        CHECK((low <= high) == (fabs(a) <= A + J * h), "a %g: [%g, %g] empty iff |a| > A + J h", a, low, high);
        if (low <= high) { /* then both ends, and all between, end the step with |a| <= A */
            CHECK(fabs(a + low * h) <= A + 1e-12, "a %g: low %g keeps |a'| <= A", a, low);
            CHECK(fabs(a + high * h) <= A + 1e-12, "a %g: high %g keeps |a'| <= A", a, high);
        }
    }
    double low, high;
    mb_jerk_window(NAN, h, J, A, &low, &high);
    CHECK(low == -J && high == J, "a NaN acceleration: [%g, %g], the jerk's bounds", low, high);
    const double beyond = -A - 5 * J * h; /* no jerk bound: the acceleration's window alone (mb_live.c's brake) */
    mb_jerk_window(beyond, h, INFINITY, A, &low, &high);
    CHECK(fabs(beyond + low * h + A) <= 1e-12 && fabs(beyond + high * h - A) <= 1e-12, "[%g, %g]", low, high);
}

/* the braking law's closed loop from x0 at rest, the jerk held over steps dt (each the exact cubic), for t_end:
 * its largest distance from the exact solution of x''' = the law, x0 e^(-w t) (1 + w t + (w t)^2/2), the lowest
 * pose, and the pose and rate at the end */
static double brake_loop(double w, double x0, double dt, double t_end, double *lowest, double end[2]) {
    double x = x0, v = 0.0, a = 0.0, worst = 0.0;
    *lowest = x0;
    const long n = lround(t_end / dt);
    for (long k = 1; k <= n; ++k) {
        mb_constant_jerk(&x, &v, &a, mb_brake_jerk(x, v, a, w), dt);
        const double t = k * dt, exact = x0 * exp(-w * t) * (1 + w * t + w * w * t * t / 2);
        worst = fmax(worst, fabs(x - exact));
        *lowest = fmin(*lowest, x);
    }
    end[0] = x, end[1] = v;
    return worst;
}

/* the braking law: zero at rest at neutral, the coefficients of (s + w)^3, and its closed loop the exact solution
 * to first order in the step (the jerk held over each), never past neutral from rest, at rest after 20 / w */
static void test_brake_jerk(void) {
    const double w = 2.0, x0 = 0.2, dt = 1e-4;
    CHECK(mb_brake_jerk(0, 0, 0, w) == 0.0, "at rest at neutral: no jerk");
    CHECK(mb_brake_jerk(1, 0, 0, w) == -w * w * w && mb_brake_jerk(0, 1, 0, w) == -3 * w * w &&
              mb_brake_jerk(0, 0, 1, w) == -3 * w,
          "the coefficients of (s + w)^3");
    double lowest, end[2], lowest_half, end_half[2];
    const double error = brake_loop(w, x0, dt, 10.0, &lowest, end);
    const double error_half = brake_loop(w, x0, dt / 2, 10.0, &lowest_half, end_half);
    CHECK(error <= w * dt * x0, "the closed loop against its exact solution: %g", error);
    CHECK(error / error_half > 1.9 && error / error_half < 2.1, "first order in the step: %g", error / error_half);
    CHECK(lowest >= 0.0 && lowest_half >= 0.0, "never past neutral from rest: %g", lowest);
    CHECK(fabs(end[0]) <= 1e-5 * x0 && fabs(end[1]) <= 1e-5 * x0, "at rest: x %g, v %g", end[0], end[1]);
}

static void test_clamp(void) {
    CHECK(mb_clamp(0.5, 0, 1) == 0.5 && mb_clamp(-1, 0, 1) == 0 && mb_clamp(2, 0, 1) == 1, "into [0, 1]");
    CHECK(isnan(mb_clamp(NAN, 0, 1)), "NaN stays NaN (a non-finite command is the caller's to see)");
    CHECK(mb_clamp(-INFINITY, -1, 1) == -1 && mb_clamp(INFINITY, -1, 1) == 1, "infinities to the ends");
}

int main(void) {
    test_jerk_window();
    test_brake_jerk();
    test_clamp();
    printf("%d passed, %d failed\n", passed, failed);
    return failed != 0;
}
