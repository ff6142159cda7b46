/* examples/common.h: what the example programs share, so that each reads as a lesson about
   the library: command-line numbers with a message naming the program, the flag and the
   value, and CSV files written atomically (a reader sees the old file or the whole new one,
   never half of one, like every writer of impinn.h). Include it after impinn.h. */
#ifndef IMPINN_EXAMPLES_COMMON_H
#define IMPINN_EXAMPLES_COMMON_H

#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* The integer `value` of `flag` in [lo, hi] into *out; else "<prog>: <flag> needs a value" or
   "<prog>: <flag> '<value>': expected an integer in [lo, hi]" on stderr and 0. */
static inline int ex_integer(const char *prog, const char *flag, const char *value, long lo,
                             long hi, long *out)
{
    char *end;
    long v;
    if (!value) {
        fprintf(stderr, "%s: %s needs a value\n", prog, flag);
        return 0;
    }
    v = strtol(value, &end, 10);
    if (end == value || *end || v < lo || v > hi) {
        fprintf(stderr, "%s: %s '%s': expected an integer in [%ld, %ld]\n", prog, flag, value, lo,
                hi);
        return 0;
    }
    *out = v;
    return 1;
}

/* The number `value` of `flag` in [lo, hi] into *out; else a message like ex_integer's
   ("expected a number in [lo, hi]") and 0. */
static inline int ex_number(const char *prog, const char *flag, const char *value, double lo,
                            double hi, double *out)
{
    char *end;
    double x;
    if (!value) {
        fprintf(stderr, "%s: %s needs a value\n", prog, flag);
        return 0;
    }
    x = strtod(value, &end);
    if (end == value || *end || !(x >= lo && x <= hi)) {
        fprintf(stderr, "%s: %s '%s': expected a number in [%g, %g]\n", prog, flag, value, lo, hi);
        return 0;
    }
    *out = x;
    return 1;
}

/* A CSV file written atomically: ex_csv_open writes to "<path>.tmp", ex_csv_row adds lines,
   ex_csv_commit renames the temporary onto path (1 on success); ex_csv_abort, or a failed
   commit, removes it. */
typedef struct ex_csv {
    FILE *f;
    char path[1200], tmp[1210];
} ex_csv;

static inline int ex_csv_open(ex_csv *c, const char *path, const char *header)
{
    snprintf(c->path, sizeof c->path, "%s", path);
    snprintf(c->tmp, sizeof c->tmp, "%s.tmp", path);
    c->f = fopen(c->tmp, "w");
    if (c->f && header) fprintf(c->f, "%s\n", header);
    return c->f != NULL;
}

#if defined(__GNUC__) || defined(__clang__)
__attribute__((format(printf, 2, 3)))
#endif
static inline void ex_csv_row(ex_csv *c, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vfprintf(c->f, fmt, ap);
    va_end(ap);
}

static inline void ex_csv_abort(ex_csv *c)
{
    if (c->f) fclose(c->f);
    c->f = NULL;
    remove(c->tmp);
}

static inline int ex_csv_commit(ex_csv *c)
{
    int ok = c->f && fclose(c->f) == 0;
    c->f = NULL;
    if (ok && rename(c->tmp, c->path) == 0) return 1;
    remove(c->tmp);
    return 0;
}

#endif /* IMPINN_EXAMPLES_COMMON_H */
