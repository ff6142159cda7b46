/* Geometry (section 4): closed-form height jets, metric, curvature, Laplace-Beltrami, the GRF's
   covariance, the Table-2 statistics routine and the effect counters. Geometry always computes
   in double, so every assertion here is in double in every build (float, double, C++). */

/* Which height effects geo_scene turns on. */
enum { GEO_W = 1, GEO_G = 2, GEO_S = 4, GEO_ALL = 7 };

/* A steep test cloth: three wrinkles (slopes up to ~0.7), a GRF (l = 0.1, 96 modes) and a
   sag, each switched on by `which`. Built from the key defaults, not from scene text. */
static void geo_scene(impinn_scene *s, unsigned which)
{
    impinn_scene_init_flat(s);
    if (which & GEO_W) {
        s->n_wrinkles = 3;
        s->wrinkle[0].amplitude = 0.03, s->wrinkle[0].freq_u = 3, s->wrinkle[0].freq_v = 2;
        s->wrinkle[0].phase = 0.4;
        s->wrinkle[1].amplitude = 0.015, s->wrinkle[1].freq_u = 5, s->wrinkle[1].freq_v = 7;
        s->wrinkle[1].phase = 1.3;
        s->wrinkle[2].amplitude = -0.01, s->wrinkle[2].freq_u = 1, s->wrinkle[2].freq_v = 4;
        s->wrinkle[2].phase = -0.7;
    }
    if (which & GEO_G) {
        s->grf_sigma = 0.02;
        s->grf_length = 0.1;
        s->grf_modes = 96;
        s->grf_seed = 11;
    }
    if (which & GEO_S) s->sag = 0.08;
    CHECK(impinn_scene_prepare(s, NULL) == IMPINN_OK);
}

/* Central difference of component `c` of the height jet along u (dir 0) or v (dir 1). */
static double geo_fd(const impinn_scene *s, double u, double v, int c, int dir, double h)
{
    double p[6], m[6];
    if (dir == 0) impinn_height(s, u + h, v, p), impinn_height(s, u - h, v, m);
    else impinn_height(s, u, v + h, p), impinn_height(s, u, v - h, m);
    return (p[c] - m[c]) / (2.0 * h);
}

/* Every closed-form derivative against a central difference of the next-lower one, at 200
   random points of [0,1]^2 (h = 2e-5). z_uv is checked both ways (d_v z_u and d_u z_v). The
   truncation error (h k)^2 / 6 with wave numbers k <= ~60 is ~2e-7 relative (2.4e-7 measured
   worst); round-off ~1e-16 |z| / h ~ 1e-12: tolerance 2e-6 relative to max(|value|, a scale
   of the derivative: 0.05 for slopes, 1 for second derivatives). */
static void geo_check_jet(unsigned which)
{
    impinn_scene s;
    impinn_rng r;
    const double h = 2e-5, rtol = 2e-6;
    int i;
    geo_scene(&s, which);
    impinn_rng_seed(&r, 100 + which);
    for (i = 0; i < 200; ++i) {
        double u = impinn_rng_uniform(&r), v = impinn_rng_uniform(&r), j[6];
        impinn_height(&s, u, v, j);
        CHECK_REL(geo_fd(&s, u, v, 0, 0, h), j[1], rtol, 0.05);
        CHECK_REL(geo_fd(&s, u, v, 0, 1, h), j[2], rtol, 0.05);
        CHECK_REL(geo_fd(&s, u, v, 1, 0, h), j[3], rtol, 1.0);
        CHECK_REL(geo_fd(&s, u, v, 1, 1, h), j[4], rtol, 1.0);
        CHECK_REL(geo_fd(&s, u, v, 2, 0, h), j[4], rtol, 1.0);
        CHECK_REL(geo_fd(&s, u, v, 2, 1, h), j[5], rtol, 1.0);
    }
}

static void height_derivatives_match_finite_differences_wrinkles_only(void)
{
    geo_check_jet(GEO_W);
}
static void height_derivatives_match_finite_differences_grf_only(void) { geo_check_jet(GEO_G); }
static void height_derivatives_match_finite_differences_sag_only(void) { geo_check_jet(GEO_S); }
static void height_derivatives_match_finite_differences_combined(void)
{
    geo_check_jet(GEO_ALL);
}

