/* error_origin: when a marching model made the error it has at a later time.
     build/error_origin CKPT [--n N] [--dt DT] [--grid G] [--from t0,t1,...] [t1 t2 ...]
   For each start time t0, the SFEM (SBDF2) is restarted from the model's own U, V at t0 (at its
   vertices) and run on; its manifold-weighted relative L2 error (impinn_rel_l2) against the
   SFEM truth from t = 0 at each later time t is the error the model would have at t if every
   window after t0 were exact: the part of its error at t that it made before t0. The row
   "model" is the model's own error, so along a column the rows say how much each stretch of
   the march adds. t0 = 0 gives ~0 (the hard initial condition is the scene's); t0 = t gives
   the model's own error at t up to the mesh's interpolation of it. Both runs share the mesh
   and the step, so the truth's own discretisation error is hardly counted (the restart begins
   with SBDF2's one-step start, and its steps fall on the truth's when t0 is a multiple of dt).
   The times may lie past the model's horizon (a t <= 100 model's errors at t = 2000 if it
   were exact after t0), the restarts not. Defaults: t0 = 0 25 100 250 500 1000 1500 (those
   the model answers), times 500 1000 1500 2000 (up to the scene's T); truth n = 200,
   dt = 0.5; grid 128. Cost: one SFEM run per t0 on the truth's mesh (~4 s to t = 2000 at
   n = 200, two cores). */
#define IMPINN_IMPLEMENTATION
#include "impinn.h"
#include "../examples/common.h"
#include "bench_common.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

enum { MAXT = 32 };

typedef struct options {
    const char *ckpt;
    double from[MAXT], times[MAXT], dt;
    int nfrom, nt;
    long n, G;
} options;

static void usage(FILE *f)
{
    fprintf(f, "usage: error_origin CKPT [--n N] [--dt DT] [--grid G] [--from t0,t1,...] "
               "[t1 t2 ...]\n"
               "  --n N     SFEM vertices per side, 2..4096 (default 200)\n"
               "  --dt DT   SFEM step (SBDF2; default 0.5)\n"
               "  --grid G  metric grid cells per side, 2..8192 (default 128)\n"
               "  --from    restart times, increasing (default 0,25,100,250,500,1000,1500)\n"
               "  t1 ...    times scored, increasing (default 500 1000 1500 2000, up to the\n"
               "            scene's T; the model's own row only up to its horizon)\n");
}

/* Reads the flags into *o; returns -1 to go on, else the exit status (0 after --help). */
static int parse_options(int argc, char **argv, options *o)
{
    const char *prog = "error_origin";
    int i;
    if (argc < 2 || !strcmp(argv[1], "--help") || !strcmp(argv[1], "-h")) {
        usage(argc < 2 ? stderr : stdout);
        return argc < 2 ? 2 : 0;
    }
    o->ckpt = argv[1];
    for (i = 2; i < argc; ++i) {
        const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        char *end;
        double x;
        int ok = 1;
        if (!strcmp(a, "--from")) ok = (o->nfrom = ex_times(prog, a, v, o->from, MAXT)) > 0;
        else if (!strcmp(a, "--n")) ok = ex_integer(prog, a, v, 2, 4096, &o->n);
        else if (!strcmp(a, "--grid")) ok = ex_integer(prog, a, v, 2, 8192, &o->G);
        else if (!strcmp(a, "--dt")) ok = ex_number(prog, a, v, 1e-6, 1e3, &o->dt);
        else if (a[0] == '-' && !(a[1] >= '0' && a[1] <= '9')) {
            fprintf(stderr, "%s: unknown option '%s' (--help)\n", prog, a);
            return 2;
        } else {
            x = strtod(a, &end);
            if (*end || !(x > 0) || o->nt >= MAXT ||
                (o->nt > 0 && !(x > o->times[o->nt - 1]))) {
                fprintf(stderr, "%s: '%s' is not a time > 0 after the last one (at most %d)\n",
                        prog, a, MAXT);
                return 2;
            }
            o->times[o->nt++] = x;
            continue;
        }
        if (!ok) return 2;
        ++i;
    }
    return -1;
}

