/* late_window: the error a marching model's late windows make themselves, and what one change
   of setting does to it.
     build/late_window CKPT --from T0 [--span H] [--iters N] [--set NAME=VALUE]... [--n N]
                       [--dt DT] [--grid G] [--map PNG]
   The model is rewound (impinn_pinn_rewind) to the first window edge t0 >= T0, the windows to
   t0 + H are trained again with N iterations each and the --set changes (the training fields
   impinn_pinn_rewind lists), and both the model as it was and the retrained one are scored
   against the exact dynamics from the model's own state at t0: the SFEM (SBDF2) started from
   the model's U, V at its vertices. Chaos amplifies whatever error a window inherits, so the
   error against the truth from t = 0 mixes what the late windows do with what they were
   handed; against the exact continuation of their own start only theirs is left, in a minute
   or two rather than a 30-minute run. Columns: rel. L2 U / V (impinn_rel_l2) and the relative
   differences of V's area > 0.1 and mean (impinn_pattern_statistics) at t0 and four times to
   t0 + H. --map writes the retrained V's error at t0 + H as a PNG heat map and prints the
   share of its square within 3, 6 and 13 grid cells of an edge. Defaults: H = 100, N = 2800
   (the t <= 2000 30-minute run's), n = 200, dt = 0.5, grid 128. */
#define IMPINN_IMPLEMENTATION
#include "impinn.h"
#include "../examples/common.h"
#include "bench_common.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

enum { NT = 5, MAXSET = 16 };

static void usage(FILE *f)
{
    fprintf(f, "usage: late_window CKPT --from T0 [--span H] [--iters N] [--set NAME=VALUE]...\n"
               "                   [--n N] [--dt DT] [--grid G] [--map PNG]\n"
               "  --from T0   retrain from the first window edge >= T0 (within the model's\n"
               "              windows)\n"
               "  --span H    retrain the windows to t0 + H (default 100)\n"
               "  --iters N   iterations a window (default 2800)\n"
               "  --set       a training field changed (lr, pseudo_tau, neumann_relax, ...:\n"
               "              impinn_pinn_rewind's list; others are fixed at create)\n"
               "  --n, --dt   the exact dynamics' SFEM (SBDF2; default 200, 0.5)\n"
               "  --grid G    metric grid cells per side (default 128)\n"
               "  --map PNG   the retrained V's error at t0 + H, and its share near the edges\n");
}

/* "U / V  area%  mean%" of fields UV (2 G^2 values) against the exact ones. */
static void print_score(const double *UV, const double *ex, const impinn_metric_grid *g)
{
    const size_t G2 = (size_t)g->n * g->n;
    impinn_pattern_stats a, b;
    impinn_pattern_statistics(UV + G2, g, 0.1, &a, NULL);
    impinn_pattern_statistics(ex + G2, g, 0.1, &b, NULL);
    printf(" %.4f / %.4f %+6.1f%% %+6.1f%% |", impinn_rel_l2(UV, ex, g),
           impinn_rel_l2(UV + G2, ex + G2, g), 100 * (a.area_fraction / b.area_fraction - 1),
           100 * (a.mean / b.mean - 1));
}

/* The share of the squared difference d (G^2 values) within w cells of an edge. */
static double edge_share(const double *d, int G, int w)
{
    double in = 0, all = 0;
    int x, y;
    for (y = 0; y < G; ++y)
        for (x = 0; x < G; ++x) {
            const double e2 = d[y * G + x] * d[y * G + x];
            all += e2;
            if (x < w || y < w || x >= G - w || y >= G - w) in += e2;
        }
    return all > 0 ? in / all : 0.0;
}

