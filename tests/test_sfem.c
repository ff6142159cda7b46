/* SFEM reference and metrics: assembly properties, manufactured solutions (L2 order 2),
   an independent finite-difference Gray-Scott, exact discrete mass balance, positivity with
   intrinsic Delaunay flips, the shared metric routines, bad arguments. */

/* A steep cloth: wrinkles + GRF + sag, slopes up to ~2 (many negative weights when lifted). */
static void sfem_steep_cloth(impinn_scene *sc)
{
    impinn_scene_init_flat(sc);
    sc->n_wrinkles = 2;
    sc->wrinkle[0].amplitude = 0.06;
    sc->wrinkle[0].freq_u = 3;
    sc->wrinkle[0].freq_v = 2;
    sc->wrinkle[0].phase = 0.4;
    sc->wrinkle[1].amplitude = 0.03;
    sc->wrinkle[1].freq_u = 5;
    sc->wrinkle[1].freq_v = 6;
    sc->wrinkle[1].phase = 1.1;
    sc->grf_sigma = 0.02;
    sc->grf_modes = 16;
    sc->sag = 0.15;
    sc->potential_eps = 0.3;
    impinn_scene_prepare(sc, NULL);
}

/* z = a cos(pi u) cos(pi v) as one wrinkle: A sin(2 pi 0.5 u + pi/2) cos(2 pi 0.5 v). Its
   slope vanishes on the boundary, so u* = cos(pi u) cos(pi v) satisfies the conormal
   (Neumann) condition. */
static void sfem_bump_scene(impinn_scene *sc, double a)
{
    impinn_scene_init_flat(sc);
    sc->n_wrinkles = 1;
    sc->wrinkle[0].amplitude = a;
    sc->wrinkle[0].freq_u = 0.5;
    sc->wrinkle[0].freq_v = 0.5;
    sc->wrinkle[0].phase = 0.5 * IMPINN__PI;
    impinn_scene_prepare(sc, NULL);
}

/* u* = cos(pi u) cos(pi v) and Delta_M u* in closed form from the geometry coefficients:
   Delta_M psi = g^ij psi_ij - c (z_u psi_u + z_v psi_v). */
static double sfem_ustar(double u, double v) { return cos(IMPINN__PI * u) * cos(IMPINN__PI * v); }

static double sfem_lap_ustar(const impinn_scene *sc, double u, double v)
{
    const double pi = IMPINN__PI;
    impinn_geom g;
    double pu = -pi * sin(pi * u) * cos(pi * v), pv = -pi * cos(pi * u) * sin(pi * v);
    double puu = -pi * pi * sfem_ustar(u, v), pvv = puu, puv = pi * pi * sin(pi * u) * sin(pi * v);
    impinn_geometry(sc, u, v, &g);
    return g.gi11 * puu + 2.0 * g.gi12 * puv + g.gi22 * pvv - g.lb_c * (g.zu * pu + g.zv * pv);
}

static impinn_sfem_config sfem_opts(int n, double dt, int delaunay)
{
    impinn_sfem_config o;
    impinn_sfem_config_init(&o);
    o.n = n;
    o.dt = dt;
    o.delaunay = delaunay;
    return o;
}

/* Dense symmetric eigenvalues by cyclic Jacobi rotations (independent of the library). */
static void sfem_jacobi_eigen(double *A, int n, double *eig)
{
    int sweep, p, q, k;
    for (sweep = 0; sweep < 60; ++sweep) {
        double off = 0.0;
        for (p = 0; p < n; ++p)
            for (q = p + 1; q < n; ++q) off += A[p * n + q] * A[p * n + q];
        if (off < 1e-30) break;
        for (p = 0; p < n; ++p)
            for (q = p + 1; q < n; ++q) {
                double apq = A[p * n + q], th, t, c, s;
                if (fabs(apq) < 1e-300) continue;
                th = (A[q * n + q] - A[p * n + p]) / (2.0 * apq);
                t = (th >= 0 ? 1.0 : -1.0) / (fabs(th) + sqrt(th * th + 1.0));
                c = 1.0 / sqrt(t * t + 1.0);
                s = t * c;
                for (k = 0; k < n; ++k) { /* columns p, q */
                    double akp = A[k * n + p], akq = A[k * n + q];
                    A[k * n + p] = c * akp - s * akq;
                    A[k * n + q] = s * akp + c * akq;
                }
                for (k = 0; k < n; ++k) { /* rows p, q */
                    double apk = A[p * n + k], aqk = A[q * n + k];
                    A[p * n + k] = c * apk - s * aqk;
                    A[q * n + k] = s * apk + c * aqk;
                }
            }
    }
    for (p = 0; p < n; ++p) eig[p] = A[p * n + p];
}

static void sfem_stiffness_is_symmetric_with_zero_row_sums_and_psd(void)
{
    impinn_scene sc;
    int pass;
    sfem_steep_cloth(&sc);
    for (pass = 0; pass < 2; ++pass) { /* lifted grid (negative weights), then flipped */
        impinn_sfem s;
        impinn_sfem_config o = sfem_opts(7, 1.0, pass);
        double *A, *eig, kmax = 0.0, emin = 1e300, e2 = 1e300;
        int i, e, asym = 0, nv, zeros = 0;
        CHECK(impinn_sfem_create(&s, &sc, &o, NULL) == IMPINN_OK);
        nv = s.nv;
        if (pass == 0) CHECK(s.quality.negative_weights > 0);
        A = (double *)calloc((size_t)nv * nv, sizeof(double));
        eig = (double *)calloc((size_t)nv, sizeof(double));
        for (i = 0; i < nv; ++i) {
            double row = s.K_diag[i];
            A[i * nv + i] = s.K_diag[i];
            if (s.K_diag[i] > kmax) kmax = s.K_diag[i];
            for (e = s.row_ptr[i]; e < s.row_ptr[i + 1]; ++e) {
                A[i * nv + s.col[e]] += s.K_off[e];
                row += s.K_off[e];
            }
            CHECK(fabs(row) <= 1e-14 * s.K_diag[i]);
        }
        for (i = 0; i < nv * nv; ++i)
            if (A[i] != A[(i % nv) * nv + i / nv]) asym++;
        CHECK(asym == 0); /* bit-exact: both halves are summed in the same order */
        /* x^T K x >= 0 for random x; impinn_sfem_apply(0, 1) is the dense K */
        {
            impinn_rng rng;
            double *x = (double *)calloc((size_t)nv, sizeof(double));
            double *y = (double *)calloc((size_t)nv, sizeof(double));
            int trial, j;
            impinn_rng_seed(&rng, 11);
            for (trial = 0; trial < 20; ++trial) {
                double q = 0.0, dmax = 0.0;
                for (i = 0; i < nv; ++i) x[i] = impinn_rng_normal(&rng);
                impinn_sfem_apply(&s, 0.0, 1.0, x, y);
                for (i = 0; i < nv; ++i) {
                    double ref = 0.0;
                    for (j = 0; j < nv; ++j) ref += A[i * nv + j] * x[j];
                    if (fabs(ref - y[i]) > dmax) dmax = fabs(ref - y[i]);
                    q += x[i] * y[i];
                }
                CHECK(q >= 0.0);
                CHECK(dmax <= 1e-13 * kmax * nv);
            }
            free(x);
            free(y);
        }
        sfem_jacobi_eigen(A, nv, eig);
        for (i = 0; i < nv; ++i) {
            if (eig[i] < emin) {
                e2 = emin;
                emin = eig[i];
            } else if (eig[i] < e2) {
                e2 = eig[i];
            }
            if (fabs(eig[i]) < 1e-10 * kmax) zeros++;
        }
        CHECK(emin >= -1e-12 * kmax); /* PSD */
        CHECK(zeros == 1);            /* kernel = constants: connected mesh */
        CHECK(e2 > 1e-4 * kmax);
        free(A);
        free(eig);
        impinn_sfem_destroy(&s);
    }
}

