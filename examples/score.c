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

int main(int argc, char **argv)
{
    double times[64] = {0, 25, 100, 250, 500, 2000}, dt = 0.5, horizon, outside[64];
    int done[64] = {0};
    impinn_pattern_stats model[64], truth[64];
    int nt = 6, n = 200, G = 128, i, k, user_times = 0;
    impinn_pinn *p = NULL;
    impinn_error err;
    impinn_sfem s;
    impinn_sfem_config opt;
    impinn_metric_grid g;
    impinn_window_info w;
    double *buf, *U0, *V0, *SU, *SV, *PU, *PV, *uvt, *tmp;
    impinn_prediction *out;
    if (argc < 2 || !strcmp(argv[1], "--help") || !strcmp(argv[1], "-h")) {
        usage(argc < 2 ? stderr : stdout);
        return argc < 2 ? 2 : 0;
    }
    for (i = 2; i < argc; ++i) {
        char *end;
        double x;
        if (!strcmp(argv[i], "--n") || !strcmp(argv[i], "--dt") || !strcmp(argv[i], "--grid")) {
            x = i + 1 < argc ? strtod(argv[i + 1], &end) : 0.0;
            if (i + 1 >= argc || *end || !(x > 0)) {
                fprintf(stderr, "score: %s needs a positive number\n", argv[i]);
                return 2;
            }
            if (!strcmp(argv[i], "--dt")) dt = x;
            else if (!strcmp(argv[i], "--n")) n = (int)x;
            else G = (int)x;
            ++i;
            continue;
        }
        x = strtod(argv[i], &end);
        if (*end || !(x >= 0) || nt >= 64) {
            fprintf(stderr, "score: '%s' is not a time >= 0 (at most 58 times)\n", argv[i]);
            return 2;
        }
        if (!user_times) nt = 0;
        user_times = 1;
        times[nt++] = x;
    }
    if (impinn_pinn_load(&p, argv[1], &err) != IMPINN_OK) {
        fprintf(stderr, "score: %s\n", err.message);
        return 1;
    }
    horizon = impinn_pinn_window(p, &w, NULL) == IMPINN_OK ? w.horizon : impinn_pinn_scene(p)->T;
    impinn_sfem_config_init(&opt);
    opt.n = n;
    opt.dt = dt;
    opt.scheme = IMPINN_SFEM_SBDF2; /* time error 3e-6 at dt 0.125, n = 400 (bench/README.md) */
    if (impinn_sfem_create(&s, impinn_pinn_scene(p), &opt, &err) != IMPINN_OK ||
        impinn_metric_grid_create(&g, impinn_pinn_scene(p), G, &err) != IMPINN_OK) {
        fprintf(stderr, "score: %s\n", err.message);
        return 1;
    }
    buf = (double *)malloc(sizeof(double) * (size_t)G * G * 10);
    out = (impinn_prediction *)malloc(sizeof *out * (size_t)G * G);
    if (!buf || !out) return 1;
    U0 = buf, V0 = U0 + G * G, SU = V0 + G * G, SV = SU + G * G, PU = SV + G * G;
    PV = PU + G * G, tmp = PV + G * G, uvt = tmp + G * G;
    impinn_sfem_eval_grid(&s, &g, U0, V0);
    printf("score: truth SFEM n = %d, dt = %g; grid %d^2; model answers t <= %g\n", n, dt, G,
           horizon);
    printf("     t   U pinn  V pinn | U held  V held | U const V const\n");
    for (k = 0; k < nt; ++k) {
        const double t = times[k];
        if (t > horizon || t < s.t) continue;
        if (impinn_sfem_advance_to(&s, t, &err) != IMPINN_OK) {
            fprintf(stderr, "score: %s\n", err.message);
            return 1;
        }
        impinn_sfem_eval_grid(&s, &g, SU, SV);
        for (i = 0; i < G * G; ++i) {
            uvt[3 * i] = g.u[i];
            uvt[3 * i + 1] = g.v[i];
            uvt[3 * i + 2] = t;
        }
        if (impinn_pinn_predict(p, (size_t)G * G, uvt, 0, out, &err) != IMPINN_OK) {
            fprintf(stderr, "score: %s\n", err.message);
            return 1;
        }
        for (i = 0; i < G * G; ++i) {
            PU[i] = out[i].U;
            PV[i] = out[i].V;
        }
        printf("%6g   %.4f  %.4f | %.4f  %.4f | %.4f  %.4f\n", t, impinn_rel_l2(PU, SU, &g),
               impinn_rel_l2(PV, SV, &g), impinn_rel_l2(U0, SU, &g), impinn_rel_l2(V0, SV, &g),
               best_constant(SU, &g, tmp), best_constant(SV, &g, tmp));
        if (impinn_pattern_statistics(PV, &g, 0.1, &model[k], &err) != IMPINN_OK ||
            impinn_pattern_statistics(SV, &g, 0.1, &truth[k], &err) != IMPINN_OK) {
            fprintf(stderr, "score: %s\n", err.message);
            return 1;
        }
        outside[k] = outside_fraction(PV, &g);
        done[k] = 1;
    }
    printf("V patterns, model/truth and difference; 'outside': area where V < -0.001 or "
           "V > 1.001\n"
           "     t   mean                 std                  area V > 0.1         "
           "wavelength           outside  min V\n");
    for (k = 0; k < nt; ++k) {
        if (!done[k]) continue;
        printf("%6g ", times[k]);
        print_stat(model[k].mean, truth[k].mean);
        print_stat(model[k].std, truth[k].std);
        print_stat(model[k].area_fraction, truth[k].area_fraction);
        print_stat(model[k].wavelength, truth[k].wavelength);
        printf("  %6.4f  %+.4f\n", outside[k], model[k].min);
    }
    free(buf);
    free(out);
    impinn_metric_grid_destroy(&g);
    impinn_sfem_destroy(&s);
    impinn_pinn_destroy(p);
    return 0;
}
