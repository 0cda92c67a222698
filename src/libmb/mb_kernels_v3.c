/* generated/mb_kernels.c compiled a second time, for x86-64-v3: AVX2's three-operand instructions,
 * FMA, which rounds a*b + c once, and the divisions by one divisor made one reciprocal and
 * multiplications (a fifth of the plant's 250 divisions per period remain). libmb calls these
 * kernels instead of the baseline build when the CPU has AVX2 and FMA (mb_kernels() in
 * mb_runtime.c): they take about a quarter fewer instructions per control period, and agree with
 * the baseline to rounding (docs/performance.md). Portable builds stay portable: the CPU is asked at
 * load, and this file compiles to nothing but on GCC for x86-64. Leave it out of a build for
 * another target. MB_KERNEL_BUILD=baseline in the environment at start-up keeps the baseline. */
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__)
#pragma GCC target("arch=x86-64-v3")
#pragma GCC optimize("fp-contract=fast", "reciprocal-math")
#pragma GCC diagnostic ignored "-Wunused-function" /* the kernels' CasADi helpers nobody calls */

/* tanh without a libm call (mb_tanh.h): the kernels' Coulomb laws call it 20 times a period */
#include "mb_tanh.h"
#define tanh mb_tanh

/* the generated file, its exported functions made static and its helpers renamed */
#define CASADI_CODEGEN_PREFIX
#define CODEGEN_PREFIX mb_v3_
#define CASADI_SYMBOL_EXPORT static
#include "mb_kernels.c"

#include <stdlib.h>
#include <string.h>

#include "mb_layout.h"

const mb_kernel_fn *mb_kernels_v3(void);

#define V3_ENTRY(name, checks_outputs, signature) mb_##name,
static const mb_kernel_fn V3[MB_N_KERNELS] = {MB_KERNELS(V3_ENTRY)};
static int usable;

__attribute__((constructor)) static void probe(void) {
    const char *build = getenv("MB_KERNEL_BUILD");
    __builtin_cpu_init();
    usable = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma") &&
             !(build != NULL && strcmp(build, "baseline") == 0);
}

const mb_kernel_fn *mb_kernels_v3(void) { return usable ? V3 : NULL; }

/* mb_tanh as compiled here, under this file's options: what tests/test_libmb.c checks */
double mb_kernels_v3_tanh(double x);
double mb_kernels_v3_tanh(double x) { return mb_tanh(x); }
#else
typedef int mb_kernels_v3_absent; /* ISO C: a translation unit declares something */
#endif
