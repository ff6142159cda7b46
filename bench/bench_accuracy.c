/* bench_accuracy: what accuracy costs in time. SFEM at several n and dt and the IM-PINN at several
   budgets (plain, causal, time-marching) against a fine SFEM truth on the default cloth, at
   t = 100, 250, 500, 1000, 2000: manifold-weighted relative L2 of U and V, the mass-balance
   residual and drift (impinn_mass_balance on one grid for every solver), pattern statistics of V
   and wall seconds. Writes accuracy.csv, accuracy.md, accuracy_{U,V}.svg (error against seconds)
   and error_vs_t_{U,V}.svg into DIR and prints the tables.
     build/bench_accuracy [--quick] [--out DIR]   (full ~30 min on 2 shared cores; --quick < 1 min)
   Seconds: SFEM = mesh build + steps to t; PINN = training (plain: the whole budget; marching:
   the windows up to t, with their initial-condition tables). Evaluation time is not counted. */
#define IMPINN_IMPLEMENTATION
#include "impinn.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>

#define NT 5
#define MAXROWS 40
static const double TS[NT] = {100, 250, 500, 1000, 2000};

typedef struct row {
    char solver[8], config[72];
    int final; /* the largest budget of a PINN run (error_vs_t.svg) */
    double sec[NT], eU[NT], eV[NT], res[NT], drift[NT];
    impinn_pattern_stats st[NT];
} row;

typedef struct bench {
    impinn_scene sc;
    impinn_metric_grid g, gm; /* errors and statistics; mass balance */
    double snap, *U, *V, *Um, *Vm, *tU[NT], *tV[NT];
    row rows[MAXROWS];
    int nrows, truth_n;
    double truth_dt;
    long steps[MAXROWS], rejected[MAXROWS]; /* SFEM rows */
    double dtmin[MAXROWS], dtmax[MAXROWS];
    int scheme[MAXROWS], first_scheme_row; /* --sfem: rows before it are the truth's */
} bench;

/* A solver fills U, V on grid gr at time t (calls come in increasing t) and its seconds to t. */
typedef int (*fields_fn)(bench *b, void *state, const impinn_metric_grid *gr, double t, double *U,
                         double *V, double *sec);

typedef struct sfem_run { impinn_sfem s; double sec; } sfem_run;
typedef struct pinn_run {
    impinn_pinn *p;
    int nwin;                            /* 1: one network; NT: time-marching windows */
    impinn_real *snap[NT];               /* marching: the weights after window k */
    double sec[NT];                      /* training seconds up to window k */
} pinn_run;
typedef struct ic_table { int n; double *U, *V; } ic_table;

static int fail(const char *what) { fprintf(stderr, "bench_accuracy: %s\n", what); return 0; }

static int sfem_fields(bench *b, void *state, const impinn_metric_grid *gr, double t, double *U,
                       double *V, double *sec)
{
    sfem_run *r = (sfem_run *)state;
    impinn_error err;
    double t0 = impinn_seconds();
    (void)b;
    if (t > r->s.t && impinn_sfem_advance_to(&r->s, t, &err) != IMPINN_OK) return fail(err.message);
    r->sec += impinn_seconds() - t0;
    impinn_sfem_eval_grid(&r->s, gr, U, V);
    *sec = r->sec;
    return 1;
}

static int pinn_predict_grid(impinn_pinn *p, const impinn_metric_grid *gr, double t,
                             double *U, double *V)
{
    impinn_error err;
    if (impinn_pinn_eval_grid(p, gr, t, U, V, &err) != IMPINN_OK) return fail(err.message);
    return 1;
}

static int pinn_fields(bench *b, void *state, const impinn_metric_grid *gr, double t, double *U,
                       double *V, double *sec)
{
    pinn_run *r = (pinn_run *)state;
    int k = 0;
    size_t n;
    (void)b;
    impinn_real *w = impinn_pinn_params(r->p, &n);
    while (r->nwin > 1 && k < r->nwin - 1 && t > TS[k] + 1e-9) ++k; /* window k holds t */
    if (r->nwin > 1) memcpy(w, r->snap[k], n * sizeof *w);
    *sec = r->sec[k];
    return pinn_predict_grid(r->p, gr, t, U, V);
}

/* The do-nothing baseline: the initial condition held for all t. */
static int ic_fields(bench *b, void *state, const impinn_metric_grid *gr, double t, double *U,
                     double *V, double *sec)
{
    size_t i, np = (size_t)gr->n * gr->n;
    (void)state, (void)t;
    for (i = 0; i < np; ++i) impinn_initial_condition(&b->sc, gr->u[i], gr->v[i], U + i, V + i);
    *sec = 0.0;
    return 1;
}

/* Run a solver over [0, T] with snapshots every b->snap (and at TS) into a new row. */
static int evaluate_to(bench *b, const char *solver, const char *config, fields_fn fn,
                       void *state, int truth, double tmax);
static int evaluate(bench *b, const char *solver, const char *config, fields_fn fn, void *state,
                    int truth)
{
    return evaluate_to(b, solver, config, fn, state, truth, TS[NT - 1]);
}

