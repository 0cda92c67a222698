/* mb_motion: the laws of motion libmb's loops share (mb_motion.h), those out of their inner loops. */
#include "mb_motion.h"

#include <math.h>

double mb_brake_jerk(double x, double v, double a, double w) {
    return -(3 * w * a + 3 * pow(w, 2) * v + pow(w, 3) * x);
}

double mb_ramp(double s) {
    if (s <= 0) return 0.0;
    if (s >= 1) return 1.0;
    return s * s * (3 - 2 * s);
}

void mb_soft_limit(double x, double low, double high, double knee, double *y, double *slope, double *curvature) {
    const double limit = x >= 0 ? high : -low, start = knee * limit, width = (1.0 - knee) * limit;
    const double over = fmax(fabs(x) - start, 0.0) / width, t = tanh(over);
    const double sign = x > 0 ? 1.0 : (x < 0 ? -1.0 : 0.0);
    *y = over > 0 ? sign * (start + width * t) : x;
    *slope = 1.0 - t * t;
    *curvature = -2.0 * sign * t * *slope / width;
}

void mb_soft_limit_motion(double x, double xd, double xdd, double low, double high, double knee, double out[3]) {
    double slope, curvature;
    mb_soft_limit(x, low, high, knee, &out[0], &slope, &curvature);
    out[1] = slope * xd;
    out[2] = curvature * xd * xd + slope * xdd;
}
