/* score: a checkpoint's accuracy against the SFEM, at the times you ask for.
     build/score CKPT [--n N] [--dt DT] [--grid G] [t1 t2 ...]
   Prints, for each time (default 0, 25, 100, 250, 500 and 2000, those the model answers):
   the manifold-weighted relative L2 (impinn_rel_l2) of the PINN's U and V against an SFEM
   truth (SBDF2, n = 200, dt = 0.5 by default), and the same for doing nothing (holding the
   initial condition) and for the best constant field, on one G x G metric grid (default 128).
   A second table compares the patterns, which a pointwise error cannot do once a labyrinth
   moves: V's mass-weighted mean, standard deviation, area fraction where V > 0.1 and dominant
   wavelength (impinn_pattern_statistics) of the model beside the truth, with the relative
   difference of each, and the area fraction where the model's V leaves its physical range
   [0, 1] by more than 0.001 (the truth's stays inside it: V = 0 and V = 1 bound it from
   below and above by the maximum principle, given U in [0, 1]) with the smallest V. */
#define IMPINN_IMPLEMENTATION
#include "impinn.h"
#include "common.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static void usage(FILE *f)
{
    fprintf(f, "usage: score CKPT [--n N] [--dt DT] [--grid G] [t1 t2 ...]\n"
               "  --n N     SFEM vertices per side (default 200)\n"
               "  --dt DT   SFEM time step (SBDF2, second order; default 0.5)\n"
               "  --grid G  metric grid cells per side (default 128)\n"
               "  t1 ...    times (default 0 25 100 250 500 2000, up to the trained span)\n");
}

/* rel. L2 of the constant field c = int f dM / area (the best constant in that norm). */
static double best_constant(const double *f, const impinn_metric_grid *g, double *tmp)
{
    int i, n = g->n * g->n;
    double c = impinn_metric_integral(f, g) / g->area;
    for (i = 0; i < n; ++i) tmp[i] = c;
    return impinn_rel_l2(tmp, f, g);
}

/* Area fraction of the grid where V leaves [0, 1] by more than OUTSIDE_TOL (the trivial
   state V = 0 covers much of the cloth, and rounding around it is not a defect; U is not
   counted, since the initial condition's 1% noise already lifts it above 1). */
#define OUTSIDE_TOL 1e-3
static double outside_fraction(const double *V, const impinn_metric_grid *g)
{
    int i, n = g->n * g->n;
    double out = 0.0;
    for (i = 0; i < n; ++i)
        if (V[i] < -OUTSIDE_TOL || V[i] > 1.0 + OUTSIDE_TOL) out += g->w[i];
    return out / g->area;
}

/* "model/truth +d%" for one statistic, the difference relative to the truth. */
static void print_stat(double model, double truth)
{
    printf(" %6.4f/%6.4f %+4.0f%%", model, truth,
           truth != 0.0 ? 100.0 * (model - truth) / truth : 0.0);
}

/* The command line: the checkpoint, the truth's resolution and the times to score. */
typedef struct options {
    const char *ckpt;
    double times[64], dt;
    int nt, n, G;
} options;

/* Reads the flags into *o; returns -1 to go on, else the exit status (0 after --help). */
static int parse_options(int argc, char **argv, options *o)
{
    int i, user_times = 0;
    if (argc < 2 || !strcmp(argv[1], "--help") || !strcmp(argv[1], "-h")) {
        usage(argc < 2 ? stderr : stdout);
        return argc < 2 ? 2 : 0;
    }
    o->ckpt = argv[1];
    for (i = 2; i < argc; ++i) {
        char *end;
        double x;
        if (!strcmp(argv[i], "--n") || !strcmp(argv[i], "--dt") || !strcmp(argv[i], "--grid")) {
            x = i + 1 < argc ? strtod(argv[i + 1], &end) : 0.0;
            if (i + 1 >= argc || *end || !(x > 0)) {
                fprintf(stderr, "score: %s needs a positive number\n", argv[i]);
                return 2;
            }
            if (!strcmp(argv[i], "--dt")) o->dt = x;
            else if (!strcmp(argv[i], "--n")) o->n = (int)x;
            else o->G = (int)x;
            ++i;
            continue;
        }
        x = strtod(argv[i], &end);
        if (*end || !(x >= 0) || o->nt >= 64) {
            fprintf(stderr, "score: '%s' is not a time >= 0 (at most 58 times)\n", argv[i]);
            return 2;
        }
        if (!user_times) o->nt = 0;
        user_times = 1;
        o->times[o->nt++] = x;
    }
    return -1;
}

/* The grid's fields: the start, the truth and the model at one time, a scratch field, the
   query points (u, v, t) and the answers; fields_alloc puts the doubles in one block, U0's. */
typedef struct fields {
    double *U0, *V0, *SU, *SV, *PU, *PV, *tmp, *uvt;
    impinn_prediction *out;
} fields;

