/* examples/common.h: what the example programs share, so that each reads as a lesson about
   the library: command-line values with a message naming the program, the flag and the
   value; errors and output folders with the same messages; CSV files written atomically (a
   reader sees the old file or the whole new one, never half of one, like every writer of
   impinn.h); the loss history's columns; a clean stop on SIGINT / SIGTERM. Include it after
   impinn.h. */
#ifndef IMPINN_EXAMPLES_COMMON_H
#define IMPINN_EXAMPLES_COMMON_H

#include <signal.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* 1 when `flag` has a value; else "<prog>: <flag> needs a value" on stderr and 0. */
static inline int ex_present(const char *prog, const char *flag, const char *value)
{
    if (value) return 1;
    fprintf(stderr, "%s: %s needs a value\n", prog, flag);
    return 0;
}

/* The integer `value` of `flag` in [lo, hi] into *out; else "<prog>: <flag> needs a value" or
   "<prog>: <flag> '<value>': expected an integer in [lo, hi]" on stderr and 0. */
static inline int ex_integer(const char *prog, const char *flag, const char *value, long lo,
                             long hi, long *out)
{
    char *end;
    long v;
    if (!ex_present(prog, flag, value)) return 0;
    v = strtol(value, &end, 10);
    if (end == value || *end || v < lo || v > hi) {
        fprintf(stderr, "%s: %s '%s': expected an integer in [%ld, %ld]\n", prog, flag, value, lo,
                hi);
        return 0;
    }
    *out = v;
    return 1;
}

/* The text `value` of `flag` (a path) into *out; else "<prog>: <flag> needs a value" and 0. */
static inline int ex_text(const char *prog, const char *flag, const char *value, const char **out)
{
    if (!ex_present(prog, flag, value && *value ? value : NULL)) return 0;
    *out = value;
    return 1;
}

/* The number `value` of `flag` in [lo, hi] into *out; else a message like ex_integer's
   ("expected a number in [lo, hi]") and 0. */
