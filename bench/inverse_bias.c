/* inverse_bias: how far a forward model's own error would move the coefficients of a
   least-squares fit through it, and how strongly each coefficient shows in V at all.
     build/inverse_bias [CKPT ...] [--n N] [--dt DT] [--truth-n N] [--truth-dt DT]
                        [--times T1,T2,...] [--points P] [--seed S]
   The scene is the first checkpoint's (the default cloth without one); every model must have
   been trained at that scene's coefficients. V is compared at P random points (seed S) at each
   time. The truth is the SFEM at --truth-n, --truth-dt (SBDF2); the sensitivities
     S_c = dV / d log c   (c = F0, k, Du, Dv)
   are central differences (log step 0.01) of the SFEM at the fit's level --n, --dt.
   Table 1 (identifiability): 0.01 |S_c| / |V| at each time, the relative change of V that a
   1% change of c makes; a fit can tell c only to within the forward model's error over it.
   Table 2 (bias): for each model, and for the SFEM at the fit's level, with the snapshots up
   to each time: the model's relative error e = |V_model - V_truth| / |V_truth| at the points
   and the coefficients' error of the linearised fit through that model,
     delta = argmin_d | V_model - V_truth - S d |,
   the Gauss-Newton step a fit started at the truth would take. A model whose delta is small
   is accurate enough for the inverse problem, whatever e is: what counts is the part of its
   error that looks like a change of the coefficients. The first row is a check: the SFEM at
   k x 1.01 in place of a model must give k +1% and the others about 0. */
#define IMPINN_IMPLEMENTATION
#include "impinn.h"
#include "bench_common.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define NC 4          /* F0, k, Du, Dv */
#define MAX_TIMES 16
#define LOG_STEP 0.01 /* central differences of log c */

typedef struct layout {
    int nt, np;
    double times[MAX_TIMES];
    double *u, *v; /* [np] */
} layout;

static void usage(void)
{
    printf("usage: inverse_bias [CKPT ...] [--n N] [--dt DT] [--truth-n N] [--truth-dt DT]\n"
           "                    [--times T1,T2,...] [--points P] [--seed S]\n"
           "  CKPT          marching models trained at the scene's coefficients (none: only the\n"
           "                SFEM rows)\n"
           "  --n, --dt     the fit's SFEM level (default 200, 1)\n"
           "  --truth-n, --truth-dt  the truth's SFEM (default 300, 0.25)\n"
           "  --times LIST  snapshot times (default 100,200,300,400,500)\n"
           "  --points P    random points a time (default 1000); --seed S (default 7)\n");
}

/* V of the SFEM at scene coefficients x coef_scale, at every point and time: out[t * np + i]. */
static int sfem_values(const impinn_scene *scene, int c_scaled, double scale, int n, double dt,
                       const layout *L, double *out)
{
    impinn_scene sc = *scene;
    impinn_sfem s;
    impinn_sfem_config cfg;
    impinn_error e;
    int t, i;
    if (c_scaled >= 0 &&
        impinn_scene_set_coef(&sc, c_scaled, impinn_scene_coef(scene, c_scaled) * scale, &e))
        return fprintf(stderr, "inverse_bias: %s\n", e.message), 0;
    impinn_sfem_config_init(&cfg);
    cfg.n = n;
    cfg.dt = dt;
    cfg.scheme = IMPINN_SFEM_SBDF2;
    if (impinn_sfem_create(&s, &sc, &cfg, &e) != IMPINN_OK)
        return fprintf(stderr, "inverse_bias: %s\n", e.message), 0;
    for (t = 0; t < L->nt; ++t) {
        if (impinn_sfem_advance_to(&s, L->times[t], &e) != IMPINN_OK) {
            impinn_sfem_destroy(&s);
            return fprintf(stderr, "inverse_bias: %s\n", e.message), 0;
        }
        for (i = 0; i < L->np; ++i)
            impinn_sfem_state_at(&s, L->u[i], L->v[i], NULL, out + (size_t)t * L->np + i);
    }
    impinn_sfem_destroy(&s);
    return 1;
}

/* Least squares over the first m rows: d = argmin |r - S d| (S: NC columns of stride ld). */
static int lstsq(const double *S, size_t ld, size_t m, const double *r, double d[NC])
{
    double A[NC][NC + 1];
    int a, b, k;
    size_t q;
    for (a = 0; a < NC; ++a)
        for (b = 0; b <= NC; ++b) {
            double s = 0.0;
            for (q = 0; q < m; ++q) s += S[a * ld + q] * (b < NC ? S[b * ld + q] : r[q]);
            A[a][b] = s;
        }
    for (k = 0; k < NC; ++k) { /* Gaussian elimination; A is symmetric positive definite */
        if (!(A[k][k] > 0.0)) return 0;
        for (a = k + 1; a < NC; ++a) {
            const double f = A[a][k] / A[k][k];
            for (b = k; b <= NC; ++b) A[a][b] -= f * A[k][b];
        }
    }
    for (a = NC - 1; a >= 0; --a) {
        double s = A[a][NC];
        for (b = a + 1; b < NC; ++b) s -= A[a][b] * d[b];
        d[a] = s / A[a][a];
    }
    return 1;
}

