/* march_diagnose: where a marching model's PDE residual lives, against an SFEM truth.
     build/march_diagnose CKPT [--n N] [--dt DT] [--grid G] [t1 t2 ...]
   Table 1, at each time (increasing; default 25 100 250 500 1000 2000, those answered), on a
   G x G metric grid (manifold-weighted RMS, per time unit):
     dU/dt     the model's time derivative (impinn_pinn_predict with derivatives)
     f(U)      the rate the PDE asks of the model's own state, Du Delta_M U + R_U(U, V)
     resid     dU/dt - f(U), the PDE residual off the collocation points
     truth     the SFEM's dU/dt (SBDF2, central difference over +-DT)
   and the same for V. A model that follows the truth has dU/dt ~ truth and resid << f(U).
   Table 2, the current window at s = 0, 0.5, 1: the scaled residual mean r^2 (1 = the do-
   nothing level of the window's scales, as in the training loss) at the model's own pool
   points (the first 16384 of a larger pool, a random sample: the pool's order is random)
   and at those points moved by a random offset of up to 0.001, 0.003 and 0.01 in u and v (the
   pool spacing is 1 / sqrt(march_pool)), with the RMS of f there. Equal numbers across the
   rows mean the state is as smooth between pool points as at them. At d = 0 and s = 0 the RMS
   of f over the whole pool is the window's own scale (printed in the first line), measured by
   the library from its pool jets: tests/cli.sh checks that the two agree.
   Table 3, the edges: at each time of table 1, V's mean over the four edges at distance d
   from them (256 points an edge), the model's against the truth's. A model that fits the
   Neumann condition but not the PDE near the edges shows a strip that does not move.
   Table 4, at each time of table 1: the coefficients F0, k, Du, Dv that the model's own rates
   ask for. The rates are linear in them (impinn_pde_rates), so they follow from least squares
   of (dU/dt, dV/dt) against f over the grid, with table 1's weights, each equation scaled by
   the RMS of its f at the scene's coefficients; r^2 is that scaled misfit, the mean of the two
   equations' (resid / f)^2, at the scene's coefficients (table 1's, squared) and at the fit.
   A model trained at the scene's coefficients whose rates follow the PDE gives them back; for
   a model with learned coefficients (impinn_pinn_config.learn) a second line gives the
   estimates its window ended with, the ones its network was trained to satisfy. */
#define IMPINN_IMPLEMENTATION
#include "impinn.h"
#include "bench_common.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef struct rates {
    double dt[2], f[2], r[2]; /* dU/dt, f(U), residual; [0] U, [1] V */
} rates;

/* dt, f and r at n points from predictions; w: weights (NULL: equal). RMS over the points. */
static rates rates_of(const impinn_scene *s, int n, const double *uvt, const impinn_prediction *p,
                      const double *w, const double *scale)
{
    rates q;
    double sw = 0.0;
    int i, c;
    memset(&q, 0, sizeof q);
    for (i = 0; i < n; ++i) {
        const double wi = w ? w[i] : 1.0, d[2] = {p[i].U_t, p[i].V_t};
        double f[2];
        impinn_pde_rates(s, uvt[3 * i], uvt[3 * i + 1], p[i].U, p[i].V, p[i].lap_U, p[i].lap_V,
                         &f[0], &f[1]);
        for (c = 0; c < 2; ++c) {
            const double r = (d[c] - f[c]) / (scale ? scale[c] : 1.0);
            q.dt[c] += wi * d[c] * d[c];
            q.f[c] += wi * f[c] * f[c];
            q.r[c] += wi * r * r;
        }
        sw += wi;
    }
    for (c = 0; c < 2; ++c) {
        q.dt[c] = sqrt(q.dt[c] / sw);
        q.f[c] = sqrt(q.f[c] / sw);
        q.r[c] = scale ? q.r[c] / sw : sqrt(q.r[c] / sw); /* scaled: mean r^2, as the loss */
    }
    return q;
}

enum { NC = 4 }; /* F0, k, Du, Dv */

typedef struct coef_fit {
    double x[NC], r2_scene, r2_fit; /* x: NaN where the fit is singular */
} coef_fit;

