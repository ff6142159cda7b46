/* sfem: the SFEM reference on a scene, on the lifted (and intrinsically flipped) grid, with a
   first- or second-order IMEX scheme, fixed or adaptive steps. Prints mesh quality, step
   statistics, CG iterations and the mass figures; writes heat maps of U and V at t = 0, T/4,
   T/2, 3T/4, T, a VTK of the surface with U and V at T and a mass-balance CSV (every ~T/200)
   into DIR.

   usage: build/sfem [scene] [--n N] [--dt DT] [--T T] [--out DIR] [--scheme S] [--tol TOL]
                     [--threads N] [--delaunay 0|1|2] */
#define IMPINN_IMPLEMENTATION
#include "impinn.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define GRID 256 /* metric and picture grid: GRID x GRID cell centres */

static void usage(FILE *f)
{
    fprintf(f, "usage: sfem [scene] [--n N] [--dt DT] [--T T] [--out DIR] [--scheme S] "
               "[--tol TOL] [--threads N] [--delaunay D]\n"
               "  scene        scene text file (default: the embedded default scene)\n"
               "  --n N        vertices per side, 2..4096 (default 200: 40,000 vertices)\n"
               "  --dt DT      time step > 0 (default 1; with --tol the first step)\n"
               "  --T T        final time > 0 (default: the scene's T)\n"
               "  --out DIR    output directory (default out/sfem; created if missing)\n"
               "  --scheme S   imex (default) or linearized (first order), sbdf2 or cnab2 "
               "(second)\n"
               "  --tol TOL    adaptive steps: relative local error per step (default 0: "
               "fixed dt)\n"
               "  --threads N  OpenMP threads of the step (make OMP=1; default 0: all)\n"
               "  --delaunay D 1 flips + boundary clamp (default), 2 flips only, 0 lifted grid\n");
}


/* A number in [lo, hi] (an integer when integral is set). Returns 0 after a message. */
static int parse_num(const char *opt, const char *v, double lo, double hi, int integral,
                     double *out)
{
    char *end;
    double x;
    if (!v) return fprintf(stderr, "sfem: %s needs a value\n", opt), 0;
    errno = 0;
    x = strtod(v, &end);
    if (errno || end == v || *end || !(x >= lo && x <= hi) || (integral && x != floor(x)))
        return fprintf(stderr, "sfem: %s '%s': need a%s number in [%g, %g]\n", opt, v,
                       integral ? "n integral" : "", lo, hi), 0;
    *out = x;
    return 1;
}

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

/* Heat maps of U and V sampled on the grid at the current time. */
static int write_maps(const impinn_sfem *s, const impinn_metric_grid *g, const char *dir,
                      double *U, double *V)
{
    char path[1100], title[64];
    impinn_error err;
    int k;
    impinn_sfem_sample(s, g, U, V);
    for (k = 0; k < 2; ++k) {
        snprintf(path, sizeof path, "%s/%s_t%06.0f.png", dir, k ? "V" : "U", s->t);
        snprintf(title, sizeof title, "%s AT T = %g", k ? "V" : "U", s->t);
        if (impinn_heatmap_write(path, k ? V : U, GRID, GRID, 0.0, 0.0, title, &err)) {
            fprintf(stderr, "sfem: %s\n", err.message);
            return 0;
        }
    }
    return 1;
}

/* VTK of the lifted surface (the parametric triangulation, flat facets) with U and V. */
static int write_vtk(const impinn_sfem *s, const char *dir)
{
    const int n = s->n, nt = 2 * (n - 1) * (n - 1);
    int *tri = (int *)malloc(sizeof(int) * 3 * (size_t)nt), i, j, c = 0, ok = 0;
    double *xyz = (double *)malloc(sizeof(double) * 3 * (size_t)s->nv);
    const char *names[2] = {"U", "V"};
    const double *fields[2];
    char path[1100];
    impinn_error err;
    fields[0] = s->U, fields[1] = s->V;
    snprintf(path, sizeof path, "%s/sfem.vtk", dir);
    if (tri && xyz) {
        for (j = 0; j < n - 1; ++j)
            for (i = 0; i < n - 1; ++i, c += 6) {
                int a = j * n + i;
                tri[c] = a, tri[c + 1] = a + 1, tri[c + 2] = a + n + 1;
                tri[c + 3] = a, tri[c + 4] = a + n + 1, tri[c + 5] = a + n;
            }
        for (i = 0; i < s->nv; ++i)
            xyz[3 * i] = (i % n) / (n - 1.0), xyz[3 * i + 1] = (i / n) / (n - 1.0),
                    xyz[3 * i + 2] = s->z[i];
        ok = impinn_vtk_write(path, s->nv, xyz, nt, tri, 2, names, fields, &err) == IMPINN_OK;
        if (!ok) fprintf(stderr, "sfem: %s\n", err.message);
    } else {
        fprintf(stderr, "sfem: out of memory for %s\n", path);
    }
    free(tri), free(xyz);
    return ok;
}