/* Each effect's height against its formula written out here (sum of effects = combined). */
static void height_values_match_scene_formulas(void)
{
    impinn_scene w, g, sg, all;
    impinn_rng r;
    const double tp = 2.0 * IMPINN__PI;
    int i, k;
    geo_scene(&w, GEO_W), geo_scene(&g, GEO_G), geo_scene(&sg, GEO_S), geo_scene(&all, GEO_ALL);
    impinn_rng_seed(&r, 5);
    for (i = 0; i < 50; ++i) {
        double u = impinn_rng_uniform(&r), v = impinn_rng_uniform(&r);
        double hw[6], hg[6], hs[6], ha[6], zw = 0, zg = 0;
        impinn_height(&w, u, v, hw), impinn_height(&g, u, v, hg);
        impinn_height(&sg, u, v, hs), impinn_height(&all, u, v, ha);
        for (k = 0; k < w.n_wrinkles; ++k)
            zw += w.wrinkle[k].amplitude * sin(tp * w.wrinkle[k].freq_u * u + w.wrinkle[k].phase) *
                  cos(tp * w.wrinkle[k].freq_v * v);
        for (k = 0; k < g.grf_modes; ++k)
            zg += cos(tp * (g.grf_kx[k] * u + g.grf_ky[k] * v) + g.grf_theta[k]);
        zg *= g.grf_sigma * sqrt(2.0 / g.grf_modes);
        CHECK_NEAR(hw[0], zw, 1e-14);
        CHECK_NEAR(hg[0], zg, 1e-14);
        CHECK_NEAR(hs[0], -sg.sag * sin(IMPINN__PI * u) * sin(IMPINN__PI * v), 1e-15);
        for (k = 0; k < 6; ++k) CHECK_REL(ha[k], hw[k] + hg[k] + hs[k], 1e-12, 1e-12);
    }
}

/* g g^-1 = I to 1e-12 for slopes up to 20 (det g up to ~800) and on the cloth; det g, sqrt g
   and the metric itself against their definitions. */
static void metric_times_inverse_is_identity_on_steep_points(void)
{
    impinn_scene s;
    impinn_rng r;
    int i;
    geo_scene(&s, GEO_ALL);
    impinn_rng_seed(&r, 17);
    for (i = 0; i < 400; ++i) {
        double h[6], zu, zv;
        impinn_geom g;
        if (i < 200) {
            int k;
            for (k = 0; k < 6; ++k) h[k] = 40.0 * impinn_rng_uniform(&r) - 20.0;
            impinn_geometry_from_height(h, &g);
        } else {
            impinn_geometry(&s, impinn_rng_uniform(&r), impinn_rng_uniform(&r), &g);
        }
        zu = g.zu, zv = g.zv;
        CHECK_NEAR(g.g11, 1.0 + zu * zu, 1e-12 * g.g11);
        CHECK_NEAR(g.g12, zu * zv, 1e-12 * g.g11);
        CHECK_NEAR(g.g22, 1.0 + zv * zv, 1e-12 * g.g22);
        CHECK_NEAR(g.g11 * g.gi11 + g.g12 * g.gi12, 1.0, 1e-12);
        CHECK_NEAR(g.g11 * g.gi12 + g.g12 * g.gi22, 0.0, 1e-12);
        CHECK_NEAR(g.g12 * g.gi11 + g.g22 * g.gi12, 0.0, 1e-12);
        CHECK_NEAR(g.g12 * g.gi12 + g.g22 * g.gi22, 1.0, 1e-12);
        CHECK_REL(g.det_g, g.g11 * g.g22 - g.g12 * g.g12, 1e-12, 1.0);
        CHECK_REL(g.sqrt_g * g.sqrt_g, g.det_g, 1e-14, 1.0);
        CHECK(g.sqrt_g >= 1.0);
    }
}

/* z = c (u^2 + v^2): K = 4c^2 / (1 + 4c^2 r^2)^2, H = 2c (1 + 2c^2 r^2) / (1 + 4c^2 r^2)^1.5
   (upward normal); z = c u v: K = -c^2 / (1 + c^2 r^2)^2, H = -c^3 u v / (1 + c^2 r^2)^1.5. */