/* The rates' design at one point: f_c = sum_j row[c][j] theta_j + y0[c], theta = F0, k, Du,
   Dv; phi = F(u,v) / F0, the potential's factor (impinn_pde_rates). */
static void design(const impinn_prediction *p, double phi, double row[2][NC], double y0[2])
{
    const double uvv = p->U * p->V * p->V;
    row[0][0] = phi * (1 - p->U), row[0][1] = 0, row[0][2] = p->lap_U, row[0][3] = 0;
    row[1][0] = -phi * p->V, row[1][1] = -p->V, row[1][2] = 0, row[1][3] = p->lap_V;
    y0[0] = -uvv, y0[1] = uvv;
}

/* The scene's coefficients theta and the columns' scales (theta, 1 where it is 0). */
static void scene_coefficients(const impinn_scene *s, double theta[NC], double col[NC])
{
    int j;
    for (j = 0; j < NC; ++j) {
        theta[j] = impinn_scene_coef(s, j);
        col[j] = theta[j] != 0 ? theta[j] : 1.0;
    }
}

/* Half the sum over the two equations of sum_i w_i (dX/dt - f_X(theta))^2 / sum_i w_i f_X^2,
   f_X at the scene's coefficients (the `scale`): table 1's (resid / f)^2, averaged. Also the
   normal equations of that misfit in z = theta / theta_scene (columns of like size) when A. */
static double misfit(const impinn_scene *s, int n, const double *uvt, const impinn_prediction *p,
                     const double *w, const double scale[2], const double *theta,
                     double A[NC][NC + 1])
{
    double ts[NC], col[NC], r2 = 0.0;
    int i, c, j, l;
    scene_coefficients(s, ts, col);
    if (A) memset(A, 0, sizeof(double) * NC * (NC + 1));
    for (i = 0; i < n; ++i) {
        const double phi = s->F0 > 0 ? impinn_feed_rate(s, uvt[3 * i], uvt[3 * i + 1]) / s->F0 : 1;
        const double d[2] = {p[i].U_t, p[i].V_t};
        double row[2][NC], y0[2];
        design(&p[i], phi, row, y0);
        for (c = 0; c < 2; ++c) {
            const double wc = scale[c] > 0 ? w[i] / scale[c] : 0.0, y = d[c] - y0[c];
            double f = 0;
            for (j = 0; j < NC; ++j) f += row[c][j] * theta[j];
            r2 += wc * (y - f) * (y - f);
            for (j = 0; A && j < NC; ++j) {
                A[j][NC] += wc * row[c][j] * col[j] * y;
                for (l = 0; l < NC; ++l) A[j][l] += wc * row[c][j] * col[j] * row[c][l] * col[l];
            }
        }
    }
    return r2 / 2;
}

/* Least squares of the model's rates against f (table 4) at n grid points of weights w. */
static coef_fit fit_coefficients(const impinn_scene *s, int n, const double *uvt,
                                 const impinn_prediction *p, const double *w)
{
    double ts[NC], col[NC], scale[2] = {0, 0}, M[NC][NC + 1];
    coef_fit q;
    int i, c, j, l;
    scene_coefficients(s, ts, col);
    for (i = 0; i < n; ++i) {
        double f[2];
        impinn_pde_rates(s, uvt[3 * i], uvt[3 * i + 1], p[i].U, p[i].V, p[i].lap_U, p[i].lap_V,
                         &f[0], &f[1]);
        for (c = 0; c < 2; ++c) scale[c] += w[i] * f[c] * f[c];
    }
    q.r2_scene = misfit(s, n, uvt, p, w, scale, ts, M);
    for (c = 0; c < NC; ++c) { /* Gauss-Jordan with partial pivoting on [A | b] */
        int piv = c;
        for (j = c + 1; j < NC; ++j)
            if (fabs(M[j][c]) > fabs(M[piv][c])) piv = j;
        for (l = 0; l <= NC; ++l) {
            const double t = M[c][l];
            M[c][l] = M[piv][l], M[piv][l] = t;
        }
        for (j = 0; j < NC; ++j)
            if (j != c && M[c][c] != 0) {
                const double r = M[j][c] / M[c][c];
                for (l = 0; l <= NC; ++l) M[j][l] -= r * M[c][l];
            }
    }
    for (j = 0; j < NC; ++j)
        q.x[j] = M[j][j] != 0 ? M[j][NC] / M[j][j] * col[j] : NAN;
    q.r2_fit = misfit(s, n, uvt, p, w, scale, q.x, NULL);
    return q;
}

