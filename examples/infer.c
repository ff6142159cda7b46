/* infer: which coefficients made this pattern? Fits F0, k, Du, Dv (and eps) of a scene to
   observations of V (or U and V) at scattered points and times (impinn.h section 7). pinn
   (default): Gauss-Newton with marching PINNs as the forward model (impinn_pinn_fit); sfem:
   Levenberg-Marquardt through the SFEM (impinn_sfem_fit). Writes DIR/params.csv
   (name,estimate,spread), DIR/estimates.svg and DIR/V_t<time>.png (the model's V beside the
   observed values at each time); the PINN also DIR/model.ckpt, its model at the estimates.
   Ctrl-C (or SIGTERM) stops the PINN fit at its next iteration: infer then writes the same
   files for the estimates so far and exits 130. Siblings: observe.c makes observations. */
#define IMPINN_IMPLEMENTATION
#include "impinn.h"
#include "common.h"

#define PROG "infer"
enum { N = 128 }; /* picture side per panel */

static void usage(void)
{
    printf("usage: infer OBS.csv [scene] [--learn LIST] [--method pinn|sfem] [--minutes M]\n"
           "             [--out DIR] [--seed S] [--set NAME=VALUE] [--n N] [--dt DT]\n"
           "  OBS.csv      header u,v,t,V or u,v,t,U,V; t in the scene's time units\n"
           "  scene        surface, initial condition and starting values (default: the cloth)\n"
           "  --learn L    coefficients to learn (default F0,k,Du,Dv; also eps)\n"
           "  --method M   pinn (default; --minutes M of wall time, default 30, --seed S,\n"
           "               --set K=V a training field as in train, e.g. soap_every=10) or\n"
           "               sfem (--n N vertices per side, default 200; --dt DT SBDF2 step, 1)\n"
           "  --out DIR    output folder (default out/infer)\n");
}

/* Model V (left) and the observed V painted at its points (right), on one colour scale. */
static int picture(const char *dir, const double *V, const impinn_observations *o, int j,
                   impinn_error *err)
{
    static unsigned char rgb[N * (2 * N + 4) * 3];
    const int W = 2 * N + 4;
    double hi = 1e-9;
    char path[1200];
    size_t r;
    int i;
    for (r = o->first[j]; r < o->first[j + 1]; ++r) hi = o->rows[r].V > hi ? o->rows[r].V : hi;
    memset(rgb, 40, sizeof rgb);
    for (i = 0; i < N * N; ++i) /* grid row 0 is v near 0: drawn at the bottom */
        impinn_colormap(V[i] / hi, rgb + 3 * ((N - 1 - i / N) * W + i % N));
    for (r = o->first[j]; r < o->first[j + 1]; ++r)
        for (i = 0; i < 9; ++i) { /* a 3 x 3 dot per observation */
            int x = (int)(o->rows[r].u * (N - 3)) + i % 3;
            int y = N - 3 - (int)(o->rows[r].v * (N - 3));
            impinn_colormap(o->rows[r].V / hi, rgb + 3 * ((y + i / 3) * W + N + 4 + x));
        }
    snprintf(path, sizeof path, "%s/V_t%g.png", dir, o->times[j]);
    return impinn_png_write_rgb(path, W, N, rgb, err) == IMPINN_OK;
}