/* One row of the table: U and V's rel. L2 at each time, and whether the time was scored. */
typedef struct row {
    double e[MAXT][2];
    int scored[MAXT];
} row;

/* Scores the fields U, V (the grid's G^2 values each) against the truth at times[j]. */
static void score(row *r, int j, const double *U, const double *V, const double *truth,
                  const impinn_metric_grid *g)
{
    const size_t G2 = (size_t)g->n * g->n;
    r->e[j][0] = impinn_rel_l2(U, truth + 2 * (size_t)j * G2, g);
    r->e[j][1] = impinn_rel_l2(V, truth + (2 * (size_t)j + 1) * G2, g);
    r->scored[j] = 1;
}

/* The SFEM s (the truth's, reused: impinn_sfem_set_state restarts its history) set to the
   model's state at t0 (its values at the vertices: the state a mesh of this n can hold) and
   scored at every time >= t0. truth: the truth's U, V on the grid, 2 G^2 values a time;
   work: 2 G^2 doubles. */
static impinn_result restart_row(impinn_pinn *p, impinn_sfem *s, const impinn_metric_grid *g,
                                 const options *o, double t0, const double *truth, double *work,
                                 row *out, impinn_error *err)
{
    const size_t G2 = (size_t)g->n * g->n;
    impinn_result r;
    int j;
    memset(out, 0, sizeof *out);
    if ((r = bench_sfem_from_model(p, s, t0, err)) != IMPINN_OK) return r;
    for (j = 0; j < o->nt; ++j) {
        if (o->times[j] < t0) continue;
        if ((r = impinn_sfem_advance_to(s, o->times[j], err)) != IMPINN_OK) return r;
        impinn_sfem_eval_grid(s, g, work, work + G2);
        score(out, j, work, work + G2, truth, g);
    }
    return IMPINN_OK;
}

/* The model's own error at every time up to its horizon (the table's last row). */
static impinn_result model_row(impinn_pinn *p, const impinn_metric_grid *g, const options *o,
                               double horizon, const double *truth, double *work, row *out,
                               impinn_error *err)
{
    const size_t G2 = (size_t)g->n * g->n;
    impinn_result r;
    int j;
    memset(out, 0, sizeof *out);
    for (j = 0; j < o->nt; ++j) {
        if (o->times[j] > horizon) continue;
        if ((r = impinn_pinn_eval_grid(p, g, o->times[j], work, work + G2, err)) != IMPINN_OK)
            return r;
        score(out, j, work, work + G2, truth, g);
    }
    return IMPINN_OK;
}

/* "    t0 |  U / V  U / V ..." with "-" where a time was not scored (NaN prints as nan). */
static void print_row(const char *label, const options *o, const row *r)
{
    int j;
    printf("%6s |", label);
    for (j = 0; j < o->nt; ++j) {
        if (!r->scored[j]) printf("        -        ");
        else printf("  %.4f / %.4f", r->e[j][0], r->e[j][1]);
    }
    printf("\n");
}

