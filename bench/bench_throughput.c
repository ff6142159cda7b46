/* bench_throughput: seconds per IM-PINN training iteration at the paper configuration (8192
   collocation, 2048 boundary, 2048 initial points, m 128, 4 x 128, mass loss on, default
   cloth), its FLOPs, the machine's own GEMM rate on the same shapes in the same run, where the
   time goes, 1 vs 2 threads, and the peak RSS. usage: bench_throughput [--quick] [--iters N]
   [--help]. Medians after warm-up; the machine may be shared, so read the ratios. */
#define IMPINN_IMPLEMENTATION
#include "impinn.h"
#include "bench_common.h"

#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <unistd.h>
#ifdef _OPENMP
#include <omp.h>
#endif

static double cpu_seconds(void) { return (double)clock() / CLOCKS_PER_SEC; }
/* Threads: OpenMP builds run chunk groups in parallel (OpenBLAS, if any, single-threaded in
   each); an OpenBLAS build without OpenMP threads inside each GEMM. */
static int threads_max(void)
{
#ifdef _OPENMP
    return omp_get_num_procs();
#elif defined(IMPINN_USE_CBLAS) && defined(OPENBLAS_VERSION)
    return openblas_get_num_procs();
#else
    return 1;
#endif
}
static void threads_set(int t)
{
#ifdef _OPENMP
    omp_set_num_threads(t);
#if defined(IMPINN_USE_CBLAS) && defined(OPENBLAS_VERSION)
    openblas_set_num_threads(1);
#endif
#elif defined(IMPINN_USE_CBLAS) && defined(OPENBLAS_VERSION)
    openblas_set_num_threads(t);
#endif
    (void)t;
}

typedef void (*gemm_fn)(int, int, int, int, int, impinn_real, const impinn_real *, int,
                        const impinn_real *, int, impinn_real, impinn_real *, int);

/* The GEMMs of one chunk of R rows (channels x points), in the library's order: forward
   R x w x 2m, (d-1) R x w x w, R x 2 x w; backward 2 x w x R, R x w x 2,
   (d-1) (w x w x R + R x w x w), w x 2m x R. Inputs A (features), H (activations), W
   (weights), Z (Z, then the adjoints Zbar) keep their size: no output is fed back as an input,
   so no value drifts into subnormals. Returns the FLOPs (f NULL: only count). */
static double gemm_chunk(gemm_fn f, const impinn_pinn_config *c, int R, impinn_real **b)
{
    const int w = c->width, m2 = 2 * c->fourier_m, d = c->depth;
    impinn_real *A = b[0], *H = b[1], *Z = b[2], *Hb = b[3], *W = b[4], *dW = b[5];
    int l;
    if (f) {
        f(0, 1, R, w, m2, 1, A, m2, W, m2, 0, Z, w);
        for (l = 1; l < d; ++l) f(0, 1, R, w, w, 1, H, w, W, w, 0, Z, w);
        f(0, 1, R, 2, w, 1, H, w, W, w, 0, Z, 2);
        f(1, 0, 2, w, R, 1, Z, 2, H, w, 1, dW, w);
        f(0, 0, R, w, 2, 1, Z, 2, W, w, 0, Hb, w);
        for (l = d - 1; l >= 1; --l) {
            f(1, 0, w, w, R, 1, Z, w, H, w, 1, dW, w);
            f(0, 0, R, w, w, 1, Z, w, W, w, 0, Hb, w);
        }
        f(1, 0, w, m2, R, 1, Z, w, A, m2, 1, dW, m2);
    }
    return 2.0 * R * ((double)w * m2 + (d - 1.0) * w * w + 2.0 * w) * 2.0 +
           2.0 * R * ((d - 1.0) * w * w + 2.0 * w);
}

#define MAX_CHUNKS 256
#define NBUF 6 /* buffers a thread */
#define MAX_THREADS 8

/* Rows of every chunk of an iteration (the three point sets in chunks of IMPINN_PINN_CHUNK). */
static int chunk_rows(const impinn_pinn_config *c, int *rows)
{
    const int sets[3][2] = {{c->n_pde, 5}, {c->n_bc, 3}, {c->n_ic, 1}};
    int s, i0, n = 0;
    for (s = 0; s < 3; ++s)
        for (i0 = 0; i0 < sets[s][0] && n < MAX_CHUNKS; i0 += IMPINN_PINN_CHUNK)
            rows[n++] = (sets[s][0] - i0 < IMPINN_PINN_CHUNK ? sets[s][0] - i0
                                                               : IMPINN_PINN_CHUNK) * sets[s][1];
    return n;
}

/* Median seconds of the iteration's GEMMs alone: chunks spread over the threads like the
   library's chunk groups (each thread its own buffers, so they stay cache-warm). */
