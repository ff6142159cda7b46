/* ensemble: Monte-Carlo over random cloths. For M realizations of the scene's Gaussian random
   field (grf_seed = seed0 + i: same statistics, different cloth) it runs the SFEM to T and
   sets each realization's pattern statistics of V at T (mean, std, area fraction V > 0.1,
   dominant wavelength) beside its curvature statistics (K, H, det g, area). One CSV row per
   realization and an SVG summary.
     build/ensemble [scene] [--members M] [--n N] [--dt DT] [--T T] [--seed0 S] [--out DIR]
     mpirun -np P build_mpi/ensemble ...   (the same program under make mpi)
   With MPI, rank r runs realizations r, r + P, ... and rank 0 gathers and writes. A
   realization that fails (bad geometry, a diverging solve) is reported in its row (ok = 0
   and the message) and skipped; --fail K corrupts realization K's cloth to show it. */
#define IMPINN_IMPLEMENTATION
#include "impinn.h"
#include "common.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#ifdef WITH_MPI
#include <mpi.h>
#endif

#define COLUMNS "index,grf_seed,ok,K_std,K_min,K_max,H_std,detg_mean,detg_max,area,V_mean," \
                "V_std,V_area_fraction,wavelength,peak_fraction,balance_residual_rel,seconds"
enum { NF = 17, MSG = sizeof(((impinn_error *)0)->message), GRID = 128 };

/* Realization i of `base`: its own cloth, the SFEM to T, the COLUMNS into f[0..NF) and, when
   it fails, the reason into message[0..MSG). */
static void run_member(const impinn_scene *base, int i, uint64_t seed, int corrupt,
                       const impinn_sfem_config *opt, double *f, char *message)
{
    static double V[GRID * GRID]; /* one realization at a time per process */
    impinn_scene s = *base;
    impinn_geometry_stats gs;
    impinn_pattern_stats ps;
    impinn_sfem fem;
    impinn_metric_grid g;
    impinn_error err;
    double t0 = impinn_seconds();
    int ok;
    memset(&fem, 0, sizeof fem);
    memset(&g, 0, sizeof g);
    f[0] = i;
    f[1] = (double)seed;
    s.grf_seed = seed;
    if (corrupt) s.grf_sigma = 1e300; /* a broken cloth: the scene check rejects it */
    ok = impinn_scene_prepare(&s, &err) == IMPINN_OK &&
         impinn_geometry_statistics(&s, 256, &gs, &err) == IMPINN_OK &&
         impinn_sfem_create(&fem, &s, opt, &err) == IMPINN_OK &&
         impinn_sfem_advance_to(&fem, s.T, &err) == IMPINN_OK &&
         impinn_metric_grid_create(&g, &s, GRID, &err) == IMPINN_OK;
    if (ok) {
        impinn_sfem_eval_grid(&fem, &g, NULL, V);
        ok = impinn_pattern_statistics(V, &g, 0.1, &ps, &err) == IMPINN_OK;
    }
    if (ok) {
        const double row[] = {gs.K.std,  gs.K.min,          gs.K.max,   gs.H.std,
                              gs.det_g.mean, gs.det_g.max,  gs.area,    ps.mean,
                              ps.std,    ps.area_fraction,  ps.wavelength, ps.peak_fraction,
                              impinn_sfem_mass_balance(&fem).residual_rel};
        memcpy(f + 3, row, sizeof row);
        f[2] = 1;
    } else { /* statistics NaN ("nan" in the CSV), the reason in the message */
        int k;
        for (k = 3; k < 16; ++k) f[k] = NAN;
        memcpy(message, err.message, MSG);
    }
    f[16] = impinn_seconds() - t0;
    impinn_sfem_destroy(&fem);
    impinn_metric_grid_destroy(&g);
}

/* Over the ok rows: mean and standard deviation of column c, and its Pearson correlation
   with the std of K (column 3): "mean +- std (r = ...)". */
static void summarize(const double *f, int M, int c, const char *name)
{
    double n = 0, mx = 0, my = 0, sxx = 0, syy = 0, sxy = 0;
    int i;
    for (i = 0; i < M; ++i)
        if (f[i * NF + 2] == 1) {
            n++;
            mx += f[i * NF + 3];
            my += f[i * NF + c];
        }
    if (n < 2) return;
    mx /= n;
    my /= n;
    for (i = 0; i < M; ++i)
        if (f[i * NF + 2] == 1) {
            double dx = f[i * NF + 3] - mx, dy = f[i * NF + c] - my;
            sxx += dx * dx;
            syy += dy * dy;
            sxy += dx * dy;
        }
    printf("ensemble: %-22s %.4g +- %.2g (std over realizations), r with std K = %.2f\n", name,
           my, sqrt(syy / (n - 1)), sxx > 0 && syy > 0 ? sxy / sqrt(sxx * syy) : 0.0);
}

