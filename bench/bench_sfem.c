/* bench_sfem: SFEM step time and CG iterations against the mesh size, with and without the
   intrinsic Delaunay flips, on a scene (default: the embedded default scene); then, at
   n = 200, every time-stepping scheme and (built with OpenMP: make OMP=1) 1 and 2 threads, in
   the same run so the ratios compare like with like.

   usage: build/bench_sfem [scene] [--quick] [--steps N]
     Each row: build the mesh, take 100 steps from t = 0 (past the first transient of the
     seeds; they also fill the extrapolation history), then time N steps (default 200;
     --quick: 30 steps and n <= 200, < 30 s).
     Times are wall clock on a shared machine: read the median. */
#define IMPINN_IMPLEMENTATION
#include "impinn.h"
#include "bench_common.h"
#include "../examples/common.h"

#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* One row of the table. Returns 0 on failure (message printed). */
static int row(const impinn_scene *scene, int n, int delaunay, int extrapolate, int steps,
               double *times, int scheme, int threads, double *median)
{
    impinn_sfem s;
    impinn_sfem_config o;
    impinn_error err;
    double t0, init;
    long it0;
    int q;
    impinn_sfem_config_init(&o);
    o.n = n;
    o.delaunay = delaunay;
    o.extrapolate = extrapolate;
    o.scheme = (impinn_sfem_scheme)scheme;
    o.threads = threads;
    t0 = impinn_seconds();
    if (impinn_sfem_create(&s, scene, &o, &err) != IMPINN_OK) {
        fprintf(stderr, "bench_sfem: %s\n", err.message);
        return 0;
    }
    init = impinn_seconds() - t0;
    if (impinn_sfem_step(&s, 100, &err) != IMPINN_OK) {
        fprintf(stderr, "bench_sfem: %s\n", err.message);
        impinn_sfem_destroy(&s);
        return 0;
    }
    it0 = s.total_iters;
    for (q = 0; q < steps; ++q) {
        if (impinn_sfem_step(&s, 1, &err) != IMPINN_OK) {
            fprintf(stderr, "bench_sfem: %s\n", err.message);
            impinn_sfem_destroy(&s);
            return 0;
        }
        times[q] = s.last_step_seconds;
    }
    qsort(times, (size_t)steps, sizeof(double), cmp_double);
    *median = times[steps / 2];
    if (threads > 0) { /* the scheme table */
        printf("%-11s %7d %9.3f %9.3f %8.2f", impinn_sfem_scheme_name(scheme), threads,
               1e3 * times[steps / 2], 1e3 * times[steps / 10],
               (double)(s.total_iters - it0) / (2.0 * steps));
        impinn_sfem_destroy(&s);
        return 1;
    }
    printf("%5d %8d %4s %6d %6d %5d %5d %9.1f %9.3f %9.3f %8.2f %9.1e\n", n, s.nv,
           delaunay ? "yes" : "no", s.quality.negative_lifted, s.quality.flips,
           s.quality.clamped, s.quality.negative_weights, 1e3 * init, 1e3 * times[steps / 2],
           1e3 * times[steps / 10], (double)(s.total_iters - it0) / (2.0 * steps),
           s.last_resid[0] > s.last_resid[1] ? s.last_resid[0] : s.last_resid[1]);
    fflush(stdout);
    impinn_sfem_destroy(&s);
    return 1;
}

int main(int argc, char **argv)
{
    static const int full[] = {50, 100, 200, 300, 400}, quick[] = {50, 100, 200};
    const char *scene_path = NULL;
    const int *ns = full;
    int count = 5, steps = 200, i, d, ok = 1, th, maxth = 1;
    double med, base = 0.0;
    impinn_scene scene;
    double *times;
    char fx[160];
    for (i = 1; i < argc; ++i) {
        if (!strcmp(argv[i], "--help") || !strcmp(argv[i], "-h")) {
            printf("usage: bench_sfem [scene] [--quick] [--steps N]\n"
                   "  scene      scene text file (default: the embedded default scene)\n"
                   "  --quick    n = 50, 100, 200 and 30 timed steps (< 30 s)\n"
                   "  --steps N  timed steps a row, 1..100000 (default 200)\n");
            return 0;
        } else if (!strcmp(argv[i], "--quick")) {
            ns = quick, count = 3, steps = 30;
        } else if (!strcmp(argv[i], "--steps")) {
            char *end;
            long v;
            errno = 0;
            v = i + 1 < argc ? strtol(argv[i + 1], &end, 10) : 0;
            if (i + 1 >= argc || errno || *end || v < 1 || v > 100000) {
                fprintf(stderr, "bench_sfem: --steps needs an integer in 1..100000\n");
                return 2;
            }
            steps = (int)v, ++i;
        } else if (argv[i][0] == '-') {
            fprintf(stderr, "bench_sfem: unknown option '%s' (see --help)\n", argv[i]);
            return 2;
        } else if (!scene_path) {
            scene_path = argv[i];
        } else {
            fprintf(stderr, "bench_sfem: more than one scene ('%s')\n", argv[i]);
            return 2;
        }
    }
    if ((i = ex_scene("bench_sfem", scene_path, NULL, 0, &scene)) != 0) return i;
    times = (double *)malloc(sizeof(double) * (size_t)steps);
    if (!times) return 1;
    printf("bench_sfem: scene %s (%s), dt 1, IMEX, lumped mass, Jacobi-PCG tol 1e-10, "
           "extrapolation order 4; %d timed steps after 100\n",
           scene_path ? scene_path : "<default>",
           impinn_scene_effects_string(&scene, fx, sizeof fx), steps);
    printf("%5s %8s %4s %6s %6s %5s %5s %9s %9s %9s %8s %9s\n", "n", "vertices", "flip", "neg0",
           "flips", "clamp", "neg", "init ms", "step ms", "p10 ms", "CG it", "residual");
    for (i = 0; i < count && ok; ++i)
        for (d = 1; d >= 0 && ok; --d) ok = row(&scene, ns[i], d, 4, steps, times, 0, 0, &med);
    if (ok) {
        printf("for scale, warm start from X^n only (extrapolation order 0):\n");
        ok = row(&scene, 200, 1, 0, steps, times, 0, 0, &med);
    }
    printf("neg0: negative cotangent weights of the lifted grid; clamp: unflippable boundary "
           "weights set to 0; neg: in use;\nstep ms: median, p10: 10th percentile; CG it: "
           "iterations a solve (U and V each), mean over the timed steps\n");
#ifdef _OPENMP
    maxth = 2;
#endif
    printf("\nschemes at n = 200 (40,000 vertices), dt 1, %d timed steps after 100 (U error at "
           "t = 500 against the converged truth: bench/README.md)\n%-11s %7s %9s %9s %8s %s\n",
           steps, "scheme", "threads", "step ms", "p10 ms", "CG it", "  / imex 1 thread");
    for (i = 0; i < 4 && ok; ++i)
        for (th = 1; th <= maxth && ok; ++th) {
            ok = row(&scene, 200, 1, 4, steps, times, i, th, &med);
            if (i == 0 && th == 1) base = med;
            if (ok) printf("   %.2fx\n", med / base);
        }
    free(times);
    return ok ? 0 : 1;
}
