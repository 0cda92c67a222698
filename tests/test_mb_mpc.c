/* C test of the MPC's step (src/libmb/mb_mpc.c), without Python: mb_mpc_step through its C interface.
 *
 *   cc -std=c99 -Isrc/libmb tests/test_mb_mpc.c src/libmb/mb_mpc.c src/libmb/mb_motion.c -lm && ./a.out CONFIG OUT
 *
 * CONFIG holds, as numbers (tests/test_mpc.py writes it from the realistic preset's Mpc): the
 * horizon N, dt, g, the head (3), the brake rate, the drop gain, sigma, alpha, eps, max_iter, accept,
 * checked, hard, warm_start, tilt_drop, fail, f0; per axis (heave, roll, pitch) ns, its channels and
 * their states, its recursion's nx and outputs nout, then its QP (Minv, H, A, b, Fx, Fr, Gx, lo, hi, rho),
 * Ad, Bd, jerk_scale, the bounds (4), per channel ad, bd, hold_x, hold_u; the heave's forced response
 * (N x N), the start states and the perception's; then K and K rows of inputs (3 x 2). The program
 * steps K times with the input held, the platform braking (half the jerks the other way: applied)
 * at every 7th step, writes the jerks (K x 3) to OUT for the test to compare with the binding's,
 * and checks each jerk finite and within its bound, and the records. Ends with "N passed, N failed".
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#include "mb_mpc.h"

#include "mb_check.h"

static FILE *config;

/* n numbers of the config, in memory of their own (the stepper's models: kept for the program's life) */
static double *numbers(long n) {
    double *out = malloc((size_t)(n > 0 ? n : 1) * sizeof(double));
    if (out == NULL) exit(2);
    for (long k = 0; k < n; ++k)
        if (fscanf(config, "%lf", &out[k]) != 1) {
            fprintf(stderr, "the config ends early\n");
            exit(2);
        }
    return out;
}

static double number(void) {
    double x;
    if (fscanf(config, "%lf", &x) != 1) {
        fprintf(stderr, "the config ends early\n");
        exit(2);
    }
    return x;
}

int main(int argc, char **argv) {
    if (argc != 3 || (config = fopen(argv[1], "r")) == NULL) {
        fprintf(stderr, "usage: %s CONFIG OUT\n", argv[0]);
        return 2;
    }
    static mb_mpc_stepper st;
    const int N = (int)number();
    st.dt = number();
    st.gravity = number();
    for (int k = 0; k < 3; ++k) st.head[k] = number();
    st.brake_rate = number();
    st.drop_gain = number();
    const double sigma = number(), alpha = number(), eps = number();
    const int max_iter = (int)number();
    const double accept = number();
    const int checked = (int)number(), hard = (int)number();
    st.warm_start = (int)number(), st.tilt_drop = (int)number(), st.fail = (int)number();
    const double f0 = number();
    long ns_total = 0, nv_total = 0;
    for (int a = 0; a < MB_MPC_AXES; ++a) {
        mb_mpc_axis *ax = &st.axis[a];
        mb_mpc_qp *qp = &ax->qp;
        ax->ns = (int)number();
        ax->channels = (int)number();
        for (int ch = 0; ch < ax->channels; ++ch) ax->vehicle[ch].n = (int)number();
        qp->nx = (int)number(), qp->nout = (int)number();
        const int ns = ax->ns, n = N, m = (qp->nout + 1) * N, nr = ax->channels * N, nx = qp->nx;
        qp->n = n, qp->m = m, qp->ns = ns, qp->nr = nr;
        qp->Minv = numbers((long)n * n), qp->H = numbers((long)n * n);
        qp->A = numbers((long)nx * nx), qp->b = numbers(nx);
        qp->Fx = numbers((long)n * ns), qp->Fr = numbers((long)n * nr), qp->Gx = numbers((long)m * ns);
        qp->lo = numbers(m), qp->hi = numbers(m), qp->rho = numbers(m);
        qp->sigma = sigma, qp->alpha = alpha, qp->eps = eps, qp->max_iter = max_iter, qp->accept = accept;
        qp->block = N, qp->checked = checked, qp->hard = hard;
        ax->Ad = numbers((long)ns * ns), ax->Bd = numbers(ns);
        ax->jerk_scale = number();
        for (int k = 0; k < 4; ++k) ax->bound[k] = number();
        for (int ch = 0; ch < ax->channels; ++ch) {
            mb_mpc_channel *c = &ax->vehicle[ch];
            c->ad = numbers((long)c->n * c->n), c->bd = numbers(c->n);
            c->hold_x = numbers((long)N * c->n), c->hold_u = numbers(N);
            nv_total += c->n;
        }
        ns_total += ns;
    }
    st.forced = numbers((long)N * N);
    double *s0 = numbers(ns_total), *v0 = numbers(nv_total);
    const long K = (long)number();
    double *inputs = numbers(6 * K);
    fclose(config);

    double *work = malloc((size_t)mb_mpc_stepper_work(&st) * sizeof(double));
    double *jerks = malloc((size_t)(3 * K) * sizeof(double));
    FILE *out = fopen(argv[2], "w");
    if (work == NULL || jerks == NULL || out == NULL) return 2;
    mb_mpc_stepper_init(&st, work);
    mb_mpc_stepper_start(&st, f0, s0, v0); /* copied: */
    free(s0), free(v0);
    int finite = 1, within = 1, recorded = 1;
    for (long k = 0; k < K; ++k) {
        mb_mpc_record record;
        double *j = jerks + 3 * k;
        mb_mpc_step(&st, inputs + 6 * k, NULL, j, &record);
        for (int a = 0; a < MB_MPC_AXES; ++a) {
            finite &= isfinite(j[a]) != 0;
            within &= fabs(j[a]) <= st.axis[a].bound[3]; /* the safety filter's, whatever the solve */
            recorded &= record.iterations[a] >= 1 && record.iterations[a] <= max_iter &&
                        record.fallback[a] == (record.status[a] == MB_MPC_FAILED) && record.seconds[a] >= 0.0;
        }
        recorded &= record.step_seconds >= record.seconds[0] + record.seconds[1] + record.seconds[2];
        if (k % 7 == 3) { /* the runner braked: half the jerks, the other way */
            const double braked[3] = {-0.5 * j[0], -0.5 * j[1], -0.5 * j[2]};
            mb_mpc_applied(&st, braked);
        }
        fprintf(out, "%.17g %.17g %.17g\n", j[0], j[1], j[2]);
    }
    fclose(out);
    free(inputs), free(jerks), free(work);
    CHECK(finite, "non-finite jerks");
    CHECK(within, "a jerk beyond its bound");
    CHECK(recorded, "a record out of its range (iterations, fallback, a step's time shorter than its solves')");
    CHECK(st.k == K, "%ld steps counted, %ld made", st.k, K);
    printf("%d passed, %d failed\n", passed, failed);
    return failed != 0;
}