static void sfem_fast_operator_matches_csr_including_long_intrinsic_edges(void)
{
    impinn_scene sc;
    impinn_sfem s;
    impinn_sfem_config o = sfem_opts(41, 1.0, 1);
    impinn_cg_info info;
    impinn_rng rng;
    double *rhs, *x, *y, rr = 0.0, bb = 0.0;
    int i;
    sfem_steep_cloth(&sc);
    o.consistent_mass = 1;
    CHECK(impinn_sfem_create(&s, &sc, &o, NULL) == IMPINN_OK);
    CHECK(s.nrem_ > 0); /* flips made edges outside the 4-offset stencil */
    rhs = (double *)calloc((size_t)s.nv, sizeof(double));
    x = (double *)calloc((size_t)s.nv, sizeof(double));
    y = (double *)calloc((size_t)s.nv, sizeof(double));
    impinn_rng_seed(&rng, 5);
    for (i = 0; i < s.nv; ++i) rhs[i] = impinn_rng_normal(&rng);
    CHECK(impinn_sfem_solve(&s, 1.0, 0.3, rhs, x, &info, NULL) == IMPINN_OK);
    CHECK(info.residual <= 1e-10);
    impinn_sfem_apply(&s, 1.0, 0.3, x, y); /* the plain CSR product */
    for (i = 0; i < s.nv; ++i) {
        rr += (y[i] - rhs[i]) * (y[i] - rhs[i]);
        bb += rhs[i] * rhs[i];
    }
    CHECK(sqrt(rr / bb) <= 2e-10);
    free(rhs);
    free(x);
    free(y);
    impinn_sfem_destroy(&s);
}

static void sfem_lumped_mass_sums_to_the_surface_area(void)
{
    impinn_scene sc;
    impinn_geometry_stats st;
    double err_prev = 0.0, area_flip = 0.0;
    int n, k = 0;
    sfem_steep_cloth(&sc);
    CHECK(impinn_geometry_statistics(&sc, 512, &st, NULL) == IMPINN_OK);
    for (n = 17; n <= 65; n = 2 * n - 1, ++k) {
        impinn_sfem s, f;
        impinn_sfem_config o = sfem_opts(n, 1.0, 0), of = sfem_opts(n, 1.0, 1);
        double sum = 0.0, sumf = 0.0, e;
        int i;
        CHECK(impinn_sfem_create(&s, &sc, &o, NULL) == IMPINN_OK);
        CHECK(impinn_sfem_create(&f, &sc, &of, NULL) == IMPINN_OK);
        for (i = 0; i < s.nv; ++i) {
            sum += s.mass[i];
            sumf += f.mass[i];
        }
        CHECK_REL(sum, s.quality.area, 1e-13, 1.0);
        CHECK_REL(sumf, sum, 1e-12, 1.0); /* flips keep the polyhedral area */
        e = fabs(sum - st.area) / st.area;
        CHECK(e < 0.1); /* 5.8e-2, 1.4e-2, 3.6e-3 */
        if (k > 0) CHECK(e < 0.35 * err_prev); /* O(h^2): about 1/4 per halving */
        err_prev = e;
        area_flip = sumf;
        impinn_sfem_destroy(&s);
        impinn_sfem_destroy(&f);
    }
    CHECK(area_flip < st.area); /* an inscribed polyhedron has less area */
}

/* Steady -Delta_M u + u = f on the bump, f = u* - Delta_M u*: (M + K) x = M f. Returns the
   manifold-weighted relative L2 error on a fine metric grid. */
static double sfem_steady_error(const impinn_scene *sc, const impinn_metric_grid *g, int n,
                                int delaunay, int consistent)
{
    impinn_sfem s;
    impinn_sfem_config o = sfem_opts(n, 1.0, delaunay);
    double *f, *rhs, *x, *a, *b, e;
    int i;
    size_t p, np = (size_t)g->n * g->n;
    o.consistent_mass = consistent;
    o.cg_tol = 1e-12;
    if (impinn_sfem_create(&s, sc, &o, NULL) != IMPINN_OK) return 1e9;
    f = (double *)calloc((size_t)s.nv, sizeof(double));
    rhs = (double *)calloc((size_t)s.nv, sizeof(double));
    x = (double *)calloc((size_t)s.nv, sizeof(double));
    for (i = 0; i < s.nv; ++i) {
        double u = (i % n) / (n - 1.0), v = (i / n) / (n - 1.0);
        f[i] = sfem_ustar(u, v) - sfem_lap_ustar(sc, u, v);
    }
    impinn_sfem_apply(&s, 1.0, 0.0, f, rhs); /* M f */
    CHECK(impinn_sfem_solve(&s, 1.0, 1.0, rhs, x, NULL, NULL) == IMPINN_OK);
    a = (double *)calloc(np, sizeof(double));
    b = (double *)calloc(np, sizeof(double));
    for (p = 0; p < np; ++p) {
        a[p] = impinn_sfem_interpolate(&s, x, g->u[p], g->v[p]);
        b[p] = sfem_ustar(g->u[p], g->v[p]);
    }
    e = impinn_rel_l2(a, b, g);
    free(f);
    free(rhs);
    free(x);
    free(a);
    free(b);
    impinn_sfem_destroy(&s);
    return e;
}

static void sfem_steady_manufactured_solution_converges_at_order_two(void)
{
    impinn_scene sc;
    impinn_metric_grid g;
    int variant;
    sfem_bump_scene(&sc, 0.3);
    CHECK(impinn_metric_grid_create(&g, &sc, 192, NULL) == IMPINN_OK);
    for (variant = 0; variant < 3; ++variant) { /* lifted; Delaunay; Delaunay + consistent */
        double e1 = sfem_steady_error(&sc, &g, 17, variant > 0, variant == 2);
        double e2 = sfem_steady_error(&sc, &g, 33, variant > 0, variant == 2);
        double e3 = sfem_steady_error(&sc, &g, 65, variant > 0, variant == 2);
        double p1 = log(e1 / e2) / log(2.0), p2 = log(e2 / e3) / log(2.0);
        CHECK(e1 < 0.05);
        CHECK(p1 >= 1.8 && p1 <= 2.2);
        CHECK(p2 >= 1.8 && p2 <= 2.2);
        if (!(p1 >= 1.8 && p1 <= 2.2 && p2 >= 1.8 && p2 <= 2.2))
            printf("    steady variant %d: errors %.3e %.3e %.3e orders %.3f %.3f\n", variant, e1,
                   e2, e3, p1, p2);
    }
    impinn_metric_grid_destroy(&g);
}

/* Heat equation u_t = Delta_M u + f with u*(t) = exp(-t) cos(pi u) cos(pi v), so
   f = -u* - Delta_M u*; backward Euler (M + dt K) x' = M (x + dt f(t')) with dt = h^2/4, so the
   time error is O(h^2) too. Relative L2 error at T. */
static double sfem_heat_error(const impinn_scene *sc, const impinn_metric_grid *g, int n)
{
    impinn_sfem s;
    impinn_sfem_config o = sfem_opts(n, 1.0, 1);
    const double h = 1.0 / (n - 1), dt = 0.25 * h * h, T = 0.0625;
    int steps = (int)(T / dt + 0.5), i, q;
    double *phi, *x, *tmp, *rhs, *a, *b, e;
    size_t p, np = (size_t)g->n * g->n;
    o.cg_tol = 1e-12;
    if (impinn_sfem_create(&s, sc, &o, NULL) != IMPINN_OK) return 1e9;
    phi = (double *)calloc((size_t)s.nv, sizeof(double));
    x = (double *)calloc((size_t)s.nv, sizeof(double));
    tmp = (double *)calloc((size_t)s.nv, sizeof(double));
    rhs = (double *)calloc((size_t)s.nv, sizeof(double));
    for (i = 0; i < s.nv; ++i) {
        double u = (i % n) * h, v = (i / n) * h;
        x[i] = sfem_ustar(u, v);
        phi[i] = -sfem_ustar(u, v) - sfem_lap_ustar(sc, u, v); /* f = exp(-t) phi */
    }
    for (q = 1; q <= steps; ++q) {
        double tq = q * dt;
        for (i = 0; i < s.nv; ++i) tmp[i] = x[i] + dt * exp(-tq) * phi[i];
        impinn_sfem_apply(&s, 1.0, 0.0, tmp, rhs);
        CHECK(impinn_sfem_solve(&s, 1.0, dt, rhs, x, NULL, NULL) == IMPINN_OK);
    }
    a = (double *)calloc(np, sizeof(double));
    b = (double *)calloc(np, sizeof(double));
    for (p = 0; p < np; ++p) {
        a[p] = impinn_sfem_interpolate(&s, x, g->u[p], g->v[p]);
        b[p] = exp(-steps * dt) * sfem_ustar(g->u[p], g->v[p]);
    }
    e = impinn_rel_l2(a, b, g);
    free(phi);
    free(x);
    free(tmp);
    free(rhs);
    free(a);
    free(b);
    impinn_sfem_destroy(&s);
    return e;
}

