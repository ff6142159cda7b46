/* sfem: the SFEM reference on a scene, on the lifted (and intrinsically flipped) grid, with a
   first- or second-order IMEX scheme, fixed or adaptive steps. Prints mesh quality, step
   statistics, CG iterations and the mass figures; writes heat maps of U and V at t = 0, T/4,
   T/2, 3T/4, T, a VTK of the surface with U and V at T and a mass-balance CSV (every ~T/200)
   into DIR.
   usage: build/sfem [scene] [--n N] [--dt DT] [--T T] [--out DIR] [--scheme S] [--tol TOL]
                     [--threads N] [--delaunay 0|1|2] [--movie PATH] */
#define IMPINN_IMPLEMENTATION
#include "impinn.h"
#include "common.h"
#include "train_common.h"

#define GRID 256  /* metric and picture grid: GRID x GRID cell centres */
#define MOVIE 96  /* --movie: frames of MOVIE x MOVIE cells */
#define FRAMES 40 /* --movie: frames after t = 0 */

static void usage(void)
{
    printf("usage: sfem [scene] [--n N] [--dt DT] [--T T] [--out DIR] [--scheme S] "
           "[--tol TOL] [--threads N] [--delaunay D] [--movie PATH]\n"
           "  scene        scene text file (default: the embedded default scene)\n"
           "  --n N        vertices per side, 2..4096 (default 200: 40,000 vertices)\n"
           "  --dt DT      time step > 0 (default 1; with --tol the first step)\n"
           "  --T T        final time > 0 (default: the scene's T)\n"
           "  --out DIR    output directory (default out/sfem; created if missing)\n"
           "  --scheme S   imex (default) or linearized (first order), sbdf2 or cnab2 (second)\n"
           "  --tol TOL    adaptive steps: relative local error per step (default 0: fixed dt)\n"
           "  --threads N  OpenMP threads of the step (make OMP=1; default 0: all)\n"
           "  --delaunay D 1 flips + boundary clamp (default), 2 flips only, 0 lifted grid\n"
           "  --movie PATH V over time as an animated PNG (%d frames)\n", FRAMES + 1);
}

/* A configuration field from --NAME: the library's ranges decide, its message says why. */
static int field(const char *flag, const char *v, impinn_sfem_config *cfg)
{
    impinn_error e;
    double x;
    if (!ex_number("sfem", flag, v, -HUGE_VAL, HUGE_VAL, &x)) return 0;
    if (impinn_sfem_config_set(cfg, flag + 2, x, &e) == IMPINN_OK) return 1;
    return fprintf(stderr, "sfem: %s '%s': %s\n", flag, v, e.message), 0;
}

/* One option into the solver's configuration (T: the scene's end time, path: --out or
   --movie); returns 0 (after a message) on a bad one. */
static int option(const char *a, const char *v, impinn_sfem_config *cfg, double *T,
                  const char **path)
{
    int k;
    if (!strcmp(a, "--n") || !strcmp(a, "--dt") || !strcmp(a, "--delaunay") ||
        !strcmp(a, "--tol") || !strcmp(a, "--threads"))
        return field(a, v, cfg);
    if (!strcmp(a, "--T")) return ex_number("sfem", a, v, 1e-12, 1e9, T);
    if ((!strcmp(a, "--out") || !strcmp(a, "--movie")) && v && *v) return *path = v, 1;
    if (!strcmp(a, "--scheme") && v) {
        for (k = 3; k >= 0 && strcmp(v, impinn_sfem_scheme_name(k)); --k) {}
        if (k >= 0) return cfg->scheme = (impinn_sfem_scheme)k, 1;
        return fprintf(stderr, "sfem: --scheme '%s': need imex, linearized, sbdf2 or cnab2\n",
                       v), 0;
    }
    return fprintf(stderr, "sfem: bad option or value at '%s' (see --help)\n", a), 0;
}

/* The command line into cfg, *T, *scene, *out, *movie; -1 to go on, else the exit status. */
static int parse(int argc, char **argv, impinn_sfem_config *cfg, double *T, const char **scene,
                 const char **out, const char **movie)
{
    int i;
    impinn_sfem_config_init(cfg); /* the options edit it */
    for (i = 1; i < argc; ++i) {
        const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (!strcmp(a, "--help") || !strcmp(a, "-h")) return usage(), 0;
        if (a[0] == '-' && !option(a, v, cfg, T, !strcmp(a, "--movie") ? movie : out)) return 2;
        if (a[0] == '-') ++i;
        else if (*scene) return fprintf(stderr, "sfem: more than one scene ('%s')\n", a), 2;
        else *scene = a;
    }
    return -1;
}

