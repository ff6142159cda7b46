/* fd_truth: Gray-Scott on the scene's surface by a second, independent discretization, to
   check the SFEM and to make observations that the project's own solver did not make.
     build/fd_truth [scene] [--set NAME=VALUE]... [--times T1,T2,...] [--n N] [--dt DT]
                    [--obs OUT.csv] [--points P] [--noise X] [--seed S] [--compare N]
   What it shares with the library is the problem, not the method: the scene, its analytic
   metric (impinn_geometry), the feed rate and the initial condition. The method is its own:
   a node-centred finite-volume Laplace-Beltrami on the parameter square's n x n grid,
     (Delta_M f)_node = (1 / (sqrt(g) |cell|)) sum over the cell's edges of the flux
                        sqrt(g) g^ij d_j f . n_i |edge|     (metric at the edge's midpoint),
   zero flux through the square's sides (the Neumann condition), half and quarter cells on
   the sides and corners, and classical RK4 in time (explicit: dt below the diffusion limit,
   which it checks). The SFEM is P1 finite elements on a triangle mesh of the lifted surface
   with SBDF2 in time, so the two agree only as far as both have converged.
   --obs writes V at P uniform random points at each time (bilinear in the grid), each value
   times 1 + X N(0, 1), as the CSV build/infer reads. --compare N runs the SFEM (n = N, SBDF2,
   dt 0.25) beside it and prints both fields' relative L2 difference at each time. */
#define IMPINN_IMPLEMENTATION
#include "impinn.h"
#include "../examples/common.h"

#define PROG "fd_truth"
enum { MAX_TIMES = 64 };

typedef struct fd_grid {
    int n;
    double h;
    double *vol, *F;          /* sqrt(g) |cell| per node; feed rate per node */
    double *eu11, *eu12;      /* u-edge (i + 1/2, j): sqrt(g) g^11 |edge|, sqrt(g) g^12 |edge| */
    double *ev22, *ev12;      /* v-edge (i, j + 1/2): sqrt(g) g^22 |edge|, sqrt(g) g^12 |edge| */
    double Du, Dv, k;
} fd_grid;

static void usage(void)
{
    printf("usage: fd_truth [scene] [--set NAME=VALUE]... [--times T1,T2,...] [--n N] [--dt DT]\n"
           "                [--obs OUT.csv] [--points P] [--noise X] [--seed S] [--compare N]\n"
           "  scene        scene file (default: the embedded cloth)\n"
           "  --set K=V    a coefficient: F0, k, Du, Dv or eps\n"
           "  --times L    report times (default 100,200,300,400,500)\n"
           "  --n N        grid nodes per side (default 257)\n"
           "  --dt DT      RK4 step (default 0.1)\n"
           "  --obs FILE   write V observations at the times (CSV u,v,t,V)\n"
           "  --points P   random points per time (default 1000)\n"
           "  --noise X    relative noise, 0.01 = 1%% (default 0)\n"
           "  --seed S     seed of the points and the noise (default 7)\n"
           "  --compare N  run the SFEM with N vertices a side beside it and print the\n"
           "               relative L2 difference of U and V at each time\n");
}

static double side(int i, int n) { return i == 0 || i == n - 1 ? 0.5 : 1.0; }