static void sfem_heat_manufactured_solution_converges_at_order_two(void)
{
    impinn_scene sc;
    impinn_metric_grid g;
    double e1, e2, e3, p1, p2;
    sfem_bump_scene(&sc, 0.3);
    CHECK(impinn_metric_grid_create(&g, &sc, 128, NULL) == IMPINN_OK);
    e1 = sfem_heat_error(&sc, &g, 9);
    e2 = sfem_heat_error(&sc, &g, 17);
    e3 = sfem_heat_error(&sc, &g, 33);
    p1 = log(e1 / e2) / log(2.0);
    p2 = log(e2 / e3) / log(2.0);
    CHECK(p1 >= 1.8 && p1 <= 2.2);
    CHECK(p2 >= 1.8 && p2 <= 2.2);
    if (!(p1 >= 1.8 && p1 <= 2.2 && p2 >= 1.8 && p2 <= 2.2))
        printf("    heat: errors %.3e %.3e %.3e orders %.3f %.3f\n", e1, e2, e3, p1, p2);
    impinn_metric_grid_destroy(&g);
}

/* Independent reference: vertex-centred 5-point finite differences with mirror (Neumann)
   ghosts, forward Euler with a small step, on the flat square. */
static void sfem_fd_gray_scott(const impinn_scene *sc, int n, double T, double dt, double *U,
                               double *V)
{
    const double h = 1.0 / (n - 1);
    double *u2 = (double *)calloc((size_t)n * n, sizeof(double));
    double *v2 = (double *)calloc((size_t)n * n, sizeof(double));
    int steps = (int)(T / dt + 0.5), q, i, j;
    for (j = 0; j < n; ++j)
        for (i = 0; i < n; ++i)
            impinn_initial_condition(sc, i * h, j * h, &U[j * n + i], &V[j * n + i]);
    for (q = 0; q < steps; ++q) {
        for (j = 0; j < n; ++j)
            for (i = 0; i < n; ++i) {
                int c = j * n + i;
                int w = i > 0 ? c - 1 : c + 1, e = i < n - 1 ? c + 1 : c - 1;
                int s = j > 0 ? c - n : c + n, no = j < n - 1 ? c + n : c - n;
                double lu = (U[w] + U[e] + U[s] + U[no] - 4.0 * U[c]) / (h * h);
                double lv = (V[w] + V[e] + V[s] + V[no] - 4.0 * V[c]) / (h * h);
                double uvv = U[c] * V[c] * V[c], F = sc->F0;
                u2[c] = U[c] + dt * (sc->Du * lu - uvv + F * (1.0 - U[c]));
                v2[c] = V[c] + dt * (sc->Dv * lv + uvv - (F + sc->k) * V[c]);
            }
        memcpy(U, u2, sizeof(double) * n * n);
        memcpy(V, v2, sizeof(double) * n * n);
    }
    free(u2);
    free(v2);
}

static void sfem_flat_scene_matches_an_independent_finite_difference_solver(void)
{
    impinn_scene sc;
    const int n = 33;
    const double T = 60.0;
    double *Uf = (double *)calloc(n * n, sizeof(double));
    double *Vf = (double *)calloc(n * n, sizeof(double));
    double err[2], dts[2] = {1.0, 0.5}, scale = 0.0, floor_;
    int k, i;
    impinn_scene_init_flat(&sc);
    sc.Du = 2e-3; /* diffusion that matters on a 33 x 33 grid: D dt / h^2 = 2 */
    sc.Dv = 1e-3;
    sc.ic_radius = 0.15;
    sc.ic_count = 3;
    impinn_scene_prepare(&sc, NULL);
    sfem_fd_gray_scott(&sc, n, T, 0.02, Uf, Vf);
    for (i = 0; i < n * n; ++i) scale += Vf[i] * Vf[i];
    for (k = 0; k < 2; ++k) {
        impinn_sfem s;
        impinn_sfem_config o = sfem_opts(n, dts[k], 1);
        double d = 0.0;
        CHECK(impinn_sfem_create(&s, &sc, &o, NULL) == IMPINN_OK);
        CHECK(s.quality.flips == 0 && s.quality.negative_weights == 0);
        CHECK(impinn_sfem_advance_to(&s, T, NULL) == IMPINN_OK);
        for (i = 0; i < n * n; ++i) d += (s.V[i] - Vf[i]) * (s.V[i] - Vf[i]);
        err[k] = sqrt(d / scale);
        impinn_sfem_destroy(&s);
    }
    /* V moves by O(1) over the run. The semi-implicit step is first order in dt (measured
       8.8e-2 at dt 1, 5.0e-2 at dt 0.5); what remains as dt -> 0 (Richardson, 1.2e-2) is the
       spatial difference of the two discretizations (the P1 lumped operator differs from the
       mirror-ghost stencil at the corners) plus the FD's own time error. */
    floor_ = 2.0 * err[1] - err[0];
    CHECK(err[0] < 0.15);
    CHECK(err[1] > 0.45 * err[0] && err[1] < 0.7 * err[0]);
    CHECK(fabs(floor_) < 0.03);
    if (!(err[0] < 0.15 && err[1] > 0.45 * err[0] && err[1] < 0.7 * err[0] && fabs(floor_) < 0.03))
        printf("    FD vs SFEM: %.4e (dt 1) %.4e (dt 0.5)\n", err[0], err[1]);
    free(Uf);
    free(Vf);
}

static void sfem_discrete_mass_balance_is_exact(void)
{
    impinn_scene sc;
    int variant;
    sfem_steep_cloth(&sc);
    sc.Du = 2e-3;
    sc.Dv = 1e-3;
    impinn_scene_prepare(&sc, NULL);
    for (variant = 0; variant < 6; ++variant) {
        impinn_sfem s;
        impinn_sfem_config o = sfem_opts(25, 2.0, 1);
        impinn_sfem_balance b;
        o.scheme = variant & 1 ? IMPINN_SFEM_LINEARIZED : IMPINN_SFEM_IMEX;
        o.consistent_mass = (variant >> 1) & 1;
        o.mass_fix = variant < 4;
        CHECK(impinn_sfem_create(&s, &sc, &o, NULL) == IMPINN_OK);
        CHECK(impinn_sfem_step(&s, 40, NULL) == IMPINN_OK);
        b = impinn_sfem_mass_balance(&s);
        CHECK(fabs(b.drift) > 1e-3 * b.mass); /* Gray-Scott is not conservative */
        if (o.mass_fix) CHECK(fabs(b.residual_rel) < 1e-12);
        else CHECK(fabs(b.residual_rel) < 1e-7); /* the solver's 1^T r, tol 1e-10 */
        CHECK(s.last_resid[0] <= 1e-10 && s.last_resid[1] <= 1e-10);
        impinn_sfem_destroy(&s);
    }
}

static double sfem_min_after(const impinn_scene *sc, int n, double dt, int delaunay, int scheme,
                             double T, double *umin)
{
    impinn_sfem s;
    impinn_sfem_config o = sfem_opts(n, dt, delaunay);
    double vmin = 1e9;
    int i;
    o.scheme = (impinn_sfem_scheme)scheme;
    *umin = 1e9;
    CHECK(impinn_sfem_create(&s, sc, &o, NULL) == IMPINN_OK);
    if (delaunay) CHECK(s.quality.negative_weights == 0);
    CHECK(impinn_sfem_advance_to(&s, T, NULL) == IMPINN_OK);
    for (i = 0; i < s.nv; ++i) {
        if (s.U[i] < *umin) *umin = s.U[i];
        if (s.V[i] < vmin) vmin = s.V[i];
    }
    impinn_sfem_destroy(&s);
    return vmin;
}

static void sfem_delaunay_flips_remove_negative_weights_and_keep_fields_nonnegative(void)
{
    impinn_scene sc[2];
    int k;
    sfem_steep_cloth(&sc[0]);
    CHECK(impinn_scene_init_cloth(&sc[1], NULL) == IMPINN_OK);
    for (k = 0; k < 2; ++k) {
        impinn_sfem s;
        impinn_sfem_config o = sfem_opts(65, 1.0, 1);
        double umin, vmin;
        CHECK(impinn_sfem_create(&s, &sc[k], &o, NULL) == IMPINN_OK);
        CHECK(s.quality.negative_lifted > 1000);
        CHECK(s.quality.flips >= s.quality.negative_lifted / 2);
        CHECK(s.quality.negative_weights == 0);
        CHECK(s.quality.clamped <= 10); /* a handful of unflippable boundary edges at most */
        CHECK(s.quality.min_weight >= -1e-12);
        CHECK(s.quality.min_angle_deg > 0.0 && s.quality.max_angle_deg < 180.0);
        impinn_sfem_destroy(&s);
        /* the paper's physics from the seeds, 33 x 33: fronts a few cells wide */
        vmin = sfem_min_after(&sc[k], 33, 1.0, 1, IMPINN_SFEM_IMEX, 200.0, &umin);
        CHECK(umin >= -1e-9 && vmin >= -1e-9); /* non-negative up to the solver tolerance */
        vmin = sfem_min_after(&sc[k], 33, 25.0, 1, IMPINN_SFEM_LINEARIZED, 200.0, &umin);
        CHECK(umin >= -1e-9 && vmin >= -1e-9); /* M-matrix: any dt */
    }
    /* the lifted grid of the steep cloth (450 negative weights) undershoots visibly */
    {
        double umin, vmin = sfem_min_after(&sc[0], 33, 1.0, 0, IMPINN_SFEM_IMEX, 200.0, &umin);
        CHECK(vmin < -1e-4);
    }
}

