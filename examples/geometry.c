/* geometry: the cloth's Table-2 statistics next to the paper's, and 512 x 512 heat maps of z, K,
   det g and the potential phi over the parametric square (the paper's geometry figures).

   usage: build/geometry [scene-file] [--n N] [--out DIR]
     scene-file  a scene text file (default: the embedded default cloth)
     --n N       statistics grid, N x N cell centres (default 1000)
     --out DIR   where the PNGs go (default out/geometry; created if missing) */
#define IMPINN_IMPLEMENTATION
#include "impinn.h"
#include "common.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static void usage(FILE *f)
{
    fprintf(f, "usage: geometry [scene-file] [--n N] [--out DIR]\n"
               "  scene-file  scene text (default: the embedded default cloth)\n"
               "  --n N       statistics grid N x N, 2..100000 (default 1000)\n"
               "  --out DIR   directory for z.png, K.png, det_g.png, phi.png "
               "(default out/geometry)\n");
}

/* The command line: which scene, how fine a statistics grid, where the maps go. */
typedef struct options {
    const char *scene_path, *out;
    long n;
} options;

/* Reads the flags into *o; returns -1 to go on, else the exit status (0 after --help). */
static int parse_options(int argc, char **argv, options *o)
{
    int i;
    o->scene_path = NULL, o->out = "out/geometry", o->n = 1000;
    for (i = 1; i < argc; ++i) {
        if (!strcmp(argv[i], "--help") || !strcmp(argv[i], "-h")) {
            usage(stdout);
            return 0;
        } else if (!strcmp(argv[i], "--n")) {
            char *end;
            if (i + 1 >= argc) {
                fprintf(stderr, "geometry: --n needs a value\n");
                return 2;
            }
            errno = 0;
            o->n = strtol(argv[++i], &end, 10);
            if (errno || end == argv[i] || *end || o->n < 2 || o->n > 100000) {
                fprintf(stderr, "geometry: --n '%s': need an integer in 2..100000\n", argv[i]);
                return 2;
            }
        } else if (!strcmp(argv[i], "--out")) {
            if (i + 1 >= argc || !argv[i + 1][0]) {
                fprintf(stderr, "geometry: --out needs a directory\n");
                return 2;
            }
            o->out = argv[++i];
        } else if (argv[i][0] == '-' && argv[i][1]) {
            fprintf(stderr, "geometry: unknown option '%s' (try --help)\n", argv[i]);
            return 2;
        } else if (o->scene_path) {
            fprintf(stderr, "geometry: more than one scene file ('%s', '%s')\n", o->scene_path,
                    argv[i]);
            return 2;
        } else {
            o->scene_path = argv[i];
        }
    }
    return -1;
}

/* One Table-2 row: ours, the paper's, and our std over the paper's. */
static void row(const char *name, impinn_field_stats s, const double paper[4])
{
    printf("%-6s %10.4g %10.4g %10.4g %10.4g | %9.6g %9.6g %9.6g %9.6g | %6.2f\n", name, s.mean,
           s.std, s.min, s.max, paper[0], paper[1], paper[2], paper[3], s.std / paper[1]);
}

/* Our statistics beside the paper's Table 2, row by row. */
static void print_table(const impinn_geometry_stats *st)
{
    /* The paper's Table 2: mean, std, min, max of z, K, H, det g; surface area. */
    static const double pz[4] = {0.003, 0.038, -0.114, 0.117};
    static const double pk[4] = {-3.75, 447.77, -2489.06, 3580.99};
    static const double ph[4] = {0.16, 14.45, -59.93, 58.20};
    static const double pd[4] = {2.62, 1.29, 1.00, 8.50};
    const double parea = 1.62;
    printf("%-6s %10s %10s %10s %10s | %9s %9s %9s %9s | %6s\n", "", "mean", "std", "min",
           "max", "paper", "std", "min", "max", "std/p");
    row("z", st->z, pz);
    row("K", st->K, pk);
    row("H", st->H, ph);
    row("det g", st->det_g, pd);
    printf("%-6s %10.4g %32s | %9.6g %29s | %6.2f\n\n", "area", st->area, "", parea, "",
           st->area / parea);
}

