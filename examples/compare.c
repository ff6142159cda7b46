/* compare: a trained IM-PINN checkpoint against the SFEM on the checkpoint's own scene, as the
   paper's Tables 3 and 4 (our PINN, our SFEM, the paper's numbers), plus the paper's analysis
   pictures at t = T: U, V (PINN and SFEM), |U_pinn - U_sfem|, |V_pinn - V_sfem|, the flux
   magnitude |grad_M U| = sqrt(g^ij U_i U_j) (central differences of the PINN, h = 1e-3), the
   reaction rate U V^2 and the potential phi.
     build/compare CKPT [--n N] [--dt DT] [--out DIR]
   Initial L2: space-time relative L2 of U over t = k T/40 < T/4 (t < 500 at T = 2000). Mass: both
   solvers through impinn_mass_balance on one 64^2 grid, snapshots every T/200. */
#define IMPINN_IMPLEMENTATION
#include "impinn.h"
#include "common.h"
#include "compare_parts.h" /* the table, and the training time train logged */

#include <sys/stat.h>

#define G 128 /* pictures and errors */
#define GM 64 /* mass balance */

static impinn_pinn *p;
static double PU[G * G], PV[G * G], SU[G * G], SV[G * G], W[G * G], su[G * G], sv[G * G];
static double Um[GM * GM], Vm[GM * GM], Sm[GM * GM], Vs[GM * GM]; /* PINN, SFEM */

/* The PINN on the grid shifted by (du, dv): a grid's points filled by hand. */
static int predict(const impinn_metric_grid *g, double t, double du, double dv, double *U,
                   double *V, impinn_error *err)
{
    impinn_metric_grid shifted = *g;
    int i;
    for (i = 0; i < g->n * g->n; ++i) su[i] = g->u[i] + du, sv[i] = g->v[i] + dv;
    shifted.u = su, shifted.v = sv;
    return impinn_pinn_eval_grid(p, &shifted, t, U, V, err) == IMPINN_OK;
}

/* A heat map; lo == hi: the field's own range. */
static int picture(const char *dir, const char *name, const double *f, double lo, double hi,
                   const char *title, impinn_error *err)
{
    char path[1100];
    snprintf(path, sizeof path, "%s/%s.png", dir, name);
    return impinn_heatmap_write(path, f, G, G, lo, hi, title, err) == IMPINN_OK;
}

static double num(const char *flag, const char *v, double lo, double hi)
{
    double x = 0;
    if (!ex_number("compare", flag, v, lo, hi, &x)) exit(2);
    return x;
}