/* Rank 0 writes the CSV and the SVG (values / ensemble mean against the std of K). */
static int write_outputs(const char *dir, const double *f, const char *msg, int M,
                         impinn_error *err)
{
    static const int cols[3] = {12, 13, 11};
    static const char *names[3] = {"area fraction V > 0.1", "wavelength", "std V"};
    char path[1200];
    double *x = (double *)calloc((size_t)M * 4, sizeof(double)), *y = x + M;
    impinn_plot plot;
    ex_csv csv;
    int i, k, n = 0, j;
    const char *c;
    snprintf(path, sizeof path, "%s/ensemble.csv", dir);
    if (!x || !ex_csv_open(&csv, path, COLUMNS ",message")) {
        free(x);
        return 0;
    }
    for (i = 0; i < M; ++i) {
        const double *row = f + (size_t)i * NF;
        for (k = 0; k < NF; ++k) fprintf(csv.f, k < 3 ? "%.0f," : "%.9g,", row[k]);
        fputc('"', csv.f);
        for (c = msg + (size_t)i * MSG; *c; ++c) fprintf(csv.f, *c == '"' ? "\"\"" : "%c", *c);
        fputs("\"\n", csv.f);
        if (row[2] == 1) x[n++] = row[3];
    }
    if (!ex_csv_commit(&csv)) {
        free(x);
        return 0;
    }
    impinn_plot_init(&plot, "ENSEMBLE: PATTERN VS CURVATURE", "std of Gaussian curvature K",
                     "value / ensemble mean");
    for (k = 0; k < 3; ++k) {
        double mean = 0;
        for (i = 0, j = 0; i < M; ++i)
            if (f[i * NF + 2] == 1) mean += (y[k * M + j++] = f[i * NF + cols[k]]) / n;
        for (j = 0; j < n; ++j) y[k * M + j] = mean != 0 ? y[k * M + j] / mean : 0;
        j = impinn_plot_add(&plot, names[k], n, x, y + k * M);
        plot.series[j].markers = plot.series[j].no_line = 1;
    }
    snprintf(path, sizeof path, "%s/ensemble.svg", dir);
    k = impinn_plot_write_svg(path, &plot, err) == IMPINN_OK;
    free(x);
    return k;
}

static void usage(void)
{
    printf("usage: ensemble [scene] [--members M] [--n N] [--dt DT] [--T T] [--seed0 S] "
           "[--out DIR] [--fail K]\n"
           "  scene        scene file (default: the embedded cloth)\n"
           "  --members M  realizations, grf_seed = seed0 .. seed0 + M - 1 (default 8)\n"
           "  --n N        SFEM vertices per side (default 128)\n"
           "  --dt DT      SFEM time step (default 1)\n"
           "  --T T        end time (default: the scene's)\n"
           "  --seed0 S    first grf_seed (default 1)\n"
           "  --out DIR    folder of ensemble.csv and ensemble.svg (default out/ensemble)\n"
           "  --fail K     corrupt realization K's cloth (shows a failed row)\n");
}

/* Options into the arguments; returns 0 to run, -1 after --help, 2 on a bad argument. */
static int parse(int argc, char **argv, const char **scene_path, const char **out, long *M,
                 long *seed0, long *fail, double *T, impinn_sfem_config *opt)
{
    int i;
    for (i = 1; i < argc; ++i) {
        const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : "";
        char *end;
        double x = strtod(v, &end);
        int num = end != v && !*end;
        if (!strcmp(a, "--help") || !strcmp(a, "-h")) return -1;
        if (a[0] != '-' && !*scene_path) {
            *scene_path = a;
            continue;
        }
        ++i; /* every option takes a value */
        if (!strcmp(a, "--members") && num && x >= 1 && x <= 100000) *M = (long)x;
        else if (!strcmp(a, "--n") && num && x >= 2 && x <= 4096) opt->n = (int)x;
        else if (!strcmp(a, "--dt") && num && x > 0) opt->dt = x;
        else if (!strcmp(a, "--T") && num && x > 0) *T = x;
        else if (!strcmp(a, "--seed0") && num && x >= 0 && x < 1e15) *seed0 = (long)x;
        else if (!strcmp(a, "--fail") && num) *fail = (long)x;
        else if (!strcmp(a, "--out") && *v) *out = v;
        else {
            fprintf(stderr, "ensemble: bad argument '%s %s' (see --help)\n", a, v);
            return 2;
        }
    }
    return 0;
}