static void sfem_mollification_and_stable_area_handle_slivers(void)
{
    /* needle: Kahan's Heron against the isosceles closed form (c/4) sqrt(4 a^2 - c^2) */
    double a = 1.0, c = 1e-9, ref = 0.25 * c * sqrt(4.0 * a * a - c * c);
    double len[6] = {1.0, 1.0, 2.0 + 1e-7, 1.0, 1.0, 1.0}, eps;
    CHECK_REL(impinn__tri_area(a, a, c), ref, 1e-14, 0.0);
    CHECK_REL(impinn__tri_area(c, a, a), ref, 1e-14, 0.0);
    CHECK(impinn__tri_area(1.0, 1.0, 2.5) == 0.0); /* violates the inequality: 0, not NaN */
    CHECK(impinn__tri_area(1.0, NAN, 1.0) == 0.0);
    eps = impinn__mollify(len, 2, 1e-6);
    CHECK(eps > 0.0);
    CHECK(len[0] + len[1] - len[2] >= 1e-6 * (1.0 - 1e-9));
    CHECK(impinn__tri_area(len[0], len[1], len[2]) > 0.0);
    CHECK(len[3] == 1.0 + eps);
    CHECK(impinn__mollify(len, 2, 1e-6) < 1e-15); /* already fine: nothing (but round-off) */
}

static void sfem_extreme_slopes_give_finite_matrices_and_steps(void)
{
    impinn_scene sc;
    impinn_sfem s;
    impinn_sfem_config o = sfem_opts(9, 1.0, 1);
    int i, finite = 1;
    impinn_scene_init_flat(&sc);
    sc.n_wrinkles = 1;
    sc.wrinkle[0].amplitude = 10.0; /* slopes ~ 6e4 against cells of 1/8 */
    sc.wrinkle[0].freq_u = 997;
    sc.wrinkle[0].freq_v = 3;
    impinn_scene_prepare(&sc, NULL);
    CHECK(impinn_sfem_create(&s, &sc, &o, NULL) == IMPINN_OK);
    CHECK(s.quality.min_angle_deg > 0.0);
    CHECK(impinn_sfem_step(&s, 3, NULL) == IMPINN_OK);
    for (i = 0; i < s.nv; ++i) finite &= impinn__finite(s.U[i]) && impinn__finite(s.V[i]) &&
                                         impinn__finite(s.K_diag[i]) && s.mass[i] > 0.0;
    CHECK(finite);
    impinn_sfem_destroy(&s);
}

static void sfem_interpolation_reproduces_linear_fields(void)
{
    impinn_scene sc;
    impinn_sfem s;
    impinn_sfem_config o = sfem_opts(11, 1.0, 1);
    impinn_rng rng;
    double *f, worst = 0.0, Uv;
    int i, k;
    sfem_steep_cloth(&sc);
    CHECK(impinn_sfem_create(&s, &sc, &o, NULL) == IMPINN_OK);
    f = (double *)calloc((size_t)s.nv, sizeof(double));
    for (i = 0; i < s.nv; ++i) f[i] = 0.3 + 2.0 * (i % 11) / 10.0 - 0.7 * (i / 11) / 10.0;
    impinn_rng_seed(&rng, 3);
    for (k = 0; k < 1000; ++k) {
        double u = impinn_rng_uniform(&rng), v = impinn_rng_uniform(&rng);
        double d = impinn_sfem_interpolate(&s, f, u, v) - (0.3 + 2.0 * u - 0.7 * v);
        if (fabs(d) > worst) worst = fabs(d);
    }
    CHECK(worst < 1e-14);
    impinn_sfem_state_at(&s, 0.3, 0.6, &Uv, NULL); /* vertex (3, 6) */
    CHECK_NEAR(Uv, s.U[6 * 11 + 3], 1e-15);
    Uv = -1.0;
    impinn_sfem_eval(&s, 0.3, 0.6, &Uv, NULL); /* the name before v0.8 still answers */
    CHECK_NEAR(Uv, s.U[6 * 11 + 3], 1e-15);
    CHECK_NEAR(impinn_sfem_interpolate(&s, f, -1.0, 2.0), f[10 * 11], 1e-15); /* clamped */
    free(f);
    impinn_sfem_destroy(&s);
}

static void sfem_initial_condition_is_the_scene_function_and_advance_lands_on_time(void)
{
    impinn_scene sc;
    impinn_sfem s;
    impinn_sfem_config o = sfem_opts(21, 1.0, 1);
    double U, V;
    sfem_steep_cloth(&sc);
    CHECK(impinn_sfem_create(&s, &sc, &o, NULL) == IMPINN_OK);
    impinn_initial_condition(&sc, 7 * (1.0 / 20), 16 * (1.0 / 20), &U, &V);
    CHECK(s.U[16 * 21 + 7] == U && s.V[16 * 21 + 7] == V);
    CHECK_NEAR(s.F[3], impinn_feed_rate(&sc, 0.15, 0.0), 1e-15);
    CHECK(impinn_sfem_advance_to(&s, 2.5, NULL) == IMPINN_OK);
    CHECK(s.t == 2.5 && s.steps == 3);
    CHECK(fabs(impinn_sfem_mass_balance(&s).residual_rel) < 1e-12);
    impinn_sfem_destroy(&s);
}

/* A host's frame loop (examples/embed.c): impinn_sfem_advance_to the time of each frame, frame
   after frame, takes the very steps of one run that only counts them (impinn_sfem_step from
   t = 0): a frame's span is cut into equal steps of dt, so the two agree to the last bit, in
   the fields and in a read at a point that moves with the frames. SBDF2, whose step ratio
   enters every step, would show a frame cut any other way (a shortened or an extra step). */
static void sfem_advanced_frame_by_frame_equals_one_counted_run(void)
{
    impinn_scene sc;
    impinn_sfem host, ref;
    impinn_sfem_config o = sfem_opts(40, 0.5, 1);
    const double frame_dt = 2.5; /* 5 steps of dt a frame */
    double diff = 0.0, moved = 0.0, a[2], b[2];
    int f, i;
    memset(&host, 0, sizeof host);
    memset(&ref, 0, sizeof ref);
    o.scheme = IMPINN_SFEM_SBDF2;
    CHECK(impinn_scene_init_cloth(&sc, NULL) == IMPINN_OK);
    if (impinn_sfem_create(&host, &sc, &o, NULL) != IMPINN_OK ||
        impinn_sfem_create(&ref, &sc, &o, NULL) != IMPINN_OK) {
        CHECK(!"impinn_sfem_create");
        impinn_sfem_destroy(&host);
        return;
    }
    for (f = 1; f <= 12; ++f) {
        const double u = 0.5 + 0.3 * cos(0.2 * f), v = 0.5 + 0.3 * sin(0.2 * f);
        CHECK(impinn_sfem_advance_to(&host, f * frame_dt, NULL) == IMPINN_OK);
        CHECK(impinn_sfem_step(&ref, 5, NULL) == IMPINN_OK);
        impinn_sfem_state_at(&host, u, v, &a[0], &a[1]);
        impinn_sfem_state_at(&ref, u, v, &b[0], &b[1]);
        diff = fmax(diff, fmax(fabs(a[0] - b[0]), fabs(a[1] - b[1])));
        for (i = 0; i < host.nv; ++i)
            diff = fmax(diff, fmax(fabs(host.U[i] - ref.U[i]), fabs(host.V[i] - ref.V[i])));
    }
    for (i = 0; i < host.nv; ++i) { /* the pattern did evolve: a 0 above is not 0 - 0 */
        double U0, V0;
        impinn_initial_condition(&sc, (i % 40) / 39.0, (i / 40) / 39.0, &U0, &V0);
        moved = fmax(moved, fabs(host.V[i] - V0));
    }
    CHECK_NEAR(diff, 0.0, 0.0);
    CHECK(moved > 1e-2);
    CHECK(host.steps == 60 && ref.steps == 60 && host.t == 30.0 && ref.t == 30.0);
    impinn_sfem_destroy(&host);
    impinn_sfem_destroy(&ref);
}