/* The same up to tmax (a marching model's horizon): later columns are NaN ("-" in the table). */
static int evaluate_to(bench *b, const char *solver, const char *config, fields_fn fn,
                       void *state, int truth, double tmax)
{
    row *r = &b->rows[b->nrows++];
    impinn_mass_balance mb;
    impinn_error err;
    double t = 0.0, sec;
    int k = 0, q = 0;
    memset(r, 0, sizeof *r);
    snprintf(r->solver, sizeof r->solver, "%s", solver);
    snprintf(r->config, sizeof r->config, "%s", config);
    impinn_mass_balance_init(&mb);
    for (;;) {
        if (!fn(b, state, &b->gm, t, b->Um, b->Vm, &sec)) return 0;
        if (impinn_mass_balance_add(&mb, &b->gm, t, b->Um, b->Vm, &err)) return fail(err.message);
        if (k < NT && fabs(t - TS[k]) < 1e-9) {
            if (!fn(b, state, &b->g, t, b->U, b->V, &sec)) return 0;
            if (truth) memcpy(b->tU[k], b->U, sizeof(double) * b->g.n * b->g.n),
                       memcpy(b->tV[k], b->V, sizeof(double) * b->g.n * b->g.n);
            r->eU[k] = impinn_rel_l2(b->U, b->tU[k], &b->g);
            r->eV[k] = impinn_rel_l2(b->V, b->tV[k], &b->g);
            r->res[k] = mb.residual_rel, r->drift[k] = mb.drift / mb.mass0, r->sec[k] = sec;
            if (impinn_pattern_statistics(b->V, &b->g, 0.1, &r->st[k], &err))
                return fail(err.message);
            ++k;
        }
        if (k == NT) break;
        t = fmin(++q * b->snap, TS[k]);
        if (t == TS[k]) q = (int)floor(t / b->snap + 1e-9);
        if (t > tmax + 1e-9) {
            for (; k < NT; ++k)
                r->eU[k] = r->eV[k] = r->res[k] = r->drift[k] = r->sec[k] = NAN;
            break;
        }
    }
    for (q = NT - 1; q > 0 && isnan(r->sec[q]); --q) {} /* the last time reached */
    printf("%-6s %-26s %9.1f s |", solver, config, r->sec[q]);
    for (k = 0; k < NT; ++k) printf(" %.1e/%.1e", r->eU[k], r->eV[k]);
    printf(" | res %+.1e drift %+.3f | V %.3f %.3f %.2f lam %.3f\n", r->res[q], r->drift[q],
           r->st[q].mean, r->st[q].std, r->st[q].area_fraction, r->st[q].wavelength);
    fflush(stdout);
    return 1;
}

/* An SFEM row: scheme, fixed dt or (tol > 0) adaptive from dt, evaluated to tmax. */
static int run_sfem_to(bench *b, int n, double dt, int scheme, double tol, int truth, double tmax)
{
    sfem_run r;
    impinn_sfem_config o;
    impinn_error err;
    char cfg[72];
    double t0 = impinn_seconds();
    int ok;
    impinn_sfem_config_init(&o);
    o.n = n, o.dt = dt, o.scheme = (impinn_sfem_scheme)scheme, o.tol = tol, o.threads = 1;
    if (impinn_sfem_create(&r.s, &b->sc, &o, &err) != IMPINN_OK) return fail(err.message);
    r.sec = impinn_seconds() - t0;
    if (tol > 0)
        snprintf(cfg, sizeof cfg, "%s n=%d tol=%g", impinn_sfem_scheme_name(scheme), n, tol);
    else if (scheme)
        snprintf(cfg, sizeof cfg, "%s n=%d dt=%g%s", impinn_sfem_scheme_name(scheme), n, dt,
                 truth ? " (truth)" : "");
    else snprintf(cfg, sizeof cfg, "n=%d dt=%g%s", n, dt, truth ? " (truth)" : "");
    if (truth) b->truth_n = n, b->truth_dt = dt;
    ok = evaluate_to(b, "SFEM", cfg, sfem_fields, &r, truth, tmax);
    if (ok) {
        b->steps[b->nrows - 1] = r.s.steps, b->rejected[b->nrows - 1] = r.s.rejected;
        b->dtmin[b->nrows - 1] = r.s.dt_min_used, b->dtmax[b->nrows - 1] = r.s.dt_max_used;
        b->scheme[b->nrows - 1] = scheme;
    }
    impinn_sfem_destroy(&r.s);
    return ok;
}

static int run_sfem(bench *b, int n, double dt, int truth)
{
    return run_sfem_to(b, n, dt, IMPINN_SFEM_IMEX, 0.0, truth, TS[NT - 1]);
}

/* --sfem: every scheme at n = 200 over dt (and adaptive over tol) to t = 500 against a
   second-order truth, checked by halving its dt and its mesh spacing. */
