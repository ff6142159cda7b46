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

/* The command line into ckpt, out and the SFEM's o; -1 to go on, else the exit status. */
static int parse_options(int argc, char **argv, const char **ckpt, const char **out,
                         impinn_sfem_config *o)
{
    int i;
    for (i = 1; i < argc; ++i) {
        const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (!strcmp(a, "--help") || !strcmp(a, "-h")) {
            printf("usage: compare CKPT [--n N] [--dt DT] [--out DIR]\n"
                   "  CKPT      a checkpoint from build/train (e.g. out/train/model.ckpt)\n"
                   "  --n N     SFEM vertices per side, 8..1000 (default 200: the paper's 40,000)\n"
                   "  --dt DT   SFEM time step, 0.01..10 (default 1)\n"
                   "  --out DIR pictures and compare.md (default out/compare)\n");
            return 0;
        } else if (!strcmp(a, "--n")) o->n = (int)num(a, v, 8, 1000), ++i;
        else if (!strcmp(a, "--dt")) o->dt = num(a, v, 0.01, 10), ++i;
        else if (!strcmp(a, "--out") && v && *v) *out = v, ++i;
        else if (a[0] == '-' || *ckpt) return fprintf(stderr, "compare: bad argument '%s'\n", a), 2;
        else *ckpt = a;
    }
    if (!*ckpt) return fprintf(stderr, "compare: no checkpoint given (see --help)\n"), 2;
    return -1;
}

/* Both solvers to T in snapshots every T/200: mass balances, the early window's L2 sums. */
static int march(impinn_sfem *s, const impinn_metric_grid *g, const impinn_metric_grid *gm,
                 double T, measured *m, impinn_error *err)
{
    int i, k, ok;
    double t0;
    impinn_mass_balance_init(&m->mp), impinn_mass_balance_init(&m->ms);
    m->num2 = m->den2 = 0;
    for (k = 0, ok = 1; k <= 200 && ok; ++k) { /* snapshots every T/200 */
        double t = T * k / 200.0;
        t0 = impinn_seconds();
        ok = impinn_sfem_advance_to(s, t, err) == IMPINN_OK;
        m->solve += impinn_seconds() - t0;
        impinn_sfem_eval_grid(s, gm, Sm, Vs);
        ok = ok && predict(gm, t, 0, 0, Um, Vm, err) &&
             !impinn_mass_balance_add(&m->mp, gm, t, Um, Vm, err) &&
             !impinn_mass_balance_add(&m->ms, gm, t, Sm, Vs, err);
        if (ok && k % 5 == 0 && k > 0 && k < 50) { /* the early window t < T/4 */
            impinn_sfem_eval_grid(s, g, SU, SV);
            ok = predict(g, t, 0, 0, PU, PV, err);
            for (i = 0; i < G * G; ++i) {
                m->num2 += g->w[i] * (PU[i] - SU[i]) * (PU[i] - SU[i]);
                m->den2 += g->w[i] * SU[i] * SU[i];
            }
        }
    }
    return ok;
}

/* Fields at T into PU, PV, SU, SV (timing both), their errors and V's patterns. */
static int at_T(const impinn_sfem *s, const impinn_metric_grid *g, double T, measured *m,
                impinn_error *err)
{
    double t0 = impinn_seconds();
    int ok = predict(g, T, 0, 0, PU, PV, err);
    m->tinf = (impinn_seconds() - t0) / (G * G);
    t0 = impinn_seconds();
    impinn_sfem_eval_grid(s, g, SU, SV);
    m->tint = (impinn_seconds() - t0) / (2.0 * G * G);
    m->eU = impinn_rel_l2(PU, SU, g), m->eV = impinn_rel_l2(PV, SV, g);
    return ok && !impinn_pattern_statistics(PV, g, 0.1, &m->stp, err) &&
           !impinn_pattern_statistics(SV, g, 0.1, &m->sts, err);
}

