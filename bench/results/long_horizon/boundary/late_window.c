/* late: a marching model's late windows retrained from window edge t0 with changed settings,
   scored against the exact dynamics from the model's own state at t0 (the local error).
   late CKPT t0 H ITERS [--seed S] [--set K=V ...]  (prototype, bench only) */
#define IMPINN_IMPLEMENTATION
#include "impinn.h" /* 26f8939 + late_window.diff */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

enum { G = 128, NT = 4 };

static void stats(const double *V, const impinn_metric_grid *g, impinn_pattern_stats *s)
{
    impinn_error e;
    if (impinn_pattern_statistics(V, g, 0.1, s, &e) != IMPINN_OK) { fprintf(stderr, "%s\n", e.message); exit(1); }
}

int main(int argc, char **argv)
{
    impinn_pinn *p;
    impinn_error err;
    impinn_sfem s;
    impinn_sfem_config sc;
    impinn_metric_grid g;
    double t0 = atof(argv[2]), H = atof(argv[3]), times[NT], *ex[NT], *orig[NT], *work;
    long iters = atol(argv[4]);
    size_t G2 = (size_t)G * G;
    int i, k, j, a;
    double *uvt, *UV, secs;
    impinn_prediction *pred;
    impinn_pinn_config c;
    if (getenv("BCFIX")) impinn__bcfix = 1;
    if (getenv("LATE_LEN")) impinn__late_t = t0, impinn__late_len = atof(getenv("LATE_LEN"));
    if (impinn_pinn_load(&p, argv[1], &err) != IMPINN_OK) { fprintf(stderr, "%s\n", err.message); return 1; }
    for (j = 0; j < NT; ++j) times[j] = t0 + H * (j + 1) / NT;
    impinn_metric_grid_create(&g, impinn_pinn_scene(p), G, &err);
    work = malloc(2 * G2 * sizeof *work);
    for (j = 0; j < NT; ++j) {
        ex[j] = malloc(2 * G2 * sizeof(double));
        orig[j] = malloc(2 * G2 * sizeof(double));
        if (impinn_pinn_eval_grid(p, &g, times[j], orig[j], orig[j] + G2, &err) != IMPINN_OK) { fprintf(stderr, "%s\n", err.message); return 1; }
    }
    /* the exact continuation of the model's state at t0 */
    impinn_sfem_config_init(&sc);
    sc.n = 200; sc.dt = 0.5; sc.scheme = IMPINN_SFEM_SBDF2;
    if (impinn_sfem_create(&s, impinn_pinn_scene(p), &sc, &err) != IMPINN_OK) { fprintf(stderr, "%s\n", err.message); return 1; }
    uvt = malloc(3 * (size_t)s.nv * sizeof *uvt);
    UV = malloc(2 * (size_t)s.nv * sizeof *UV);
    pred = malloc((size_t)s.nv * sizeof *pred);
    for (i = 0; i < s.nv; ++i) { uvt[3 * i] = (i % s.n) / (s.n - 1.0); uvt[3 * i + 1] = (i / s.n) / (s.n - 1.0); uvt[3 * i + 2] = t0; }
    if (impinn_pinn_predict(p, (size_t)s.nv, uvt, 0, pred, &err) != IMPINN_OK) { fprintf(stderr, "%s\n", err.message); return 1; }
    for (i = 0; i < s.nv; ++i) UV[i] = pred[i].U, UV[s.nv + i] = pred[i].V;
    impinn_sfem_set_state(&s, t0, UV, UV + s.nv, &err);
    for (j = 0; j < NT; ++j) {
        impinn_sfem_advance_to(&s, times[j], &err);
        impinn_sfem_eval_grid(&s, &g, ex[j], ex[j] + G2);
    }
    /* rewind to window k (edge t0) */
    for (k = 0; impinn_march_edge(&p->cfg, p->scene.T, k) < t0 - 1e-9; ++k) {}
    if (k < 1 || k > p->win) { fprintf(stderr, "bad t0\n"); return 1; }
    p->win = k;
    p->win_iter = 0;
    memcpy(p->params, p->wstore + (size_t)(k - 1) * p->n_params, p->n_params * sizeof(impinn_real));
    c = p->cfg;
    for (a = 5; a < argc; ++a) {
        if (!strcmp(argv[a], "--seed")) impinn_rng_seed(&p->rng, strtoull(argv[++a], NULL, 10));
        else if (!strcmp(argv[a], "--set")) {
            char name[64]; const char *eq = strchr(argv[++a], '=');
            memcpy(name, argv[a], eq - argv[a]); name[eq - argv[a]] = 0;
            if (impinn_pinn_config_set(&c, name, atof(eq + 1), &err) != IMPINN_OK) { fprintf(stderr, "%s\n", err.message); return 1; }
        }
    }
    c.log_every = 0;
    p->cfg = c;
    impinn__pool_ready(p);
    impinn__snapshot(p, 0);
    secs = impinn_seconds();
    if (impinn_pinn_march(p, t0 + H, 0, iters, NULL, NULL, &err) != IMPINN_OK) { fprintf(stderr, "%s\n", err.message); return 1; }
    secs = impinn_seconds() - secs;
    printf("# %s t0 %g H %g iters %ld:", argv[1], t0, H, iters);
    for (a = 5; a < argc; ++a) printf(" %s", argv[a]);
    printf(" | %.1f s\n", secs);
    printf("#   t   | orig vs exact U / V  area  mean | new vs exact U / V  area  mean\n");
    for (j = 0; j < NT; ++j) {
        impinn_pattern_stats se, so, sn;
        if (impinn_pinn_eval_grid(p, &g, times[j], work, work + G2, &err) != IMPINN_OK) { fprintf(stderr, "%s\n", err.message); return 1; }
        stats(ex[j] + G2, &g, &se); stats(orig[j] + G2, &g, &so); stats(work + G2, &g, &sn);
        printf("%7g | %.4f / %.4f %+6.2f%% %+6.2f%% | %.4f / %.4f %+6.2f%% %+6.2f%%\n", times[j],
               impinn_rel_l2(orig[j], ex[j], &g), impinn_rel_l2(orig[j] + G2, ex[j] + G2, &g),
               100 * (so.area_fraction / se.area_fraction - 1), 100 * (so.mean / se.mean - 1),
               impinn_rel_l2(work, ex[j], &g), impinn_rel_l2(work + G2, ex[j] + G2, &g),
               100 * (sn.area_fraction / se.area_fraction - 1), 100 * (sn.mean / se.mean - 1));
    }
    if (getenv("ERRMAP")) {
        for (i = 0; i < (int)G2; ++i) work[G2 + i] -= ex[NT - 1][G2 + i];
        impinn_heatmap_write(getenv("ERRMAP"), work + G2, G, G, -0.3, 0.3, "V NEW - EXACT", &err);
        { int b, bw[3] = {3, 6, 13}; for (b = 0; b < 3; ++b) { double in = 0, all = 0; int x, y;
          for (y = 0; y < G; ++y) for (x = 0; x < G; ++x) { double e2 = work[G2 + y * G + x] * work[G2 + y * G + x];
            all += e2; if (x < bw[b] || y < bw[b] || x >= G - bw[b] || y >= G - bw[b]) in += e2; }
          printf("band %d cells (%.0f%% of the area): %.0f%% of the squared V error\n", bw[b], 100.0 * (1 - (G - 2.0 * bw[b]) * (G - 2.0 * bw[b]) / (G * G)), 100 * in / all); } }
        for (i = 0; i < (int)G2; ++i) work[G2 + i] = orig[NT - 1][G2 + i] - ex[NT - 1][G2 + i];
        impinn_heatmap_write("orig_err.png", work + G2, G, G, -0.3, 0.3, "V ORIG - EXACT", &err);
        impinn_heatmap_write("exact.png", ex[NT - 1] + G2, G, G, 0, 0, "V EXACT", &err);
    }
    return 0;
}