static void sfem_metric_grid_weights_and_relative_l2(void)
{
    impinn_scene sc;
    impinn_metric_grid g;
    impinn_geometry_stats st;
    double *a, *b, *z;
    size_t p, np;
    sfem_steep_cloth(&sc);
    CHECK(impinn_metric_grid_create(&g, &sc, 64, NULL) == IMPINN_OK);
    CHECK(impinn_geometry_statistics(&sc, 64, &st, NULL) == IMPINN_OK);
    CHECK_REL(g.area, st.area, 1e-13, 1.0); /* the same midpoint rule */
    np = (size_t)g.n * g.n;
    a = (double *)calloc(np, sizeof(double));
    b = (double *)calloc(np, sizeof(double));
    z = (double *)calloc(np, sizeof(double));
    for (p = 0; p < np; ++p) {
        b[p] = 1.0 + g.u[p] * g.v[p];
        a[p] = 1.01 * b[p];
    }
    CHECK_NEAR(impinn_rel_l2(a, b, &g), 0.01, 1e-14);
    CHECK(impinn_rel_l2(b, b, &g) == 0.0);
    CHECK(impinn_rel_l2(a, z, &g) == HUGE_VAL);
    CHECK(impinn_rel_l2(z, z, &g) == 0.0);
    CHECK_REL(impinn_metric_integral(b, &g), impinn_metric_integral(a, &g) / 1.01, 1e-14, 1.0);
    CHECK_NEAR(g.F[0], impinn_feed_rate(&sc, g.u[0], g.v[0]), 1e-15);
    free(a);
    free(b);
    free(z);
    impinn_metric_grid_destroy(&g);
    CHECK(impinn_metric_grid_create(&g, &sc, 1, NULL) == IMPINN_ERR_RANGE);
}

/* U(t) = 1 - (1 - U0) exp(-F t), V = 0 solves dU/dt = F (1 - U) = R_U exactly: the
   trapezoid balance residual falls like the snapshot spacing squared. */
static void sfem_mass_balance_accumulator_converges_on_an_exact_solution(void)
{
    impinn_scene sc;
    impinn_metric_grid g;
    double res[2];
    int k;
    sfem_steep_cloth(&sc);
    sc.potential_eps = 0.0; /* uniform F, so U stays uniform */
    impinn_scene_prepare(&sc, NULL);
    CHECK(impinn_metric_grid_create(&g, &sc, 16, NULL) == IMPINN_OK);
    for (k = 0; k < 2; ++k) {
        impinn_mass_balance mb;
        size_t np = (size_t)g.n * g.n, p;
        double *U = (double *)calloc(np, sizeof(double)), *V = (double *)calloc(np, sizeof(double));
        int q, snaps = k ? 40 : 20;
        impinn_mass_balance_init(&mb);
        for (q = 0; q <= snaps; ++q) {
            double t = 50.0 * q / snaps, u = 1.0 - 0.7 * exp(-sc.F0 * t);
            for (p = 0; p < np; ++p) U[p] = u;
            CHECK(impinn_mass_balance_add(&mb, &g, t, U, V, NULL) == IMPINN_OK);
        }
        CHECK_REL(mb.mass, g.area * (1.0 - 0.7 * exp(-sc.F0 * 50.0)), 1e-13, 1.0);
        CHECK_REL(mb.drift, mb.reaction, 1e-3, 1e-9);
        res[k] = fabs(mb.residual_rel);
        /* errors leave mb unchanged */
        {
            impinn_mass_balance copy = mb;
            impinn_error err;
            CHECK(impinn_mass_balance_add(&mb, &g, 50.0, U, V, &err) == IMPINN_ERR_ARGUMENT);
            CHECK(strstr(err.message, "t = 50") != NULL);
            U[3] = NAN;
            CHECK(impinn_mass_balance_add(&mb, &g, 60.0, U, V, NULL) == IMPINN_ERR_NUMERIC);
            CHECK(memcmp(&copy, &mb, sizeof mb) == 0);
        }
        free(U);
        free(V);
    }
    CHECK(res[0] < 1e-3);
    CHECK(res[1] < 0.3 * res[0]); /* trapezoid: about 1/4 per halving */
    impinn_metric_grid_destroy(&g);
}

static void sfem_sfem_on_the_metric_grid_balances_to_discretization_accuracy(void)
{
    impinn_scene sc;
    impinn_sfem s;
    impinn_sfem_config o = sfem_opts(41, 1.0, 1);
    impinn_metric_grid g;
    impinn_mass_balance mb;
    double *U, *V;
    int q;
    sfem_steep_cloth(&sc);
    sc.Du = 1e-3;
    sc.Dv = 5e-4;
    impinn_scene_prepare(&sc, NULL);
    CHECK(impinn_sfem_create(&s, &sc, &o, NULL) == IMPINN_OK);
    CHECK(impinn_metric_grid_create(&g, &sc, 40, NULL) == IMPINN_OK);
    U = (double *)calloc(1600, sizeof(double));
    V = (double *)calloc(1600, sizeof(double));
    impinn_mass_balance_init(&mb);
    for (q = 0; q <= 60; ++q) {
        if (q) CHECK(impinn_sfem_step(&s, 1, NULL) == IMPINN_OK);
        impinn_sfem_eval_grid(&s, &g, U, V);
        CHECK(impinn_mass_balance_add(&mb, &g, s.t, U, V, NULL) == IMPINN_OK);
    }
    /* the SFEM's own balance is exact; the shared quadrature sees O(dt) + O(h^2) */
    CHECK(fabs(impinn_sfem_mass_balance(&s).residual_rel) < 1e-12);
    CHECK(fabs(mb.residual_rel) < 0.05);
    CHECK_REL(mb.drift, impinn_sfem_mass_balance(&s).drift, 0.05, 1e-6);
    free(U);
    free(V);
    impinn_metric_grid_destroy(&g);
    impinn_sfem_destroy(&s);
}

/* The one name table programs spell schemes with, in enum order; NULL outside it. */
static void sfem_scheme_names_follow_the_enum(void)
{
    CHECK(strcmp(impinn_sfem_scheme_name(IMPINN_SFEM_IMEX), "imex") == 0);
    CHECK(strcmp(impinn_sfem_scheme_name(IMPINN_SFEM_LINEARIZED), "linearized") == 0);
    CHECK(strcmp(impinn_sfem_scheme_name(IMPINN_SFEM_SBDF2), "sbdf2") == 0);
    CHECK(strcmp(impinn_sfem_scheme_name(IMPINN_SFEM_CNAB2), "cnab2") == 0);
    CHECK(impinn_sfem_scheme_name(-1) == NULL);
    CHECK(impinn_sfem_scheme_name(IMPINN_SFEM_SCHEME_COUNT) == NULL);
}

/* impinn_sfem_config_set: by name, with the ranges of impinn_sfem_create, nothing changed on
   error. */
static void sfem_config_set_takes_names_and_checks_the_create_ranges(void)
{
    impinn_sfem_config c, keep;
    impinn_sfem s;
    impinn_scene sc;
    impinn_error e;
    impinn_sfem_config_init(&c);
    CHECK(impinn_sfem_config_set(&c, "tol", 0.7, &e) == IMPINN_OK && c.tol == 0.7);
    CHECK(impinn_sfem_config_set(&c, "scheme", 2, &e) == IMPINN_OK &&
          c.scheme == IMPINN_SFEM_SBDF2);
    CHECK(impinn_sfem_config_set(&c, "n", 30, &e) == IMPINN_OK && c.n == 30);
    keep = c;
    CHECK(impinn_sfem_config_set(&c, "tol", 1.0, &e) == IMPINN_ERR_RANGE);
    CHECK(strstr(e.message, "sfem.tol = 1 (need 0 <= tol < 1") != NULL);
    CHECK(impinn_sfem_config_set(&c, "n", 30.5, &e) == IMPINN_ERR_RANGE);
    CHECK(impinn_sfem_config_set(&c, "dt", NAN, &e) == IMPINN_ERR_RANGE);
    CHECK(impinn_sfem_config_set(&c, "scheme", 4, &e) == IMPINN_ERR_RANGE);
    CHECK(impinn_sfem_config_set(&c, "bogus", 1, &e) == IMPINN_ERR_ARGUMENT);
    CHECK(strstr(e.message, "sfem.bogus") != NULL);
    CHECK(memcmp(&c, &keep, sizeof c) == 0);
    /* what it accepts, impinn_sfem_create accepts */
    impinn_scene_init_flat(&sc);
    CHECK(impinn_sfem_config_set(&c, "tol", 0.999, &e) == IMPINN_OK);
    CHECK(impinn_sfem_create(&s, &sc, &c, &e) == IMPINN_OK);
    impinn_sfem_destroy(&s);
}