/* The pictures at T from PU, PV, SU, SV: U and V of both, errors, reaction, phi, flux. */
static int pictures(const char *out, const impinn_metric_grid *g, const impinn_scene *sc,
                    double T, impinn_error *err)
{
    static double Up[G * G], Un[G * G], Vp[G * G], Vn[G * G];
    const double h = 1e-3;
    double lo, hi;
    int i, k, ok = picture(out, "U_sfem", SU, 0, 0, "SFEM U AT T", err) &&
                   picture(out, "V_sfem", SV, 0, 0, "SFEM V AT T", err);
    /* the PINN on the SFEM's colour scale, so that equal colours mean equal values */
    impinn_field_range(SU, G * G, &lo, &hi);
    ok = ok && picture(out, "U_pinn", PU, lo, hi, "PINN U AT T (SFEM SCALE)", err);
    impinn_field_range(SV, G * G, &lo, &hi);
    ok = ok && picture(out, "V_pinn", PV, lo, hi, "PINN V AT T (SFEM SCALE)", err);
    for (k = 0; k < 3 && ok; ++k) { /* |U_p - U_s|, |V_p - V_s|, U V^2 */
        static const char *name[3] = {"error_U", "error_V", "reaction"}, *title[3] = {
            "|U_PINN - U_SFEM| AT T", "|V_PINN - V_SFEM| AT T", "REACTION RATE U V^2 (PINN) AT T"};
        for (i = 0; i < G * G; ++i)
            W[i] = k == 0   ? fabs(PU[i] - SU[i])
                   : k == 1 ? fabs(PV[i] - SV[i])
                            : PU[i] * PV[i] * PV[i];
        ok = picture(out, name[k], W, 0, 0, title[k], err);
    }
    for (i = 0; i < G * G; ++i) W[i] = impinn_potential(sc, g->u[i], g->v[i]);
    ok = ok && picture(out, "potential", W, 0, 0, "POTENTIAL PHI", err);
    /* |grad_M U|^2 = g^ij U_i U_j with U_u, U_v by central differences */
    ok = ok && predict(g, T, h, 0, Up, NULL, err) && predict(g, T, -h, 0, Un, NULL, err) &&
         predict(g, T, 0, h, Vp, NULL, err) && predict(g, T, 0, -h, Vn, NULL, err);
    for (i = 0; i < G * G && ok; ++i) {
        impinn_geom ge;
        double du = (Up[i] - Un[i]) / (2 * h), dv = (Vp[i] - Vn[i]) / (2 * h);
        impinn_geometry(sc, g->u[i], g->v[i], &ge);
        W[i] = sqrt(fmax(0.0, ge.gi11 * du * du + 2 * ge.gi12 * du * dv + ge.gi22 * dv * dv));
    }
    return ok && picture(out, "flux_U", W, 0, 0, "FLUX |GRAD_M U| (PINN) AT T", err);
}

int main(int argc, char **argv)
{
    const char *ckpt = NULL, *out = "out/compare";
    impinn_sfem_config o;
    impinn_sfem s;
    impinn_metric_grid g, gm;
    impinn_window_info w;
    impinn_error err;
    measured m;
    const impinn_scene *sc;
    double T, t0, per_it;
    char path[1100];
    int rc;
    impinn_sfem_config_init(&o);
    if ((rc = parse_options(argc, argv, &ckpt, &out, &o)) >= 0) return rc;
    if (impinn_pinn_load(&p, ckpt, &err) != IMPINN_OK) return ex_fail("compare", &err);
    sc = impinn_pinn_scene(p);
    T = sc->T;
    /* a marching model: compare at the end of its trained windows */
    if (impinn_pinn_window(p, &w, NULL) == IMPINN_OK) T = w.horizon;
    if (!ex_make_dirs("compare", out)) return 1;
    if (impinn_metric_grid_create(&g, sc, G, &err) || impinn_metric_grid_create(&gm, sc, GM, &err))
        return ex_fail("compare", &err);
    t0 = impinn_seconds();
    if (impinn_sfem_create(&s, sc, &o, &err) != IMPINN_OK) return ex_fail("compare", &err);
    m.solve = impinn_seconds() - t0;
    printf("compare: %s (%lld iterations), SFEM n %d (%d vertices), dt %g, T %g\n", ckpt,
           (long long)impinn_pinn_iteration(p), o.n, s.nv, o.dt, T);
    if (!march(&s, &g, &gm, T, &m, &err)) return ex_fail("compare", &err);
    if (!at_T(&s, &g, T, &m, &err) || !pictures(out, &g, sc, T, &err))
        return ex_fail("compare", &err);
    m.it = (double)impinn_pinn_iteration(p);
    per_it = step_seconds(p); /* last: training steps change the loaded model */
    fill_table(&m, &s, impinn_pinn_get_config(p), ckpt, per_it);
    snprintf(path, sizeof path, "%s/compare.md", out);
    if (!write_table(path)) return fprintf(stderr, "compare: cannot write %s\n", path), 1;
    printf("wrote %s/compare.md and U_pinn, V_pinn, U_sfem, V_sfem, error_U, error_V, flux_U, "
           "reaction, potential .png\n", out);
    impinn_sfem_destroy(&s), impinn_metric_grid_destroy(&g), impinn_metric_grid_destroy(&gm);
    impinn_pinn_destroy(p);
    return 0;
}
