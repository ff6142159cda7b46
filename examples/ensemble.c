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
#include "train_common.h"

#define COLUMNS "index,grf_seed,ok,K_std,K_min,K_max,H_std,detg_mean,detg_max,area,V_mean," \
                "V_std,V_area_fraction,wavelength,peak_fraction,balance_residual_rel,seconds"
enum { NF = 17, MSG = sizeof(((impinn_error *)0)->message), GRID = 128, MAX_M = 100000 };

/* Realization i of `base`: its own cloth, the SFEM to T, the COLUMNS into f[0..NF) and, when
   it fails, the reason into message[0..MSG). */
static void run_member(const impinn_scene *base, int i, uint64_t seed, int corrupt,
                       const impinn_sfem_config *opt, double *f, char *message)
{
    static double V[GRID * GRID]; /* one realization at a time per process */
    impinn_scene s = *base;
    impinn_geometry_stats gs;
    impinn_pattern_stats ps;
    impinn_sfem fem = {0}; /* zero: destroyed whatever happens */
    impinn_metric_grid g = {0};
    impinn_error err;
    double t0 = impinn_seconds();
    int k, ok;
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
        const double row[] = {1 /* ok */, gs.K.std, gs.K.min, gs.K.max, gs.H.std, gs.det_g.mean,
                              gs.det_g.max, gs.area, ps.mean, ps.std, ps.area_fraction,
                              ps.wavelength, ps.peak_fraction,
                              impinn_sfem_mass_balance(&fem).residual_rel};
        memcpy(f + 2, row, sizeof row);
    } else { /* statistics NaN ("nan" in the CSV), the reason in the message */
        for (k = 3; k < 16; ++k) f[k] = NAN;
        memcpy(message, err.message, MSG);
    }
    f[16] = impinn_seconds() - t0;
    impinn_sfem_destroy(&fem);
    impinn_metric_grid_destroy(&g);
}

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

/* Rank 0: a line per realization, the ok ones' figures, ensemble.csv and .svg; exit status. */
static int report(double (*f)[NF], char (*msg)[MSG], long M, int P, double wall, const char *out)
{
    static const int stat_col[3] = {12, 13, 11}; /* the statistics set beside std K (col. 3) */
    static const char *stat_name[3] = {"area fraction V > 0.1", "wavelength", "std V"};
    static double ok[4 * MAX_M]; /* the n ok ones' std K and 3 statistics: 4 columns of M */
    char path[1200];
    impinn_plot plot;
    ex_csv csv;
    int i, k, n = 0, written;
    for (i = 0; i < M; ++i) {
        const double *row = f[i];
        if (row[2] != 1) {
            printf("ensemble: %3d  grf_seed %-4.0f FAILED, skipped: %s\n", i, row[1], msg[i]);
            continue;
        }
        printf("ensemble: %3d  grf_seed %-4.0f std K %7.1f  area %.4f | V: std %.4f  area "
               "fraction %.3f  wavelength %.4f | %.2f s\n", i, row[1], row[3], row[9], row[11],
               row[12], row[13], row[16]);
        for (k = 0; k < 3; ++k) ok[(k + 1) * M + n] = row[stat_col[k]]; /* the statistics */
        ok[n++] = row[3]; /* beside std K */
    }
    printf("ensemble: %d of %ld realizations ok, %d ranks, %.2f s wall, %.3f s per "
           "realization\n", n, M, P, wall, wall / M);
    snprintf(path, sizeof path, "%s/ensemble.csv", out);
    written = ex_csv_open(&csv, path, COLUMNS ",message");
    for (i = 0; i < M && written; ++i) {
        for (k = 0; k < NF; ++k) fprintf(csv.f, k < 3 ? "%.0f," : "%.9g,", f[i][k]);
        fputc('"', csv.f);
        for (k = 0; msg[i][k]; ++k) fprintf(csv.f, msg[i][k] == '"' ? "\"\"" : "%c", msg[i][k]);
        fputs("\"\n", csv.f);
    }
    impinn_plot_init(&plot, "ENSEMBLE: PATTERN VS CURVATURE", "std of Gaussian curvature K",
                     "value / ensemble mean");
    for (k = 0; k < 3; ++k) { /* each statistic: its figures, then its points / their mean */
        double mean = 0, *yk = ok + (size_t)(k + 1) * M;
        summarize(ok, yk, n, stat_name[k]);
        for (i = 0; i < n; ++i) mean += yk[i] / n;
        for (i = 0; i < n; ++i) yk[i] = mean != 0 ? yk[i] / mean : 0;
        i = impinn_plot_add(&plot, stat_name[k], n, ok, yk);
        plot.series[i].markers = plot.series[i].no_line = 1;
    }
    snprintf(path, sizeof path, "%s/ensemble.svg", out);
    if (!written || !ex_csv_commit(&csv) || impinn_plot_write_svg(path, &plot, NULL) != IMPINN_OK)
        return fprintf(stderr, "ensemble: cannot write %s/ensemble.csv or .svg\n", out), 1;
    printf("ensemble: wrote %s/ensemble.csv and %s/ensemble.svg\n", out, out);
    return n == 0 ? 3 : 0;
}

int main(int argc, char **argv)
{
    const char *scene_path = NULL, *out = "out/ensemble";
    long M = 8, seed0 = 1, fail = -1;
    int rank = 0, P = 1, i, status;
    double T = 0, t0, wall = 0, (*f)[NF] = NULL;
    char (*msg)[MSG] = NULL;
    impinn_scene scene;
    impinn_sfem_config opt;
    impinn_error err;
    ON_MPI(tc_mpi_start(&argc, &argv, &rank, &P));
    impinn_sfem_config_init(&opt);
    opt.n = 128;
    for (i = 1, status = 0; i < argc && status == 0; ++i) {
        const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : "";
        char *end;
        double x = strtod(v, &end);
        int num = end != v && !*end, takes_value = a[0] == '-' || scene_path != NULL;
        if (!strcmp(a, "--help") || !strcmp(a, "-h")) status = -1;
        else if (!takes_value) scene_path = a;
        else if (!strcmp(a, "--members") && num && x >= 1 && x <= MAX_M) M = (long)x;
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
        if (tc_scene(&scene, scene_path, T, &err) != IMPINN_OK) status = ex_fail("ensemble", &err);
        else if (rank == 0 && !ex_make_dirs("ensemble", out)) status = 1;
        f = (double(*)[NF])calloc((size_t)M, sizeof *f);
        msg = (char(*)[MSG])calloc((size_t)M, sizeof *msg);
        if (!f || !msg) status = 1;
    }
    ON_MPI(status = tc_mpi_agree(status)); /* any rank's problem stops all */
    if (status == 0) {
        t0 = impinn_seconds();
        for (i = rank; i < M; i += P)
            run_member(&scene, i, (uint64_t)(seed0 + i), i == fail, &opt, f[i], msg[i]);
        /* each row is one rank's and zero on the others: a sum (an or) gathers it */
        ON_MPI(MPI_Reduce(rank ? f : MPI_IN_PLACE, f, (int)(M * NF), MPI_DOUBLE, MPI_SUM, 0,
                          MPI_COMM_WORLD);
               MPI_Reduce(rank ? msg : MPI_IN_PLACE, msg, (int)(M * MSG), MPI_BYTE, MPI_BOR, 0,
                          MPI_COMM_WORLD));
        wall = impinn_seconds() - t0;
    }
    if (status == 0 && rank == 0) status = report(f, msg, M, P, wall, out);
    free(f), free(msg);
    ON_MPI(MPI_Finalize());
    return status < 0 ? 0 : status;
}