static inline int ex_number(const char *prog, const char *flag, const char *value, double lo,
                            double hi, double *out)
{
    char *end;
    double x;
    if (!ex_present(prog, flag, value)) return 0;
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

/* "<prog>: <why>" on stderr for a failed library call; returns 1, the exit status. */
static inline int ex_fail(const char *prog, const impinn_error *err)
{
    fprintf(stderr, "%s: %s\n", prog, err->message);
    return 1;
}

/* The output folder and its parents; else ex_fail's message (it names the path) and 0. */
static inline int ex_make_dirs(const char *prog, const char *dir)
{
    impinn_error err;
    if (impinn_make_dirs(dir, &err) == IMPINN_OK) return 1;
    ex_fail(prog, &err);
    return 0;
}

/* A training run's loss history, one column per EX_LOSS_COLUMNS, kept bounded: when it is
   full, every other entry goes. ex_history_write writes it as DIR/loss.csv and, given a
   title, plots it as DIR/loss.svg. */
#define EX_LOSS_COLUMNS "iteration,total,pde,bc,ic,mass,seconds"
enum { EX_HISTORY_CAP = 100000 };
typedef struct ex_history {
    int64_t n;
    double *col[7];
} ex_history;

static inline int ex_history_init(ex_history *h)
{
    int c;
    h->n = 0;
    h->col[0] = (double *)calloc((size_t)EX_HISTORY_CAP * 7, sizeof(double));
    for (c = 1; c < 7; ++c) h->col[c] = h->col[0] ? h->col[0] + (size_t)c * EX_HISTORY_CAP : NULL;
    return h->col[0] != NULL;
}

static inline void ex_history_add(ex_history *h, const impinn_progress *pr)
{
    const double v[7] = {(double)pr->iteration, pr->losses.total, pr->losses.pde,
                         pr->losses.bc, pr->losses.ic, pr->losses.mass, pr->seconds};
    int64_t k;
    int c;
    if (h->n == EX_HISTORY_CAP) {
        for (k = 0; k < h->n / 2; ++k)
            for (c = 0; c < 7; ++c) h->col[c][k] = h->col[c][2 * k + 1];
        h->n /= 2;
    }
    for (c = 0; c < 7; ++c) h->col[c][h->n] = v[c];
    h->n++;
}

static inline int ex_history_write(const ex_history *h, const char *dir, const char *title,
                                   impinn_error *err)
{
    static const char *name[5] = {"total", "pde", "bc", "ic", "mass"};
    double *const *v = h->col;
    char path[1200];
    impinn_plot plot;
    ex_csv csv;
    int64_t k;
    int c;
    snprintf(path, sizeof path, "%s/loss.csv", dir);
    if (!ex_csv_open(&csv, path, EX_LOSS_COLUMNS))
        return snprintf(err->message, sizeof err->message, "%.400s: cannot write", csv.tmp), 0;
    for (k = 0; k < h->n; ++k)
        ex_csv_row(&csv, "%.0f,%.9g,%.9g,%.9g,%.9g,%.9g,%.4f\n", v[0][k], v[1][k], v[2][k],
                   v[3][k], v[4][k], v[5][k], v[6][k]);
    if (!ex_csv_commit(&csv))
        return snprintf(err->message, sizeof err->message, "%.400s: write failed", path), 0;
    if (!title) return 1;
    impinn_plot_init(&plot, title, "iteration", "loss");
    plot.log_y = 1;
    for (c = 0; c < 5; ++c) impinn_plot_add(&plot, name[c], (int)h->n, v[0], v[c + 1]);
    snprintf(path, sizeof path, "%s/loss.svg", dir);
    return impinn_plot_write_svg(path, &plot, err) == IMPINN_OK;
}

/* "NAME=NUMBER" (--set) split into name (at most size - 1 characters) and *x; else
   "<prog>: --set '<kv>': expected NAME=NUMBER" on stderr and 0. */
static inline int ex_name_number(const char *prog, const char *kv, char *name, size_t size,
                                 double *x)
{
    const char *eq = strchr(kv, '=');
    char *end = NULL;
    if (eq) *x = strtod(eq + 1, &end);
    if (!eq || (size_t)(eq - kv) >= size || end == eq + 1 || *end)
        return fprintf(stderr, "%s: --set '%s': expected NAME=NUMBER\n", prog, kv), 0;
    memcpy(name, kv, (size_t)(eq - kv));
    name[eq - kv] = 0;
    return 1;
}

/* "F0=0.042" (--set): the scene's coefficient NAME (F0, k, Du, Dv or eps) set to VALUE; else
   "<prog>: --set '<kv>': <why>" on stderr and 0. */
static inline int ex_set_coef(const char *prog, impinn_scene *s, const char *kv)
{
    char name[32];
    double x;
    int mask, c;
    impinn_error err;
    if (!ex_name_number(prog, kv, name, sizeof name, &x)) return 0;
    if (impinn_learn_parse(name, &mask, &err) != IMPINN_OK)
        return fprintf(stderr, "%s: --set '%s': %s\n", prog, kv, err.message), 0;
    for (c = 0; !(mask & IMPINN_LEARN(c)); ++c) {}
    if (impinn_scene_set_coef(s, c, x, &err) != IMPINN_OK)
        return fprintf(stderr, "%s: --set '%s': %s\n", prog, kv, err.message), 0;
    return 1;
}

/* "width=128" (--set): any numeric field of the training configuration (the ablation
   switches, impinn_pinn_config_set); else "<prog>: --set...: <why>" on stderr and 0. */
static inline int ex_set_field(const char *prog, impinn_pinn_config *c, const char *kv)
{
    char name[64];
    double x;
    impinn_error err;
    if (!ex_name_number(prog, kv, name, sizeof name, &x)) return 0;
    if (impinn_pinn_config_set(c, name, x, &err) == IMPINN_OK) return 1;
    return fprintf(stderr, "%s: --set: %s\n", prog, err.message), 0;
}

/* The scene of a program's command line: the file at path (NULL: the embedded cloth), then
   each "NAME=VALUE" of sets[0..nsets) (ex_set_coef). 0 on success, else the exit status after
   the message: 1 for a scene that does not load, 2 for a bad --set. */
static inline int ex_scene(const char *prog, const char *path, const char *const *sets,
                           int nsets, impinn_scene *s)
{
    impinn_error err;
    int i;
    if ((path ? impinn_scene_load(s, path, &err) : impinn_scene_init_cloth(s, &err)) !=
        IMPINN_OK)
        return ex_fail(prog, &err);
    for (i = 0; i < nsets; ++i)
        if (!ex_set_coef(prog, s, sets[i])) return 2;
    return 0;
}

/* "100,200,500" (the list of `flag`) into times[] (at most max), ascending and >= 0: the
   count, or 0 with "<prog>: <flag> '<list>': expected at most <max> ascending times >= 0" on
   stderr (also for an empty list, a trailing comma or more than max times). */
static inline int ex_times(const char *prog, const char *flag, const char *list, double *times,
                           int max)
{
    int n = 0;
    const char *p = list;
    while (p && *p) {
        char *end;
        double t = n < max ? strtod(p, &end) : -1.0;
        if (n >= max || end == p || (*end && *end != ',') || (*end == ',' && !end[1]) ||
            !(t >= 0) || (n && t <= times[n - 1])) {
            n = 0;
            break;
        }
        times[n++] = t;
        p = *end ? end + 1 : end;
    }
    if (!n)
        fprintf(stderr, "%s: %s '%s': expected at most %d ascending times >= 0\n", prog, flag,
                list ? list : "", max);
    return n;
}

/* A training run's stop request: ex_catch_stop makes SIGINT (Ctrl-C) and SIGTERM set ex_stop
   instead of killing the program, so that the progress callback can stop training at the end
   of an iteration and the program saves its checkpoint before it exits. */
static volatile sig_atomic_t ex_stop;
static inline void ex_on_signal(int sig)
{
    (void)sig;
    ex_stop = 1;
}

static inline void ex_catch_stop(void)
{
    signal(SIGINT, ex_on_signal);
    signal(SIGTERM, ex_on_signal);
}

#endif /* IMPINN_EXAMPLES_COMMON_H */