/* Table 2's lines for one model's values. */
static void bias_rows(const char *name, const double *Vm, const double *Vt, const double *S,
                      const layout *L, double *r)
{
    const size_t ld = (size_t)L->nt * (size_t)L->np;
    int t, c;
    size_t q;
    for (q = 0; q < ld; ++q) r[q] = Vm[q] - Vt[q];
    for (t = 1; t <= L->nt; ++t) {
        const size_t m = (size_t)t * (size_t)L->np;
        double num = 0.0, den = 0.0, d[NC];
        for (q = 0; q < m; ++q) {
            num += r[q] * r[q];
            den += Vt[q] * Vt[q];
        }
        printf("%-28s t <= %-6g %8.4f", name, L->times[t - 1], sqrt(num / den));
        if (lstsq(S, ld, m, r, d))
            for (c = 0; c < NC; ++c) printf(" %+8.2f%%", 100.0 * d[c]);
        else
            printf("  (the sensitivities are degenerate)");
        printf("\n");
    }
}

static int parse_times(const char *s, layout *L)
{
    char *end;
    L->nt = 0;
    while (*s && L->nt < MAX_TIMES) {
        const double t = strtod(s, &end);
        if (end == s || !(t > 0) || (L->nt && t <= L->times[L->nt - 1])) return 0;
        L->times[L->nt++] = t;
        if ((*end && *end != ',') || (*end == ',' && !end[1])) return 0; /* "a,b," too */
        s = *end == ',' ? end + 1 : end;
    }
    return L->nt > 0 && !*s;
}