/* What the mesh in use is like: its size, angles and area, and the cotangent weights. */
static void describe_mesh(const impinn_mesh_quality *q)
{
    printf("mesh: %d triangles, %d edges, angles %.2f..%.2f deg, area %.6f, mollify eps %g\n"
           "      negative cotangent weights: lifted grid %d -> in use %d (%d flips, %d boundary "
           "clamped), min weight %.3g\n", q->triangles, q->edges, q->min_angle_deg,
           q->max_angle_deg, q->area, q->mollify_eps, q->negative_lifted, q->negative_weights,
           q->flips, q->clamped, q->min_weight);
}

/* A row of mass.csv at s->t, its snapshot added to mb; U and V: the grid's buffers. */
static int mass_row(const impinn_sfem *s, const impinn_metric_grid *g, impinn_mass_balance *mb,
                    ex_csv *csv, double *U, double *V, impinn_error *err)
{
    impinn_sfem_balance b = impinn_sfem_mass_balance(s);
    double umin = 1e300, vmin = 1e300;
    int i, ok;
    impinn_sfem_eval_grid(s, g, U, V);
    ok = impinn_mass_balance_add(mb, g, s->t, U, V, err) == IMPINN_OK;
    for (i = 0; i < s->nv; ++i) umin = fmin(umin, s->U[i]), vmin = fmin(vmin, s->V[i]);
    ex_csv_row(csv, "%.10g,%.15g,%.6e,%.6e,%.3e,%.15g,%.6e,%.3e,%.8f,%.6e,%.6e,%d,%d\n", s->t,
               b.mass, b.drift, b.reaction, b.residual_rel, mb->mass, mb->drift,
               mb->residual_rel, impinn_metric_integral(V, g) / g->area, umin, vmin,
               s->last_iters[0], s->last_iters[1]);
    return ok;
}

/* The summary at the end: steps, the two mass balances, and what was written. */
static void report(const impinn_sfem *s, const impinn_mass_balance *mb, double T,
                   const char *out, const char *movie)
{
    impinn_sfem_balance b = impinn_sfem_mass_balance(s);
    printf("steps %ld (%ld rejected), dt %.4g / %.4g / %.4g (min / mean / max), %.3f ms a step "
           "(mean); CG %.2f iterations a solve\n", s->steps, s->rejected, s->dt_min_used,
           T / (double)s->steps, s->dt_max_used, 1e3 * s->total_step_seconds / (double)s->steps,
           (double)s->total_iters / (2.0 * (double)s->steps));
    printf("mass (scheme, lumped dM): int U %.8f -> %.8f, drift %+.6e (%+.3f%%), "
           "balance residual %.2e of int|R_U|\n", s->mass0, b.mass, b.drift,
           100.0 * b.drift / s->mass0, b.residual_rel);
    printf("mass (metric grid %d^2, trapezoid over %d snapshots): drift %+.6e, balance residual "
           "%.2e of int|R_U|\n", GRID, mb->count, mb->drift, mb->residual_rel);
    printf("wrote %s/{U,V}_t*.png, %s/sfem.vtk, %s/mass.csv%s%s\n", out, out, out,
           movie ? ", " : "", movie ? movie : "");
}