static double weighted_rms(const double *f, const impinn_metric_grid *g)
{
    double s = 0.0;
    int i;
    for (i = 0; i < g->n * g->n; ++i) s += g->w[i] * f[i] * f[i];
    return sqrt(s / g->area);
}

static double reflect01(double x) { return x < 0.0 ? -x : x > 1.0 ? 2.0 - x : x; }

enum { EDGE_N = 256, EDGE_D = 6 };
static const double edge_d[EDGE_D] = {0.0, 0.005, 0.01, 0.02, 0.04, 0.08};

/* The 4 x EDGE_N points at distance d from the edges, at time t, into uvt. */
static void edge_points(double d, double t, double *uvt)
{
    int e, i;
    for (e = 0; e < 4; ++e)
        for (i = 0; i < EDGE_N; ++i) {
            const double q = (i + 0.5) / EDGE_N;
            double *x = uvt + 3 * (e * EDGE_N + i);
            x[0] = e == 0 ? d : e == 1 ? 1.0 - d : q;
            x[1] = e == 2 ? d : e == 3 ? 1.0 - d : q;
            x[2] = t;
        }
}

/* The truth's mean V at the edge points of distance edge_d[j], added with weight w. */
static void edge_truth(const impinn_sfem *sfem, double *uvt, double w, double *mean)
{
    int j, i;
    for (j = 0; j < EDGE_D; ++j) {
        edge_points(edge_d[j], 0.0, uvt);
        for (i = 0; i < 4 * EDGE_N; ++i) {
            double U, V;
            impinn_sfem_state_at(sfem, uvt[3 * i], uvt[3 * i + 1], &U, &V);
            mean[j] += w * V / (4 * EDGE_N);
        }
    }
}