/* params.csv, estimates.svg and the pictures of either method's report. */
static int report(const char *dir, const impinn_fit_report *rep, const impinn_observations *o,
                  impinn_pinn *pinn, const impinn_scene *scene, const impinn_sfem_config *opt,
                  impinn_error *err)
{
    static double V[N * N], x[IMPINN_FIT_MAX_HISTORY], y[IMPINN_COEF_COUNT][IMPINN_FIT_MAX_HISTORY];
    char path[1200];
    impinn_plot plot;
    impinn_metric_grid g;
    impinn_sfem s;
    ex_csv csv;
    impinn_window_info w;
    int c, k, j, ok = 1;
    w.horizon = o->times[o->n_times - 1]; /* a stopped fit's model may end before the last time */
    if (pinn && impinn_pinn_window(pinn, &w, err) != IMPINN_OK) return 0;
    snprintf(path, sizeof path, "%s/params.csv", dir);
    if (!ex_csv_open(&csv, path, "name,estimate,spread")) return 0;
    impinn_plot_init(&plot, "ESTIMATES OVER THEIR STARTING VALUES", "STEP",
                     "ESTIMATE / START");
    printf("%-4s %12s %12s %12s\n", "name", "start", "estimate", "spread");
    for (k = 0; k < rep->n_history; ++k) x[k] = k;
    for (c = 0; c < IMPINN_COEF_COUNT; ++c) {
        if (!(rep->learn & IMPINN_LEARN(c))) continue;
        ex_csv_row(&csv, "%s,%.9g,%.9g\n", impinn_coef_name(c), rep->estimate[c], rep->spread[c]);
        printf("%-4s %12.6g %12.6g %12.3g\n", impinn_coef_name(c), rep->start[c],
               rep->estimate[c], rep->spread[c]);
        for (k = 0; k < rep->n_history; ++k) y[c][k] = rep->history[k][c] / rep->start[c];
        impinn_plot_add(&plot, impinn_coef_name(c), rep->n_history, x, y[c]);
    }
    snprintf(path, sizeof path, "%s/estimates.svg", dir);
    if (!ex_csv_commit(&csv) || impinn_plot_write_svg(path, &plot, err) != IMPINN_OK ||
        impinn_metric_grid_create(&g, scene, N, err) != IMPINN_OK)
        return 0;
    if (!pinn) ok = impinn_sfem_create(&s, scene, opt, err) == IMPINN_OK;
    for (j = 0; j < o->n_times && o->times[j] <= w.horizon && ok; ++j) {
        if (pinn) ok = impinn_pinn_eval_grid(pinn, &g, o->times[j], NULL, V, err) == IMPINN_OK;
        else if ((ok = impinn_sfem_advance_to(&s, o->times[j], err) == IMPINN_OK))
            impinn_sfem_eval_grid(&s, &g, NULL, V);
        ok = ok && picture(dir, V, o, j, err);
    }
    if (!pinn) impinn_sfem_destroy(&s);
    impinn_metric_grid_destroy(&g);
    return ok;
}

/* The fit's progress: one line a Gauss-Newton step. */
static void log_line(void *user, const char *line)
{
    (void)user;
    printf("%s\n", line);
    fflush(stdout);
}

/* After every training iteration of the fit: stop on a signal. */
static int stop_requested(const impinn_progress *progress, void *user)
{
    (void)progress, (void)user;
    return ex_stop != 0;
}

/* The PINN method: Gauss-Newton through marching PINNs (impinn_pinn_fit) in `minutes`;
   DIR/model.ckpt is the final model, trained at the estimates. Returns 1 on success, 130
   when a signal stopped the fit (*rep and *p then hold the estimate so far), 0 on error. */
static int fit_pinn(const impinn_scene *scene, const impinn_observations *obs,
                    impinn_pinn_fit_config *pc, double minutes, const char *dir,
                    impinn_fit_report *rep, impinn_pinn **p, impinn_error *err)
{
    char path[1200];
    impinn_result r;
    pc->seconds = minutes * 60, pc->log_fn = log_line, pc->callback = stop_requested;
    ex_catch_stop();
    r = impinn_pinn_fit(scene, obs, pc, rep, p, err);
    if (r != IMPINN_OK && r != IMPINN_ERR_INTERRUPTED) return 0;
    if (r == IMPINN_ERR_INTERRUPTED) fprintf(stderr, PROG ": %s\n", err->message);
    snprintf(path, sizeof path, "%s/model.ckpt", dir);
    return impinn_pinn_save(*p, path, err) == IMPINN_OK ? (r == IMPINN_OK ? 1 : 130) : 0;
}