static void sfem_bad_arguments_get_clear_errors_and_leave_an_empty_solver(void)
{
    impinn_scene sc;
    impinn_sfem s, copy;
    impinn_sfem_config o;
    impinn_error err;
    double *U0;
    int i;
    sfem_steep_cloth(&sc);
    memset(&s, 0xA5, sizeof s); /* garbage in: a failed create must still leave s empty */
    memset(&copy, 0, sizeof copy);
    o = sfem_opts(1, 1.0, 1);
    CHECK(impinn_sfem_create(&s, &sc, &o, &err) == IMPINN_ERR_RANGE);
    CHECK(strstr(err.message, "n = 1") != NULL);
    o = sfem_opts(-3, 1.0, 1);
    CHECK(impinn_sfem_create(&s, &sc, &o, &err) == IMPINN_ERR_RANGE);
    o = sfem_opts(8, 0.0, 1);
    CHECK(impinn_sfem_create(&s, &sc, &o, &err) == IMPINN_ERR_RANGE);
    CHECK(strstr(err.message, "dt") != NULL);
    o = sfem_opts(8, -1.0, 1);
    CHECK(impinn_sfem_create(&s, &sc, &o, &err) == IMPINN_ERR_RANGE);
    o = sfem_opts(8, NAN, 1);
    CHECK(impinn_sfem_create(&s, &sc, &o, &err) == IMPINN_ERR_RANGE);
    o = sfem_opts(8, 1.0, 1);
    o.cg_tol = NAN;
    CHECK(impinn_sfem_create(&s, &sc, &o, &err) == IMPINN_ERR_RANGE);
    o = sfem_opts(8, 1.0, 1);
    o.mollify = NAN;
    CHECK(impinn_sfem_create(&s, &sc, &o, &err) == IMPINN_ERR_RANGE);
    o = sfem_opts(8, 1.0, 1);
    o.scheme = (impinn_sfem_scheme)7;
    CHECK(impinn_sfem_create(&s, &sc, &o, &err) == IMPINN_ERR_RANGE);
    CHECK(strstr(err.message, "scheme = 7") != NULL);
    o = sfem_opts(8, 1.0, 1);
    o.tol = -1e-3;
    CHECK(impinn_sfem_create(&s, &sc, &o, &err) == IMPINN_ERR_RANGE);
    CHECK(strstr(err.message, "tol") != NULL);
    o.tol = 1e-3;
    o.dt_min = 2.0;
    o.dt_max = 1.0;
    CHECK(impinn_sfem_create(&s, &sc, &o, &err) == IMPINN_ERR_RANGE);
    CHECK(strstr(err.message, "dt_min = 2") != NULL);
    o = sfem_opts(8, 1.0, 1);
    o.threads = -2;
    CHECK(impinn_sfem_create(&s, &sc, &o, &err) == IMPINN_ERR_RANGE);
    CHECK(strstr(err.message, "threads = -2") != NULL);
    o = sfem_opts(8, 1.0, 1);
    sc.T = 0.0;
    CHECK(impinn_sfem_create(&s, &sc, &o, &err) == IMPINN_ERR_RANGE);
    CHECK(strstr(err.message, "T = 0") != NULL);
    sc.T = 2000.0;
    sc.Du = NAN;
    CHECK(impinn_sfem_create(&s, &sc, &o, &err) == IMPINN_ERR_RANGE);
    sc.Du = 2e-5;
    CHECK(impinn_sfem_create(NULL, &sc, &o, &err) == IMPINN_ERR_ARGUMENT);
    CHECK(impinn_sfem_create(&s, NULL, &o, &err) == IMPINN_ERR_ARGUMENT);
    CHECK(impinn_sfem_create(&s, &sc, NULL, &err) == IMPINN_ERR_ARGUMENT); /* init it first */
    CHECK(memcmp(&s, &copy, sizeof s) == 0); /* every failure leaves it zeroed ... */
    impinn_sfem_destroy(&s);                  /* ... which destroy accepts */
    /* a working solver: bad step arguments leave the state as it was */
    CHECK(impinn_sfem_create(&s, &sc, &o, NULL) == IMPINN_OK);
    CHECK(impinn_sfem_step(&s, 2, NULL) == IMPINN_OK);
    U0 = (double *)calloc((size_t)s.nv, sizeof(double));
    memcpy(U0, s.U, sizeof(double) * s.nv);
    CHECK(impinn_sfem_step(&s, -1, &err) == IMPINN_ERR_ARGUMENT);
    CHECK(impinn_sfem_advance_to(&s, NAN, &err) == IMPINN_ERR_ARGUMENT);
    CHECK(impinn_sfem_advance_to(&s, 1.0, &err) == IMPINN_ERR_ARGUMENT); /* before t = 2 */
    CHECK(strstr(err.message, "t_end = 1") != NULL);
    U0[5] = NAN;
    CHECK(impinn_sfem_set_state(&s, 0.0, U0, s.V, &err) == IMPINN_ERR_NUMERIC);
    U0[5] = s.U[5];
    CHECK(impinn_sfem_solve(&s, 0.0, 1.0, U0, U0, NULL, &err) == IMPINN_ERR_ARGUMENT);
    CHECK(s.t == 2.0 && s.steps == 2);
    for (i = 0; i < s.nv; ++i) CHECK(s.U[i] == U0[i]);
    free(U0);
    impinn_sfem_destroy(&s);
    impinn_sfem_destroy(NULL);
    impinn_sfem_destroy(&s); /* zeroed: fine twice */
}

/* ||a - b|| / ||b|| in L2(dM) with the lumped mass, U and V together. */
static double sfem_rel_diff(const impinn_sfem *s, const double *Ua, const double *Va,
                            const double *Ub, const double *Vb)
{
    double num = 0.0, den = 0.0;
    int i;
    for (i = 0; i < s->nv; ++i) {
        double du = Ua[i] - Ub[i], dv = Va[i] - Vb[i];
        num += s->mass[i] * (du * du + dv * dv);
        den += s->mass[i] * (Ub[i] * Ub[i] + Vb[i] * Vb[i]);
    }
    return sqrt(num / den);
}

static const char *sfem_scheme_name(int scheme)
{
    static const char *names[4] = {"imex", "linearized", "sbdf2", "cnab2"};
    return names[scheme];
}

/* Self-convergence in time on a fixed mesh: dt halved three times from 1 on the default cloth
   (n = 30, to t = 50, CG to 1e-13), e(dt) = |X_dt - X_dt/2|; e(dt)/e(dt/2) = 2^order. */
static void sfem_time_order_self_convergence_is_one_or_two(void)
{
    impinn_scene sc;
    int scheme, k;
    CHECK(impinn_scene_init_cloth(&sc, NULL) == IMPINN_OK);
    for (scheme = 0; scheme < 4; ++scheme) {
        const double want = scheme >= IMPINN_SFEM_SBDF2 ? 2.0 : 1.0;
        const double slack = want == 2.0 ? 0.2 : 0.1;
        impinn_sfem s[5];
        double e[4];
        for (k = 0; k < 5; ++k) {
            impinn_sfem_config o = sfem_opts(30, 1.0 / (1 << k), 1);
            o.scheme = (impinn_sfem_scheme)scheme;
            o.cg_tol = 1e-13;
            CHECK(impinn_sfem_create(&s[k], &sc, &o, NULL) == IMPINN_OK);
            CHECK(impinn_sfem_advance_to(&s[k], 50.0, NULL) == IMPINN_OK);
        }
        for (k = 0; k < 4; ++k) e[k] = sfem_rel_diff(&s[0], s[k].U, s[k].V, s[k + 1].U, s[k + 1].V);
        for (k = 0; k < 3; ++k) {
            double order = log(e[k] / e[k + 1]) / log(2.0);
            if (fabs(order - want) > slack)
                printf("    %s: order %.3f between dt = %g and %g\n", sfem_scheme_name(scheme),
                       order, 1.0 / (1 << k), 1.0 / (1 << (k + 1)));
            CHECK_NEAR(order, want, slack);
        }
        for (k = 0; k < 5; ++k) impinn_sfem_destroy(&s[k]);
    }
}

/* A manufactured solution of the semi-discrete system: nodal fields Xs(t) = (Us, Vs) and the
   source S = m^-1 (M dXs/dt + D K Xs) - R(Xs) (M consistent when the solver's is), so Xs(t)
   solves the SFEM's ODE exactly and the error of a run is the time error alone. */
typedef struct sfem_mms {
    int n, calls;
    double *dU, *dV, *y; /* scratch [nv] */
} sfem_mms;