int main(int argc, char **argv)
{
    const char *scene_path = NULL, *out = "out/ensemble";
    long M = 8, seed0 = 1, fail = -1;
    int rank = 0, P = 1, i, ok = 0, status;
    double T = 0, t0, wall, *f = NULL;
    char *msg = NULL;
    impinn_scene scene;
    impinn_sfem_config opt;
    impinn_error err;
#ifdef WITH_MPI
    MPI_Init(&argc, &argv);
    MPI_Comm_rank(MPI_COMM_WORLD, &rank);
    MPI_Comm_size(MPI_COMM_WORLD, &P);
#endif
    impinn_sfem_config_init(&opt);
    opt.n = 128;
    status = parse(argc, argv, &scene_path, &out, &M, &seed0, &fail, &T, &opt);
    if (status < 0 && rank == 0) usage();
    if (status == 0) {
        impinn_result r = scene_path ? impinn_scene_load(&scene, scene_path, &err)
                                     : impinn_scene_init_cloth(&scene, &err);
        if (r == IMPINN_OK && T > 0) scene.T = T;
        if (r != IMPINN_OK || (rank == 0 && impinn_make_dirs(out, &err) != IMPINN_OK)) {
            fprintf(stderr, "ensemble: %s\n", err.message);
            status = 1;
        }
        f = (double *)calloc((size_t)M * NF, sizeof(double));
        msg = (char *)calloc((size_t)M * MSG, 1);
        if (!f || !msg) status = 1;
    }
#ifdef WITH_MPI /* any rank's problem stops all */
    MPI_Allreduce(MPI_IN_PLACE, &status, 1, MPI_INT, MPI_MAX, MPI_COMM_WORLD);
#endif
    if (status == 0) {
        t0 = impinn_seconds();
        for (i = rank; i < M; i += P)
            run_member(&scene, i, (uint64_t)(seed0 + i), i == fail, &opt, f + (size_t)i * NF,
                       msg + (size_t)i * MSG);
#ifdef WITH_MPI /* each row is one rank's and zero on the others: a sum (an or) gathers it */
        MPI_Reduce(rank ? f : MPI_IN_PLACE, f, (int)(M * NF), MPI_DOUBLE, MPI_SUM, 0,
                   MPI_COMM_WORLD);
        MPI_Reduce(rank ? msg : MPI_IN_PLACE, msg, (int)(M * MSG), MPI_BYTE, MPI_BOR, 0,
                   MPI_COMM_WORLD);
#endif
        wall = impinn_seconds() - t0;
    }
    for (i = 0; status == 0 && rank == 0 && i < M; ++i) {
        const double *row = f + (size_t)i * NF;
        ok += row[2] == 1;
        if (row[2] == 1)
            printf("ensemble: %3d  grf_seed %-4.0f std K %7.1f  area %.4f | V: std %.4f  area "
                   "fraction %.3f  wavelength %.4f | %.2f s\n", i, row[1], row[3], row[9],
                   row[11], row[12], row[13], row[16]);
        else
            printf("ensemble: %3d  grf_seed %-4.0f FAILED, skipped: %s\n", i, row[1],
                   msg + (size_t)i * MSG);
    }
    if (status == 0 && rank == 0) {
        printf("ensemble: %d of %ld realizations ok, %d ranks, %.2f s wall, %.3f s per "
               "realization\n", ok, M, P, wall, wall / M);
        summarize(f, (int)M, 12, "area fraction V > 0.1");
        summarize(f, (int)M, 13, "wavelength");
        summarize(f, (int)M, 11, "std V");
        if (!write_outputs(out, f, msg, (int)M, &err)) {
            fprintf(stderr, "ensemble: cannot write %s/ensemble.csv or .svg\n", out);
            status = 1;
        } else {
            printf("ensemble: wrote %s/ensemble.csv and %s/ensemble.svg\n", out, out);
            if (ok == 0) status = 3;
        }
    }
    free(f);
    free(msg);
#ifdef WITH_MPI
    MPI_Finalize();
#endif
    return status < 0 ? 0 : status;
}