static void curvature_matches_closed_forms_on_paraboloid_and_saddle(void)
{
    impinn_rng r;
    int i;
    impinn_rng_seed(&r, 23);
    for (i = 0; i < 200; ++i) {
        double c = 0.2 + 3.0 * impinn_rng_uniform(&r);
        double u = 2.0 * impinn_rng_uniform(&r) - 1.0, v = 2.0 * impinn_rng_uniform(&r) - 1.0;
        double r2 = u * u + v * v, qp = 1.0 + 4.0 * c * c * r2, qs = 1.0 + c * c * r2;
        double hp[6], hs[6];
        impinn_geom gp, gs;
        hp[0] = c * r2, hp[1] = 2 * c * u, hp[2] = 2 * c * v, hp[3] = 2 * c, hp[4] = 0,
        hp[5] = 2 * c;
        hs[0] = c * u * v, hs[1] = c * v, hs[2] = c * u, hs[3] = 0, hs[4] = c, hs[5] = 0;
        impinn_geometry_from_height(hp, &gp);
        impinn_geometry_from_height(hs, &gs);
        CHECK_REL(gp.K, 4 * c * c / (qp * qp), 1e-12, 1e-300);
        CHECK_REL(gp.H, 2 * c * (1 + 2 * c * c * r2) / pow(qp, 1.5), 1e-12, 1e-300);
        CHECK_REL(gs.K, -c * c / (qs * qs), 1e-12, 1e-300);
        CHECK_REL(gs.H, -c * c * c * u * v / pow(qs, 1.5), 1e-12, 1e-12);
        /* Delta_M u = 2 H n_u with n = (-z_u, -z_v, 1)/W, i.e. c_LB = 2 H / W. */
        CHECK_REL(gp.lb_c, 2 * gp.H / gp.sqrt_g, 1e-12, 1e-12);
        CHECK_REL(gs.lb_c, 2 * gs.H / gs.sqrt_g, 1e-12, 1e-12);
    }
}

/* K and H on the cloth by a second method: the fundamental forms of r(u,v) = (u, v, z) from
   finite differences of z alone (4th-order stencils, h = 2.5e-4: truncation (hk)^4/30 ~ 1e-9
   for wave numbers k <= ~50, round-off ~1e-9 in the second differences), unit normal
   r_u x r_v / |.| (upward), K = (LN - M^2) / (EG - F^2), H = (EN - 2FM + GL) / (2 (EG - F^2)). */
static void curvature_on_cloth_matches_fundamental_forms_from_finite_differences(void)
{
    impinn_scene s;
    impinn_rng r;
    const double h = 2.5e-4;
    int i;
    geo_scene(&s, GEO_ALL);
    impinn_rng_seed(&r, 29);
    for (i = 0; i < 100; ++i) {
        double u = impinn_rng_uniform(&r), v = impinn_rng_uniform(&r);
        double z[5][5], ru[3], rv[3], n[3], ruu, ruv, rvv, nn, E, F, G, L, M, N, K, H;
        int a, b;
        impinn_geom g;
        for (a = 0; a < 5; ++a)
            for (b = 0; b < 5; ++b) {
                double j[6];
                impinn_height(&s, u + (a - 2) * h, v + (b - 2) * h, j);
                z[a][b] = j[0];
            }
        /* d/dx f ~ (f(-2) - 8 f(-1) + 8 f(1) - f(2)) / 12h;
           d2/dx2 f ~ (-f(-2) + 16 f(-1) - 30 f(0) + 16 f(1) - f(2)) / 12h^2 */
        ru[0] = 1, ru[1] = 0;
        ru[2] = (z[0][2] - 8 * z[1][2] + 8 * z[3][2] - z[4][2]) / (12 * h);
        rv[0] = 0, rv[1] = 1;
        rv[2] = (z[2][0] - 8 * z[2][1] + 8 * z[2][3] - z[2][4]) / (12 * h);
        ruu = (-z[0][2] + 16 * z[1][2] - 30 * z[2][2] + 16 * z[3][2] - z[4][2]) / (12 * h * h);
        rvv = (-z[2][0] + 16 * z[2][1] - 30 * z[2][2] + 16 * z[2][3] - z[2][4]) / (12 * h * h);
        {
            static const double w[5] = {1, -8, 0, 8, -1};
            double acc = 0;
            for (a = 0; a < 5; ++a)
                for (b = 0; b < 5; ++b) acc += w[a] * w[b] * z[a][b];
            ruv = acc / (144 * h * h);
        }
        n[0] = ru[1] * rv[2] - ru[2] * rv[1];
        n[1] = ru[2] * rv[0] - ru[0] * rv[2];
        n[2] = ru[0] * rv[1] - ru[1] * rv[0];
        nn = sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
        n[0] /= nn, n[1] /= nn, n[2] /= nn;
        CHECK(n[2] > 0);
        E = ru[0] * ru[0] + ru[1] * ru[1] + ru[2] * ru[2];
        F = ru[0] * rv[0] + ru[1] * rv[1] + ru[2] * rv[2];
        G = rv[0] * rv[0] + rv[1] * rv[1] + rv[2] * rv[2];
        L = ruu * n[2], M = ruv * n[2], N = rvv * n[2]; /* r_ij = (0, 0, z_ij) */
        K = (L * N - M * M) / (E * G - F * F);
        H = (E * N - 2 * F * M + G * L) / (2 * (E * G - F * F));
        impinn_geometry(&s, u, v, &g);
        CHECK_REL(g.K, K, 1e-5, 10.0);
        CHECK_REL(g.H, H, 1e-5, 1.0);
        CHECK_REL(g.det_g, E * G - F * F, 1e-8, 1.0);
    }
}

