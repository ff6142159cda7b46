/* bench_effects: what each effect of a scene costs. Scenes add one effect of the default cloth
   at a time: flat -> + wrinkles -> + GRF -> + sag -> + potential -> + mass loss. For each, the
   SFEM step (40,000 vertices) and the IM-PINN training iteration of the paper configuration,
   with the evaluation counters proving that absent effects are never evaluated.
   usage: bench_effects [--quick] [--help]. Medians; the machine may be shared. */
#define IMPINN_IMPLEMENTATION
#include "impinn.h"
#include "bench_common.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>

#define NSCENES 6

/* Scene k: the flat key defaults plus the first k effects of the default cloth. */
static void make_scene(impinn_scene *s, const impinn_scene *cloth, int k)
{
    impinn_scene_init_flat(s);
    if (k >= 1) {
        s->n_wrinkles = cloth->n_wrinkles;
        memcpy(s->wrinkle, cloth->wrinkle, sizeof s->wrinkle);
    }
    if (k >= 2) {
        s->grf_sigma = cloth->grf_sigma;
        s->grf_length = cloth->grf_length;
        s->grf_modes = cloth->grf_modes;
        s->grf_seed = cloth->grf_seed;
    }
    if (k >= 3) s->sag = cloth->sag;
    if (k >= 4) {
        s->potential_eps = cloth->potential_eps;
        s->potential_p = cloth->potential_p;
        s->potential_q = cloth->potential_q;
    }
    if (k >= 5) {
        s->mass_weight = cloth->mass_weight;
        s->mass_warmup = cloth->mass_warmup;
    }
    impinn_scene_prepare(s, NULL);
}