static int sfem_table(bench *b, int quick)
{
    static const double imex[] = {0.125, 0.25, 0.5, 1}, lin[] = {0.25, 0.5, 1},
                        sbdf[] = {0.5, 1, 1.5, 2, 2.5, 3}, cn[] = {1, 2, 3, 4, 5},
                        tsb[] = {3e-4, 6e-4, 1.2e-3}, tcn[] = {2e-3, 4e-3, 8e-3};
    const double tmax = TS[2];
    const int n = quick ? 100 : 200;
    int i, ok;
    ok = quick ? run_sfem_to(b, 200, 0.25, IMPINN_SFEM_SBDF2, 0, 1, tmax)
               : run_sfem_to(b, 400, 0.125, IMPINN_SFEM_SBDF2, 0, 1, tmax) &&
                     run_sfem_to(b, 400, 0.0625, IMPINN_SFEM_SBDF2, 0, 0, tmax);
    b->first_scheme_row = b->nrows;
    for (i = 0; ok && i < 4; ++i) ok = run_sfem_to(b, n, imex[i], IMPINN_SFEM_IMEX, 0, 0, tmax);
    for (i = 0; ok && i < 3; ++i) ok = run_sfem_to(b, n, lin[i], IMPINN_SFEM_LINEARIZED, 0, 0, tmax);
    for (i = 0; ok && i < 6; ++i) ok = run_sfem_to(b, n, sbdf[i], IMPINN_SFEM_SBDF2, 0, 0, tmax);
    for (i = 0; ok && i < 5; ++i) ok = run_sfem_to(b, n, cn[i], IMPINN_SFEM_CNAB2, 0, 0, tmax);
    for (i = 0; ok && i < 3; ++i) ok = run_sfem_to(b, n, 1, IMPINN_SFEM_SBDF2, tsb[i], 0, tmax);
    for (i = 0; ok && i < 3; ++i) ok = run_sfem_to(b, n, 1, IMPINN_SFEM_CNAB2, tcn[i], 0, tmax);
    return ok;
}

/* sfem.md: the rows with steps, and per scheme the lower envelope of U error at t = 500
   against seconds, and the fewest steps that reach U <= 0.005 at t = 500. */
static int write_sfem(const bench *b, const char *dir, const char *mach, double total)
{
    char path[1100], date[64];
    time_t now = time(NULL);
    FILE *f;
    int i, k, sc;
    strftime(date, sizeof date, "%Y-%m-%d %H:%M UTC", gmtime(&now));
    snprintf(path, sizeof path, "%s/sfem.md", dir);
    if (!(f = fopen(path, "w"))) return fail("cannot write sfem.md");
    fprintf(f, "Measured %s on %s (one thread); %.0f s in all. Truth: SFEM %s. Relative L2 on "
               "the %d^2 metric grid.\n\n| configuration | steps (rejected) | dt min / max | s to t=500 |",
            date, mach, total, b->rows[0].config, b->g.n);
    for (k = 0; k < 3; ++k) fprintf(f, " U / V at t=%g |", TS[k]);
    fprintf(f, "\n| --- | ---: | --- | ---: | --- | --- | --- |\n");
    for (i = 0; i < b->nrows; ++i) {
        const row *r = &b->rows[i];
        fprintf(f, "| %s | %ld (%ld) | %.3g / %.3g | %.2f |", r->config, b->steps[i],
                b->rejected[i], b->dtmin[i], b->dtmax[i], r->sec[2]);
        for (k = 0; k < 3; ++k) fprintf(f, " %.2g / %.2g |", r->eU[k], r->eV[k]);
        fprintf(f, "\n");
    }
    fprintf(f, "\nWithout --quick the second row is the truth's own time error (dt halved).\n\nLower envelope "
               "per scheme (rows no cheaper row beats), U at t=500: seconds -> error\n\n");
    for (sc = 0; sc < 4; ++sc) {
        double best = HUGE_VAL;
        fprintf(f, "- %s:", impinn_sfem_scheme_name(sc));
        for (;;) { /* the cheapest row not yet listed that improves on the best so far */
            int pick = -1;
            for (i = b->first_scheme_row; i < b->nrows; ++i) {
                const row *r = &b->rows[i];
                if (b->scheme[i] != sc || !(r->eU[2] < best)) continue;
                if (pick < 0 || r->sec[2] < b->rows[pick].sec[2]) pick = i;
            }
            if (pick < 0) break;
            best = b->rows[pick].eU[2];
            fprintf(f, " %.2f s -> %.2g (%s);", b->rows[pick].sec[2], best, b->rows[pick].config);
        }
        fprintf(f, "\n");
    }
    {
        int fixed = -1, adapt = -1;
        for (i = b->first_scheme_row; i < b->nrows; ++i) {
            int *which = strstr(b->rows[i].config, "tol=") ? &adapt : &fixed;
            if (b->rows[i].eU[2] <= 0.005 && (*which < 0 || b->steps[i] < b->steps[*which]))
                *which = i;
        }
        fprintf(f, "\nFewest steps to U <= 0.005 at t=500: fixed dt %s (%ld steps), adaptive %s "
                   "(%ld steps, %ld rejected).\n", fixed >= 0 ? b->rows[fixed].config : "none",
                fixed >= 0 ? b->steps[fixed] : 0L, adapt >= 0 ? b->rows[adapt].config : "none",
                adapt >= 0 ? b->steps[adapt] : 0L, adapt >= 0 ? b->rejected[adapt] : 0L);
    }
    if (fclose(f)) return fail("cannot write sfem.md");
    printf("wrote %s\n", path);
    return 1;
}