/* Test functions psi with closed-form gradient and Hessian: out = psi, _u, _v, _uu, _uv, _vv. */
static void geo_psi(int which, double u, double v, double o[6])
{
    if (which == 0) { /* sin(2u) cos(3v) */
        double s2 = sin(2 * u), c2 = cos(2 * u), s3 = sin(3 * v), c3 = cos(3 * v);
        o[0] = s2 * c3, o[1] = 2 * c2 * c3, o[2] = -3 * s2 * s3;
        o[3] = -4 * s2 * c3, o[4] = -6 * c2 * s3, o[5] = -9 * s2 * c3;
    } else if (which == 1) { /* exp(u v) */
        double e = exp(u * v);
        o[0] = e, o[1] = v * e, o[2] = u * e;
        o[3] = v * v * e, o[4] = (1 + u * v) * e, o[5] = u * u * e;
    } else { /* u^2 v */
        o[0] = u * u * v, o[1] = 2 * u * v, o[2] = u * u;
        o[3] = 2 * v, o[4] = 2 * u, o[5] = 0;
    }
}

/* Flux F^i = sqrt(g) g^ij d_j psi at (u,v), with d_j psi by a 4th-order central difference of
   psi values (step h) and the metric from impinn_geometry at that point. */
static void geo_flux(const impinn_scene *s, int which, double u, double v, double h, double f[2])
{
    double o[6], p[4], q[4], pu, pv;
    impinn_geom g;
    int k;
    for (k = 0; k < 4; ++k) {
        static const double off[4] = {-2, -1, 1, 2};
        geo_psi(which, u + off[k] * h, v, o), p[k] = o[0];
        geo_psi(which, u, v + off[k] * h, o), q[k] = o[0];
    }
    pu = (p[0] - 8 * p[1] + 8 * p[2] - p[3]) / (12 * h);
    pv = (q[0] - 8 * q[1] + 8 * q[2] - q[3]) / (12 * h);
    impinn_geometry(s, u, v, &g);
    f[0] = g.sqrt_g * (g.gi11 * pu + g.gi12 * pv);
    f[1] = g.sqrt_g * (g.gi12 * pu + g.gi22 * pv);
}

/* Delta_M psi = g^ij psi_ij - c (z_u psi_u + z_v psi_v) (the Monge-patch form, from
   impinn_geometry) against the divergence form (1/sqrt g) d_i(sqrt g g^ij d_j psi) by nested
   4th-order central differences (outer step 2.5e-4 on the flux at shifted points, inner 2.5e-4
   on psi). The flux holds products of z derivatives (wave numbers up to ~90): measured error
   1.1e-6, 7e-8, 4.5e-9 relative at h = 1e-3, 5e-4, 2.5e-4 (4th order); round-off ~1e-9. */
static void laplace_beltrami_matches_divergence_form_by_finite_differences(void)
{
    impinn_scene s;
    impinn_rng r;
    const double h = 2.5e-4, hi = 2.5e-4;
    int i, which;
    geo_scene(&s, GEO_ALL);
    impinn_rng_seed(&r, 31);
    for (which = 0; which < 3; ++which) {
        for (i = 0; i < 60; ++i) {
            double u = impinn_rng_uniform(&r), v = impinn_rng_uniform(&r), o[6], lb, div;
            double fu[4][2], fv[4][2];
            impinn_geom g;
            int k;
            for (k = 0; k < 4; ++k) {
                static const double off[4] = {-2, -1, 1, 2};
                geo_flux(&s, which, u + off[k] * h, v, hi, fu[k]);
                geo_flux(&s, which, u, v + off[k] * h, hi, fv[k]);
            }
            div = (fu[0][0] - 8 * fu[1][0] + 8 * fu[2][0] - fu[3][0]) / (12 * h) +
                  (fv[0][1] - 8 * fv[1][1] + 8 * fv[2][1] - fv[3][1]) / (12 * h);
            impinn_geometry(&s, u, v, &g);
            div /= g.sqrt_g;
            geo_psi(which, u, v, o);
            lb = g.gi11 * o[3] + 2 * g.gi12 * o[4] + g.gi22 * o[5] -
                 g.lb_c * (g.zu * o[1] + g.zv * o[2]);
            CHECK_REL(lb, div, 1e-6, 1.0);
        }
    }
}