int main(int argc, char **argv)
{
    static const double defaults[] = {25, 100, 250, 500, 1000, 2000};
    static const double jitter[] = {0.0, 1e-3, 3e-3, 1e-2}, sfrac[] = {0.0, 0.5, 1.0};
    const char *ckpt = NULL;
    double times[64], dt = 0.5, *uvt = NULL, *buf = NULL, edge[64][2][EDGE_D];
    coef_fit fits[64];
    static impinn_fit_report history; /* a learned model's estimates at its window edges */
    int shown[64] = {0};
    int nt = 0, n = 200, G = 128, i, a, j, N, np;
    impinn_pinn *pinn = NULL;
    impinn_error err;
    impinn_window_info wi;
    impinn_metric_grid g;
    impinn_sfem sfem;
    impinn_sfem_config so;
    impinn_prediction *pr = NULL;
    const impinn_scene *s;
    const double *pu, *pv;
    for (i = 1; i < argc; ++i) {
        if (!strcmp(argv[i], "--help") || !strcmp(argv[i], "-h")) {
            printf("usage: march_diagnose CKPT [--n N] [--dt DT] [--grid G] [t1 t2 ...]\n"
                   "  --n N     SFEM vertices per side of the truth (default 200)\n"
                   "  --dt DT   SFEM step (SBDF2) and half the difference of dU/dt (0.5)\n"
                   "  --grid G  metric grid cells per side (default 128)\n"
                   "  t1 ...    times, increasing (default 25 100 250 500 1000 2000, those\n"
                   "            answered)\n");
            return 0;
        } else if ((!strcmp(argv[i], "--n") || !strcmp(argv[i], "--dt") ||
                    !strcmp(argv[i], "--grid")) && i + 1 < argc) {
            const double x = atof(argv[i + 1]);
            if (!(x > 0)) return fprintf(stderr, "march_diagnose: bad %s\n", argv[i]), 2;
            if (argv[i][2] == 'n') n = (int)x;
            else if (argv[i][2] == 'd') dt = x;
            else G = (int)x;
            ++i;
        } else if (!ckpt) {
            ckpt = argv[i];
        } else if (nt < 64) {
            times[nt++] = atof(argv[i]);
        }
    }
    if (!ckpt) return fprintf(stderr, "usage: march_diagnose CKPT [...] (--help)\n"), 2;
    if (impinn_pinn_load(&pinn, ckpt, &err) != IMPINN_OK ||
        impinn_pinn_window(pinn, &wi, &err) != IMPINN_OK) {
        fprintf(stderr, "march_diagnose: %s\n", err.message);
        impinn_pinn_destroy(pinn);
        return 1;
    }
    if (!nt)
        for (a = 0; a < 6; ++a)
            if (defaults[a] <= wi.horizon) times[nt++] = defaults[a];
    s = impinn_pinn_scene(pinn);
    impinn_sfem_config_init(&so);
    so.n = n, so.dt = dt, so.scheme = IMPINN_SFEM_SBDF2;
    np = impinn_pinn_pool(pinn, &pu, &pv);
    if (np > 16384) np = 16384; /* table 2 on the first 16384 (the pool's order is random) */
    N = G * G > np ? G * G : np;
    if (N < 4 * EDGE_N) N = 4 * EDGE_N;
    memset(edge, 0, sizeof edge);
    uvt = (double *)malloc(sizeof(double) * 3 * (size_t)N);
    buf = (double *)malloc(sizeof(double) * 4 * (size_t)N);
    pr = (impinn_prediction *)malloc(sizeof *pr * (size_t)N);
    if (!uvt || !buf || !pr || impinn_metric_grid_create(&g, s, G, &err) != IMPINN_OK ||
        impinn_sfem_create(&sfem, s, &so, &err) != IMPINN_OK) {
        fprintf(stderr, "march_diagnose: %s\n", uvt && buf && pr ? err.message : "out of memory");
        return 1;
    }
    printf("march_diagnose: %s, window %d/%d [%g, %g], %lld iterations in it, scales %.4e "
           "%.4e; truth SFEM n = %d, dt = %g; grid %d^2\n", ckpt, wi.index + 1, wi.count,
           wi.t_start, wi.t_end, (long long)wi.iterations, wi.scale_U, wi.scale_V, n, dt, G);
    printf("     t | U: dU/dt    f(U)      resid     truth     | V: dV/dt    f(V)      resid"
           "     truth\n");
    for (a = 0; a < nt; ++a) {
        const double t = times[a];
        double *U1 = buf, *V1 = buf + N, *U2 = buf + 2 * N, *V2 = buf + 3 * N, tr[2];
        rates q;
        if (t - dt < sfem.t || t > wi.horizon) continue; /* the truth only moves forward */
        for (i = 0; i < G * G; ++i) uvt[3 * i] = g.u[i], uvt[3 * i + 1] = g.v[i], uvt[3 * i + 2] = t;
        if (impinn_pinn_predict(pinn, (size_t)(G * G), uvt, 1, pr, &err) != IMPINN_OK ||
            impinn_sfem_advance_to(&sfem, t - dt, &err) != IMPINN_OK) break;
        q = rates_of(s, G * G, uvt, pr, g.w, NULL);
        fits[a] = fit_coefficients(s, G * G, uvt, pr, g.w);
        impinn_sfem_eval_grid(&sfem, &g, U1, V1);
        edge_truth(&sfem, uvt, 0.5, edge[a][1]); /* the truth at t: the mean of t -+ dt */
        if (impinn_sfem_advance_to(&sfem, t + dt, &err) != IMPINN_OK) break;
        impinn_sfem_eval_grid(&sfem, &g, U2, V2);
        edge_truth(&sfem, uvt, 0.5, edge[a][1]);
        for (j = 0; j < EDGE_D; ++j) {
            edge_points(edge_d[j], t, uvt);
            if (impinn_pinn_predict(pinn, 4 * EDGE_N, uvt, 0, pr, &err) != IMPINN_OK) break;
            for (i = 0; i < 4 * EDGE_N; ++i) edge[a][0][j] += pr[i].V / (4 * EDGE_N);
        }
        if (err.code != IMPINN_OK) break;
        shown[a] = 1;
        for (i = 0; i < G * G; ++i) U1[i] = (U2[i] - U1[i]) / (2 * dt), V1[i] = (V2[i] - V1[i]) / (2 * dt);
        tr[0] = weighted_rms(U1, &g), tr[1] = weighted_rms(V1, &g);
        printf("%6g | %.3e %.3e %.3e %.3e | %.3e %.3e %.3e %.3e\n", t, q.dt[0], q.f[0], q.r[0],
               tr[0], q.dt[1], q.f[1], q.r[1], tr[1]);
    }
    printf("V along the edges: mean over the four edges at distance d, model/truth\n"
           "     t |");
    for (j = 0; j < EDGE_D; ++j) printf(" d %-13g", edge_d[j]);
    printf("\n");
    for (a = 0; a < nt && err.code == IMPINN_OK; ++a) {
        if (!shown[a]) continue;
        printf("  t %g |", times[a]);
        for (j = 0; j < EDGE_D; ++j) printf(" %.4f/%.4f", edge[a][0][j], edge[a][1][j]);
        printf("\n");
    }
    printf("the coefficients the model's rates ask for (least squares), relative to the scene's "
           "(F0 %g, k %g, Du %g, Dv %g)\n     t |", s->F0, s->k, s->Du, s->Dv);
    for (j = 0; j < NC; ++j) printf(" %-15s", impinn_coef_name(j));
    printf(" | r^2 scene  r^2 fit\n");
    impinn_pinn_coefficients(pinn, &history);
    for (a = 0; a < nt && err.code == IMPINN_OK; ++a) {
        double theta[NC], col[NC];
        int k = 0, end;
        if (!shown[a]) continue;
        scene_coefficients(s, theta, col);
        printf("%6g |", times[a]);
        for (j = 0; j < NC; ++j)
            printf(" %.3e %+4.0f%%", fits[a].x[j], 100 * (fits[a].x[j] / theta[j] - 1));
        printf(" | %.4f   %.4f\n", fits[a].r2_scene, fits[a].r2_fit);
        if (!impinn_pinn_get_config(pinn)->learn) continue;
        /* the window of t (the later one at an edge, as predictions) ended with history[k + 1],
           the current window with the last entry (now) */
        while (k < wi.index &&
               times[a] >= impinn_march_edge(impinn_pinn_get_config(pinn), s->T, k + 1))
            ++k;
        end = k == wi.index ? history.n_history - 1 : k + 1 < history.n_history - 1 ? k + 1 : -1;
        if (end < 0) continue;
        printf("       |");
        for (j = 0; j < NC; ++j) printf(" %.3e      ", history.history[end][j]);
        printf(" | the estimates window %d ended with\n", k + 1);
    }
    printf("window %d: scaled residual mean r^2 (1: doing nothing) at the %d pool points, moved by "
           "up to d\n      d     s | r^2 U   r^2 V | RMS f(U)  RMS f(V)\n", wi.index + 1, np);
    for (j = 0; j < 4; ++j)
        for (a = 0; a < 3; ++a) {
            const double scale[2] = {wi.scale_U, wi.scale_V};
            impinn_rng rng;
            rates q;
            impinn_rng_seed(&rng, 5);
            for (i = 0; i < np; ++i) {
                uvt[3 * i] = reflect01(pu[i] + jitter[j] * (2 * impinn_rng_uniform(&rng) - 1));
                uvt[3 * i + 1] = reflect01(pv[i] + jitter[j] * (2 * impinn_rng_uniform(&rng) - 1));
                uvt[3 * i + 2] = wi.t_start + sfrac[a] * (wi.t_end - wi.t_start);
            }
            if (impinn_pinn_predict(pinn, (size_t)np, uvt, 1, pr, &err) != IMPINN_OK) break;
            q = rates_of(s, np, uvt, pr, NULL, scale);
            printf("  %.0e  %4.2f | %.3f   %.3f   | %.3e %.3e\n", jitter[j], sfrac[a], q.r[0],
                   q.r[1], q.f[0], q.f[1]);
        }
    if (err.code != IMPINN_OK) fprintf(stderr, "march_diagnose: %s\n", err.message);
    free(uvt), free(buf), free(pr);
    impinn_metric_grid_destroy(&g);
    impinn_sfem_destroy(&sfem);
    impinn_pinn_destroy(pinn);
    return err.code != IMPINN_OK;
}