static double gemm_floor(gemm_fn f, const impinn_pinn_config *c, int reps, impinn_real **buf)
{
    int rows[MAX_CHUNKS], n = chunk_rows(c, rows), r, k;
    double t[64];
    for (r = 0; r <= reps; ++r) {
        double t0 = impinn_seconds();
#ifdef _OPENMP
#pragma omp parallel for schedule(dynamic, 1)
#endif
        for (k = 0; k < n; ++k) {
#ifdef _OPENMP
            impinn_real **b = buf + NBUF * omp_get_thread_num();
#else
            impinn_real **b = buf;
#endif
            gemm_chunk(f, c, rows[k], b);
        }
        if (r > 0) t[r - 1] = impinn_seconds() - t0; /* r = 0: warm-up */
    }
    return median(t, reps);
}

static void usage(FILE *f)
{
    fprintf(f, "usage: bench_throughput [--quick] [--iters N] [--help]\n"
               "  Paper configuration on the default cloth: median seconds per training\n"
               "  iteration after warm-up, FLOPs per iteration (from the GEMM shapes), achieved\n"
               "  GFLOP/s, the GEMM floor measured on the same shapes in the same run (built-in\n"
               "  kernel and the compiled backend), the time breakdown, 1 vs 2 threads (OpenMP\n"
               "  build `make OMP=1`, or OpenBLAS), peak RSS.\n"
               "  --quick    5 timed iterations a thread count (default 20), 2 warm-up (3)\n"
               "  --iters N  timed iterations a thread count, 1..60\n");
}