/* Delta_M of the embedding is the mean-curvature vector: Delta_M (u, v, z) = 2 H n with the
   upward unit normal n = (-z_u, -z_v, 1) / W; for a graph that fixes c = 2H / W. */
static void laplace_beltrami_of_coordinates_is_mean_curvature_normal(void)
{
    impinn_scene s;
    impinn_rng r;
    int i;
    geo_scene(&s, GEO_ALL);
    impinn_rng_seed(&r, 37);
    for (i = 0; i < 200; ++i) {
        impinn_geom g;
        double lu, lv, lz;
        impinn_geometry(&s, impinn_rng_uniform(&r), impinn_rng_uniform(&r), &g);
        lu = -g.lb_c * g.zu; /* psi = u: psi_u = 1, no second derivatives */
        lv = -g.lb_c * g.zv;
        lz = g.gi11 * g.zuu + 2 * g.gi12 * g.zuv + g.gi22 * g.zvv -
             g.lb_c * (g.zu * g.zu + g.zv * g.zv);
        CHECK_REL(lu, -2 * g.H * g.zu / g.sqrt_g, 1e-12, 1e-9);
        CHECK_REL(lv, -2 * g.H * g.zv / g.sqrt_g, 1e-12, 1e-9);
        CHECK_REL(lz, 2 * g.H / g.sqrt_g, 1e-12, 1e-9);
    }
}

/* E[G(x) G(x + d)] = exp(-r^2 / 2l^2): 400 realizations (grf_seed 1..400, 64 modes each) x 50
   random points x a random direction per point, at r = 0, l/2, l, 2l. Var(G G') <= 2 gives an
   i.i.d. standard error <= 0.01 and the per-realization spread (1/M) Var cos <= 1/128 adds
   <= 0.0045 over 400 realizations: tol 0.05 is ~4.5 sigma (measured deviations <= 0.01). The
   i.i.d. standard error is asserted too, so a heavier-tailed G cannot pass by luck. */
static void grf_empirical_covariance_matches_squared_exponential(void)
{
    impinn_scene s;
    impinn_rng r;
    const double l = 0.08, rs[4] = {0.0, 0.5, 1.0, 2.0};
    const int reals = 400, pts = 50;
    double sum[4] = {0, 0, 0, 0}, sum2[4] = {0, 0, 0, 0}, nsamp = (double)reals * pts;
    int q, i, k;
    impinn_scene_init_flat(&s);
    s.grf_sigma = 0.5, s.grf_length = l, s.grf_modes = 64;
    impinn_rng_seed(&r, 41);
    for (q = 0; q < reals; ++q) {
        s.grf_seed = (uint64_t)(q + 1);
        CHECK(impinn_scene_prepare(&s, NULL) == IMPINN_OK);
        for (i = 0; i < pts; ++i) {
            double u = impinn_rng_uniform(&r), v = impinn_rng_uniform(&r);
            double a = 2.0 * IMPINN__PI * impinn_rng_uniform(&r), h0[6], g0;
            impinn_height(&s, u, v, h0);
            g0 = h0[0] / s.grf_sigma;
            for (k = 0; k < 4; ++k) {
                double h1[6], p;
                impinn_height(&s, u + rs[k] * l * cos(a), v + rs[k] * l * sin(a), h1);
                p = g0 * h1[0] / s.grf_sigma;
                sum[k] += p, sum2[k] += p * p;
            }
        }
    }
    for (k = 0; k < 4; ++k) {
        double mean = sum[k] / nsamp, se = sqrt((sum2[k] / nsamp - mean * mean) / nsamp);
        CHECK_NEAR(mean, exp(-0.5 * rs[k] * rs[k]), 0.05);
        CHECK(se < 0.015);
    }
}