int main(int argc, char **argv)
{
    const char *ckpt = NULL, *out = "out/compare";
    impinn_sfem_config o;
    impinn_sfem s;
    impinn_metric_grid g, gm;
    impinn_mass_balance mp, ms;
    impinn_pattern_stats stp, sts;
    impinn_error err;
    impinn_losses L;
    const impinn_scene *sc;
    double T, num2 = 0, den2 = 0, solve = 0, t0, tinf, tint, logged, per_it;
    double mb_sfem, sfem_bytes, eU, eV, it, steps[5], lo, hi;
    const impinn_pinn_config *c;
    char path[1100];
    int i, k, ok;
    struct stat st;
    impinn_sfem_config_init(&o);
    for (i = 1; i < argc; ++i) {
        const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (!strcmp(a, "--help") || !strcmp(a, "-h")) {
            printf("usage: compare CKPT [--n N] [--dt DT] [--out DIR]\n"
                   "  CKPT      a checkpoint from build/train (e.g. out/train/model.ckpt)\n"
                   "  --n N     SFEM vertices per side, 8..1000 (default 200: the paper's 40,000)\n"
                   "  --dt DT   SFEM time step, 0.01..10 (default 1)\n"
                   "  --out DIR pictures and compare.md (default out/compare)\n");
            return 0;
        } else if (!strcmp(a, "--n")) o.n = (int)num(a, v, 8, 1000), ++i;
        else if (!strcmp(a, "--dt")) o.dt = num(a, v, 0.01, 10), ++i;
        else if (!strcmp(a, "--out") && v && *v) out = v, ++i;
        else if (a[0] == '-' || ckpt) return fprintf(stderr, "compare: bad argument '%s'\n", a), 2;
        else ckpt = a;
    }
    if (!ckpt) return fprintf(stderr, "compare: no checkpoint given (see --help)\n"), 2;
    if (impinn_pinn_load(&p, ckpt, &err) != IMPINN_OK) return ex_fail("compare", &err);
    sc = impinn_pinn_scene(p), c = impinn_pinn_get_config(p);
    T = sc->T;
    {   /* a marching model: compare at the end of its trained windows */
        impinn_window_info w;
        if (impinn_pinn_window(p, &w, NULL) == IMPINN_OK) T = w.horizon;
    }
    if (!ex_make_dirs("compare", out)) return 1;
    if (impinn_metric_grid_create(&g, sc, G, &err) || impinn_metric_grid_create(&gm, sc, GM, &err))
        return ex_fail("compare", &err);
    t0 = impinn_seconds();
    if (impinn_sfem_create(&s, sc, &o, &err) != IMPINN_OK) return ex_fail("compare", &err);
    solve = impinn_seconds() - t0;
    impinn_mass_balance_init(&mp), impinn_mass_balance_init(&ms);
    printf("compare: %s (%lld iterations), SFEM n %d (%d vertices), dt %g, T %g\n", ckpt,
           (long long)impinn_pinn_iteration(p), o.n, s.nv, o.dt, T);
    for (k = 0, ok = 1; k <= 200 && ok; ++k) { /* snapshots every T/200 */
        double t = T * k / 200.0;
        t0 = impinn_seconds();
        ok = impinn_sfem_advance_to(&s, t, &err) == IMPINN_OK;
        solve += impinn_seconds() - t0;
        impinn_sfem_eval_grid(&s, &gm, Sm, Vs);
        ok = ok && predict(&gm, t, 0, 0, Um, Vm, &err) &&
             !impinn_mass_balance_add(&mp, &gm, t, Um, Vm, &err) &&
             !impinn_mass_balance_add(&ms, &gm, t, Sm, Vs, &err);
        if (ok && k % 5 == 0 && k > 0 && k < 50) { /* the early window t < T/4 */
            impinn_sfem_eval_grid(&s, &g, SU, SV);
            ok = predict(&g, t, 0, 0, PU, PV, &err);
            for (i = 0; i < G * G; ++i)
                num2 += g.w[i] * (PU[i] - SU[i]) * (PU[i] - SU[i]), den2 += g.w[i] * SU[i] * SU[i];
        }
    }
    if (!ok) return ex_fail("compare", &err);
    /* Fields at T, errors and pictures. */
    t0 = impinn_seconds();
    ok = predict(&g, T, 0, 0, PU, PV, &err);
    tinf = (impinn_seconds() - t0) / (G * G);
    t0 = impinn_seconds();
    impinn_sfem_eval_grid(&s, &g, SU, SV);
    tint = (impinn_seconds() - t0) / (2.0 * G * G);
    eU = impinn_rel_l2(PU, SU, &g), eV = impinn_rel_l2(PV, SV, &g);
    ok = ok && !impinn_pattern_statistics(PV, &g, 0.1, &stp, &err) &&
         !impinn_pattern_statistics(SV, &g, 0.1, &sts, &err) &&
         picture(out, "U_sfem", SU, 0, 0, "SFEM U AT T", &err) &&
         picture(out, "V_sfem", SV, 0, 0, "SFEM V AT T", &err);
    /* the PINN on the SFEM's colour scale, so that equal colours mean equal values */
    impinn_field_range(SU, G * G, &lo, &hi);
    ok = ok && picture(out, "U_pinn", PU, lo, hi, "PINN U AT T (SFEM SCALE)", &err);
    impinn_field_range(SV, G * G, &lo, &hi);
    ok = ok && picture(out, "V_pinn", PV, lo, hi, "PINN V AT T (SFEM SCALE)", &err);
    for (k = 0; k < 3 && ok; ++k) { /* |U_p - U_s|, |V_p - V_s|, U V^2 */
        static const char *name[3] = {"error_U", "error_V", "reaction"}, *title[3] = {
            "|U_PINN - U_SFEM| AT T", "|V_PINN - V_SFEM| AT T", "REACTION RATE U V^2 (PINN) AT T"};
        for (i = 0; i < G * G; ++i)
            W[i] = k == 0   ? fabs(PU[i] - SU[i])
                   : k == 1 ? fabs(PV[i] - SV[i])
                            : PU[i] * PV[i] * PV[i];
        ok = picture(out, name[k], W, 0, 0, title[k], &err);
    }
    for (i = 0; i < G * G; ++i) W[i] = impinn_potential(sc, g.u[i], g.v[i]);
    ok = ok && picture(out, "potential", W, 0, 0, "POTENTIAL PHI", &err);
    {   /* |grad_M U|^2 = g^ij U_i U_j with U_u, U_v by central differences */
        static double Up[G * G], Un[G * G], Vp[G * G], Vn[G * G];
        const double h = 1e-3;
        ok = ok && predict(&g, T, h, 0, Up, NULL, &err) && predict(&g, T, -h, 0, Un, NULL, &err) &&
             predict(&g, T, 0, h, Vp, NULL, &err) && predict(&g, T, 0, -h, Vn, NULL, &err);
        for (i = 0; i < G * G && ok; ++i) {
            impinn_geom ge;
            double du = (Up[i] - Un[i]) / (2 * h), dv = (Vp[i] - Vn[i]) / (2 * h);
            impinn_geometry(sc, g.u[i], g.v[i], &ge);
            W[i] = sqrt(fmax(0.0, ge.gi11 * du * du + 2 * ge.gi12 * du * dv + ge.gi22 * dv * dv));
        }
        ok = ok && picture(out, "flux_U", W, 0, 0, "FLUX |GRAD_M U| (PINN) AT T", &err);
    }
    if (!ok) return ex_fail("compare", &err);
    mb_sfem = impinn_sfem_mass_balance(&s).residual_rel;
    sfem_bytes = 8.0 * s.nv * 7 + 4.0 * (s.nv + 1) + 12.0 * s.nnz + 12.0 * s.ntri;
    logged = logged_seconds(ckpt);
    it = (double)impinn_pinn_iteration(p);
    for (i = 0; i < 5; ++i) { /* last: training steps change the loaded model; median of 5 */
        t0 = impinn_seconds();
        impinn_pinn_step(p, &L, NULL);
        steps[i] = impinn_seconds() - t0;
        for (k = i; k > 0 && steps[k - 1] > steps[k]; --k)
            t0 = steps[k], steps[k] = steps[k - 1], steps[k - 1] = t0;
    }
    per_it = steps[2];
    stat(ckpt, &st);
    put(0, 0, "%.3g", sqrt(num2 / den2)), put(0, 1, "(reference)");
    put(1, 0, "%.3g / %.3g", eU, eV), put(1, 1, "(reference)");
    put(2, 0, "%+.3g", mp.residual_rel), put(2, 1, "%+.3g", ms.residual_rel);
    put(3, 0, "%+.3g (%+.1f%%)", mp.drift, 100 * mp.drift / mp.mass0);
    put(3, 1, "%+.3g (%+.1f%%)", ms.drift, 100 * ms.drift / ms.mass0);
    put(4, 0, "%.3f, %.2f, %.3f", stp.mean, stp.area_fraction, stp.wavelength);
    put(4, 1, "%.3f, %.2f, %.3f", sts.mean, sts.area_fraction, sts.wavelength);
    if (logged >= 0) put(5, 0, "%.1f s (loss.csv)", logged);
    else put(5, 0, "~%.0f s (%.0f it x %.3f s)", per_it * it, it, per_it);
    put(5, 1, "%.2f s (%ld steps)", solve, s.steps);
    put(6, 0, "%.3f s", per_it), put(6, 1, "%.2f ms", 1e3 * s.total_step_seconds / s.steps);
    put(7, 0, "%zu", impinn_pinn_param_count(c));
    put(7, 1, "%d vertices (%d unknowns)", s.nv, 2 * s.nv);
    put(8, 0, "%.2f MB (float; file %.2f MB)", 4e-6 * (double)impinn_pinn_param_count(c),
        (double)st.st_size * 1e-6);
    put(8, 1, "%.2f MB (K, mass, mesh, fields)", sfem_bytes * 1e-6);
    put(9, 0, "%.3g us", 1e6 * tinf);
    put(9, 1, "%.3g us interpolation (after a solve)", 1e6 * tint);
    put(10, 0, "-"), put(10, 1, "%+.1e", mb_sfem);
    put(11, 0, "%d", c->n_pde), put(11, 1, "-");
    snprintf(path, sizeof path, "%s/compare.md", out);
    if (!write_table(path)) return fprintf(stderr, "compare: cannot write %s\n", path), 1;
    printf("wrote %s/compare.md and U_pinn, V_pinn, U_sfem, V_sfem, error_U, error_V, flux_U, "
           "reaction, potential .png\n", out);
    impinn_sfem_destroy(&s), impinn_metric_grid_destroy(&g), impinn_metric_grid_destroy(&gm);
    impinn_pinn_destroy(p);
    return 0;
}