int main(int argc, char **argv)
{
    impinn_scene scene;
    impinn_pinn_config cfg;
    impinn_pinn *p = NULL;
    impinn_error err;
    impinn_real *buf[NBUF * MAX_THREADS];
    impinn_pinn_timings tm[3];
    double flops = 0, t[64], u[64], med[3], cpu[3], gb[3], ge[3], load0, rss = -1;
    int rows[MAX_CHUNKS], nchunks, iters = 20, warm = 3, i, nt, tmax, k;
    char fx[160], date[64];
    time_t now = time(NULL);
    for (i = 1; i < argc; ++i) {
        if (!strcmp(argv[i], "--help") || !strcmp(argv[i], "-h")) {
            usage(stdout);
            return 0;
        } else if (!strcmp(argv[i], "--quick")) {
            iters = 5, warm = 2;
        } else if (!strcmp(argv[i], "--iters")) {
            char *end;
            long v;
            errno = 0;
            v = i + 1 < argc ? strtol(argv[i + 1], &end, 10) : 0;
            if (i + 1 >= argc || errno || *end || v < 1 || v > 60) {
                fprintf(stderr, "bench_throughput: --iters needs an integer in 1..60\n");
                return 2;
            }
            iters = (int)v, ++i;
        } else {
            fprintf(stderr, "bench_throughput: unknown argument '%s'\n", argv[i]);
            usage(stderr);
            return 2;
        }
    }
    if (impinn_scene_init_cloth(&scene, &err) != IMPINN_OK) {
        fprintf(stderr, "bench_throughput: %s\n", err.message);
        return 1;
    }
    impinn_pinn_config_init_paper(&cfg);
    load0 = load_average();
    strftime(date, sizeof date, "%Y-%m-%d %H:%M UTC", gmtime(&now));
    tmax = threads_max();
    if (tmax > 2) tmax = 2; /* the project's machine: 2 cores */
    printf("impinn %s bench_throughput, %s, %ld cores online, load average %.2f at start\n",
           impinn_version(), date, sysconf(_SC_NPROCESSORS_ONLN), load0);
    printf("build: real = %s, gemm = %s (built-in kernel %s), %s, gcc %s\n",
           sizeof(impinn_real) == 4 ? "float" : "double", impinn_gemm_backend(),
           IMPINN__GEMM_BUILTIN_NAME,
#ifdef _OPENMP
           "OpenMP: chunk groups in parallel",
#else
           "no OpenMP",
#endif
           __VERSION__);
#if defined(IMPINN_USE_CBLAS) && defined(OPENBLAS_VERSION)
    printf("OpenBLAS core %s (OPENBLAS_CORETYPE=SkylakeX selects its AVX-512 kernels)\n",
           openblas_get_corename());
#endif
    printf("scene: default cloth (%s)\nnetwork: m %d, %d x %d; batch %d / %d / %d points, "
           "%d mass slices, chunks of %d points\n",
           impinn_scene_effects_string(&scene, fx, sizeof fx), cfg.fourier_m, cfg.depth,
           cfg.width, cfg.n_pde, cfg.n_bc, cfg.n_ic, cfg.mass_slices, IMPINN_PINN_CHUNK);
    nchunks = chunk_rows(&cfg, rows);
    for (k = 0; k < nchunks; ++k) flops += gemm_chunk(NULL, &cfg, rows[k], NULL);
    printf("FLOPs of one iteration, from its GEMM shapes: R = 5 n_pde + 3 n_bc + n_ic = %d rows,"
           "\n  forward 2R(2m w + (d-1) w^2 + 2w) + weight gradients (the same) + input "
           "gradients 2R((d-1) w^2 + 2w)\n  = %.3f GFLOP\n",
           5 * cfg.n_pde + 3 * cfg.n_bc + cfg.n_ic, flops * 1e-9);
    if (impinn_pinn_create(&p, &scene, &cfg, &err) != IMPINN_OK) {
        fprintf(stderr, "bench_throughput: %s\n", err.message);
        return 1;
    }

    for (nt = 1; nt <= tmax; ++nt) {
        threads_set(nt);
        for (i = 0; i < warm; ++i) impinn_pinn_step(p, NULL, NULL);
        impinn_pinn_reset_timings(p);
        for (i = 0; i < iters; ++i) {
            double t0 = impinn_seconds(), c0 = cpu_seconds();
            if (impinn_pinn_step(p, NULL, &err) != IMPINN_OK) {
                fprintf(stderr, "bench_throughput: %s\n", err.message);
                return 1;
            }
            t[i] = impinn_seconds() - t0;
            u[i] = cpu_seconds() - c0;
        }
        impinn_pinn_get_timings(p, &tm[nt]);
        med[nt] = median(t, iters);
        cpu[nt] = median(u, iters);
        if (nt == 1) { /* the model alone so far; then the floor's buffers */
            size_t big = (size_t)IMPINN_PINN_CHUNK * 5 * 2 * (size_t)cfg.fourier_m, q;
            impinn_rng rng;
            rss = peak_rss_mb();
            impinn_rng_seed(&rng, 3);
            for (k = 0; k < NBUF * tmax; ++k) {
                buf[k] = (impinn_real *)malloc(big * sizeof(impinn_real));
                if (!buf[k]) {
                    fprintf(stderr, "bench_throughput: out of memory\n");
                    return 1;
                }
                for (q = 0; q < big; ++q) /* features, activations ~ 1, weights ~ 1/16 */
                    buf[k][q] = (impinn_real)(impinn_rng_uniform(&rng) - 0.5) *
                                (impinn_real)(k % NBUF == 4 ? 0.125 : 1.0);
            }
        }
        gb[nt] = gemm_floor(impinn_gemm_builtin, &cfg, warm + 2, buf);
        ge[nt] = gemm_floor(impinn_gemm, &cfg, warm + 2, buf);
    }
    printf("\nSeconds per iteration (median of %d after %d warm-up; load average %.2f at start, "
           "%.2f at end)\n",
           iters, warm, load0, load_average());
    printf("%7s %9s %9s %8s %10s %10s %8s %8s\n", "threads", "iter s", "cpu s", "GFLOP/s",
           "GEMM b s", "GEMM be s", "iter/b", "iter/be");
    for (nt = 1; nt <= tmax; ++nt)
        printf("%7d %9.4f %9.4f %8.1f %10.4f %10.4f %8.2f %8.2f\n", nt, med[nt], cpu[nt],
               flops / med[nt] * 1e-9, gb[nt], ge[nt], med[nt] / gb[nt], med[nt] / ge[nt]);
    if (tmax > 1) printf("2 threads vs 1: %.2fx faster\n", med[1] / med[2]);
    printf("cpu s: process CPU seconds an iteration (all threads); GEMM b / be: the iteration's "
           "GEMMs alone,\nsame shapes, same threads, with the built-in kernel / the compiled "
           "backend (%s): the floor.\n",
           impinn_gemm_backend());
    printf("\nWhere the time goes (ms per iteration; parts inside the chunk loop are summed over "
           "threads)\n%7s %8s %8s %8s %8s %8s %8s %8s %8s %8s\n",
           "threads", "gemm", "features", "jets", "loss", "geometry", "sampling", "optim",
           "total", "elem %");
    for (nt = 1; nt <= tmax; ++nt) {
        const impinn_pinn_timings *a = &tm[nt];
        double s = 1e3 / (double)a->steps;
        double parts = a->gemm + a->features + a->jets + a->loss + a->geometry + a->sampling +
                       a->optimizer;
        printf("%7d %8.1f %8.1f %8.1f %8.1f %8.1f %8.1f %8.1f %8.1f %8.1f\n", nt, a->gemm * s,
               a->features * s, a->jets * s, a->loss * s, a->geometry * s, a->sampling * s,
               a->optimizer * s, a->total * s, 100 * (a->features + a->jets + a->loss) / parts);
    }
    printf("elem %%: elementwise work (features + jets + loss) as a share of all parts; GEMM "
           "inside the iteration: %.0f GFLOP/s (1 thread)\n",
           flops * tm[1].steps / tm[1].gemm * 1e-9);
    printf("peak RSS of a paper-config training run (the process after the 1-thread runs, "
           "before the floor's buffers): %.1f MB\n",
           rss);
    impinn_pinn_destroy(p);
    for (k = 0; k < NBUF * tmax; ++k) free(buf[k]);
    return 0;
}
