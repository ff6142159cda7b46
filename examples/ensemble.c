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

#ifdef WITH_MPI /* ON_MPI(code): code only in the MPI build (make mpi) */
#include <mpi.h>
#define ON_MPI(code) code
#else
#define ON_MPI(code)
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
    int k, ok;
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
    if (ok) impinn_sfem_eval_grid(&fem, &g, NULL, V);
    if (ok && impinn_pattern_statistics(V, &g, 0.1, &ps, &err) == IMPINN_OK) {
        const double row[] = {gs.K.std,  gs.K.min,          gs.K.max,   gs.H.std,
                              gs.det_g.mean, gs.det_g.max,  gs.area,    ps.mean,
                              ps.std,    ps.area_fraction,  ps.wavelength, ps.peak_fraction,
                              impinn_sfem_mass_balance(&fem).residual_rel};
        memcpy(f + 3, row, sizeof row);
        f[2] = 1;
    } else { /* statistics NaN ("nan" in the CSV), the reason in the message */
        for (k = 3; k < 16; ++k) f[k] = NAN;
        memcpy(message, err.message, MSG);
    }
    f[16] = impinn_seconds() - t0;
    impinn_sfem_destroy(&fem);
    impinn_metric_grid_destroy(&g);
}

/* The pattern statistics set beside the std of K (column 3): their columns and names. */
static const int stat_col[3] = {12, 13, 11};
static const char *stat_name[3] = {"area fraction V > 0.1", "wavelength", "std V"};

/* "mean +- std" of y[0..n) and its Pearson correlation with x, the std of K. */
static void summarize(const double *x, const double *y, int n, const char *name)
{
    double mx = 0, my = 0, sxx = 0, syy = 0, sxy = 0;
    int i;
    if (n < 2) return;
    for (i = 0; i < n; ++i) mx += x[i], my += y[i];
    mx /= n, my /= n;
    for (i = 0; i < n; ++i) {
        double dx = x[i] - mx, dy = y[i] - my;
        sxx += dx * dx, syy += dy * dy, sxy += dx * dy;
    }
    printf("ensemble: %-22s %.4g +- %.2g (std over realizations), r with std K = %.2f\n", name,
           my, sqrt(syy / (n - 1)), sxx > 0 && syy > 0 ? sxy / sqrt(sxx * syy) : 0.0);
}

/* Rank 0 writes the CSV of all M rows and the SVG of the n ok ones: y[k M ..], each divided
   by its ensemble mean, against x, the std of K. */