/* The grid's cells and edges (1), or 0 when out of memory. */
static int fd_setup(fd_grid *G, const impinn_scene *s, int n)
{
    const size_t nn = (size_t)n * n;
    int i, j;
    impinn_geom g;
    G->n = n;
    G->h = 1.0 / (n - 1);
    G->vol = (double *)calloc(nn, sizeof(double));
    G->F = (double *)calloc(nn, sizeof(double));
    G->eu11 = (double *)calloc(nn, sizeof(double));
    G->eu12 = (double *)calloc(nn, sizeof(double));
    G->ev22 = (double *)calloc(nn, sizeof(double));
    G->ev12 = (double *)calloc(nn, sizeof(double));
    G->Du = s->Du;
    G->Dv = s->Dv;
    G->k = s->k;
    if (!G->vol || !G->F || !G->eu11 || !G->eu12 || !G->ev22 || !G->ev12) return 0;
    for (j = 0; j < n; ++j)
        for (i = 0; i < n; ++i) {
            const size_t q = (size_t)j * n + i;
            const double u = i * G->h, v = j * G->h;
            impinn_geometry(s, u, v, &g);
            G->vol[q] = g.sqrt_g * side(i, n) * side(j, n) * G->h * G->h;
            G->F[q] = impinn_feed_rate(s, u, v);
            if (i + 1 < n) { /* the edge's length is in v: h, or h/2 on the sides */
                impinn_geometry(s, u + 0.5 * G->h, v, &g);
                G->eu11[q] = g.sqrt_g * g.gi11 * side(j, n) * G->h;
                G->eu12[q] = g.sqrt_g * g.gi12 * side(j, n) * G->h;
            }
            if (j + 1 < n) {
                impinn_geometry(s, u, v + 0.5 * G->h, &g);
                G->ev22[q] = g.sqrt_g * g.gi22 * side(i, n) * G->h;
                G->ev12[q] = g.sqrt_g * g.gi12 * side(i, n) * G->h;
            }
        }
    return 1;
}

static void fd_free(fd_grid *G)
{
    free(G->vol);
    free(G->F);
    free(G->eu11);
    free(G->eu12);
    free(G->ev22);
    free(G->ev12);
}

/* d/dv of f at (i + 1/2, j): the mean of the two columns' differences, one-sided on a side. */
static double dv_at_uedge(const double *f, int n, int i, int j, double h)
{
    const int a = j > 0 ? j - 1 : j, b = j < n - 1 ? j + 1 : j;
    return (f[b * n + i] + f[b * n + i + 1] - f[a * n + i] - f[a * n + i + 1]) /
           (2.0 * (b - a) * h);
}

/* d/du of f at (i, j + 1/2), likewise. */
static double du_at_vedge(const double *f, int n, int i, int j, double h)
{
    const int a = i > 0 ? i - 1 : i, b = i < n - 1 ? i + 1 : i;
    return (f[j * n + b] + f[(j + 1) * n + b] - f[j * n + a] - f[(j + 1) * n + a]) /
           (2.0 * (b - a) * h);
}

/* lap = Delta_M f at every node (finite volumes, zero flux through the sides). */
static void fd_lap(const fd_grid *G, const double *f, double *lap)
{
    const int n = G->n;
    const double h = G->h;
    int i, j;
    for (i = 0; i < n * n; ++i) lap[i] = 0.0;
    for (j = 0; j < n; ++j)
        for (i = 0; i < n; ++i) {
            const int q = j * n + i;
            if (i + 1 < n) {
                const double fl = G->eu11[q] * (f[q + 1] - f[q]) / h +
                                  G->eu12[q] * dv_at_uedge(f, n, i, j, h);
                lap[q] += fl;
                lap[q + 1] -= fl;
            }
            if (j + 1 < n) {
                const double fl = G->ev22[q] * (f[q + n] - f[q]) / h +
                                  G->ev12[q] * du_at_vedge(f, n, i, j, h);
                lap[q] += fl;
                lap[q + n] -= fl;
            }
        }
    for (i = 0; i < n * n; ++i) lap[i] /= G->vol[i];
}

/* (dU, dV) = the Gray-Scott rates of (U, V); w: 2 n^2 scratch. */
static void fd_rates(const fd_grid *G, const double *U, const double *V, double *dU, double *dV,
                     double *w)
{
    const int nn = G->n * G->n;
    int q;
    fd_lap(G, U, w);
    fd_lap(G, V, w + nn);
    for (q = 0; q < nn; ++q) {
        const double uvv = U[q] * V[q] * V[q];
        dU[q] = G->Du * w[q] - uvv + G->F[q] * (1.0 - U[q]);
        dV[q] = G->Dv * w[nn + q] + uvv - (G->F[q] + G->k) * V[q];
    }
}