int main(int argc, char **argv)
{
    static const double from_default[] = {0, 25, 100, 250, 500, 1000, 1500},
                        times_default[] = {500, 1000, 1500, 2000};
    const int nfrom_default = (int)(sizeof from_default / sizeof *from_default),
              nt_default = (int)(sizeof times_default / sizeof *times_default);
    options o;
    double horizon, T, *truth = NULL, *work = NULL;
    int a, j, rc;
    char label[32];
    row r;
    impinn_pinn *p = NULL;
    impinn_error err;
    impinn_sfem s;
    impinn_sfem_config opt;
    impinn_metric_grid g;
    impinn_window_info w;
    memset(&o, 0, sizeof o);
    memset(&g, 0, sizeof g);
    memset(&s, 0, sizeof s);
    o.dt = 0.5, o.n = 200, o.G = 128;
    if ((rc = parse_options(argc, argv, &o)) >= 0) return rc;
    if (impinn_pinn_load(&p, o.ckpt, &err) != IMPINN_OK ||
        impinn_pinn_window(p, &w, &err) != IMPINN_OK) {
        fprintf(stderr, "error_origin: %s\n", err.message);
        impinn_pinn_destroy(p);
        return 1;
    }
    horizon = w.horizon;
    T = impinn_pinn_scene(p)->T;
    if (!o.nfrom)
        for (a = 0; a < nfrom_default; ++a)
            if (from_default[a] <= horizon) o.from[o.nfrom++] = from_default[a];
    if (!o.nt)
        for (a = 0; a < nt_default; ++a)
            if (times_default[a] <= T) o.times[o.nt++] = times_default[a];
    rc = 0;
    if (!o.nt || o.times[o.nt - 1] > T)
        rc = fprintf(stderr, "error_origin: %s past the scene's T = %g\n",
                     o.nt ? "a time is" : "every default time is", T);
    else if (o.from[o.nfrom - 1] > horizon)
        rc = fprintf(stderr, "error_origin: restart t0 = %g is past the model's horizon %g\n",
                     o.from[o.nfrom - 1], horizon);
    if (rc) {
        impinn_pinn_destroy(p);
        return 2;
    }
    impinn_sfem_config_init(&opt);
    opt.n = (int)o.n, opt.dt = o.dt, opt.scheme = IMPINN_SFEM_SBDF2;
    truth = (double *)malloc(sizeof(double) * 2 * (size_t)o.G * o.G * o.nt);
    work = (double *)malloc(sizeof(double) * 2 * (size_t)o.G * o.G);
    if (!truth || !work) {
        err.code = IMPINN_ERR_NOMEM;
        snprintf(err.message, sizeof err.message, "out of memory (grid %ld)", o.G);
        goto done;
    }
    if (impinn_metric_grid_create(&g, impinn_pinn_scene(p), (int)o.G, &err) != IMPINN_OK ||
        impinn_sfem_create(&s, impinn_pinn_scene(p), &opt, &err) != IMPINN_OK)
        goto done;
    for (j = 0; j < o.nt && err.code == IMPINN_OK; ++j)
        if (impinn_sfem_advance_to(&s, o.times[j], &err) == IMPINN_OK)
            impinn_sfem_eval_grid(&s, &g, truth + 2 * (size_t)j * o.G * o.G,
                                  truth + (2 * (size_t)j + 1) * o.G * o.G);
    if (err.code != IMPINN_OK) goto done;
    printf("error_origin: %s, horizon %g; truth SFEM n = %ld, dt = %g (SBDF2); grid %ld^2\n"
           "rel. L2 U / V against the truth of the SFEM restarted from the model's state at t0\n"
           "    t0 |", o.ckpt, horizon, o.n, o.dt, o.G);
    for (j = 0; j < o.nt; ++j) printf("     t = %-7g ", o.times[j]);
    printf("\n");
    for (a = 0; a < o.nfrom; ++a) {
        if (restart_row(p, &s, &g, &o, o.from[a], truth, work, &r, &err) != IMPINN_OK)
            goto done;
        snprintf(label, sizeof label, "%g", o.from[a]);
        print_row(label, &o, &r);
        fflush(stdout);
    }
    if (o.times[0] <= horizon) { /* else the model has nothing to show */
        if (model_row(p, &g, &o, horizon, truth, work, &r, &err) != IMPINN_OK) goto done;
        print_row("model", &o, &r);
    }
    err.code = IMPINN_OK;
done:
    if (err.code != IMPINN_OK) fprintf(stderr, "error_origin: %s\n", err.message);
    free(truth), free(work);
    impinn_sfem_destroy(&s);
    impinn_metric_grid_destroy(&g);
    impinn_pinn_destroy(p);
    return err.code != IMPINN_OK;
}
