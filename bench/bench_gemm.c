/* bench_gemm: GFLOP/s of the built-in GEMM and of impinn_gemm (the compiled backend: OpenBLAS
   in a `make BLAS=openblas` build) on the PINN's layer shapes, 7 jet channels x 8192 points.
   Usage: bench_gemm [--quick] [--help]. Median (and best) of repeats; the two functions run
   interleaved so that load from other processes hits both alike. */
#define IMPINN_IMPLEMENTATION
#include "impinn.h"
#include "bench_common.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define ROWS (7 * 8192) /* jet channels x collocation points */

typedef void (*gemm_fn)(int, int, int, int, int, impinn_real, const impinn_real *, int,
                        const impinn_real *, int, impinn_real, impinn_real *, int);

typedef struct shape {
    const char *what;
    int ta, tb, M, N, K;
} shape;

static const shape shapes[] = {
    {"hidden fwd   X W^T", 0, 1, ROWS, 128, 128},
    {"first fwd    F W1^T", 0, 1, ROWS, 128, 256},
    {"input grad   dY W", 0, 0, ROWS, 128, 128},
    {"weight grad  dY^T X", 1, 0, 128, 128, ROWS},
    {"first wgrad  dY^T F", 1, 0, 128, 256, ROWS},
    {"head fwd     X w^T", 0, 1, ROWS, 2, 128},
    {"head igrad   dy w", 0, 0, ROWS, 128, 2},
    {"head wgrad   dy^T X", 1, 0, 2, 128, ROWS},
};

static double time_one(gemm_fn fn, const shape *s, const impinn_real *A, const impinn_real *B,
                       impinn_real *C)
{
    int lda = s->ta ? s->M : s->K, ldb = s->tb ? s->K : s->N;
    double t0 = impinn_seconds();
    fn(s->ta, s->tb, s->M, s->N, s->K, 1, A, lda, B, ldb, 0, C, s->N);
    return impinn_seconds() - t0;
}

/* Seconds per call of both functions, median and best of `reps` interleaved calls (after one
   warm-up call each). */
static void time_pair(const shape *s, const impinn_real *A, const impinn_real *B,
                      impinn_real *C1, impinn_real *C2, int reps, double out[4])
{
    double t1[64], t2[64];
    int r;
    time_one(impinn_gemm_builtin, s, A, B, C1);
    time_one(impinn_gemm, s, A, B, C2);
    for (r = 0; r < reps; ++r) {
        t1[r] = time_one(impinn_gemm_builtin, s, A, B, C1);
        t2[r] = time_one(impinn_gemm, s, A, B, C2);
    }
    out[0] = median(t1, reps);
    out[1] = t1[0];
    out[2] = median(t2, reps);
    out[3] = t2[0];
}

static void usage(FILE *f)
{
    fprintf(f, "usage: bench_gemm [--quick] [--help]\n"
               "  GFLOP/s (median and best of repeats) of impinn_gemm_builtin and of\n"
               "  impinn_gemm (the compiled backend: `make BLAS=openblas` compares with\n"
               "  OpenBLAS) on the PINN layer shapes (%d rows = 7 jet channels x 8192 points).\n"
               "  --quick  3 repeats instead of 15 (whole run well under 20 s)\n"
               "  Single thread: OPENBLAS_NUM_THREADS=1 (OMP=1 build: OMP_NUM_THREADS=1)\n",
               ROWS);
}

int main(int argc, char **argv)
{
    int reps = 15, i, n = (int)(sizeof shapes / sizeof shapes[0]);
    size_t big = (size_t)ROWS * 256, k;
    impinn_real *A, *B, *C1, *C2;
    impinn_rng rng;
    for (i = 1; i < argc; ++i) {
        if (strcmp(argv[i], "--quick") == 0) {
            reps = 3;
        } else if (strcmp(argv[i], "--help") == 0 || strcmp(argv[i], "-h") == 0) {
            usage(stdout);
            return 0;
        } else {
            fprintf(stderr, "bench_gemm: unknown argument '%s'\n", argv[i]);
            usage(stderr);
            return 2;
        }
    }
    A = (impinn_real *)malloc(big * sizeof *A);
    B = (impinn_real *)malloc(big * sizeof *B);
    C1 = (impinn_real *)malloc(big * sizeof *C1);
    C2 = (impinn_real *)malloc(big * sizeof *C2);
    if (!A || !B || !C1 || !C2) {
        fprintf(stderr, "bench_gemm: out of memory (%zu MB)\n", 4 * big * sizeof *A >> 20);
        return 1;
    }
    impinn_rng_seed(&rng, 1);
    for (k = 0; k < big; ++k) {
        A[k] = (impinn_real)(impinn_rng_uniform(&rng) - 0.5);
        B[k] = (impinn_real)(impinn_rng_uniform(&rng) - 0.5);
    }
    printf("impinn %s bench_gemm: real = %s, builtin = %s, impinn_gemm = %s, %d repeats\n",
           impinn_version(), sizeof(impinn_real) == 4 ? "float" : "double",
           IMPINN__GEMM_BUILTIN_NAME, impinn_gemm_backend(), reps);
#if defined(IMPINN_USE_CBLAS) && defined(OPENBLAS_VERSION)
    printf("OpenBLAS: %d thread(s), core %s (OPENBLAS_NUM_THREADS, OPENBLAS_CORETYPE)\n",
           openblas_get_num_threads(), openblas_get_corename());
#endif
    printf("%-20s %2s %2s %6s %4s %6s  %15s  %15s  %6s  %s\n", "layer", "tA", "tB", "M", "N",
           "K", "builtin", "backend", "ratio", "max|diff|");
    printf("%-20s %2s %2s %6s %4s %6s  %15s  %15s  %6s  %s\n", "", "", "", "", "", "",
           "GFLOP/s med/best", "GFLOP/s med/best", "(med)", "/ max|C|");
    for (i = 0; i < n; ++i) {
        const shape *s = &shapes[i];
        double flop = 2.0 * s->M * s->N * s->K, t[4], dmax = 0, cmax = 0;
        size_t m = (size_t)s->M * s->N;
        time_pair(s, A, B, C1, C2, reps, t);
        for (k = 0; k < m; ++k) {
            double d = C1[k] - C2[k], c = C2[k] < 0 ? -C2[k] : C2[k];
            if (d < 0) d = -d;
            if (d > dmax) dmax = d;
            if (c > cmax) cmax = c;
        }
        printf("%-20s %2d %2d %6d %4d %6d  %7.1f %7.1f  %7.1f %7.1f  %6.2f  %.1e\n", s->what,
               s->ta, s->tb, s->M, s->N, s->K, flop / t[0] * 1e-9, flop / t[1] * 1e-9,
               flop / t[2] * 1e-9, flop / t[3] * 1e-9, t[2] / t[0], cmax > 0 ? dmax / cmax : dmax);
    }
    printf("ratio = builtin / backend GFLOP/s, from the medians (1.00: the backend is the "
           "builtin)\n");
    free(A);
    free(B);
    free(C1);
    free(C2);
    return 0;
}