/* Bilinear interpolation of the previous window's end state on its cell-centre table. */
static void ic_lookup(void *user, double u, double v, double *U, double *V)
{
    const ic_table *tb = (const ic_table *)user;
    const int n = tb->n;
    double x = fmin(fmax(u * n - 0.5, 0.0), n - 1.0), y = fmin(fmax(v * n - 0.5, 0.0), n - 1.0);
    int i = (int)fmin(x, n - 2.0), j = (int)fmin(y, n - 2.0);
    double fx = x - i, fy = y - j, w[4];
    size_t a = (size_t)j * n + i;
    w[0] = (1 - fx) * (1 - fy), w[1] = fx * (1 - fy), w[2] = (1 - fx) * fy, w[3] = fx * fy;
    *U = w[0] * tb->U[a] + w[1] * tb->U[a + 1] + w[2] * tb->U[a + n] + w[3] * tb->U[a + n + 1];
    *V = w[0] * tb->V[a] + w[1] * tb->V[a + 1] + w[2] * tb->V[a + n] + w[3] * tb->V[a + n + 1];
}

/* Plain or causal PINN evaluated after each budget (one run: a prefix of Adam is the shorter
   run), or time-marching with windows [TS[k-1], TS[k]] and `iters` iterations each. */
static int run_pinn(bench *b, int batch, double sigma, double causal, const int *budgets, int nb,
                    int march)
{
    impinn_pinn_config cfg;
    pinn_run r;
    ic_table tb;
    impinn_error err;
    size_t n;
    char name[40], var[24];
    int k, ok = 1;
    impinn_pinn_config_init_paper(&cfg);
    cfg.n_pde = batch, cfg.n_bc = cfg.n_ic = batch / 4, cfg.causal_eps = causal;
    cfg.fourier_sigma = sigma;
    snprintf(var, sizeof var, "%s", causal > 0 ? " causal" : "");
    if (sigma != 10) snprintf(var + strlen(var), sizeof var - strlen(var), " sigma=%g", sigma);
    if (march) cfg.t_end = TS[0];
    memset(&r, 0, sizeof r);
    tb.n = b->g.n, tb.U = b->U, tb.V = b->V;
    if (impinn_pinn_create(&r.p, &b->sc, &cfg, &err) != IMPINN_OK) return fail(err.message);
    impinn_pinn_params(r.p, &n);
    for (k = 0; ok && k < (march ? NT : nb); ++k) {
        double t0 = impinn_seconds();
        if (march && k > 0) /* the previous window's end state is this window's start */
            ok = pinn_predict_grid(r.p, &b->g, TS[k - 1], b->U, b->V) &&
                 impinn_pinn_set_window(r.p, TS[k - 1], TS[k], ic_lookup, &tb, &err) == IMPINN_OK;
        if (ok && impinn_pinn_train(r.p, march ? (k + 1) * budgets[0] : budgets[k], NULL, NULL,
                                    &err) != IMPINN_OK) ok = fail(err.message);
        r.sec[march ? k : 0] = (k > 0 ? r.sec[march ? k - 1 : 0] : 0.0) + impinn_seconds() - t0;
        if (march) {
            r.snap[k] = (impinn_real *)malloc(n * sizeof(impinn_real));
            if (!r.snap[k]) ok = fail("out of memory");
            else memcpy(r.snap[k], impinn_pinn_params(r.p, &n), n * sizeof(impinn_real));
        } else if (ok) {
            r.nwin = 1;
            snprintf(name, sizeof name, "b=%d it=%d%s", batch, budgets[k], var);
            ok = evaluate(b, "PINN", name, pinn_fields, &r, 0);
            b->rows[b->nrows - 1].final = k == nb - 1;
        }
    }
    if (ok && march) {
        r.nwin = NT;
        snprintf(name, sizeof name, "b=%d march %dx%d%s", batch, NT, budgets[0], var);
        ok = evaluate(b, "PINN", name, pinn_fields, &r, 0);
        b->rows[b->nrows - 1].final = 1;
    }
    for (k = 0; k < NT; ++k) free(r.snap[k]);
    impinn_pinn_destroy(r.p);
    return ok;
}

/* The time-marching recipe (impinn_pinn_config_init, as build/train): a wall budget of
   `minutes` spread evenly over the windows up to `until` (each window gets an even share of
   what is left), optional configuration changes "name=value,name=value" (the ablation).
   Seconds at t: training time until the window holding t was done. */
typedef struct recipe_run {
    impinn_pinn *p;
    double t0, sec[NT];
} recipe_run;

/* After each iteration: the windows before the current one are done, so each TS they cover
   gets the seconds so far. */
static int recipe_progress(const impinn_progress *pr, void *user)
{
    recipe_run *r = (recipe_run *)user;
    impinn_window_info w;
    int k;
    (void)pr;
    impinn_pinn_window(r->p, &w, NULL);
    for (k = 0; k < NT; ++k)
        if (isnan(r->sec[k]) && TS[k] <= w.t_start + 1e-9) r->sec[k] = impinn_seconds() - r->t0;
    return 0;
}

