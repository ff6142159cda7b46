/* Helpers shared by the benchmarks: medians, peak memory, machine load. Include after impinn.h
   (with IMPINN_IMPLEMENTATION) in a benchmark source. */
#ifndef IMPINN_BENCH_COMMON_H
#define IMPINN_BENCH_COMMON_H
#include <stdio.h>
#include <stdlib.h>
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
#endif