/* Single wrinkle z = A sin(2 pi u) cos(2 pi v): with C = cos 4 pi u, D = cos 4 pi v,
   det g = 1 + 2 pi^2 A^2 (1 + C D), so mean det g = 1 + A^2 (2 pi)^2 / 2, std det g = pi^2 A^2,
   std z = A / 2, mean z = 0; the midpoint grid (n = 64) sums these trigonometric polynomials
   exactly. Grid extremes: z max = A cos^2(pi/n) (centres half a cell from the peak); C D
   ranges over +-cos^2(2 pi/n). Area against a Simpson rule on 400 x 400 intervals of
   sqrt(det g) written out here. */
static void statistics_of_single_wrinkle_match_closed_forms(void)
{
    impinn_scene s;
    impinn_geometry_stats st;
    impinn_error err;
    const double A = 0.1, pi = IMPINN__PI, b = 2 * pi * pi * A * A;
    const int n = 64, ns = 400;
    double c2 = cos(2 * pi / n) * cos(2 * pi / n), area = 0;
    int i, j;
    impinn_scene_init_flat(&s);
    s.n_wrinkles = 1;
    s.wrinkle[0].amplitude = A, s.wrinkle[0].freq_u = 1, s.wrinkle[0].freq_v = 1;
    s.wrinkle[0].phase = 0;
    CHECK(impinn_scene_prepare(&s, NULL) == IMPINN_OK);
    CHECK(impinn_geometry_statistics(&s, n, &st, &err) == IMPINN_OK);
    CHECK(st.n == n);
    CHECK_NEAR(st.z.mean, 0.0, 1e-14);
    CHECK_NEAR(st.z.std, A / 2, 1e-13);
    CHECK_NEAR(st.z.max, A * cos(pi / n) * cos(pi / n), 1e-14);
    CHECK_NEAR(st.z.min, -A * cos(pi / n) * cos(pi / n), 1e-14);
    CHECK_NEAR(st.det_g.mean, 1 + A * A * 4 * pi * pi / 2, 1e-13);
    CHECK_NEAR(st.det_g.std, pi * pi * A * A, 1e-12);
    CHECK_NEAR(st.det_g.max, 1 + b * (1 + c2), 1e-13);
    CHECK_NEAR(st.det_g.min, 1 + b * (1 - c2), 1e-13);
    for (j = 0; j <= ns; ++j) {
        double v = (double)j / ns, wv = (j == 0 || j == ns) ? 1 : (j % 2 ? 4 : 2);
        for (i = 0; i <= ns; ++i) {
            double u = (double)i / ns, wu = (i == 0 || i == ns) ? 1 : (i % 2 ? 4 : 2);
            area += wu * wv * sqrt(1 + b * (1 + cos(4 * pi * u) * cos(4 * pi * v)));
        }
    }
    area /= 9.0 * ns * ns;
    CHECK_NEAR(st.area, area, 1e-10);
    CHECK(st.area > 1.0 && st.area < sqrt(st.det_g.mean)); /* Jensen: E W < sqrt(E W^2) */
}

/* The routine's aggregation (mean, population std, min, max, midpoint area) against a direct
   two-pass computation over the same cell centres, on the full cloth; bad n is an error. */