/* Heat maps of z, K, det g and phi on a px x px grid of cell centres. K is dominated by a few
   sharp GRF peaks, so its colours are clipped to +-3 std (said in the title); the others use
   their data range. Returns 0 on success. */
static int write_maps(const impinn_scene *scene, const char *dir, int px)
{
    static const char *const file[4] = {"z.png", "K.png", "det_g.png", "phi.png"};
    const char *title[4] = {"z", "K (clipped to +-3 std)", "det g", NULL};
    char phi_title[96];
    double *f[4], s1 = 0.0, s2 = 0.0, np = (double)px * px;
    int i, j, k, rc = 0;
    impinn_error err;
    snprintf(phi_title, sizeof phi_title, "phi = cos(2 pi %d u) sin(2 pi %d v), eps = %g",
             scene->potential_p, scene->potential_q, scene->potential_eps);
    title[3] = phi_title;
    for (k = 0; k < 4; ++k) f[k] = (double *)malloc(sizeof(double) * (size_t)px * px);
    if (!f[0] || !f[1] || !f[2] || !f[3]) {
        fprintf(stderr, "geometry: out of memory for %d x %d maps\n", px, px);
        rc = 1;
    }
    for (j = 0; j < px && !rc; ++j) {
        for (i = 0; i < px; ++i) {
            double u = (i + 0.5) / px, v = (j + 0.5) / px;
            size_t at = (size_t)j * px + i;
            impinn_geom g;
            impinn_geometry(scene, u, v, &g);
            f[0][at] = g.z, f[1][at] = g.K, f[2][at] = g.det_g;
            f[3][at] = impinn_potential(scene, u, v);
            s1 += g.K, s2 += g.K * g.K;
        }
    }
    for (k = 0; k < 4 && !rc; ++k) {
        char path[1100];
        double lo = 0.0, hi = 0.0;
        if (k == 1) { /* symmetric about 0 so the sign of K reads off the colour */
            double sd = sqrt(fmax(s2 / np - (s1 / np) * (s1 / np), 0.0));
            lo = -3.0 * sd, hi = 3.0 * sd;
        }
        if (k != 1 || hi == 0.0) impinn_field_range(f[k], (size_t)px * px, &lo, &hi);
        snprintf(path, sizeof path, "%s/%s", dir, file[k]);
        if (impinn_heatmap_write(path, f[k], px, px, lo, hi, title[k], &err) != IMPINN_OK) {
            fprintf(stderr, "geometry: %s\n", err.message);
            rc = 1;
        } else {
            printf("wrote %s/%-9s colours [%10.4g, %10.4g]  %s\n", dir, file[k], lo, hi,
                   title[k]);
        }
    }
    for (k = 0; k < 4; ++k) free(f[k]);
    return rc;
}

int main(int argc, char **argv)
{
    options o;
    impinn_scene scene;
    impinn_error err;
    impinn_geometry_stats st;
    char fx[128];
    double t0;
    int rc = parse_options(argc, argv, &o);
    if (rc >= 0) return rc;

    if ((rc = ex_scene("geometry", o.scene_path, NULL, 0, &scene)) != 0) return rc;
    printf("geometry: scene %s, effects %s, grid %ld x %ld\n",
           o.scene_path ? o.scene_path : "<default cloth>",
           impinn_scene_effects_string(&scene, fx, sizeof fx), o.n, o.n);

    t0 = impinn_seconds();
    if (impinn_geometry_statistics(&scene, (int)o.n, &st, &err) != IMPINN_OK) {
        fprintf(stderr, "geometry: %s\n", err.message);
        return 1;
    }
    printf("statistics in %.2f s (cell centres, population std)\n\n", impinn_seconds() - t0);
    print_table(&st);

    if (impinn_make_dirs(o.out, NULL) != IMPINN_OK) {
        fprintf(stderr, "geometry: cannot create directory '%s'\n", o.out);
        return 1;
    }
    return write_maps(&scene, o.out, 512);
}