static int fields_alloc(fields *f, int G)
{
    f->U0 = (double *)malloc(sizeof(double) * (size_t)G * G * 10);
    f->out = (impinn_prediction *)malloc(sizeof *f->out * (size_t)G * G);
    if (!f->U0 || !f->out) return 0;
    f->V0 = f->U0 + G * G, f->SU = f->V0 + G * G, f->SV = f->SU + G * G, f->PU = f->SV + G * G;
    f->PV = f->PU + G * G, f->tmp = f->PV + G * G, f->uvt = f->tmp + G * G;
    return 1;
}

/* One row of the L2 table at time t, and the patterns of the model and the truth there. */
static int score_time(impinn_pinn *p, impinn_sfem *s, const impinn_metric_grid *g, double t,
                      const fields *f, impinn_pattern_stats *model, impinn_pattern_stats *truth,
                      impinn_error *err)
{
    int i, n = g->n * g->n;
    if (impinn_sfem_advance_to(s, t, err) != IMPINN_OK) return 0;
    impinn_sfem_eval_grid(s, g, f->SU, f->SV);
    for (i = 0; i < n; ++i) {
        f->uvt[3 * i] = g->u[i];
        f->uvt[3 * i + 1] = g->v[i];
        f->uvt[3 * i + 2] = t;
    }
    if (impinn_pinn_predict(p, (size_t)n, f->uvt, 0, f->out, err) != IMPINN_OK) return 0;
    for (i = 0; i < n; ++i) {
        f->PU[i] = f->out[i].U;
        f->PV[i] = f->out[i].V;
    }
    printf("%6g   %.4f  %.4f | %.4f  %.4f | %.4f  %.4f\n", t, impinn_rel_l2(f->PU, f->SU, g),
           impinn_rel_l2(f->PV, f->SV, g), impinn_rel_l2(f->U0, f->SU, g),
           impinn_rel_l2(f->V0, f->SV, g), best_constant(f->SU, g, f->tmp),
           best_constant(f->SV, g, f->tmp));
    return impinn_pattern_statistics(f->PV, g, 0.1, model, err) == IMPINN_OK &&
           impinn_pattern_statistics(f->SV, g, 0.1, truth, err) == IMPINN_OK;
}

int main(int argc, char **argv)
{
    options o = {NULL, {0, 25, 100, 250, 500, 2000}, 0.5, 6, 200, 128};
    fields f;
    double horizon, outside[64];
    int done[64] = {0};
    impinn_pattern_stats model[64], truth[64];
    int k, rc = parse_options(argc, argv, &o);
    impinn_pinn *p = NULL;
    impinn_error err;
    impinn_sfem s;
    impinn_sfem_config opt;
    impinn_metric_grid g;
    impinn_window_info w;
    if (rc >= 0) return rc;
    if (impinn_pinn_load(&p, o.ckpt, &err) != IMPINN_OK) return ex_fail("score", &err);
    horizon = impinn_pinn_window(p, &w, NULL) == IMPINN_OK ? w.horizon : impinn_pinn_scene(p)->T;
    impinn_sfem_config_init(&opt);
    opt.n = o.n;
    opt.dt = o.dt;
    opt.scheme = IMPINN_SFEM_SBDF2; /* time error 3e-6 at dt 0.125, n = 400 (bench/README.md) */
    if (impinn_sfem_create(&s, impinn_pinn_scene(p), &opt, &err) != IMPINN_OK ||
        impinn_metric_grid_create(&g, impinn_pinn_scene(p), o.G, &err) != IMPINN_OK)
        return ex_fail("score", &err);
    if (!fields_alloc(&f, o.G)) return 1;
    impinn_sfem_eval_grid(&s, &g, f.U0, f.V0);
    printf("score: truth SFEM n = %d, dt = %g; grid %d^2; model answers t <= %g\n", o.n, o.dt,
           o.G, horizon);
    printf("     t   U pinn  V pinn | U held  V held | U const V const\n");
    for (k = 0; k < o.nt; ++k) {
        if (o.times[k] > horizon || o.times[k] < s.t) continue;
        if (!score_time(p, &s, &g, o.times[k], &f, &model[k], &truth[k], &err))
            return ex_fail("score", &err);
        outside[k] = outside_fraction(f.PV, &g);
        done[k] = 1;
    }
    printf("V patterns, model/truth and difference; 'outside': area where V < -0.001 or "
           "V > 1.001\n"
           "     t   mean                 std                  area V > 0.1         "
           "wavelength           outside  min V\n");
    for (k = 0; k < o.nt; ++k) {
        if (!done[k]) continue;
        printf("%6g ", o.times[k]);
        print_stat(model[k].mean, truth[k].mean);
        print_stat(model[k].std, truth[k].std);
        print_stat(model[k].area_fraction, truth[k].area_fraction);
        print_stat(model[k].wavelength, truth[k].wavelength);
        printf("  %6.4f  %+.4f\n", outside[k], model[k].min);
    }
    free(f.U0);
    free(f.out);
    impinn_metric_grid_destroy(&g);
    impinn_sfem_destroy(&s);
    impinn_pinn_destroy(p);
    return 0;
}