static void sfem_mms_fields(int n, double t, int i, double *U, double *V, double *dU, double *dV)
{
    const double u = (i % n) / (n - 1.0), v = (i / n) / (n - 1.0), pi = IMPINN__PI;
    const double a = cos(pi * u) * cos(pi * v), b = cos(2.0 * pi * u) + 0.5 * cos(pi * v);
    *U = 0.6 + 0.25 * a * cos(0.2 * t);
    *V = 0.2 + 0.08 * b * sin(0.3 * t + 0.4);
    *dU = -0.05 * a * sin(0.2 * t);
    *dV = 0.024 * b * cos(0.3 * t + 0.4);
}

static void sfem_mms_source(void *user, double t, const impinn_sfem *s, double *SU, double *SV)
{
    sfem_mms *m = (sfem_mms *)user;
    int i, c;
    m->calls++;
    for (c = 0; c < 2; ++c) {
        double *S = c ? SV : SU, D = c ? s->Dv : s->Du;
        for (i = 0; i < s->nv; ++i) {
            double U, V, dU, dV;
            sfem_mms_fields(m->n, t, i, &U, &V, &dU, &dV);
            S[i] = c ? V : U; /* Xs, for K Xs below */
            m->dU[i] = c ? dV : dU;
        }
        impinn_sfem_apply(s, 0.0, D, S, m->y); /* D K Xs */
        for (i = 0; i < s->nv; ++i) m->y[i] /= s->mass[i];
        if (s->M_off) {
            impinn_sfem_apply(s, 1.0, 0.0, m->dU, m->dV); /* M dXs/dt */
            for (i = 0; i < s->nv; ++i) m->dV[i] /= s->mass[i];
        } else {
            memcpy(m->dV, m->dU, sizeof(double) * (size_t)s->nv);
        }
        for (i = 0; i < s->nv; ++i) {
            double U, V, dU, dV, uvv;
            sfem_mms_fields(m->n, t, i, &U, &V, &dU, &dV);
            uvv = U * V * V;
            S[i] = m->dV[i] + m->y[i] -
                   (c ? uvv - (s->F[i] + s->k) * V : -uvv + s->F[i] * (1.0 - U));
        }
    }
}

static double sfem_mms_error(int scheme, int consistent, double dt)
{
    const int n = 17;
    impinn_scene sc;
    impinn_sfem s;
    impinn_sfem_config o = sfem_opts(n, dt, 1);
    sfem_mms m;
    double *U, *V, e;
    int i;
    CHECK(impinn_scene_init_cloth(&sc, NULL) == IMPINN_OK);
    sc.Du = 2e-3; /* diffusion that matters on this coarse mesh */
    sc.Dv = 1e-3;
    o.scheme = (impinn_sfem_scheme)scheme;
    o.consistent_mass = consistent;
    o.cg_tol = 1e-13;
    o.source = sfem_mms_source;
    o.source_user = &m;
    m.n = n;
    m.calls = 0;
    m.dU = (double *)calloc(n * n, sizeof(double));
    m.dV = (double *)calloc(n * n, sizeof(double));
    m.y = (double *)calloc(n * n, sizeof(double));
    U = (double *)calloc(n * n, sizeof(double));
    V = (double *)calloc(n * n, sizeof(double));
    CHECK(impinn_sfem_create(&s, &sc, &o, NULL) == IMPINN_OK);
    for (i = 0; i < s.nv; ++i) {
        double du, dv;
        sfem_mms_fields(n, 0.0, i, &U[i], &V[i], &du, &dv);
    }
    CHECK(impinn_sfem_set_state(&s, 0.0, U, V, NULL) == IMPINN_OK);
    CHECK(impinn_sfem_advance_to(&s, 8.0, NULL) == IMPINN_OK);
    for (i = 0; i < s.nv; ++i) {
        double du, dv;
        sfem_mms_fields(n, 8.0, i, &U[i], &V[i], &du, &dv);
    }
    e = sfem_rel_diff(&s, s.U, s.V, U, V);
    CHECK(m.calls == s.steps); /* one time a step: t^(n-1) is the last step's t^n, reused */
    impinn_sfem_destroy(&s);
    free(m.dU), free(m.dV), free(m.y), free(U), free(V);
    return e;
}

static void sfem_manufactured_solution_gives_time_order_one_or_two(void)
{
    int scheme, consistent, k;
    for (consistent = 0; consistent < 2; ++consistent)
        for (scheme = 0; scheme < 4; ++scheme) {
            const double want = scheme >= IMPINN_SFEM_SBDF2 ? 2.0 : 1.0;
            const double slack = want == 2.0 ? 0.2 : 0.1;
            double e[4];
            for (k = 0; k < 4; ++k) e[k] = sfem_mms_error(scheme, consistent, 0.5 / (1 << k));
            CHECK(e[3] < 1e-2);
            for (k = 0; k < 3; ++k) {
                double order = log(e[k] / e[k + 1]) / log(2.0);
                if (fabs(order - want) > slack)
                    printf("    %s%s: order %.3f (errors %.3e, %.3e)\n", sfem_scheme_name(scheme),
                           consistent ? " consistent" : "", order, e[k], e[k + 1]);
                CHECK_NEAR(order, want, slack);
            }
        }
}

/* The two-step balance from the states alone: with constant dt, SBDF2 satisfies
   (3/2) dQ^n - (1/2) dQ^(n-1) = dt m^T (2 R^n - R^(n-1)) and CNAB2 dQ^n = dt m^T
   ((3/2) R^n - (1/2) R^(n-1)), Q = m^T U, after a first step dQ^0 = dt m^T R^0; the solver's
   own balance residual stays at round-off. */
static void sfem_two_step_schemes_balance_mass_exactly(void)
{
    enum { STEPS = 30 };
    impinn_scene sc;
    int scheme, step, i, consistent;
    sfem_steep_cloth(&sc);
    sc.Du = 2e-3;
    sc.Dv = 1e-3;
    impinn_scene_prepare(&sc, NULL);
    for (consistent = 0; consistent < 2; ++consistent)
        for (scheme = IMPINN_SFEM_SBDF2; scheme <= IMPINN_SFEM_CNAB2; ++scheme) {
            impinn_sfem s;
            impinn_sfem_config o = sfem_opts(25, 2.0, 1);
            double Q[STEPS + 1], R[STEPS + 1], dt = o.dt;
            impinn_sfem_balance b;
            o.scheme = (impinn_sfem_scheme)scheme;
            o.consistent_mass = consistent;
            CHECK(impinn_sfem_create(&s, &sc, &o, NULL) == IMPINN_OK);
            for (step = 0; step <= STEPS; ++step) {
                Q[step] = R[step] = 0.0;
                for (i = 0; i < s.nv; ++i) {
                    double u = s.U[i], v = s.V[i];
                    Q[step] += s.mass[i] * u;
                    R[step] += s.mass[i] * (-u * v * v + s.F[i] * (1.0 - u));
                }
                if (step < STEPS) CHECK(impinn_sfem_step(&s, 1, NULL) == IMPINN_OK);
            }
            CHECK_NEAR(Q[1] - Q[0], dt * R[0], 1e-13 * Q[0]);
            for (step = 1; step < STEPS; ++step) {
                double lhs = scheme == IMPINN_SFEM_SBDF2
                                 ? 1.5 * (Q[step + 1] - Q[step]) - 0.5 * (Q[step] - Q[step - 1])
                                 : Q[step + 1] - Q[step];
                double rhs = scheme == IMPINN_SFEM_SBDF2 ? dt * (2.0 * R[step] - R[step - 1])
                                                         : dt * (1.5 * R[step] - 0.5 * R[step - 1]);
                CHECK_NEAR(lhs, rhs, 1e-13 * Q[0]);
            }
            CHECK(fabs(Q[STEPS] - Q[0]) > 1e-3 * Q[0]); /* mass does change */
            b = impinn_sfem_mass_balance(&s);
            CHECK(fabs(b.residual_rel) < 1e-12);
            impinn_sfem_destroy(&s);
        }
}

/* Fixed-block reductions: 1, 2 and 3 threads give the same bits (with OpenMP; without it the
   option is ignored and this checks determinism). Long intrinsic edges and consistent mass
   exercise the remainder entries and the CSR right-hand side. */