static void statistics_on_cloth_match_two_pass_computation(void)
{
    impinn_scene s;
    impinn_geometry_stats st, keep;
    impinn_error err;
    const int n = 48;
    double sum[4] = {0, 0, 0, 0}, ss[4] = {0, 0, 0, 0}, mn[4], mx[4], area = 0;
    const impinn_field_stats *f[4];
    int i, j, k;
    geo_scene(&s, GEO_ALL);
    CHECK(impinn_geometry_statistics(&s, n, &st, &err) == IMPINN_OK);
    for (k = 0; k < 4; ++k) mn[k] = 1e300, mx[k] = -1e300;
    for (j = 0; j < n; ++j)
        for (i = 0; i < n; ++i) {
            impinn_geom g;
            double x[4];
            impinn_geometry(&s, (i + 0.5) * (1.0 / n), (j + 0.5) * (1.0 / n), &g);
            x[0] = g.z, x[1] = g.K, x[2] = g.H, x[3] = g.det_g;
            for (k = 0; k < 4; ++k) {
                sum[k] += x[k];
                if (x[k] < mn[k]) mn[k] = x[k];
                if (x[k] > mx[k]) mx[k] = x[k];
            }
            area += g.sqrt_g / ((double)n * n);
        }
    f[0] = &st.z, f[1] = &st.K, f[2] = &st.H, f[3] = &st.det_g;
    for (j = 0; j < n; ++j)
        for (i = 0; i < n; ++i) {
            impinn_geom g;
            double x[4];
            impinn_geometry(&s, (i + 0.5) * (1.0 / n), (j + 0.5) * (1.0 / n), &g);
            x[0] = g.z, x[1] = g.K, x[2] = g.H, x[3] = g.det_g;
            for (k = 0; k < 4; ++k) {
                double d = x[k] - sum[k] / ((double)n * n);
                ss[k] += d * d;
            }
        }
    for (k = 0; k < 4; ++k) {
        double mean = sum[k] / ((double)n * n), sd = sqrt(ss[k] / ((double)n * n));
        CHECK_REL(f[k]->mean, mean, 1e-10, 1e-12 + 1e-10 * sd);
        CHECK_REL(f[k]->std, sd, 1e-10, 1e-12);
        CHECK_REL(f[k]->min, mn[k], 1e-12, 1e-12);
        CHECK_REL(f[k]->max, mx[k], 1e-12, 1e-12);
    }
    CHECK_REL(st.area, area, 1e-12, 1.0);
    CHECK(st.det_g.min >= 1.0 && st.area > 1.0);
    keep = st;
    CHECK(impinn_geometry_statistics(&s, 1, &st, &err) == IMPINN_ERR_RANGE);
    CHECK(err.code == IMPINN_ERR_RANGE && strstr(err.message, "n = 1") != NULL);
    CHECK(memcmp(&keep, &st, sizeof st) == 0);
    CHECK(impinn_geometry_statistics(NULL, n, &st, &err) == IMPINN_ERR_ARGUMENT);
}

/* Area of the (non-periodic) cloth: the routine's midpoint rule at n = 200 against Simpson on
   400 x 400 intervals of sqrt_g; both are O(h^2) / O(h^4) accurate, agreeing to ~1e-5. */
static void statistics_area_on_cloth_matches_simpson_rule(void)
{
    impinn_scene s;
    impinn_geometry_stats st;
    const int ns = 400;
    double area = 0;
    int i, j;
    geo_scene(&s, GEO_W | GEO_S);
    CHECK(impinn_geometry_statistics(&s, 200, &st, NULL) == IMPINN_OK);
    for (j = 0; j <= ns; ++j) {
        double wv = (j == 0 || j == ns) ? 1 : (j % 2 ? 4 : 2);
        for (i = 0; i <= ns; ++i) {
            double wu = (i == 0 || i == ns) ? 1 : (i % 2 ? 4 : 2);
            impinn_geom g;
            impinn_geometry(&s, (double)i / ns, (double)j / ns, &g);
            area += wu * wv * g.sqrt_g;
        }
    }
    area /= 9.0 * ns * ns;
    CHECK_REL(st.area, area, 1e-5, 1.0);
}

/* Absent effects cost nothing: a flat scene evaluates no geometry, a wrinkle-only scene never
   touches GRF or sag, a GRF-only scene never touches wrinkles or sag, eps = 0 never evaluates
   phi. The positive controls count exactly. */