static int write_outputs(const char *dir, const double *f, const char *msg, int M,
                         const double *x, double *y, int n, impinn_error *err)
{
    char path[1200];
    impinn_plot plot;
    ex_csv csv;
    int i, k;
    const char *c;
    snprintf(path, sizeof path, "%s/ensemble.csv", dir);
    if (!ex_csv_open(&csv, path, COLUMNS ",message")) return 0;
    for (i = 0; i < M; ++i) {
        for (k = 0; k < NF; ++k) fprintf(csv.f, k < 3 ? "%.0f," : "%.9g,", f[(size_t)i * NF + k]);
        fputc('"', csv.f);
        for (c = msg + (size_t)i * MSG; *c; ++c) fprintf(csv.f, *c == '"' ? "\"\"" : "%c", *c);
        fputs("\"\n", csv.f);
    }
    if (!ex_csv_commit(&csv)) return 0;
    impinn_plot_init(&plot, "ENSEMBLE: PATTERN VS CURVATURE", "std of Gaussian curvature K",
                     "value / ensemble mean");
    for (k = 0; k < 3; ++k) {
        double mean = 0, *yk = y + (size_t)k * M;
        for (i = 0; i < n; ++i) mean += yk[i] / n;
        for (i = 0; i < n; ++i) yk[i] = mean != 0 ? yk[i] / mean : 0;
        i = impinn_plot_add(&plot, stat_name[k], n, x, yk);
        plot.series[i].markers = plot.series[i].no_line = 1;
    }
    snprintf(path, sizeof path, "%s/ensemble.svg", dir);
    return impinn_plot_write_svg(path, &plot, err) == IMPINN_OK;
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

int main(int argc, char **argv)
{
    const char *scene_path = NULL, *out = "out/ensemble";
    long M = 8, seed0 = 1, fail = -1;
    int rank = 0, P = 1, i, k, n = 0, status;
    double T = 0, t0, wall = 0, *f = NULL, *ok_rows = NULL;
    char *msg = NULL;
    impinn_scene scene;
    impinn_sfem_config opt;
    impinn_error err;
    ON_MPI(MPI_Init(&argc, &argv); MPI_Comm_rank(MPI_COMM_WORLD, &rank);
           MPI_Comm_size(MPI_COMM_WORLD, &P));
    impinn_sfem_config_init(&opt);
    opt.n = 128;
    for (i = 1, status = 0; i < argc && status == 0; ++i) {
        const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : "";
        char *end;
        double x = strtod(v, &end);
        int num = end != v && !*end, takes_value = a[0] == '-' || scene_path != NULL;
        if (!strcmp(a, "--help") || !strcmp(a, "-h")) status = -1;
        else if (!takes_value) scene_path = a;
        else if (!strcmp(a, "--members") && num && x >= 1 && x <= 100000) M = (long)x;
        else if (!strcmp(a, "--n") && num && x >= 2 && x <= 4096) opt.n = (int)x;
        else if (!strcmp(a, "--dt") && num && x > 0) opt.dt = x;
        else if (!strcmp(a, "--T") && num && x > 0) T = x;
        else if (!strcmp(a, "--seed0") && num && x >= 0 && x < 1e15) seed0 = (long)x;
        else if (!strcmp(a, "--fail") && num) fail = (long)x;
        else if (!strcmp(a, "--out") && *v) out = v;
        else status = (fprintf(stderr, "ensemble: bad argument '%s %s' (see --help)\n", a, v), 2);
        i += takes_value; /* every option takes a value */
    }
    if (status < 0 && rank == 0) usage();
    if (status == 0) {
        if ((scene_path ? impinn_scene_load(&scene, scene_path, &err)
                        : impinn_scene_init_cloth(&scene, &err)) != IMPINN_OK)
            status = ex_fail("ensemble", &err);
        else if (rank == 0 && !ex_make_dirs("ensemble", out))
            status = 1;
        if (T > 0) scene.T = T;
        f = (double *)calloc((size_t)M * NF, sizeof(double));
        msg = (char *)calloc((size_t)M * MSG, 1);
        ok_rows = (double *)calloc((size_t)M * 4, sizeof(double)); /* std K, 3 statistics */
        if (!f || !msg || !ok_rows) status = 1;
    }
    /* any rank's problem stops all */
    ON_MPI(MPI_Allreduce(MPI_IN_PLACE, &status, 1, MPI_INT, MPI_MAX, MPI_COMM_WORLD));
    if (status == 0) {
        t0 = impinn_seconds();
        for (i = rank; i < M; i += P)
            run_member(&scene, i, (uint64_t)(seed0 + i), i == fail, &opt, f + (size_t)i * NF,
                       msg + (size_t)i * MSG);
        /* each row is one rank's and zero on the others: a sum (an or) gathers it */
        ON_MPI(MPI_Reduce(rank ? f : MPI_IN_PLACE, f, (int)(M * NF), MPI_DOUBLE, MPI_SUM, 0,
                          MPI_COMM_WORLD);
               MPI_Reduce(rank ? msg : MPI_IN_PLACE, msg, (int)(M * MSG), MPI_BYTE, MPI_BOR, 0,
                          MPI_COMM_WORLD));
        wall = impinn_seconds() - t0;
    }
    for (i = 0; status == 0 && rank == 0 && i < M; ++i) {
        const double *row = f + (size_t)i * NF;
        if (row[2] != 1) {
            printf("ensemble: %3d  grf_seed %-4.0f FAILED, skipped: %s\n", i, row[1],
                   msg + (size_t)i * MSG);
            continue;
        }
        printf("ensemble: %3d  grf_seed %-4.0f std K %7.1f  area %.4f | V: std %.4f  area "
               "fraction %.3f  wavelength %.4f | %.2f s\n", i, row[1], row[3], row[9], row[11],
               row[12], row[13], row[16]);
        ok_rows[n] = row[3]; /* std K and the statistics set beside it */
        for (k = 0; k < 3; ++k) ok_rows[(k + 1) * M + n] = row[stat_col[k]];
        n++;
    }
    if (status == 0 && rank == 0) {
        printf("ensemble: %d of %ld realizations ok, %d ranks, %.2f s wall, %.3f s per "
               "realization\n", n, M, P, wall, wall / M);
        for (k = 0; k < 3; ++k) summarize(ok_rows, ok_rows + (k + 1) * M, n, stat_name[k]);
        if (!write_outputs(out, f, msg, (int)M, ok_rows, ok_rows + M, n, &err)) {
            fprintf(stderr, "ensemble: cannot write %s/ensemble.csv or .svg\n", out);
            status = 1;
        } else {
            printf("ensemble: wrote %s/ensemble.csv and %s/ensemble.svg\n", out, out);
            if (n == 0) status = 3;
        }
    }
    free(f), free(msg), free(ok_rows);
    ON_MPI(MPI_Finalize());
    return status < 0 ? 0 : status;
}