int main(int argc, char **argv)
{
    static double U[GRID * GRID], V[GRID * GRID], frames[FRAMES + 1][MOVIE * MOVIE]; /* large */
    const char *scene_path = NULL, *out = "out/sfem", *movie = NULL;
    double T = -1.0, t_map = 0, t_csv = 0;
    impinn_scene scene;
    impinn_sfem_config cfg;
    impinn_sfem s;
    impinn_metric_grid g, gm;
    impinn_mass_balance mb;
    impinn_sfem_balance b;
    impinn_error err;
    ex_csv csv;
    char fx[160], path[1100];
    int i, ok = 1, maps = 0, nf = 0;
    if ((i = parse(argc, argv, &cfg, &T, &scene_path, &out, &movie)) >= 0) return i;
    if (tc_scene(&scene, scene_path, T, &err) != IMPINN_OK) return ex_fail("sfem", &err);
    if (cfg.tol <= 0 && scene.T / cfg.dt > 1e7)
        return fprintf(stderr, "sfem: T/dt = %.3g steps is too many\n", scene.T / cfg.dt), 2;
    printf("sfem: scene %s, effects %s, n %d (%d vertices), dt %g, T %g, %s, tol %g, "
           "delaunay %d\n", scene_path ? scene_path : "<default>",
           impinn_scene_effects_string(&scene, fx, sizeof fx), cfg.n, cfg.n * cfg.n, cfg.dt,
           scene.T, impinn_sfem_scheme_name(cfg.scheme), cfg.tol, cfg.delaunay);
    if (impinn_sfem_create(&s, &scene, &cfg, &err) != IMPINN_OK ||
        impinn_metric_grid_create(&g, &scene, GRID, &err) != IMPINN_OK ||
        impinn_metric_grid_create(&gm, &scene, MOVIE, &err) != IMPINN_OK)
        return ex_fail("sfem", &err);
    describe_mesh(&s.quality);
    if (impinn_make_dirs(out, NULL) != IMPINN_OK)
        return fprintf(stderr, "sfem: cannot create '%s'\n", out), 1;
    snprintf(path, sizeof path, "%s/mass.csv", out);
    if (!ex_csv_open(&csv, path, "t,mass,drift,reaction,residual_rel,grid_mass,grid_drift,"
                                 "grid_residual_rel,mean_V,min_U,min_V,cg_U,cg_V"))
        return fprintf(stderr, "sfem: cannot start (%s)\n", path), 1;
    impinn_mass_balance_init(&mb);
    for (;;) { /* a step at a time: k dt, or the controller's steps with the last landing on T */
        if (s.t >= t_csv - 1e-9 * cfg.dt || s.t >= scene.T) {
            ok = mass_row(&s, &g, &mb, &csv, U, V, &err);
            t_csv += scene.T / 200;
        }
        if (ok && s.t >= t_map - 1e-9 * cfg.dt) {
            b = impinn_sfem_mass_balance(&s);
            printf("t %8.2f  mean U %.5f  mean V %.5f  CG %d+%d it (residual %.1e)  step %.2f ms\n",
                   s.t, b.mass / s.quality.area, b.mass_V / s.quality.area, s.last_iters[0],
                   s.last_iters[1], fmax(s.last_resid[0], s.last_resid[1]),
                   1e3 * s.last_step_seconds);
            impinn_sfem_eval_grid(&s, &g, U, V);
            ok = tc_maps(out, "%06.0f", s.t, U, V, GRID, &err);
            t_map = scene.T * (double)++maps / 4.0;
        }
        while (movie && nf <= FRAMES && s.t >= scene.T * nf / FRAMES - 1e-9 * cfg.dt)
            impinn_sfem_eval_grid(&s, &gm, NULL, frames[nf++]);
        /* (adaptive steps longer than a frame repeat the state of the step past it) */
        if (!ok || s.t >= scene.T) break;
        if (cfg.tol > 0 && s.t + 2.0 * s.dt_next < scene.T) ok = !impinn_sfem_step(&s, 1, &err);
        else ok = !impinn_sfem_advance_to(&s, cfg.tol > 0 ? scene.T
                                          : fmin(scene.T, (s.steps + 1) * cfg.dt), &err);
    }
    if (!ok || !ex_csv_commit(&csv)) { /* no half-written mass.csv */
        ex_csv_abort(&csv);
        return fprintf(stderr, "sfem: %s\n", ok ? path : err.message), 1;
    }
    snprintf(path, sizeof path, "%s/sfem.vtk", out);
    if (impinn_sfem_write_vtk(&s, path, &err)) return ex_fail("sfem", &err);
    if (movie) {
        const double *fp[FRAMES + 1];
        for (i = 0; i < nf; ++i) fp[i] = frames[i];
        if (impinn_heatmap_movie_write(movie, fp, nf, MOVIE, MOVIE, 0, 0, NULL, 120, &err))
            return ex_fail("sfem", &err);
    }
    report(&s, &mb, scene.T, out, movie);
    impinn_metric_grid_destroy(&g);
    impinn_metric_grid_destroy(&gm);
    impinn_sfem_destroy(&s);
    return 0;
}
