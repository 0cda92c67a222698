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

/* tanh where it is ±1 without a call. The kernels' Coulomb laws take tanh(v / v_s) of the leg and
 * actuator rates (v_s = 1 mm/s): 20 calls a period, nearly all with |v| > 22 v_s, where libm's tanh
 * is ±1 to rounding (fdlibm's, glibc's and musl's return exactly that). A call makes the compiler
 * store every live floating-point value around it (the System V ABI preserves no XMM register);
 * with the call on a branch taken rarely, that cost goes with it (docs/performance.md). Other
 * arguments, NaN among them, go to libm, so the results are libm's bit for bit. */
#include <math.h>
static inline double mb_tanh(double x) {
    if (__builtin_expect(fabs(x) > 22.0, 1)) return copysign(1.0, x);
    return tanh(x);
}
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
#else
typedef int mb_kernels_v3_absent; /* ISO C: a translation unit declares something */
#endif