static int recipe_fields(bench *b, void *state, const impinn_metric_grid *gr, double t,
                         double *U, double *V, double *sec)
{
    recipe_run *r = (recipe_run *)state;
    int k = 0;
    (void)b;
    while (k < NT - 1 && t > TS[k] + 1e-9) ++k;
    *sec = r->sec[k];
    return pinn_predict_grid(r->p, gr, t, U, V);
}

static int run_recipe(bench *b, const char *spec)
{
    impinn_pinn_config cfg;
    impinn_window_info w;
    impinn_error err;
    recipe_run r;
    double minutes, until, t0, end;
    char name[72], sets[200] = "", *tok, *save = NULL;
    int k, ok = 1;
    if (sscanf(spec, "%lf:%lf:%199s", &minutes, &until, sets) < 2 || !(minutes > 0) ||
        !(until > 0 && until <= b->sc.T))
        return fail("--recipe wants MINUTES:UNTIL[:name=value,...]");
    impinn_pinn_config_init(&cfg);
    cfg.march_iters = 0;
    snprintf(name, sizeof name, "recipe %gmin t<=%g%s%s", minutes, until, *sets ? " " : "",
             sets);
    for (tok = name; *tok; ++tok)
        if (*tok == ',') *tok = ' '; /* the name is a CSV field */
    for (tok = strtok_r(sets, ",", &save); tok; tok = strtok_r(NULL, ",", &save)) {
        char *eq = strchr(tok, '=');
        if (!eq) return fail("--recipe: a change is name=value");
        *eq = 0;
        if (impinn_pinn_config_set(&cfg, tok, atof(eq + 1), &err) != IMPINN_OK)
            return fail(err.message);
    }
    if (!cfg.hard_ic && cfg.n_ic == 0) cfg.n_ic = cfg.n_pde / 4; /* a soft IC needs points */
    memset(&r, 0, sizeof r);
    if (impinn_pinn_create(&r.p, &b->sc, &cfg, &err) != IMPINN_OK) return fail(err.message);
    t0 = impinn_seconds();
    end = t0 + minutes * 60.0;
    for (k = 0; k < NT; ++k) r.sec[k] = NAN;
    if (!cfg.march) { /* the ablation without marching: one network over [0, T], same budget */
        while (impinn_seconds() < end) {
            impinn_result rc = impinn_pinn_step(r.p, NULL, &err);
            if (rc != IMPINN_OK && rc != IMPINN_ERR_NUMERIC) {
                ok = fail(err.message);
                break;
            }
        }
        for (k = 0; k < NT; ++k) r.sec[k] = impinn_seconds() - t0;
        ok = ok && evaluate(b, "PINN", name, recipe_fields, &r, 0);
        impinn_pinn_destroy(r.p);
        return ok;
    }
    r.t0 = t0;
    if (impinn_pinn_march(r.p, until, minutes * 60.0, 0, recipe_progress, &r, &err) != IMPINN_OK)
        ok = fail(err.message);
    impinn_pinn_window(r.p, &w, NULL);
    for (k = 0; k < NT; ++k) /* the last window's times: done now */
        if (isnan(r.sec[k]) && TS[k] <= w.horizon + 1e-9) r.sec[k] = impinn_seconds() - t0;
    impinn_pinn_window(r.p, &w, NULL);
    ok = ok && evaluate_to(b, "PINN", name, recipe_fields, &r, 0, w.horizon);
    if (ok) b->rows[b->nrows - 1].final = 1;
    impinn_pinn_destroy(r.p);
    return ok;
}

static void machine(char *buf, size_t cap)
{
    char line[256], model[128] = "unknown CPU";
    int cpus = 0;
    FILE *f = fopen("/proc/cpuinfo", "r");
    while (f && fgets(line, sizeof line, f)) {
        char *c = strchr(line, ':');
        if (!strncmp(line, "processor", 9)) ++cpus;
        if (!strncmp(line, "model name", 10) && c && cpus <= 1) {
            snprintf(model, sizeof model, "%s", c + 2);
            model[strcspn(model, "\n")] = '\0';
        }
    }
    if (f) fclose(f);
    snprintf(buf, cap, "%s, %d logical CPUs, gemm %s, real %s", model, cpus, impinn_gemm_backend(),
             sizeof(impinn_real) == 4 ? "float" : "double");
}

/* accuracy_{U,V}.svg: for each solver and time, the best error reached within a cost (the
   lower envelope over every run); error_vs_t.svg: the error of chosen runs against t. */
