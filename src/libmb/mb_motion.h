/* mb_motion: the laws of motion libmb's loops share, written once.
 *
 * The governor (mb_runtime.c), the live runner (mb_live.c) and the MPC's step (mb_mpc.c) call these,
 * and Python calls the same C through motionbase._kernels (NumPy ufuncs over them: soft_limit,
 * soft_limit_motion, constant_jerk, ramp), so the C and the Python sides agree by construction:
 *
 *   mb_clamp            a value into [low, high]
 *   mb_constant_jerk    pose, rate and acceleration after a time at constant jerk: the exact cubic
 *   mb_jerk_window      the jerks of one step within their bound that end it with the acceleration within its own
 *   mb_brake_jerk       the braking law to rest at neutral: a triple pole
 *   mb_ramp             the smooth ramp 3 s^2 - 2 s^3 of an input from 0 to 1
 *   mb_soft_limit       the smooth limiter of a pose (identity to the knee, then tanh to the limit), and of a
 *                       pose's motion (its rate and acceleration through the chain rule)
 *   mb_dot, mb_matvec   the dot and matrix-vector products under the loops' linear models
 *
 * Those the loops call in their inner loops are static inline here; the others are in mb_motion.c. C99, libm only.
 */
#ifndef MB_MOTION_H
#define MB_MOTION_H

#ifdef __cplusplus
extern "C" {
#endif

/* value into [low, high] (low where value < low, whatever high; NaN stays NaN) */
static inline double mb_clamp(double value, double low, double high) {
    return value < low ? low : (value > high ? high : value);
}

/* (x, v, a) advanced by tau at the constant jerk j: the exact cubic x + v tau + a tau^2/2 + j tau^3/6 and its
 * derivatives, in Horner's form (fewer roundings). A command of piecewise-constant jerk is this between its
 * switches, so its rate and acceleration are its exact derivatives (the governor's command, the MPC's). */
static inline void mb_constant_jerk(double *x, double *v, double *a, double j, double tau) {
    *x += tau * (*v + tau * (*a / 2 + tau * j / 6));
    *v += tau * (*a + tau * j / 2);
    *a += tau * j;
}

/* The jerks j over a step h from the acceleration a with |j| <= J and the acceleration at the step's end,
 * a + j h (linear over the step), within +-A: [max(-J, (-A - a) / h), min(J, (A - a) / h)]. Empty (low > high)
 * where |a| > A + J h: the jerk bound cannot bring the acceleration back in one step (what then is the caller's
 * choice). A NaN acceleration gives [-J, J]. */
static inline void mb_jerk_window(double a, double h, double J, double A, double *low, double *high) {
    const double from = (-A - a) / h, to = (A - a) / h;
    *low = from > -J ? from : -J;
    *high = to < J ? to : J;
}

/* The braking law to rest at neutral: the jerk -(3 w a + 3 w^2 v + w^3 x), a triple pole at -w (the closed
 * loop x''' = -(3 w x'' + 3 w^2 x' + w^3 x) has the characteristic polynomial (s + w)^3: critically damped, no
 * overshoot of neutral from rest). The MPC's fallback without a plan, and the live runner's on a late step. */
double mb_brake_jerk(double x, double v, double a, double w);

/* The smooth ramp of an input from 0 at s <= 0 to 1 at s >= 1, 3 s^2 - 2 s^3 between: zero slope at both
 * ends, so a ramped input starts and ends without a step in its rate. */
double mb_ramp(double s);

/* The smooth limiter s(x) and its derivatives s'(x), s''(x): identity up to knee L, then
 * s(x) = sgn(x) (k L + (1 - k) L tanh((|x| - k L) / ((1 - k) L))), L = high for x >= 0 and -low below:
 * continuous to the second derivative at the knee (tanh''(0) = 0) and never reaching L. */
void mb_soft_limit(double x, double low, double high, double knee, double *y, double *slope, double *curvature);

/* A pose's motion (x, xd, xdd) through the limiter: s(x), s'(x) xd, s''(x) xd^2 + s'(x) xdd (out: 3). */
void mb_soft_limit_motion(double x, double xd, double xdd, double low, double high, double knee, double out[3]);

/* the dot product of a and x (n), with four accumulators: the chain of dependent additions broken, without
 * -ffast-math (the ADMM's products, the washout's) */
static inline double mb_dot(const double *a, const double *x, int n) {
    double s0 = 0.0, s1 = 0.0, s2 = 0.0, s3 = 0.0;
    int j = 0;
    for (; j + 4 <= n; j += 4) {
        s0 += a[j] * x[j];
        s1 += a[j + 1] * x[j + 1];
        s2 += a[j + 2] * x[j + 2];
        s3 += a[j + 3] * x[j + 3];
    }
    for (; j < n; ++j) s0 += a[j] * x[j];
    return (s0 + s1) + (s2 + s3);
}

/* y = A x, A rows x cols row-major */
static inline void mb_matvec(const double *A, int rows, int cols, const double *x, double *y) {
    for (int i = 0; i < rows; ++i) y[i] = mb_dot(A + (long)i * cols, x, cols);
}

/* y += A x */
static inline void mb_matvec_add(const double *A, int rows, int cols, const double *x, double *y) {
    for (int i = 0; i < rows; ++i) y[i] += mb_dot(A + (long)i * cols, x, cols);
}

#ifdef __cplusplus
}
#endif

#endif /* MB_MOTION_H */