int main(int argc, char **argv)
{
    static const char *names[NSCENES] = {"flat", "+ wrinkles", "+ GRF", "+ sag", "+ potential",
                                         "+ mass loss"};
    impinn_scene cloth, sc[NSCENES];
    impinn_error err;
    double sfem_init[NSCENES], sfem_step[NSCENES], sfem_cg[NSCENES], it_s[NSCENES];
    double it_cpu[NSCENES], geo_ms[NSCENES], gemm_ms[NSCENES], rest_ms[NSCENES], u[64];
    double grf_per_it[NSCENES], geo_per_it[NSCENES], t[64], rss_sfem, load0 = -1, load1 = -1;
    int quick = 0, i, k, sfem_n = 200, sfem_warm = 20, sfem_steps = 30, warm = 2, iters = 12;
    char date[64];
    time_t now = time(NULL);
    FILE *f;
    for (i = 1; i < argc; ++i) {
        if (!strcmp(argv[i], "--help") || !strcmp(argv[i], "-h")) {
            printf("usage: bench_effects [--quick] [--help]\n"
                   "  Cost of each scene effect, added one at a time to a flat square (flat,\n"
                   "  + wrinkles, + GRF, + sag, + potential, + mass loss, from the default\n"
                   "  cloth): SFEM step on 200 x 200 = 40,000 vertices (median of 30 after 20),\n"
                   "  IM-PINN paper-config iteration (median of 12 after 2), geometry time and\n"
                   "  counted evaluations per iteration, peak RSS.\n"
                   "  --quick  SFEM 15 timed steps, PINN 4 timed iterations (< 1 minute)\n");
            return 0;
        } else if (!strcmp(argv[i], "--quick")) {
            quick = 1, sfem_steps = 15, sfem_warm = 10, iters = 4, warm = 1;
        } else {
            fprintf(stderr, "bench_effects: unknown argument '%s' (see --help)\n", argv[i]);
            return 2;
        }
    }
    (void)quick;
    if (impinn_scene_init_cloth(&cloth, &err) != IMPINN_OK) {
        fprintf(stderr, "bench_effects: %s\n", err.message);
        return 1;
    }
    for (k = 0; k < NSCENES; ++k) make_scene(&sc[k], &cloth, k);
    if ((f = fopen("/proc/loadavg", "r")) != NULL) {
        if (fscanf(f, "%lf", &load0) != 1) load0 = -1;
        fclose(f);
    }
    strftime(date, sizeof date, "%Y-%m-%d %H:%M UTC", gmtime(&now));
    printf("impinn %s bench_effects, %s, load average %.2f at start; real = %s, gemm = %s\n",
           impinn_version(), date, load0, sizeof(impinn_real) == 4 ? "float" : "double",
           impinn_gemm_backend());

    /* SFEM first, so the peak RSS after it is the SFEM run's own. */
    for (k = 0; k < NSCENES; ++k) {
        impinn_sfem s;
        impinn_sfem_config o;
        double t0;
        long it0;
        int q;
        impinn_sfem_config_init(&o);
        o.n = sfem_n;
        t0 = impinn_seconds();
        if (impinn_sfem_create(&s, &sc[k], &o, &err) != IMPINN_OK) {
            fprintf(stderr, "bench_effects: SFEM on '%s': %s\n", names[k], err.message);
            return 1;
        }
        sfem_init[k] = impinn_seconds() - t0;
        if (impinn_sfem_step(&s, sfem_warm, &err) != IMPINN_OK) {
            fprintf(stderr, "bench_effects: SFEM on '%s': %s\n", names[k], err.message);
            return 1;
        }
        it0 = s.total_iters;
        for (q = 0; q < sfem_steps; ++q) {
            if (impinn_sfem_step(&s, 1, &err) != IMPINN_OK) {
                fprintf(stderr, "bench_effects: SFEM on '%s': %s\n", names[k], err.message);
                return 1;
            }
            t[q] = s.last_step_seconds;
        }
        sfem_step[k] = median(t, sfem_steps);
        sfem_cg[k] = (double)(s.total_iters - it0) / (2.0 * sfem_steps);
        impinn_sfem_destroy(&s);
    }
    rss_sfem = peak_rss_mb();

    for (k = 0; k < NSCENES; ++k) {
        impinn_pinn_config c;
        impinn_pinn *p = NULL;
        impinn_pinn_timings tm;
        impinn_counters cnt;
        impinn_scene s = sc[k];
        memset(&cnt, 0, sizeof cnt);
        s.counters = &cnt;
        impinn_pinn_config_init_paper(&c);
        if (impinn_pinn_create(&p, &s, &c, &err) != IMPINN_OK) {
            fprintf(stderr, "bench_effects: PINN on '%s': %s\n", names[k], err.message);
            return 1;
        }
        for (i = 0; i < warm; ++i) impinn_pinn_step(p, NULL, NULL);
        impinn_pinn_reset_timings(p);
        memset(&cnt, 0, sizeof cnt);
        for (i = 0; i < iters; ++i) {
            double t0 = impinn_seconds();
            clock_t c0 = clock();
            if (impinn_pinn_step(p, NULL, &err) != IMPINN_OK) {
                fprintf(stderr, "bench_effects: PINN on '%s': %s\n", names[k], err.message);
                return 1;
            }
            t[i] = impinn_seconds() - t0;
            u[i] = (double)(clock() - c0) / CLOCKS_PER_SEC;
        }
        impinn_pinn_get_timings(p, &tm);
        it_s[k] = median(t, iters);
        it_cpu[k] = median(u, iters);
        geo_ms[k] = 1e3 * tm.geometry / (double)tm.steps;
        gemm_ms[k] = 1e3 * tm.gemm / (double)tm.steps;
        rest_ms[k] = 1e3 * (tm.total - tm.gemm) / (double)tm.steps;
        grf_per_it[k] = (double)cnt.grf / iters;
        geo_per_it[k] = (double)cnt.geometry / iters;
        impinn_pinn_destroy(p);
    }
    if ((f = fopen("/proc/loadavg", "r")) != NULL) {
        if (fscanf(f, "%lf", &load1) != 1) load1 = -1;
        fclose(f);
    }

    printf("\n%-12s %7s %6s %6s | %7s %7s %6s %7s %7s %6s %7s %8s\n", "scene", "SFEM", "step",
           "CG it", "PINN it", "cpu", "GEMM", "other", "d other", "geom", "height", "GRF");
    printf("%-12s %7s %6s %6s | %7s %7s %6s %7s %7s %6s %7s %8s\n", "", "init ms", "ms", "",
           "s", "s", "ms", "ms", "ms", "ms", "pts/it", "modes/it");
    for (k = 0; k < NSCENES; ++k)
        printf("%-12s %7.0f %6.2f %6.1f | %7.4f %7.4f %6.1f %7.1f %+7.1f %6.2f %7.0f %8.0f\n",
               names[k], 1e3 * sfem_init[k], 1e3 * sfem_step[k], sfem_cg[k], it_s[k], it_cpu[k],
               gemm_ms[k], rest_ms[k], k ? rest_ms[k] - rest_ms[k - 1] : 0.0, geo_ms[k],
               geo_per_it[k], grf_per_it[k]);
    for (k = 0; k < NSCENES; ++k) {
        char fx[160];
        printf("%s%s = %s", k ? "; " : "effects: ", names[k],
               impinn_scene_effects_string(&sc[k], fx, sizeof fx));
    }
    printf("\n");
    printf("SFEM: %d x %d = %d vertices, dt 1, defaults (IMEX, intrinsic Delaunay, Jacobi-PCG "
           "1e-10); init: mesh, geometry,\nflips, assembly; step: median of %d steps after %d; "
           "CG it: iterations a solve. The mass loss is a training\nterm (no SFEM effect). "
           "PINN: paper config, median wall s and process CPU s of %d iterations after %d;\n"
           "GEMM, other: mean ms an iteration in GEMMs (the same shapes in every scene) and in "
           "the rest (where effects\ncan cost); d other: change from the row above; geom: "
           "per-point metric and feed rate (part of other);\nheight, GRF: the scene's "
           "counters, evaluations per iteration (0 where the effect is absent).\n",
           sfem_n, sfem_n, sfem_n * sfem_n, sfem_steps, sfem_warm, iters, warm);
    printf("load average %.2f at start, %.2f at end\n", load0, load1);
    printf("peak RSS: %.1f MB after the SFEM runs (40,000 vertices), %.1f MB after the PINN "
           "runs\n",
           rss_sfem, peak_rss_mb());
    return 0;
}