static int plots(const bench *b, const char *dir)
{
    static double xs[2][NT][MAXROWS], ys[2][NT][MAXROWS], tt[NT], ey[16][NT];
    static char names[16][64];
    static const char *colour[16] = {"#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd",
                                     "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf",
                                     "#aec7e8", "#ffbb78", "#98df8a", "#ff9896", "#c5b0d5",
                                     "#c49c94"}; /* no black: that is the baseline's */
    impinn_plot pl;
    impinn_error err;
    char path[1100];
    int c, s, k, i, j;
    for (c = 0; c < 2; ++c) {
        impinn_plot_init(&pl, c ? "RELATIVE L2 OF V VS WALL TIME" : "RELATIVE L2 OF U VS WALL TIME",
                         "wall seconds to reach t",
                         c ? "relative L2 error of V" : "relative L2 error of U");
        pl.log_x = pl.log_y = 1, pl.width = 760, pl.height = 560, pl.legend = 3;
        pl.y_min = 1e-5, pl.y_max = c ? 10 : 1; /* the lower decades hold the legend */
        for (s = 0; s < 2; ++s)
            for (k = 0; k < NT; ++k) {
                int m = 0;
                for (i = 0; i < b->nrows; ++i) { /* rows by cost; keep the improving ones */
                    const row *r = &b->rows[i];
                    double e = c ? r->eV[k] : r->eU[k];
                    if (strcmp(r->solver, s ? "PINN" : "SFEM") || e <= 0) continue;
                    for (j = m; j > 0 && xs[s][k][j - 1] > r->sec[k]; --j)
                        xs[s][k][j] = xs[s][k][j - 1], ys[s][k][j] = ys[s][k][j - 1];
                    xs[s][k][j] = r->sec[k], ys[s][k][j] = e, ++m;
                }
                for (i = 1, j = 1; i < m; ++i)
                    if (ys[s][k][i] < ys[s][k][j - 1])
                        xs[s][k][j] = xs[s][k][i], ys[s][k][j] = ys[s][k][i], ++j;
                snprintf(names[s * NT + k], 64, "%s t=%g", s ? "PINN" : "SFEM", TS[k]);
                j = impinn_plot_add(&pl, names[s * NT + k], m ? j : 0, xs[s][k], ys[s][k]);
                pl.series[j].color = colour[k], pl.series[j].markers = s; /* PINN: dots */
            }
        snprintf(path, sizeof path, "%s/accuracy_%s.svg", dir, c ? "V" : "U");
        if (impinn_plot_write_svg(path, &pl, &err)) return fail(err.message);
    }
    for (k = 0; k < NT; ++k) tt[k] = TS[k];
    for (c = 0; c < 2; ++c) {
        impinn_plot_init(&pl, c ? "RELATIVE L2 OF V AGAINST SIMULATED TIME"
                                : "RELATIVE L2 OF U AGAINST SIMULATED TIME", "t",
                         c ? "relative L2 error of V" : "relative L2 error of U");
        pl.log_y = 1, pl.width = 760, pl.height = 560, pl.legend = 3;
        pl.y_min = c ? 1e-4 : 1e-5, pl.y_max = c ? 10 : 1;
        for (i = 0, s = 0; i < b->nrows && s < 16; ++i) {
            const row *r = &b->rows[i];
            if (strstr(r->config, "truth") || (!strcmp(r->solver, "PINN") && !r->final) ||
                (!strcmp(r->solver, "SFEM") && !strstr(r->config, "dt=1")))
                continue; /* SFEM at dt = 1, the largest budget of each PINN run, the baseline */
            snprintf(names[s], 64, "%s %s", r->solver, r->config);
            for (k = 0; k < NT; ++k) ey[s][k] = c ? r->eV[k] : r->eU[k];
            j = impinn_plot_add(&pl, names[s], NT, tt, ey[s]);
            pl.series[j].markers = 1;
            pl.series[j].color = strcmp(r->solver, "BASE") ? colour[s] : "#000000";
            ++s;
        }
        snprintf(path, sizeof path, "%s/error_vs_t_%s.svg", dir, c ? "V" : "U");
        if (impinn_plot_write_svg(path, &pl, &err)) return fail(err.message);
    }
    return 1;
}