/* One classical RK4 step of y = (U, V) (2 n^2 values); s: 12 n^2 scratch. */
static void fd_rk4(const fd_grid *G, double *y, double dt, double *s)
{
    const int nn = G->n * G->n, m = 2 * nn;
    double *k1 = s, *k2 = s + m, *k3 = s + 2 * m, *k4 = s + 3 * m, *t = s + 4 * m, *w = s + 5 * m;
    int q;
    fd_rates(G, y, y + nn, k1, k1 + nn, w);
    for (q = 0; q < m; ++q) t[q] = y[q] + 0.5 * dt * k1[q];
    fd_rates(G, t, t + nn, k2, k2 + nn, w);
    for (q = 0; q < m; ++q) t[q] = y[q] + 0.5 * dt * k2[q];
    fd_rates(G, t, t + nn, k3, k3 + nn, w);
    for (q = 0; q < m; ++q) t[q] = y[q] + dt * k3[q];
    fd_rates(G, t, t + nn, k4, k4 + nn, w);
    for (q = 0; q < m; ++q) y[q] += dt / 6.0 * (k1[q] + 2.0 * k2[q] + 2.0 * k3[q] + k4[q]);
}

static double bilinear(const double *f, int n, double u, double v)
{
    const double x = u * (n - 1), y = v * (n - 1);
    int i = (int)x, j = (int)y;
    double a, b;
    if (i > n - 2) i = n - 2;
    if (j > n - 2) j = n - 2;
    a = x - i;
    b = y - j;
    return (1 - a) * (1 - b) * f[j * n + i] + a * (1 - b) * f[j * n + i + 1] +
           (1 - a) * b * f[(j + 1) * n + i] + a * b * f[(j + 1) * n + i + 1];
}

/* The relative L2 difference of the SFEM's f (species sp) from the grid's g at the nodes. */
static double rel_l2(const impinn_sfem *s, int sp, const double *g, int n)
{
    double d = 0.0, r = 0.0;
    int i, j;
    for (j = 0; j < n; ++j)
        for (i = 0; i < n; ++i) {
            double U, V, x;
            impinn_sfem_state_at(s, i / (n - 1.0), j / (n - 1.0), &U, &V);
            x = (sp ? V : U) - g[j * n + i];
            d += x * x;
            r += g[j * n + i] * g[j * n + i];
        }
    return sqrt(d / r);
}