int main(int argc, char **argv)
{
    static impinn_scene scene;
    layout L = {0, 1000, {100, 200, 300, 400, 500}, NULL, NULL};
    int n = 200, tn = 300, i, c, t, nmodels = 0, seed = 7, ok = 1;
    double dt = 1.0, tdt = 0.25;
    const char *models[64];
    impinn_error e;
    impinn_rng rng;
    double *Vt, *Vm, *S, *Sm, *r, t0 = impinn_seconds();
    size_t ld, q;
    L.nt = 5;
    for (i = 1; i < argc; ++i) {
        const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (!strcmp(a, "--help") || !strcmp(a, "-h")) return usage(), 0;
        if (a[0] != '-') {
            if (nmodels == 64) return fprintf(stderr, "inverse_bias: at most 64 models\n"), 2;
            models[nmodels++] = a;
            continue;
        }
        if (!v) return fprintf(stderr, "inverse_bias: %s needs a value\n", a), 2;
        ++i;
        if (!strcmp(a, "--n")) ok = (n = atoi(v)) >= 4;
        else if (!strcmp(a, "--truth-n")) ok = (tn = atoi(v)) >= 4;
        else if (!strcmp(a, "--dt")) ok = (dt = atof(v)) > 0;
        else if (!strcmp(a, "--truth-dt")) ok = (tdt = atof(v)) > 0;
        else if (!strcmp(a, "--points")) ok = (L.np = atoi(v)) >= NC && L.np <= 1000000;
        else if (!strcmp(a, "--seed")) ok = (seed = atoi(v)) >= 0;
        else if (!strcmp(a, "--times")) ok = parse_times(v, &L);
        else return fprintf(stderr, "inverse_bias: unknown option '%s' (see --help)\n", a), 2;
        if (!ok) return fprintf(stderr, "inverse_bias: bad value '%s' for %s\n", v, a), 2;
    }
    if (nmodels) {
        impinn_pinn *p;
        if (impinn_pinn_load(&p, models[0], &e) != IMPINN_OK)
            return fprintf(stderr, "inverse_bias: %s\n", e.message), 1;
        scene = *impinn_pinn_scene(p);
        impinn_pinn_destroy(p);
    } else if (impinn_scene_init_cloth(&scene, &e) != IMPINN_OK) {
        return fprintf(stderr, "inverse_bias: %s\n", e.message), 1;
    }
    ld = (size_t)L.nt * (size_t)L.np;
    L.u = (double *)malloc((size_t)L.np * sizeof(double));
    L.v = (double *)malloc((size_t)L.np * sizeof(double));
    Vt = (double *)malloc(ld * sizeof(double));
    Vm = (double *)malloc(ld * sizeof(double));
    Sm = (double *)malloc(ld * sizeof(double));
    S = (double *)malloc(NC * ld * sizeof(double));
    r = (double *)malloc(ld * sizeof(double));
    if (!L.u || !L.v || !Vt || !Vm || !Sm || !S || !r)
        return fprintf(stderr, "inverse_bias: out of memory\n"), 1;
    impinn_rng_seed(&rng, (uint64_t)seed);
    for (i = 0; i < L.np; ++i) {
        L.u[i] = impinn_rng_uniform(&rng);
        L.v[i] = impinn_rng_uniform(&rng);
    }
    if (!sfem_values(&scene, -1, 1.0, tn, tdt, &L, Vt)) return 1;
    for (c = 0; c < NC; ++c) {
        if (!sfem_values(&scene, c, exp(LOG_STEP), n, dt, &L, S + c * ld) ||
            !sfem_values(&scene, c, exp(-LOG_STEP), n, dt, &L, Sm))
            return 1;
        for (q = 0; q < ld; ++q) S[c * ld + q] = (S[c * ld + q] - Sm[q]) / (2.0 * LOG_STEP);
    }
    printf("inverse_bias: F0 %g, k %g, Du %g, Dv %g; %d points a time; truth SFEM n = %d, "
           "dt = %g; sensitivities n = %d, dt = %g (SBDF2)\n",
           impinn_scene_coef(&scene, 0), impinn_scene_coef(&scene, 1),
           impinn_scene_coef(&scene, 2), impinn_scene_coef(&scene, 3), L.np, tn, tdt, n, dt);
    printf("\nTable 1: relative change of V per 1%% of each coefficient, 0.01 |S_c| / |V|\n");
    printf("%-8s %9s %9s %9s %9s\n", "t", "F0", "k", "Du", "Dv");
    for (t = 0; t < L.nt; ++t) {
        double vv = 0.0;
        for (i = 0; i < L.np; ++i) vv += Vt[(size_t)t * L.np + i] * Vt[(size_t)t * L.np + i];
        printf("%-8g", L.times[t]);
        for (c = 0; c < NC; ++c) {
            double ss = 0.0;
            for (i = 0; i < L.np; ++i) {
                const double s = S[c * ld + (size_t)t * L.np + i];
                ss += s * s;
            }
            printf(" %9.4f", 0.01 * sqrt(ss / vv));
        }
        printf("\n");
    }
    printf("\nTable 2: the model's V error e at the points, and the coefficients' error of the "
           "linearised fit through it\n%-28s %-11s %8s %9s %9s %9s %9s\n", "model", "snapshots",
           "e", "F0", "k", "Du", "Dv");
    if (!sfem_values(&scene, IMPINN_COEF_K, 1.01, tn, tdt, &L, Vm)) return 1;
    bias_rows("check: truth at k x 1.01", Vm, Vt, S, &L, r);
    if (!sfem_values(&scene, -1, 1.0, n, dt, &L, Vm)) return 1;
    bias_rows("sfem (the fit's level)", Vm, Vt, S, &L, r);
    for (i = 0; i < nmodels; ++i) {
        impinn_pinn *p;
        double uvt[3];
        impinn_prediction o;
        if (impinn_pinn_load(&p, models[i], &e) != IMPINN_OK)
            return fprintf(stderr, "inverse_bias: %s\n", e.message), 1;
        for (c = 0; c < NC; ++c)
            if (impinn_scene_coef(impinn_pinn_scene(p), c) != impinn_scene_coef(&scene, c))
                return fprintf(stderr, "inverse_bias: %s was trained at %s = %g, the first "
                               "model at %g\n", models[i], impinn_coef_name(c),
                               impinn_scene_coef(impinn_pinn_scene(p), c),
                               impinn_scene_coef(&scene, c)), 1;
        for (q = 0; q < ld; ++q) {
            uvt[0] = L.u[q % (size_t)L.np];
            uvt[1] = L.v[q % (size_t)L.np];
            uvt[2] = L.times[q / (size_t)L.np];
            if (impinn_pinn_predict(p, 1, uvt, 0, &o, &e) != IMPINN_OK)
                return fprintf(stderr, "inverse_bias: %s: %s\n", models[i], e.message), 1;
            Vm[q] = o.V;
        }
        impinn_pinn_destroy(p);
        bias_rows(models[i], Vm, Vt, S, &L, r);
    }
    printf("\n(%.1f s)\n", impinn_seconds() - t0);
    free(L.u), free(L.v), free(Vt), free(Vm), free(Sm), free(S), free(r);
    return 0;
}