static int write_results(const bench *b, const char *dir, const char *stem, const char *mach,
                         double total)
{
    char path[1100], date[64];
    time_t now = time(NULL);
    FILE *f;
    int i, k;
    strftime(date, sizeof date, "%Y-%m-%d %H:%M UTC", gmtime(&now));
    snprintf(path, sizeof path, "%s/%s.csv", dir, stem);
    if (!(f = fopen(path, "w"))) return fail("cannot write the csv");
    fprintf(f, "solver,config,t,seconds,rel_l2_U,rel_l2_V,balance_residual_rel,drift_rel,mean_V,"
               "std_V,area_V_gt_0.1,wavelength\n");
    for (i = 0; i < b->nrows; ++i)
        for (k = 0; k < NT; ++k) {
            const row *r = &b->rows[i];
            fprintf(f, "%s,%s,%g,%.4f,%.6e,%.6e,%.6e,%.6e,%.6f,%.6f,%.6f,%.6f\n", r->solver,
                    r->config, TS[k], r->sec[k], r->eU[k], r->eV[k], r->res[k], r->drift[k],
                    r->st[k].mean, r->st[k].std, r->st[k].area_fraction, r->st[k].wavelength);
        }
    if (fclose(f)) return fail("cannot write the csv");
    snprintf(path, sizeof path, "%s/%s.md", dir, stem);
    if (!(f = fopen(path, "w"))) return fail("cannot write the md");
    fprintf(f, "Measured %s on %s; %.0f s in all. Grids: errors and statistics %d^2, mass %d^2 "
               "every %g time units.\n\n| solver | configuration | s to t=2000 |", date, mach,
            total, b->g.n, b->gm.n, b->snap);
    for (k = 0; k < NT; ++k) fprintf(f, " U / V at t=%g |", TS[k]);
    fprintf(f, "\n| --- | --- | ---: |");
    for (k = 0; k < NT; ++k) fprintf(f, " --- |");
    for (i = 0; i < b->nrows; ++i) {
        const row *r = &b->rows[i];
        int q = NT - 1;
        while (q > 0 && isnan(r->sec[q])) --q; /* a marching row: seconds to its last t */
        fprintf(f, "\n| %s | %s | %.1f%s |", r->solver, r->config, r->sec[q],
                q < NT - 1 ? " (to its last t)" : "");
        for (k = 0; k < NT; ++k)
            if (isnan(r->eU[k])) fprintf(f, " - |");
            else fprintf(f, " %.2g / %.2g |", r->eU[k], r->eV[k]);
    }
    fprintf(f, "\n\n| solver | configuration | balance residual, t=500 / 2000 | drift of int U dM, "
               "t=2000 | mean V | std V | area V>0.1 | wavelength |\n| --- | --- | --- | ---: | "
               "---: | ---: | ---: | ---: |\n");
    for (i = 0; i < b->nrows; ++i) { /* a marching row: at its last time instead of 2000 */
        const row *r = &b->rows[i];
        int q = NT - 1;
        const impinn_pattern_stats *st;
        while (q > 0 && isnan(r->sec[q])) --q;
        st = &r->st[q];
        fprintf(f, "| %s | %s | %+.1e / %+.1e | %+.1f%% | %.3f | %.3f | %.2f | %.3f |%s\n",
                r->solver, r->config, r->res[2], r->res[q], 100 * r->drift[q], st->mean, st->std,
                st->area_fraction, st->wavelength, q < NT - 1 ? " (at its last t)" : "");
    }
    fprintf(f, "\nThe best constant field (the truth's own mean at each t) has relative L2 U / V:");
    for (k = 0; k < NT; ++k) { /* sqrt(sum w (f - mean)^2 / sum w f^2) */
        double m[2], num[2] = {0, 0}, den[2] = {0, 0};
        size_t p, np = (size_t)b->g.n * b->g.n;
        m[0] = impinn_metric_integral(b->tU[k], &b->g) / b->g.area;
        m[1] = impinn_metric_integral(b->tV[k], &b->g) / b->g.area;
        for (p = 0; p < np; ++p)
            for (i = 0; i < 2; ++i) {
                double x = (i ? b->tV[k] : b->tU[k])[p];
                num[i] += b->g.w[p] * (x - m[i]) * (x - m[i]), den[i] += b->g.w[p] * x * x;
            }
        fprintf(f, "%s %.2g / %.2g at t=%g", k ? "," : "", sqrt(num[0] / den[0]),
                sqrt(num[1] / den[1]), TS[k]);
    }
    fprintf(f, ".\n\nTruth: SFEM sbdf2 n=%d dt=%g (second order in time: halving its dt moves U "
               "by 3e-6 at t=500, bench_accuracy --sfem). The IMEX rows n=%d dt=%g and n=%d "
               "dt=%g show the shares of the mesh and of first-order time steps.\n",
            b->truth_n, b->truth_dt, b->truth_n / 2, b->truth_dt, b->truth_n, 2 * b->truth_dt);
    if (fclose(f)) return fail("cannot write the md");
    return strcmp(stem, "accuracy") ? 1 : plots(b, dir);
}