int main(int argc, char **argv)
{
    const char *scene_path = NULL, *obs_path = NULL, *sets[8], *tlist = "100,200,300,400,500";
    long n = 257, points = 1000, seed = 7, compare = 0;
    double times[MAX_TIMES], dt = 0.1, noise = 0.0, t = 0.0, limit, t0 = impinn_seconds();
    int i, j, nt, nsets = 0, rc;
    static impinn_scene scene;
    fd_grid G;
    impinn_sfem sf;
    impinn_rng rng;
    impinn_error err;
    ex_csv csv;
    double *y, *scratch;
    for (i = 1; i < argc; ++i) {
        const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        int ok = 1, takes = a[0] == '-';
        if (!strcmp(a, "--help") || !strcmp(a, "-h")) return usage(), 0;
        if (!takes && !scene_path) scene_path = a;
        else if (!takes) return fprintf(stderr, PROG ": unexpected argument '%s'\n", a), 2;
        else if (!strcmp(a, "--set") && v && nsets < 8) sets[nsets++] = v;
        else if (!strcmp(a, "--times")) ok = ex_text(PROG, a, v, &tlist);
        else if (!strcmp(a, "--n")) ok = ex_integer(PROG, a, v, 3, 4097, &n);
        else if (!strcmp(a, "--dt")) ok = ex_number(PROG, a, v, 1e-6, 100, &dt);
        else if (!strcmp(a, "--obs")) ok = ex_text(PROG, a, v, &obs_path);
        else if (!strcmp(a, "--points")) ok = ex_integer(PROG, a, v, 1, 10000000L, &points);
        else if (!strcmp(a, "--noise")) ok = ex_number(PROG, a, v, 0, 1, &noise);
        else if (!strcmp(a, "--seed")) ok = ex_integer(PROG, a, v, 0, 2147483647L, &seed);
        else if (!strcmp(a, "--compare")) ok = ex_integer(PROG, a, v, 2, 4096, &compare);
        else return fprintf(stderr, PROG ": unknown option '%s' (see --help)\n", a), 2;
        if (!ok) return 2;
        i += takes;
    }
    if (!(nt = ex_times(PROG, "--times", tlist, times, MAX_TIMES))) return 2;
    if ((rc = ex_scene(PROG, scene_path, sets, nsets, &scene)) != 0) return rc;
    if (!fd_setup(&G, &scene, (int)n))
        return fprintf(stderr, PROG ": out of memory at n = %ld\n", n), 1;
    /* RK4's real-axis limit is 2.78: with the largest diffusion eigenvalue below
       8 D max(g^ii) / h^2 <= 8 D / h^2 (g^ii <= 1 on a graph), dt stays inside it */
    limit = 2.78 * G.h * G.h / (8.0 * (scene.Du > scene.Dv ? scene.Du : scene.Dv));
    if (dt > limit)
        return fprintf(stderr, PROG ": --dt %g is above RK4's diffusion limit %.3g at n = %ld\n",
                       dt, limit, n),
               2;
    y = (double *)calloc((size_t)2 * n * n, sizeof(double));
    scratch = (double *)calloc((size_t)12 * n * n, sizeof(double));
    if (!y || !scratch)
        return fprintf(stderr, PROG ": out of memory at n = %ld\n", n), 1;
    for (j = 0; j < n; ++j)
        for (i = 0; i < n; ++i)
            impinn_initial_condition(&scene, i * G.h, j * G.h, &y[j * n + i],
                                     &y[n * n + j * n + i]);
    if (compare) {
        impinn_sfem_config o;
        impinn_sfem_config_init(&o);
        o.n = (int)compare;
        o.dt = 0.25;
        o.scheme = IMPINN_SFEM_SBDF2;
        if (impinn_sfem_create(&sf, &scene, &o, &err) != IMPINN_OK) return ex_fail(PROG, &err);
    }
    if (obs_path && !ex_csv_open(&csv, obs_path, "u,v,t,V"))
        return fprintf(stderr, PROG ": cannot write %s\n", obs_path), 1;
    impinn_rng_seed(&rng, (uint64_t)seed);
    printf(PROG ": n %ld, dt %g (RK4), F0 %g, k %g, Du %g, Dv %g, eps %g\n", n, dt, scene.F0,
           scene.k, scene.Du, scene.Dv, scene.potential_eps);
    for (j = 0; j < nt; ++j) {
        const long steps = (long)ceil((times[j] - t) / dt - 1e-9);
        long st;
        for (st = 0; st < steps; ++st) fd_rk4(&G, y, (times[j] - t) / steps, scratch);
        t = times[j];
        {
            double m = 0.0, area = 0.0;
            for (i = 0; i < n * n; ++i) {
                m += G.vol[i] * y[n * n + i];
                area += G.vol[i];
            }
            printf(PROG ": t %g  mean V %.5f", t, m / area);
        }
        if (compare) {
            if (impinn_sfem_advance_to(&sf, t, &err) != IMPINN_OK) {
                if (obs_path) ex_csv_abort(&csv);
                return ex_fail(PROG, &err);
            }
            printf("  SFEM n %ld vs this: U %.4f  V %.4f", compare, rel_l2(&sf, 0, y, (int)n),
                   rel_l2(&sf, 1, y + n * n, (int)n));
        }
        printf("  (%.1f s)\n", impinn_seconds() - t0);
        fflush(stdout); /* a line a time, also into a file */
        for (i = 0; obs_path && i < points; ++i) {
            const double u = impinn_rng_uniform(&rng), v = impinn_rng_uniform(&rng);
            const double V = bilinear(y + n * n, (int)n, u, v);
            ex_csv_row(&csv, "%.9f,%.9f,%.9g,%.9g\n", u, v, t,
                       V * (1.0 + noise * impinn_rng_normal(&rng)));
        }
    }
    if (obs_path && !ex_csv_commit(&csv))
        return fprintf(stderr, PROG ": cannot write %s\n", obs_path), 1;
    if (obs_path) printf(PROG ": %ld observations a time -> %s\n", points, obs_path);
    if (compare) impinn_sfem_destroy(&sf);
    free(y);
    free(scratch);
    fd_free(&G);
    return 0;
}