static void effect_counters_show_absent_effects_are_never_evaluated(void)
{
    impinn_scene s;
    impinn_counters c;
    impinn_geometry_stats st;
    double h[6];
    int k, zero = 1;
    char buf[128];

    impinn_scene_init_flat(&s); /* flat */
    memset(&c, 0, sizeof c);
    s.counters = &c;
    CHECK((s.effects & IMPINN_EFFECT_CURVED) == 0);
    h[0] = 1;
    impinn_height(&s, 0.3, 0.7, h);
    for (k = 0; k < 6; ++k) zero &= h[k] == 0.0;
    CHECK(zero);
    CHECK(impinn_geometry_statistics(&s, 8, &st, NULL) == IMPINN_OK);
    CHECK(st.area == 1.0 && st.K.max == 0.0 && st.det_g.min == 1.0);
    CHECK(c.geometry == 0 && c.wrinkles == 0 && c.grf == 0 && c.sag == 0);
    CHECK(impinn_feed_rate(&s, 0.3, 0.7) == s.F0);
    CHECK(c.potential == 0);
    CHECK(strstr(impinn_scene_effects_string(&s, buf, sizeof buf), "grf") == NULL);

    geo_scene(&s, GEO_W);
    memset(&c, 0, sizeof c);
    s.counters = &c;
    impinn_height(&s, 0.3, 0.7, h);
    CHECK(c.geometry == 1 && c.wrinkles == 3 && c.grf == 0 && c.sag == 0);
    CHECK(strcmp(impinn_scene_effects_string(&s, buf, sizeof buf),
                 "wrinkles+reaction+diffusion") == 0);

    geo_scene(&s, GEO_G);
    memset(&c, 0, sizeof c);
    s.counters = &c;
    CHECK(impinn_geometry_statistics(&s, 4, &st, NULL) == IMPINN_OK);
    CHECK(c.geometry == 16 && c.grf == 16 * 96 && c.wrinkles == 0 && c.sag == 0);

    geo_scene(&s, GEO_S);
    memset(&c, 0, sizeof c);
    s.counters = &c;
    impinn_height(&s, 0.3, 0.7, h);
    CHECK(c.geometry == 1 && c.sag == 1 && c.wrinkles == 0 && c.grf == 0);

    /* every effect: each term once per call */
    geo_scene(&s, GEO_ALL);
    memset(&c, 0, sizeof c);
    s.counters = &c;
    impinn_height(&s, 0.3, 0.7, h);
    CHECK(c.geometry == 1 && c.wrinkles == 3 && c.grf == 96 && c.sag == 1 && c.potential == 0);

    /* eps = 0: F = F0 and phi is never evaluated; eps != 0: once per call, the right value */
    memset(&c, 0, sizeof c);
    CHECK(impinn_feed_rate(&s, 0.1, 0.2) == s.F0 && c.potential == 0);
    s.potential_eps = 0.5;
    CHECK(impinn_scene_prepare(&s, NULL) == IMPINN_OK);
    CHECK((s.effects & IMPINN_EFFECT_POTENTIAL) != 0);
    CHECK_NEAR(impinn_feed_rate(&s, 0.1, 0.2),
               s.F0 * (1 + 0.5 * cos(4 * IMPINN__PI * 0.1) * sin(4 * IMPINN__PI * 0.2)), 1e-15);
    CHECK(c.potential == 1);
}

/* impinn_pde_rates is the Gray-Scott right-hand side with the scene's F(u,v), Du, Dv, k. */
static void pde_rates_are_the_gray_scott_right_hand_side(void)
{
    impinn_scene s;
    const double u = 0.1, v = 0.2, U = 0.7, V = 0.25, lu = -3.0, lv = 5.0;
    double F, fu, fv;
    impinn_scene_init_flat(&s);
    s.potential_eps = 0.5;
    s.Du = 3e-5, s.Dv = 2e-5, s.k = 0.055;
    CHECK(impinn_scene_prepare(&s, NULL) == IMPINN_OK);
    F = s.F0 * (1 + 0.5 * cos(4 * IMPINN__PI * u) * sin(4 * IMPINN__PI * v));
    impinn_pde_rates(&s, u, v, U, V, lu, lv, &fu, &fv);
    CHECK_NEAR(fu, 3e-5 * lu - U * V * V + F * (1 - U), 1e-15);
    CHECK_NEAR(fv, 2e-5 * lv + U * V * V - (F + 0.055) * V, 1e-15);
}

static void suite_geometry(void)
{
    RUN(height_derivatives_match_finite_differences_wrinkles_only);
    RUN(pde_rates_are_the_gray_scott_right_hand_side);
    RUN(height_derivatives_match_finite_differences_grf_only);
    RUN(height_derivatives_match_finite_differences_sag_only);
    RUN(height_derivatives_match_finite_differences_combined);
    RUN(height_values_match_scene_formulas);
    RUN(metric_times_inverse_is_identity_on_steep_points);
    RUN(curvature_matches_closed_forms_on_paraboloid_and_saddle);
    RUN(curvature_on_cloth_matches_fundamental_forms_from_finite_differences);
    RUN(laplace_beltrami_matches_divergence_form_by_finite_differences);
    RUN(laplace_beltrami_of_coordinates_is_mean_curvature_normal);
    RUN(grf_empirical_covariance_matches_squared_exponential);
    RUN(statistics_of_single_wrinkle_match_closed_forms);
    RUN(statistics_on_cloth_match_two_pass_computation);
    RUN(statistics_area_on_cloth_matches_simpson_rule);
    RUN(effect_counters_show_absent_effects_are_never_evaluated);
}