int main(int argc, char **argv)
{
    static const int sn_full[][2] = {{50, 8}, {100, 8}, {200, 8}, {400, 8}, {200, 4}, {400, 4},
                                     {50, 2}, {100, 2}, {200, 2}, {400, 2}, {200, 1}}, /* n, 8 dt */
                     sn_quick[][2] = {{50, 8}, {100, 8}, {100, 4}, {200, 8}};
    static const int b1[] = {100, 300, 1000, 3000, 10000}, b2[] = {300, 1000, 3000},
                     bc[] = {300, 1000, 3000}, m1[] = {200}, m2[] = {600}, m3[] = {2000},
                     q1[] = {50, 200}, q2[] = {40}; /* budgets; marching: iterations a window */
    const char *out = NULL, *recipes[16];
    int quick = 0, i, ok = 1, gn, gm, ns, nrecipes = 0, sfem = 0;
    bench *b = (bench *)calloc(1, sizeof(bench));
    impinn_error err;
    char mach[300];
    double t0 = impinn_seconds(), causal = 10.0;
    for (i = 1; i < argc; ++i) {
        if (!strcmp(argv[i], "--help") || !strcmp(argv[i], "-h")) {
            printf("usage: bench_accuracy [--quick] [--sfem] [--recipe M:T1[:name=v,...]]... "
                   "[--out DIR]\n"
                   "  --quick    small truth, batches and budgets (< 2 minutes)\n"
                   "  --sfem     only the SFEM: every scheme over dt and adaptive tol at n = 200\n"
                   "             to t = 500, against an SBDF2 truth; writes sfem.md (~3 min)\n"
                   "  --recipe   only the truth, the baseline and the time-marching recipe\n"
                   "             trained M minutes to t = T1 (with configuration changes);\n"
                   "             writes recipe.{csv,md} (repeat the flag for more rows)\n"
                   "  --out DIR  results folder (default bench/results; --quick: "
                   "out/bench_accuracy)\n");
            return 0;
        } else if (!strcmp(argv[i], "--quick")) quick = 1;
        else if (!strcmp(argv[i], "--sfem")) sfem = 1;
        else if (!strcmp(argv[i], "--recipe") && i + 1 < argc && nrecipes < 16)
            recipes[nrecipes++] = argv[++i];
        else if (!strcmp(argv[i], "--out") && i + 1 < argc && argv[i + 1][0]) out = argv[++i];
        else return fprintf(stderr, "bench_accuracy: bad argument '%s' (see --help)\n", argv[i]), 2;
    }
    if (!out) out = quick ? "out/bench_accuracy" : "bench/results";
    mkdir("out", 0777), mkdir(out, 0777);
    gn = quick ? 64 : 128, gm = quick ? 32 : 64, b->snap = quick ? 25 : 10;
    if (!b || impinn_scene_init_cloth(&b->sc, &err) ||
        impinn_metric_grid_create(&b->g, &b->sc, gn, &err) ||
        impinn_metric_grid_create(&b->gm, &b->sc, gm, &err))
        return fprintf(stderr, "bench_accuracy: %s\n", b ? err.message : "out of memory"), 1;
    b->U = (double *)malloc(sizeof(double) * gn * gn * (4 + 2 * NT));
    if (!b->U) return fprintf(stderr, "bench_accuracy: out of memory\n"), 1;
    b->V = b->U + gn * gn, b->Um = b->V + gn * gn, b->Vm = b->Um + gn * gn;
    for (i = 0; i < NT; ++i)
        b->tU[i] = b->Vm + gn * gn * (1 + 2 * i), b->tV[i] = b->tU[i] + gn * gn;
    machine(mach, sizeof mach);
    printf("bench_accuracy%s: default cloth, %s\nrelative L2 U/V at t = 100 250 500 1000 2000 "
           "| at t = 2000: balance residual, drift, V mean std area>0.1 wavelength\n",
           quick ? " --quick" : "", mach);
    if (sfem) {
        b->snap = 50; /* mass snapshots: few, so they hardly constrain adaptive steps */
        ok = sfem_table(b, quick) && write_sfem(b, out, mach, impinn_seconds() - t0);
        return ok ? 0 : 1;
    }
    /* truth: second order in time (its dt-halving difference is 3e-6 in U at t = 500) */
    ok = run_sfem_to(b, quick ? 200 : 400, quick ? 0.5 : 0.125, IMPINN_SFEM_SBDF2, 0.0, 1,
                     TS[NT - 1]);
    ns = nrecipes ? 0 : quick ? 4 : 11;
    for (i = 0; ok && i < ns; ++i) {
        const int *c = quick ? sn_quick[i] : sn_full[i];
        ok = run_sfem(b, c[0], c[1] / 8.0, 0);
    }
    ok = ok && evaluate(b, "BASE", "initial condition held", ic_fields, NULL, 0);
    if (nrecipes) {
        for (i = 0; ok && i < nrecipes; ++i) ok = run_recipe(b, recipes[i]);
    } else if (quick) { /* sigma 10 is the paper's; sigma 2 a smoother feature map */
        ok = ok && run_pinn(b, 256, 10, 0, q1, 2, 0) &&
             run_pinn(b, 256, 10, causal, q1 + 1, 1, 0) && run_pinn(b, 256, 10, 0, q2, 1, 1) &&
             run_pinn(b, 256, 2, 0, q1 + 1, 1, 0);
    } else {
        ok = ok && run_pinn(b, 1024, 10, 0, b1, 5, 0) && run_pinn(b, 2048, 10, 0, b2, 3, 0) &&
             run_pinn(b, 1024, 10, causal, bc, 3, 0) && run_pinn(b, 1024, 10, 0, m1, 1, 1) &&
             run_pinn(b, 1024, 10, 0, m2, 1, 1) && run_pinn(b, 1024, 10, causal, m2, 1, 1) &&
             run_pinn(b, 1024, 10, 0, m3, 1, 1) && run_pinn(b, 1024, 2, 0, b1 + 1, 4, 0) &&
             run_pinn(b, 1024, 2, 0, m2, 1, 1);
    }
    ok = ok && write_results(b, out, nrecipes ? "recipe" : "accuracy", mach,
                             impinn_seconds() - t0);
    if (ok && nrecipes) printf("wrote %s/recipe.{csv,md} (%.0f s)\n", out, impinn_seconds() - t0);
    else if (ok) printf("wrote %s/accuracy.{csv,md}, accuracy_{U,V}.svg, error_vs_t_{U,V}.svg "
                        "(%.0f s)\n", out, impinn_seconds() - t0);
    return ok ? 0 : 1;
}