int main(int argc, char **argv)
{
    const char *obs_path = NULL, *scene_path = NULL, *learn = "F0,k,Du,Dv", *method = "pinn";
    const char *out = "out/infer";
    long seed = 1, n = 200;
    impinn_pinn_fit_config pc;
    double minutes = 30, dt = 1, t0;
    int i, ok = 1, stopped;
    static impinn_scene scene, fitted; /* large: not on the stack */
    static impinn_fit_report rep;
    impinn_observations obs;
    impinn_fit_config fc;
    impinn_pinn *p = NULL;
    impinn_error err;
    impinn_pinn_fit_config_init(&pc); /* --set edits its recipe, pc.pinn */
    for (i = 1; i < argc && ok; ++i) {
        const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (!strcmp(a, "--help") || !strcmp(a, "-h")) return usage(), 0;
        if (a[0] != '-' && !obs_path) obs_path = a;
        else if (a[0] != '-' && !scene_path) scene_path = a;
        else if (a[0] != '-') return fprintf(stderr, PROG ": unexpected argument '%s'\n", a), 2;
        else if (!strcmp(a, "--learn")) ok = ex_text(PROG, a, v, &learn);
        else if (!strcmp(a, "--method")) ok = ex_text(PROG, a, v, &method);
        else if (!strcmp(a, "--minutes")) ok = ex_number(PROG, a, v, 1e-3, 1e6, &minutes);
        else if (!strcmp(a, "--out")) ok = ex_text(PROG, a, v, &out);
        else if (!strcmp(a, "--seed")) ok = ex_integer(PROG, a, v, 0, 2147483647L, &seed);
        else if (!strcmp(a, "--set"))
            ok = ex_present(PROG, a, v) && ex_set_field(PROG, &pc.pinn, v);
        else if (!strcmp(a, "--n")) ok = ex_integer(PROG, a, v, 4, 4096, &n);
        else if (!strcmp(a, "--dt")) ok = ex_number(PROG, a, v, 1e-6, 100, &dt);
        else return fprintf(stderr, PROG ": unknown option '%s' (see --help)\n", a), 2;
        i += a[0] == '-';
    }
    if (!ok || !obs_path) return ok ? (usage(), 2) : 2;
    if (strcmp(method, "pinn") && strcmp(method, "sfem"))
        return fprintf(stderr, PROG ": --method '%s': expected pinn or sfem\n", method), 2;
    impinn_fit_config_init(&fc);
    if ((i = ex_scene(PROG, scene_path, NULL, 0, &scene)) != 0) return i;
    if (impinn_observations_load(&obs, obs_path, scene.T, &err) != IMPINN_OK)
        return ex_fail(PROG, &err);
    if (impinn_learn_parse(learn, &fc.learn, &err) != IMPINN_OK)
        return impinn_observations_destroy(&obs),
               fprintf(stderr, PROG ": --learn '%s': %s\n", learn, err.message), 2;
    pc.learn = fc.learn, pc.pinn.seed = (uint64_t)seed;
    if (strcmp(method, "sfem") && impinn_pinn_create(&p, &scene, &pc.pinn, &err) != IMPINN_OK)
        return impinn_observations_destroy(&obs), ex_fail(PROG, &err); /* a bad --set, before DIR */
    impinn_pinn_destroy(p);
    p = NULL;
    if (!ex_make_dirs(PROG, out)) return impinn_observations_destroy(&obs), 1;
    printf(PROG ": %zu observations of %s at %d times up to t = %g; method %s\n", obs.n,
           obs.has_U ? "U and V" : "V", obs.n_times, obs.times[obs.n_times - 1], method);
    fc.sfem.n = (int)n, fc.sfem.dt = dt;
    fc.sfem.scheme = IMPINN_SFEM_SBDF2; /* second order in time too */
    t0 = impinn_seconds();
    ok = strcmp(method, "sfem") ? fit_pinn(&scene, &obs, &pc, minutes, out, &rep, &p, &err)
                                : impinn_sfem_fit(&scene, &obs, &fc, &rep, &err) == IMPINN_OK;
    stopped = ok == 130;
    fitted = scene; /* the SFEM's pictures run at the estimates */
    for (i = 0; i < IMPINN_COEF_COUNT && ok; ++i)
        if (fc.learn & IMPINN_LEARN(i))
            ok = impinn_scene_set_coef(&fitted, i, rep.estimate[i], &err) == IMPINN_OK;
    ok = ok && report(out, &rep, &obs, p, &fitted, &fc.sfem, &err);
    if (ok) printf(PROG ": %s fit in %.1f s%s; wrote %s/params.csv, estimates.svg, V_t*.png%s\n",
                   method, impinn_seconds() - t0, stopped ? " (stopped)" : "", out,
                   p ? ", model.ckpt" : "");
    impinn_pinn_destroy(p);
    impinn_observations_destroy(&obs);
    return ok ? (stopped ? 130 : 0) : ex_fail(PROG, &err);
}