static void sfem_threads_give_bit_identical_steps(void)
{
    impinn_scene sc;
    int variant, th;
    sfem_steep_cloth(&sc);
    for (variant = 0; variant < 3; ++variant) {
        impinn_sfem s[3];
        for (th = 0; th < 3; ++th) {
            impinn_sfem_config o = sfem_opts(61, 1.0, 1); /* 3721 vertices: 8 blocks */
            o.scheme = variant == 0 ? IMPINN_SFEM_SBDF2 : variant == 1 ? IMPINN_SFEM_CNAB2
                                                                       : IMPINN_SFEM_IMEX;
            o.consistent_mass = variant == 1;
            o.tol = variant == 0 ? 1e-3 : 0.0;
            o.threads = th + 1;
            CHECK(impinn_sfem_create(&s[th], &sc, &o, NULL) == IMPINN_OK);
            CHECK(s[th].nrem_ > 0);
            CHECK(impinn_sfem_advance_to(&s[th], 40.0, NULL) == IMPINN_OK);
        }
        for (th = 1; th < 3; ++th) {
            CHECK(s[th].steps == s[0].steps && s[th].total_iters == s[0].total_iters);
            CHECK(memcmp(s[th].U, s[0].U, sizeof(double) * s[0].nv) == 0);
            CHECK(memcmp(s[th].V, s[0].V, sizeof(double) * s[0].nv) == 0);
        }
        for (th = 0; th < 3; ++th) impinn_sfem_destroy(&s[th]);
    }
}

/* Adaptive steps: land on every requested time exactly; a 10x smaller tol buys a smaller error
   against a fine fixed-step reference with more steps; a too long first step is rejected, not
   taken blind; a tol too small for dt_min fails with NUMERIC and keeps the last accepted
   state (here the initial one: the first step is checked too). */
static void sfem_adaptive_steps_follow_the_tolerance(void)
{
    impinn_scene sc;
    impinn_sfem ref, s[2];
    impinn_sfem_config o = sfem_opts(30, 1.0 / 16, 1);
    impinn_error err;
    double e[2], t_before, *U0;
    int k, q;
    CHECK(impinn_scene_init_cloth(&sc, NULL) == IMPINN_OK);
    o.scheme = IMPINN_SFEM_SBDF2;
    o.cg_tol = 1e-13;
    CHECK(impinn_sfem_create(&ref, &sc, &o, NULL) == IMPINN_OK);
    CHECK(impinn_sfem_advance_to(&ref, 60.0, NULL) == IMPINN_OK);
    for (k = 0; k < 2; ++k) {
        o.dt = 0.25;
        o.tol = k ? 1e-4 : 1e-3;
        CHECK(impinn_sfem_create(&s[k], &sc, &o, NULL) == IMPINN_OK);
        for (q = 1; q <= 7; ++q) { /* frames at awkward times */
            double t = q == 7 ? 60.0 : 8.3 * q;
            CHECK(impinn_sfem_advance_to(&s[k], t, NULL) == IMPINN_OK);
            CHECK(s[k].t == t);
        }
        e[k] = sfem_rel_diff(&ref, s[k].U, s[k].V, ref.U, ref.V);
        CHECK(s[k].dt_max_used > 2.0 * s[k].dt_min_used); /* the steps did adapt */
    }
    CHECK(s[1].steps > s[0].steps);
    CHECK(e[1] < e[0] / 3.0);
    CHECK(e[0] < 1e-2);
    impinn_sfem_destroy(&s[0]);
    impinn_sfem_destroy(&s[1]);
    impinn_sfem_destroy(&ref);
    /* rejections, then failure at dt_min */
    o.dt = 4.0;
    o.tol = 1e-5;
    CHECK(impinn_sfem_create(&s[0], &sc, &o, NULL) == IMPINN_OK);
    CHECK(impinn_sfem_advance_to(&s[0], 20.0, NULL) == IMPINN_OK);
    CHECK(s[0].rejected > 0);
    impinn_sfem_destroy(&s[0]);
    o.tol = 1e-12;
    o.dt = 1.0;
    o.dt_min = 0.5;
    CHECK(impinn_sfem_create(&s[0], &sc, &o, NULL) == IMPINN_OK);
    U0 = (double *)malloc(sizeof(double) * s[0].nv);
    memcpy(U0, s[0].U, sizeof(double) * s[0].nv);
    t_before = s[0].t;
    CHECK(impinn_sfem_advance_to(&s[0], 10.0, &err) == IMPINN_ERR_NUMERIC);
    CHECK(strstr(err.message, "dt_min") != NULL);
    CHECK(s[0].t == t_before);
    CHECK(memcmp(U0, s[0].U, sizeof(double) * s[0].nv) == 0);
    free(U0);
    impinn_sfem_destroy(&s[0]);
}

/* The SFEM's VTK: the lifted grid's n^2 points (u, v, z), 2 (n-1)^2 triangles split along the
   cell diagonal, and U, V at the vertices, numbers exact (read back with strtod). */
static void sfem_vtk_holds_the_lifted_grid_and_the_fields(void)
{
    const char *path = "build/tests/out_sfem.vtk";
    impinn_scene sc;
    impinn_sfem s;
    impinn_sfem_config o = sfem_opts(3, 1.0, 1);
    impinn_error err;
    unsigned char *txt;
    const char *p;
    size_t len;
    CHECK(impinn_scene_init_cloth(&sc, NULL) == IMPINN_OK);
    CHECK(impinn_sfem_create(&s, &sc, &o, NULL) == IMPINN_OK);
    CHECK(impinn_sfem_step(&s, 2, NULL) == IMPINN_OK);
    CHECK(impinn_sfem_write_vtk(&s, path, &err) == IMPINN_OK);
    CHECK(impinn_sfem_write_vtk(NULL, path, &err) == IMPINN_ERR_ARGUMENT);
    txt = out_read_file(path, &len);
    CHECK(txt != NULL);
    if (txt) {
        double z4, u8;
        p = strstr((const char *)txt, "POINTS 9 double\n");
        CHECK(p != NULL);
        if (p) { /* vertex 4 is the centre (0.5, 0.5, z) */
            int q;
            p += strlen("POINTS 9 double\n");
            for (q = 0; q < 14; ++q) p = strchr(p, q % 3 == 2 ? '\n' : ' ') + 1;
            z4 = strtod(p, NULL);
            CHECK(z4 == s.z[4]);
        }
        CHECK(strstr((const char *)txt, "\nPOLYGONS 8 32\n3 0 1 4\n3 0 4 3\n") != NULL);
        p = strstr((const char *)txt, "SCALARS U double 1\nLOOKUP_TABLE default\n");
        CHECK(p != NULL);
        if (p) {
            int q;
            p += strlen("SCALARS U double 1\nLOOKUP_TABLE default\n");
            for (q = 0; q < 8; ++q) p = strchr(p, '\n') + 1;
            u8 = strtod(p, NULL);
            CHECK(u8 == s.U[8]);
        }
        CHECK(strstr((const char *)txt, "SCALARS V double 1\n") != NULL);
        free(txt);
    }
    impinn_sfem_destroy(&s);
}

static void suite_sfem(void)
{
    RUN(sfem_stiffness_is_symmetric_with_zero_row_sums_and_psd);
    RUN(sfem_fast_operator_matches_csr_including_long_intrinsic_edges);
    RUN(sfem_lumped_mass_sums_to_the_surface_area);
    RUN(sfem_steady_manufactured_solution_converges_at_order_two);
    RUN(sfem_heat_manufactured_solution_converges_at_order_two);
    RUN(sfem_flat_scene_matches_an_independent_finite_difference_solver);
    RUN(sfem_discrete_mass_balance_is_exact);
    RUN(sfem_delaunay_flips_remove_negative_weights_and_keep_fields_nonnegative);
    RUN(sfem_mollification_and_stable_area_handle_slivers);
    RUN(sfem_extreme_slopes_give_finite_matrices_and_steps);
    RUN(sfem_interpolation_reproduces_linear_fields);
    RUN(sfem_initial_condition_is_the_scene_function_and_advance_lands_on_time);
    RUN(sfem_advanced_frame_by_frame_equals_one_counted_run);
    RUN(sfem_metric_grid_weights_and_relative_l2);
    RUN(sfem_mass_balance_accumulator_converges_on_an_exact_solution);
    RUN(sfem_sfem_on_the_metric_grid_balances_to_discretization_accuracy);
    RUN(sfem_bad_arguments_get_clear_errors_and_leave_an_empty_solver);
    RUN(sfem_time_order_self_convergence_is_one_or_two);
    RUN(sfem_manufactured_solution_gives_time_order_one_or_two);
    RUN(sfem_two_step_schemes_balance_mass_exactly);
    RUN(sfem_threads_give_bit_identical_steps);
    RUN(sfem_adaptive_steps_follow_the_tolerance);
    RUN(sfem_vtk_holds_the_lifted_grid_and_the_fields);
    RUN(sfem_scheme_names_follow_the_enum);
    RUN(sfem_config_set_takes_names_and_checks_the_create_ranges);
}