int main(int argc, char **argv)
{
    const char *scene_path = NULL, *out = "out/sfem";
    static const char *schemes[4] = {"imex", "linearized", "sbdf2", "cnab2"};
    double n = 200, dt = 1.0, T = -1.0, dl = 1, tol = 0, th = 0, *U, *V, *times, t_map, mean_it;
    double t_csv;
    impinn_scene scene;
    impinn_sfem_options opt;
    impinn_sfem s;
    impinn_metric_grid g;
    impinn_mass_balance mb;
    impinn_sfem_balance b;
    impinn_error err;
    char fx[160], path[1100];
    long maps = 0, nt = 0, cap = 1024;
    int i, ok = 1, scheme = 0;
    FILE *csv;
    for (i = 1; i < argc; ++i) {
        const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (!strcmp(a, "--help") || !strcmp(a, "-h")) return usage(stdout), 0;
        else if (!strcmp(a, "--n")) ok = parse_num(a, v, 2, 4096, 1, &n), ++i;
        else if (!strcmp(a, "--dt")) ok = parse_num(a, v, 1e-12, 1e9, 0, &dt), ++i;
        else if (!strcmp(a, "--T")) ok = parse_num(a, v, 1e-12, 1e9, 0, &T), ++i;
        else if (!strcmp(a, "--delaunay")) ok = parse_num(a, v, 0, 2, 1, &dl), ++i;
        else if (!strcmp(a, "--tol")) ok = parse_num(a, v, 0, 0.5, 0, &tol), ++i;
        else if (!strcmp(a, "--threads")) ok = parse_num(a, v, 0, 1024, 1, &th), ++i;
        else if (!strcmp(a, "--out") && v && *v) out = v, ++i;
        else if (!strcmp(a, "--scheme") && v) {
            for (scheme = 3; scheme >= 0 && strcmp(v, schemes[scheme]); --scheme) {}
            if (scheme < 0)
                return fprintf(stderr, "sfem: --scheme '%s': need imex, linearized, sbdf2 or "
                                       "cnab2\n", v), 2;
            ++i;
        }
        else if (a[0] == '-')
            return fprintf(stderr, "sfem: bad option or value at '%s' (see --help)\n", a), 2;
        else if (!scene_path) scene_path = a;
        else return fprintf(stderr, "sfem: more than one scene ('%s')\n", a), 2;
        if (!ok) return 2;
    }
    impinn_sfem_options_defaults(&opt);
    opt.scheme = (impinn_sfem_scheme)scheme;
    opt.tol = tol;
    opt.threads = (int)th;
    impinn_scene_defaults(&scene);
    if ((scene_path ? impinn_scene_load(&scene, scene_path, &err)
                    : impinn_scene_default(&scene, &err)) != IMPINN_OK)
        return fprintf(stderr, "sfem: %s\n", err.message), 1;
    if (T > 0) scene.T = T;
    opt.n = (int)n;
    opt.dt = dt;
    opt.delaunay = (int)dl;
    if (tol <= 0 && scene.T / dt > 1e7)
        return fprintf(stderr, "sfem: T/dt = %.3g steps is too many\n", scene.T / dt), 2;
    printf("sfem: scene %s, effects %s, n %d (%d vertices), dt %g, T %g, %s, tol %g, "
           "delaunay %d\n", scene_path ? scene_path : "<default>",
           impinn_scene_effects_string(&scene, fx, sizeof fx), opt.n, opt.n * opt.n, dt, scene.T,
           schemes[scheme], tol, opt.delaunay);
    if (impinn_sfem_init(&s, &scene, &opt, &err) != IMPINN_OK ||
        impinn_metric_grid_init(&g, &scene, GRID, &err) != IMPINN_OK)
        return fprintf(stderr, "sfem: %s\n", err.message), 1;
    printf("mesh: %d triangles, %d edges, angles %.2f..%.2f deg, area %.6f, mollify eps %g\n"
           "      negative cotangent weights: lifted grid %d -> in use %d (%d flips, %d boundary "
           "clamped), min weight %.3g\n", s.quality.triangles, s.quality.edges,
           s.quality.min_angle_deg, s.quality.max_angle_deg, s.quality.area,
           s.quality.mollify_eps, s.quality.negative_lifted, s.quality.negative_weights,
           s.quality.flips, s.quality.clamped, s.quality.min_weight);
    if (impinn_make_dirs(out, NULL) != IMPINN_OK) return fprintf(stderr, "sfem: cannot create '%s'\n", out), 1;
    snprintf(path, sizeof path, "%s/mass.csv.tmp", out); /* renamed to mass.csv when complete */
    U = (double *)malloc(sizeof(double) * GRID * GRID);
    V = (double *)malloc(sizeof(double) * GRID * GRID);
    times = (double *)malloc(sizeof(double) * (size_t)cap);
    csv = fopen(path, "w");
    if (!U || !V || !times || !csv) return fprintf(stderr, "sfem: cannot start (%s)\n", path), 1;
    fprintf(csv, "t,mass,drift,reaction,residual_rel,grid_mass,grid_drift,grid_residual_rel,"
                 "mean_V,min_U,min_V,cg_U,cg_V\n");
    impinn_mass_balance_init(&mb);
    t_map = t_csv = 0.0;
    for (;;) { /* a step at a time: k dt, or the controller's steps with the last landing on T */
        if (s.t >= t_csv - 1e-9 * dt || s.t >= scene.T) {
            double umin = 1e300, vmin = 1e300;
            impinn_sfem_sample(&s, &g, U, V);
            ok = impinn_mass_balance_add(&mb, &g, s.t, U, V, &err) == IMPINN_OK;
            for (i = 0; i < s.nv; ++i) umin = fmin(umin, s.U[i]), vmin = fmin(vmin, s.V[i]);
            b = impinn_sfem_mass_balance(&s);
            fprintf(csv, "%.10g,%.15g,%.6e,%.6e,%.3e,%.15g,%.6e,%.3e,%.8f,%.6e,%.6e,%d,%d\n", s.t,
                    b.mass, b.drift, b.reaction, b.residual_rel, mb.mass, mb.drift,
                    mb.residual_rel, impinn_metric_integral(V, &g) / g.area, umin, vmin,
                    s.last_iters[0], s.last_iters[1]);
            t_csv += scene.T / 200;
        }
        if (ok && s.t >= t_map - 1e-9 * dt) {
            b = impinn_sfem_mass_balance(&s);
            printf("t %8.2f  mean U %.5f  mean V %.5f  CG %d+%d it (residual %.1e)  step %.2f ms\n",
                   s.t, b.mass / s.quality.area, b.mass_V / s.quality.area, s.last_iters[0],
                   s.last_iters[1], fmax(s.last_resid[0], s.last_resid[1]),
                   1e3 * s.last_step_seconds);
            ok = write_maps(&s, &g, out, U, V);
            t_map = scene.T * (double)++maps / 4.0;
        }
        if (!ok || s.t >= scene.T) break;
        {
            const double sec0 = s.total_step_seconds, target = fmin(scene.T, (s.steps + 1) * dt);
            const long n0 = s.steps;
            if (tol > 0 && s.t + 2.0 * s.dt_next < scene.T) ok = !impinn_sfem_step(&s, 1, &err);
            else ok = !impinn_sfem_advance_to(&s, tol > 0 ? scene.T : target, &err);
            if (nt == cap && !(times = (double *)realloc(times, sizeof(double) * (cap *= 2))))
                return fprintf(stderr, "sfem: out of memory\n"), 1;
            times[nt++] = (s.total_step_seconds - sec0) / (double)(s.steps > n0 ? s.steps - n0 : 1);
        }
    }
    if (fclose(csv) != 0 || !ok) {
        remove(path); /* no half-written mass.csv */
        return fprintf(stderr, "sfem: %s\n", ok ? path : err.message), 1;
    }
    {
        char done[1100];
        snprintf(done, sizeof done, "%s/mass.csv", out);
        if (rename(path, done) != 0) return remove(path), fprintf(stderr, "sfem: %s\n", done), 1;
    }
    if (!write_vtk(&s, out)) return 1;
    qsort(times, (size_t)nt, sizeof(double), cmp_double);
    mean_it = (double)s.total_iters / (2.0 * (double)s.steps);
    b = impinn_sfem_mass_balance(&s);
    printf("steps %ld (%ld rejected), dt %.4g / %.4g / %.4g (min / mean / max): median %.3f ms, "
           "mean %.3f ms a step; CG %.2f iterations a solve (mean)\n", s.steps, s.rejected,
           s.dt_min_used, scene.T / (double)s.steps, s.dt_max_used, 1e3 * times[nt / 2],
           1e3 * s.total_step_seconds / (double)s.steps, mean_it);
    printf("mass (scheme, lumped dM): int U %.8f -> %.8f, drift %+.6e (%+.3f%%), "
           "balance residual %.2e of int|R_U|\n", s.mass0, b.mass, b.drift,
           100.0 * b.drift / s.mass0, b.residual_rel);
    printf("mass (metric grid %d^2, trapezoid over %d snapshots): drift %+.6e, balance residual "
           "%.2e of int|R_U|\n", GRID, mb.count, mb.drift, mb.residual_rel);
    printf("wrote %s/{U,V}_t*.png, %s/sfem.vtk, %s/mass.csv\n", out, out, out);
    free(U), free(V), free(times);
    impinn_metric_grid_free(&g);
    impinn_sfem_free(&s);
    return 0;
}
