/* Helpers shared by the benchmarks: medians, peak memory, machine load, an SFEM started from a
   model's state. Include after impinn.h (with IMPINN_IMPLEMENTATION) in a benchmark source. */
#ifndef IMPINN_BENCH_COMMON_H
#define IMPINN_BENCH_COMMON_H
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>

#if defined(__GNUC__) || defined(__clang__)
#define BENCH_UNUSED __attribute__((unused))
#else
#define BENCH_UNUSED
#endif

static BENCH_UNUSED int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

/* Median of t[0..n) (sorts t in place). */
static BENCH_UNUSED double median(double *t, int n)
{
    qsort(t, (size_t)n, sizeof *t, cmp_double);
    return n % 2 ? t[n / 2] : 0.5 * (t[n / 2 - 1] + t[n / 2]);
}

/* Peak resident memory of this process in MiB (-1 when unknown). */
static BENCH_UNUSED double peak_rss_mb(void)
{
    struct rusage ru;
    return getrusage(RUSAGE_SELF, &ru) == 0 ? ru.ru_maxrss / 1024.0 : -1.0;
}

/* The 1-minute load average (-1 where /proc/loadavg is missing). */
static BENCH_UNUSED double load_average(void)
{
    double l = -1;
    FILE *f = fopen("/proc/loadavg", "r");
    if (f) {
        if (fscanf(f, "%lf", &l) != 1) l = -1;
        fclose(f);
    }
    return l;
}

#ifdef IMPINN_H
/* The SFEM s (created on the model's scene) set to a marching model's state at t0: the model's
   U, V at s's vertices (a = x + n y at (x h, y h), h = 1 / (n - 1), as impinn_sfem_create lays
   them out), its history restarted (impinn_sfem_set_state). */
static BENCH_UNUSED impinn_result bench_sfem_from_model(impinn_pinn *p, impinn_sfem *s,
                                                        double t0, impinn_error *err)
{
    const size_t nv = (size_t)s->nv;
    const double h = 1.0 / (s->n - 1);
    double *uvt = (double *)malloc(sizeof(double) * 3 * nv);
    double *UV = (double *)malloc(sizeof(double) * 2 * nv);
    impinn_prediction *pred = (impinn_prediction *)malloc(sizeof *pred * nv);
    impinn_result r = IMPINN_ERR_NOMEM;
    size_t a;
    if (!uvt || !UV || !pred) {
        snprintf(err->message, sizeof err->message, "out of memory (n %d)", s->n);
        err->code = r;
        goto done;
    }
    for (a = 0; a < nv; ++a) {
        uvt[3 * a] = (double)(a % (size_t)s->n) * h;
        uvt[3 * a + 1] = (double)(a / (size_t)s->n) * h;
        uvt[3 * a + 2] = t0;
    }
    if ((r = impinn_pinn_predict(p, nv, uvt, 0, pred, err)) != IMPINN_OK) goto done;
    for (a = 0; a < nv; ++a) UV[a] = pred[a].U, UV[nv + a] = pred[a].V;
    if ((r = impinn_sfem_set_state(s, t0, UV, UV + nv, err)) != IMPINN_OK) {
        size_t len = strlen(err->message); /* a non-finite model: say where */
        snprintf(err->message + len, sizeof err->message - len, " (the model at t0 = %g)", t0);
    }
done:
    free(uvt), free(UV), free(pred);
    return r;
}
#endif
#endif