int main(int argc, char **argv)
{
    const char *prog = "late_window", *ckpt, *map = NULL, *sets[MAXSET];
    static const int bands[3] = {3, 6, 13};
    double T0 = -1, H = 100, dt = 0.5, t0 = 0, times[NT], share[3], secs;
    double *ex = NULL, *orig = NULL, *work = NULL;
    long iters = 2800, n = 200, G = 128;
    int i, j, k, nsets = 0, have_orig[NT];
    size_t G2;
    impinn_pinn *p = NULL;
    impinn_pinn_config c;
    impinn_window_info w;
    impinn_sfem s;
    impinn_sfem_config opt;
    impinn_metric_grid g;
    impinn_error err;
    memset(&s, 0, sizeof s);
    memset(&g, 0, sizeof g);
    if (argc < 2 || !strcmp(argv[1], "--help") || !strcmp(argv[1], "-h")) {
        usage(argc < 2 ? stderr : stdout);
        return argc < 2 ? 2 : 0;
    }
    ckpt = argv[1];
    for (i = 2; i < argc; i += 2) {
        const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        int ok;
        if (!strcmp(a, "--from")) ok = ex_number(prog, a, v, 0, 1e9, &T0);
        else if (!strcmp(a, "--span")) ok = ex_number(prog, a, v, 1e-9, 1e9, &H);
        else if (!strcmp(a, "--iters")) ok = ex_integer(prog, a, v, 1, 100000000, &iters);
        else if (!strcmp(a, "--n")) ok = ex_integer(prog, a, v, 2, 4096, &n);
        else if (!strcmp(a, "--dt")) ok = ex_number(prog, a, v, 1e-6, 1e3, &dt);
        else if (!strcmp(a, "--grid")) ok = ex_integer(prog, a, v, 2, 8192, &G);
        else if (!strcmp(a, "--map")) ok = ex_text(prog, a, v, &map);
        else if (!strcmp(a, "--set") && nsets == MAXSET)
            return fprintf(stderr, "%s: at most %d --set\n", prog, MAXSET), 2;
        else if (!strcmp(a, "--set")) ok = ex_text(prog, a, v, &sets[nsets++]);
        else return fprintf(stderr, "%s: unknown option '%s' (--help)\n", prog, a), 2;
        if (!ok) return 2;
    }
    if (T0 < 0) return fprintf(stderr, "%s: --from T0 is required (--help)\n", prog), 2;
    if (impinn_pinn_load(&p, ckpt, &err) != IMPINN_OK ||
        impinn_pinn_window(p, &w, &err) != IMPINN_OK) {
        impinn_pinn_destroy(p);
        return ex_fail(prog, &err);
    }
    c = *impinn_pinn_get_config(p);
    for (i = 0; i < nsets; ++i)
        if (!ex_set_field(prog, &c, sets[i])) return impinn_pinn_destroy(p), 2;
    for (k = 1; k <= w.index && (t0 = impinn_march_edge(&c, impinn_pinn_scene(p)->T, k)) <
                                    T0 * (1 - 1e-12); ++k) {}
    if (k > w.index || t0 + H > impinn_pinn_scene(p)->T) {
        fprintf(stderr, "%s: %s (the model's windows start up to t = %g, the scene ends at %g)\n",
                prog, k > w.index ? "no window edge >= T0 to rewind to" : "t0 + H is past T",
                w.t_start, impinn_pinn_scene(p)->T);
        return impinn_pinn_destroy(p), 2;
    }
    G2 = (size_t)G * G;
    ex = (double *)malloc(sizeof(double) * 2 * G2 * NT);
    orig = (double *)malloc(sizeof(double) * 2 * G2 * NT);
    work = (double *)malloc(sizeof(double) * 2 * G2 * NT);
    impinn_sfem_config_init(&opt);
    opt.n = (int)n, opt.dt = dt, opt.scheme = IMPINN_SFEM_SBDF2;
    if (!ex || !orig || !work) {
        err.code = IMPINN_ERR_NOMEM;
        snprintf(err.message, sizeof err.message, "out of memory (grid %ld)", G);
        goto done;
    }
    if (impinn_metric_grid_create(&g, impinn_pinn_scene(p), (int)G, &err) != IMPINN_OK) goto done;
    for (j = 0; j < NT; ++j) { /* the model as it was */
        times[j] = t0 + H * j / (NT - 1);
        have_orig[j] = times[j] <= w.horizon;
        if (have_orig[j] && impinn_pinn_eval_grid(p, &g, times[j], orig + 2 * G2 * j,
                                                  orig + 2 * G2 * j + G2, &err) != IMPINN_OK)
            goto done;
    }
    /* rewound first (a fixed field is refused before any work); it still answers t0 */
    if (impinn_pinn_rewind(p, k, &c, &err) != IMPINN_OK ||
        impinn_sfem_create(&s, impinn_pinn_scene(p), &opt, &err) != IMPINN_OK ||
        bench_sfem_from_model(p, &s, t0, &err) != IMPINN_OK)
        goto done;
    for (j = 0; j < NT; ++j) { /* the exact continuation */
        if (impinn_sfem_advance_to(&s, times[j], &err) != IMPINN_OK) goto done;
        impinn_sfem_eval_grid(&s, &g, ex + 2 * G2 * j, ex + 2 * G2 * j + G2);
    }
    secs = impinn_seconds();
    if (impinn_pinn_march(p, t0 + H, 0.0, iters, NULL, NULL, &err) != IMPINN_OK) goto done;
    secs = impinn_seconds() - secs;
    for (j = 0; j < NT; ++j)
        if (impinn_pinn_eval_grid(p, &g, times[j], work + 2 * G2 * j, work + 2 * G2 * j + G2,
                                  &err) != IMPINN_OK)
            goto done;
    if (map) { /* the retrained V's error at t0 + H, written before anything is printed */
        double *d = (double *)malloc(sizeof(double) * G2);
        const double *V = work + 2 * G2 * (NT - 1) + G2, *E = ex + 2 * G2 * (NT - 1) + G2;
        if (!d) {
            err.code = IMPINN_ERR_NOMEM;
            snprintf(err.message, sizeof err.message, "out of memory (grid %ld)", G);
            goto done;
        }
        for (i = 0; i < (int)G2; ++i) d[i] = V[i] - E[i];
        for (i = 0; i < 3; ++i) share[i] = edge_share(d, (int)G, bands[i]);
        if (impinn_heatmap_write(map, d, (int)G, (int)G, -0.3, 0.3, "V RETRAINED - EXACT",
                                 &err) != IMPINN_OK) {
            free(d);
            goto done;
        }
        free(d);
    }
    printf("late_window: %s from window %d (t0 = %g) to t = %g, %ld iterations a window", ckpt, k,
           t0, t0 + H, iters);
    for (i = 0; i < nsets; ++i) printf(" --set %s", sets[i]);
    printf(" (%.1f s); exact: SFEM n = %ld, dt = %g from the model at t0; grid %ld^2\n", secs, n,
           dt, G);
    printf("       t |  as trained: U / V  area  mean  |   retrained: U / V  area  mean  |\n");
    for (j = 0; j < NT; ++j) {
        printf("%8g |", times[j]);
        if (have_orig[j]) print_score(orig + 2 * G2 * j, ex + 2 * G2 * j, &g);
        else printf("%33s|", "- ");
        print_score(work + 2 * G2 * j, ex + 2 * G2 * j, &g);
        printf("\n");
    }
    if (map)
        printf("squared V error at t = %g within %d / %d / %d cells of an edge (%.0f / %.0f / "
               "%.0f%% of the area): %.0f / %.0f / %.0f%%\n", t0 + H, bands[0], bands[1],
               bands[2], 100 * (1 - (G - 2.0 * bands[0]) * (G - 2.0 * bands[0]) / G2),
               100 * (1 - (G - 2.0 * bands[1]) * (G - 2.0 * bands[1]) / G2),
               100 * (1 - (G - 2.0 * bands[2]) * (G - 2.0 * bands[2]) / G2), 100 * share[0],
               100 * share[1], 100 * share[2]);
    err.code = IMPINN_OK;
done:
    if (err.code != IMPINN_OK) fprintf(stderr, "%s: %s\n", prog, err.message);
    free(ex), free(orig), free(work);
    impinn_sfem_destroy(&s);
    impinn_metric_grid_destroy(&g);
    impinn_pinn_destroy(p);
    return err.code != IMPINN_OK;
}
