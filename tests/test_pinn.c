/* IM-PINN: jets vs finite differences, parameter gradients vs finite differences, Adam,
   Monte-Carlo mass estimator, checkpoints, training, effects. */

static impinn_pinn_config pinn_small_config(void)
{
    impinn_pinn_config c;
    impinn_pinn_config_init_paper(&c);
    c.fourier_m = 6;
    c.fourier_sigma = 1.5;
    c.depth = 2;
    c.width = 10;
    c.n_pde = 24;
    c.n_bc = 12;
    c.n_ic = 12;
    c.mass_slices = 4;
    c.seed = 11;
    return c;
}

/* A curved scene with every height effect and a potential, physics scaled so every term of the
   residual matters at t ~ T. */
static void pinn_curved_scene(impinn_scene *s)
{
    impinn_scene_init_flat(s);
    s->n_wrinkles = 2;
    s->wrinkle[0].amplitude = 0.05;
    s->wrinkle[0].freq_u = 1.5;
    s->wrinkle[0].freq_v = 1.0;
    s->wrinkle[0].phase = 0.3;
    s->wrinkle[1].amplitude = 0.02;
    s->wrinkle[1].freq_u = 3.0;
    s->wrinkle[1].freq_v = 2.0;
    s->grf_sigma = 0.01;
    s->grf_length = 0.2;
    s->grf_modes = 16;
    s->sag = 0.1;
    s->potential_eps = 0.3;
    s->T = 3.0;
    s->Du = 0.2;
    s->Dv = 0.1;
    s->F0 = 0.5;
    s->k = 0.3;
    impinn_scene_prepare(s, NULL);
}

static void pinn_param_count_matches_paper_82690(void)
{
    impinn_pinn_config c;
    impinn_pinn_config_init_paper(&c);
    CHECK(impinn_pinn_param_count(&c) == 82690);
}

#ifdef IMPINN_DOUBLE
/* U at (u, v, t) for finite differences. */
static void pinn_uv(impinn_pinn *p, double u, double v, double t, double *U, double *V)
{
    double x[3];
    impinn_prediction o;
    x[0] = u;
    x[1] = v;
    x[2] = t;
    impinn_pinn_predict(p, 1, x, 0, &o, NULL);
    *U = o.U;
    *V = o.V;
}

/* Every jet channel vs central differences of the network at random cloth points: U_t, and
   Delta_M against the divergence form (1/sqrt g) d_i (sqrt g g^ij d_j psi) built from finite
   differences of the network and impinn_geometry at shifted points. */
static void pinn_jets_match_finite_differences_on_cloth(void)
{
    impinn_scene s;
    impinn_pinn *p = NULL;
    impinn_pinn_config c = pinn_small_config();
    impinn_rng r;
    int k;
    double worst_t = 0, worst_lap = 0;
    pinn_curved_scene(&s);
    CHECK(impinn_pinn_create(&p, &s, &c, NULL) == IMPINN_OK);
    if (!p) return;
    impinn_rng_seed(&r, 5);
    for (k = 0; k < 12; ++k) {
        const double h = 1e-4, u = 0.1 + 0.8 * impinn_rng_uniform(&r),
                     v = 0.1 + 0.8 * impinn_rng_uniform(&r), t = s.T * impinn_rng_uniform(&r);
        double x[3], Up, Um, Vp, Vm, flux[2][2][2], lapU_fd, lapV_fd;
        impinn_prediction o;
        int d, sgn, sp;
        x[0] = u;
        x[1] = v;
        x[2] = t;
        impinn_pinn_predict(p, 1, x, 1, &o, NULL);
        pinn_uv(p, u, v, t + h, &Up, &Vp);
        pinn_uv(p, u, v, t - h, &Um, &Vm);
        CHECK_REL(o.U_t, (Up - Um) / (2 * h), 1e-5, 1e-3);
        CHECK_REL(o.V_t, (Vp - Vm) / (2 * h), 1e-5, 1e-3);
        if (fabs(o.U_t - (Up - Um) / (2 * h)) > worst_t) worst_t = fabs(o.U_t - (Up - Um) / (2 * h));
        /* flux[d][sgn][sp] = sqrt(g) g^dj psi_j at the point shifted by +-H in direction d */
        for (d = 0; d < 2; ++d) {
            for (sgn = 0; sgn < 2; ++sgn) {
                const double H = 5e-4, e = sgn ? H : -H;
                double uu = u + (d == 0 ? e : 0), vv = v + (d == 1 ? e : 0);
                double a1, a2, b1, b2, c1, c2, e1, e2;
                impinn_geom g;
                impinn_geometry(&s, uu, vv, &g);
                pinn_uv(p, uu + h, vv, t, &a1, &a2);
                pinn_uv(p, uu - h, vv, t, &b1, &b2);
                pinn_uv(p, uu, vv + h, t, &c1, &c2);
                pinn_uv(p, uu, vv - h, t, &e1, &e2);
                for (sp = 0; sp < 2; ++sp) {
                    double pu = sp ? (a2 - b2) / (2 * h) : (a1 - b1) / (2 * h);
                    double pv = sp ? (c2 - e2) / (2 * h) : (c1 - e1) / (2 * h);
                    double row = d == 0 ? g.gi11 * pu + g.gi12 * pv : g.gi12 * pu + g.gi22 * pv;
                    flux[d][sgn][sp] = g.sqrt_g * row;
                }
            }
        }
        {
            impinn_geom g0;
            const double H = 5e-4;
            impinn_geometry(&s, u, v, &g0);
            lapU_fd = ((flux[0][1][0] - flux[0][0][0]) + (flux[1][1][0] - flux[1][0][0])) /
                      (2 * H) / g0.sqrt_g;
            lapV_fd = ((flux[0][1][1] - flux[0][0][1]) + (flux[1][1][1] - flux[1][0][1])) /
                      (2 * H) / g0.sqrt_g;
        }
        CHECK_REL(o.lap_U, lapU_fd, 2e-3, 1.0);
        CHECK_REL(o.lap_V, lapV_fd, 2e-3, 1.0);
        if (fabs(o.lap_U - lapU_fd) > worst_lap) worst_lap = fabs(o.lap_U - lapU_fd);
    }
    impinn_pinn_destroy(p);
}

static int pinn_causal; /* pinn_gradient_check with causal weights and a time window */
static int pinn_big;    /* pinn_gradient_check with several chunks a set and vector blocks */

static void pinn_ic_wave(void *user, double u, double v, double *U, double *V)
{
    (void)user;
    *U = 0.8 + 0.1 * cos(3 * u) * v;
    *V = 0.1 + 0.05 * sin(2 * v);
}

/* The parameter gradient of each loss term (others weighted 0) vs central differences. */
static void pinn_gradient_check(double w_pde, double w_bc, double w_ic, double mass_weight,
                                const char *what)
{
    impinn_scene s;
    impinn_pinn *p = NULL;
    impinn_pinn_config c = pinn_small_config();
    impinn_losses L;
    impinn_real *theta, grad_copy[2000];
    size_t n, i, step;
    int bad = 0;
    pinn_curved_scene(&s);
    s.mass_weight = mass_weight;
    s.mass_warmup = 0;
    impinn_scene_prepare(&s, NULL);
    c.w_pde = w_pde;
    c.w_bc = w_bc;
    c.w_ic = w_ic;
    if (pinn_big) {
        /* 2m = 20 and width 20: one full vector block of 16 and a tail; 600 PDE points in 7
           slices of 85-86 (chunks of 2 whole slices), 300 boundary and initial points (chunks
           of IMPINN_PINN_CHUNK = 256 and 44) */
        c.fourier_m = 10;
        c.width = 20;
        c.n_pde = 600;
        c.n_bc = 300;
        c.n_ic = 300;
        c.mass_slices = 7;
    }
    if (pinn_causal) {
        c.causal_eps = 0.5; /* w_s ~ 0 after the first slices: the held-constant weights
                               then barely change the loss, so differences can check it */
        c.t_start = 0.4 * s.T;
        c.t_end = 0.9 * s.T;
        c.ic_fn = pinn_ic_wave;
    }
    CHECK(impinn_pinn_create(&p, &s, &c, NULL) == IMPINN_OK);
    if (!p) return;
    impinn_pinn_sample(p);
    if (pinn_causal) {
        impinn_pinn_losses(p, 0, &L);
        CHECK(p->pde.tau[0] >= 0.4 - 1e-12 && p->pde.tau[p->pde.n - 1] <= 0.9 + 1e-12);
        CHECK(p->pde.tau[0] <= p->pde.tau[p->pde.n - 1]);
        CHECK(p->ic.tau[0] == 0.4 * s.T / s.T && p->ic.a[0] < 0.91);
        CHECK(L.causal_min < 1.0 && (L.causal_min > 0.0 || pinn_big)); /* big: underflows */
        CHECK(L.pde_weighted < L.pde);
    }
    impinn_pinn_losses(p, 1, &L);
    CHECK(L.total > 0);
    theta = impinn_pinn_params(p, &n);
    CHECK(n <= 2000);
    memcpy(grad_copy, impinn_pinn_grad(p, NULL), n * sizeof(impinn_real));
    step = n / 97 + 1;
    for (i = 0; i < n; i += step) {
        const double h = 1e-6;
        double save = theta[i], lp, lm, fd;
        impinn_losses a, b;
        theta[i] = (impinn_real)(save + h);
        impinn_pinn_losses(p, 0, &a);
        theta[i] = (impinn_real)(save - h);
        impinn_pinn_losses(p, 0, &b);
        theta[i] = (impinn_real)save;
        lp = a.total;
        lm = b.total;
        fd = (lp - lm) / (2 * h);
        if (fabs(grad_copy[i] - fd) > 1e-5 * (fabs(fd) + 1e-3 * L.total + 1e-12)) {
            if (bad++ < 3)
                printf("    %s: param %zu grad %.10g fd %.10g\n", what, i, (double)grad_copy[i], fd);
        }
    }
    CHECK(bad == 0);
    impinn_pinn_destroy(p);
}

static void pinn_pde_loss_gradient_matches_finite_differences(void)
{
    pinn_gradient_check(1, 0, 0, 0, "pde");
}
static void pinn_neumann_loss_gradient_matches_finite_differences(void)
{
    pinn_gradient_check(0, 1, 0, 0, "bc");
}
static void pinn_initial_loss_gradient_matches_finite_differences(void)
{
    pinn_gradient_check(0, 0, 1, 0, "ic");
}
static void pinn_mass_loss_gradient_matches_finite_differences(void)
{
    pinn_gradient_check(0, 0, 0, 5.0, "mass");
}
static void pinn_total_loss_gradient_matches_finite_differences(void)
{
    pinn_gradient_check(0.7, 1.3, 2.0, 3.0, "total");
}

/* Causal weights (held constant) and a time window with a callback initial condition. */
static void pinn_causal_windowed_gradient_matches_finite_differences(void)
{
    pinn_causal = 1;
    pinn_gradient_check(1.0, 0.5, 1.0, 2.0, "causal");
    pinn_causal = 0;
}

/* Sets larger than a chunk (slices kept whole) and rows longer than a vector block. */
static void pinn_multi_chunk_gradient_matches_finite_differences(void)
{
    pinn_big = 1;
    pinn_gradient_check(0.7, 1.3, 2.0, 3.0, "chunks");
    pinn_causal = 1;
    pinn_gradient_check(1.0, 0.5, 1.0, 2.0, "chunks causal");
    pinn_causal = 0;
    pinn_big = 0;
}
#endif

/* Chunking is an evaluation order only: one slice (100 points) per chunk gives the losses and
   the gradient of the default chunks up to round-off, with mass, causal weights across chunk
   borders and a time window. */
static void pinn_chunk_size_changes_results_only_by_round_off(void)
{
    impinn_scene s;
    impinn_pinn *p[2] = {NULL, NULL};
    impinn_pinn_config c = pinn_small_config();
    impinn_losses L[2];
    double gmax = 0, dmax = 0, tol = sizeof(impinn_real) == 4 ? 1e-4 : 1e-11;
    size_t i;
    int r;
    pinn_curved_scene(&s);
    s.mass_weight = 2.0;
    s.mass_warmup = 0;
    impinn_scene_prepare(&s, NULL);
    c.fourier_m = 10;
    c.width = 20;
    c.n_pde = 600;
    c.n_bc = 300;
    c.n_ic = 300;
    c.mass_slices = 7;
    c.causal_eps = 0.003;
    c.t_start = 0.2 * s.T;
    c.t_end = 0.7 * s.T;
    for (r = 0; r < 2; ++r) {
        CHECK(impinn_pinn_create(&p[r], &s, &c, NULL) == IMPINN_OK);
        if (!p[r]) return;
        CHECK(p[r]->chunk == 256);
        if (r) p[r]->chunk = 100; /* within the workspace and the task list; PDE chunks:
                                     one slice each, boundary and initial: 100, 100, 100 */
        impinn_pinn_sample(p[r]);
        impinn_pinn_losses(p[r], 1, &L[r]);
    }
    CHECK(L[0].causal_min < 0.5 && L[0].causal_min > 1e-6);
    CHECK_REL(L[1].total, L[0].total, tol, 0.0);
    CHECK_REL(L[1].pde_weighted, L[0].pde_weighted, tol, 0.0);
    CHECK_REL(L[1].mass, L[0].mass, tol, 0.0);
    CHECK_REL(L[1].bc, L[0].bc, tol, 0.0);
    CHECK_REL(L[1].ic, L[0].ic, tol, 0.0);
    CHECK_REL(L[1].causal_min, L[0].causal_min, tol, 0.0);
    for (i = 0; i < p[0]->n_params; ++i) {
        double a = p[0]->grad[i], d = fabs(a - p[1]->grad[i]);
        if (fabs(a) > gmax) gmax = fabs(a);
        if (d > dmax) dmax = d;
    }
    CHECK(gmax > 0);
    CHECK_NEAR(dmax / gmax, 0.0, tol);
    impinn_pinn_destroy(p[0]);
    impinn_pinn_destroy(p[1]);
}

/* The vectorized sin/cos kernel of the features and the geometry against libm. */
static void pinn_fast_sincos_matches_libm(void)
{
    double worst = 0, s, c, x;
    int i;
    for (i = -400000; i <= 400000; ++i) {
        /* |x| <= 1000, every quadrant many times; one rounding at most (a contracted
           a * b + c in C++ would shift the test point between the two calls) */
        x = i % 2 ? i * 2.44140625e-3 : i * 2.5e-3;
        impinn__sincos(x, &s, &c);
        if (fabs(s - sin(x)) > worst) worst = fabs(s - sin(x));
        if (fabs(c - cos(x)) > worst) worst = fabs(c - cos(x));
    }
    for (i = 0; i < 2000; ++i) {
        x = (i - 1000) * 999.37; /* up to the 1e6 limit of the polynomial path */
        impinn__sincos(x, &s, &c);
        if (fabs(s - sin(x)) > worst) worst = fabs(s - sin(x));
        if (fabs(c - cos(x)) > worst) worst = fabs(c - cos(x));
    }
    CHECK_NEAR(worst, 0.0, 4e-16);
    impinn__sincos(3e7, &s, &c); /* beyond: libm */
    CHECK(s == sin(3e7) && c == cos(3e7));
    impinn__sincos(NAN, &s, &c);
    CHECK(s != s && c != c);
    impinn__sincos(0.0, &s, &c);
    CHECK(s == 0.0 && c == 1.0);
}

/* The batched per-point geometry of a sampled batch equals impinn_geometry and
   impinn_feed_rate at the same points (all effects of the default cloth, and a tail block). */
static void pinn_batched_geometry_matches_impinn_geometry(void)
{
    impinn_scene s;
    impinn_pinn *p = NULL;
    impinn_pinn_config c = pinn_small_config();
    double worst = 0;
    int i, k;
    CHECK(impinn_scene_init_cloth(&s, NULL) == IMPINN_OK);
    c.n_pde = 203;
    c.n_bc = 37;
    CHECK(impinn_pinn_create(&p, &s, &c, NULL) == IMPINN_OK);
    if (!p) return;
    impinn_pinn_sample(p);
    for (k = 0; k < 2; ++k) {
        const impinn__pointset *ps = k ? &p->bc : &p->pde;
        CHECK(ps->curved);
        for (i = 0; i < ps->n; ++i) {
            impinn_geom g;
            double d[7];
            int j;
            impinn_geometry(&s, ps->u[i], ps->v[i], &g);
            d[0] = fabs(ps->gi11[i] - g.gi11);
            d[1] = fabs(ps->gi12[i] - g.gi12);
            d[2] = fabs(ps->gi22[i] - g.gi22);
            d[3] = fabs(ps->cu[i] - g.lb_c * g.zu) / (1 + fabs(g.lb_c * g.zu));
            d[4] = fabs(ps->cv[i] - g.lb_c * g.zv) / (1 + fabs(g.lb_c * g.zv));
            d[5] = fabs(ps->sqrt_g[i] - g.sqrt_g);
            d[6] = fabs(ps->F[i] - impinn_feed_rate(&s, ps->u[i], ps->v[i])) / s.F0;
            for (j = 0; j < 7; ++j)
                if (d[j] > worst) worst = d[j];
        }
    }
    CHECK_NEAR(worst, 0.0, 1e-13);
    impinn_pinn_destroy(p);
}

static int pinn_same_state(impinn_pinn *a, impinn_pinn *b);

/* Training is bit-identical run to run; with OpenMP and the built-in GEMM also for 1 and 2
   threads (every parallel loop writes disjoint points; sums over points stay serial). */
static void pinn_training_is_bit_identical_run_to_run_and_across_threads(void)
{
    impinn_scene s;
    impinn_pinn *p[2] = {NULL, NULL};
    impinn_pinn_config c = pinn_small_config();
    impinn_losses L[2];
    int r;
#ifdef _OPENMP
    int keep = omp_get_max_threads();
#endif
    pinn_curved_scene(&s);
    s.mass_weight = 1.0;
    s.mass_warmup = 0;
    impinn_scene_prepare(&s, NULL);
    c.fourier_m = 24;
    c.width = 40;
    c.n_pde = 700;
    c.n_bc = 300;
    c.n_ic = 300;
    c.mass_slices = 5;
    for (r = 0; r < 2; ++r) {
#if defined(_OPENMP) && !defined(IMPINN_USE_CBLAS)
        omp_set_num_threads(r + 1);
#endif
        CHECK(impinn_pinn_create(&p[r], &s, &c, NULL) == IMPINN_OK);
        if (!p[r]) return;
        CHECK(impinn_pinn_train(p[r], 3, NULL, NULL, NULL) == IMPINN_OK);
        impinn_pinn_losses(p[r], 1, &L[r]);
    }
#ifdef _OPENMP
    omp_set_num_threads(keep);
#endif
    CHECK(pinn_same_state(p[0], p[1]));
    CHECK(memcmp(p[0]->grad, p[1]->grad, p[0]->n_params * sizeof(impinn_real)) == 0);
    CHECK(L[0].total == L[1].total && L[0].mass == L[1].mass);
    impinn_pinn_destroy(p[0]);
    impinn_pinn_destroy(p[1]);
}

/* One Adam step by hand: with m = v = 0, the first update is lr * g / (|g| + eps) per entry. */
static void pinn_adam_first_and_second_steps_match_hand_computation(void)
{
    impinn_scene s;
    impinn_pinn *p = NULL;
    impinn_pinn_config c = pinn_small_config();
    impinn_real before[2000], g1[2000];
    impinn_real *theta;
    size_t n, i;
    double worst = 0;
    impinn_scene_init_flat(&s);
    c.lr = 1e-2;
    CHECK(impinn_pinn_create(&p, &s, &c, NULL) == IMPINN_OK);
    if (!p) return;
    theta = impinn_pinn_params(p, &n);
    memcpy(before, theta, n * sizeof(impinn_real));
    CHECK(impinn_pinn_step(p, NULL, NULL) == IMPINN_OK);
    memcpy(g1, impinn_pinn_grad(p, NULL), n * sizeof(impinn_real));
    for (i = 0; i < n; ++i) {
        /* m1 = (1-b1) g, v1 = (1-b2) g^2; bias-corrected: g and g^2 */
        double g = g1[i], expect = before[i] - c.lr * g / (fabs(g) + c.adam_eps);
        double d = fabs(theta[i] - expect);
        if (d > worst) worst = d;
    }
    CHECK_NEAR(worst, 0.0, sizeof(impinn_real) == 4 ? 1e-6 : 1e-12);
    /* second step: m2 = b1 m1 + (1-b1) g2, v2 = b2 v1 + (1-b2) g2^2 */
    memcpy(before, theta, n * sizeof(impinn_real));
    CHECK(impinn_pinn_step(p, NULL, NULL) == IMPINN_OK);
    worst = 0;
    for (i = 0; i < n; ++i) {
        double ga = g1[i], gb = impinn_pinn_grad(p, NULL)[i];
        double m = c.beta1 * (1 - c.beta1) * ga + (1 - c.beta1) * gb;
        double v = c.beta2 * (1 - c.beta2) * ga * ga + (1 - c.beta2) * gb * gb;
        double mh = m / (1 - c.beta1 * c.beta1), vh = v / (1 - c.beta2 * c.beta2);
        double expect = before[i] - c.lr * mh / (sqrt(vh) + c.adam_eps);
        double d = fabs(theta[i] - expect);
        if (d > worst) worst = d;
    }
    CHECK_NEAR(worst, 0.0, sizeof(impinn_real) == 4 ? 1e-6 : 1e-12);
    impinn_pinn_destroy(p);
}

/* The mass loss integrates with dM = sqrt(g) du dv by Monte Carlo over the PDE points: its
   estimate of the area int_M 1 dM must converge like 1/sqrt(N) to the fine-grid area. */
static void pinn_monte_carlo_area_error_shrinks_like_inverse_sqrt_n(void)
{
    impinn_scene s;
    impinn_geometry_stats st;
    double rms[3];
    int sizes[3] = {64, 256, 1024}, k;
    pinn_curved_scene(&s);
    s.sag = 0.3; /* a large area excess */
    impinn_scene_prepare(&s, NULL);
    impinn_geometry_statistics(&s, 600, &st, NULL);
    for (k = 0; k < 3; ++k) {
        impinn_pinn_config c = pinn_small_config();
        impinn_pinn *p = NULL;
        double acc = 0;
        int rep, reps = 200, i;
        c.n_pde = sizes[k];
        c.sampler = IMPINN_SAMPLER_UNIFORM;
        c.seed = 100 + (uint64_t)k;
        CHECK(impinn_pinn_create(&p, &s, &c, NULL) == IMPINN_OK);
        if (!p) return;
        for (rep = 0; rep < reps; ++rep) {
            double est = 0;
            impinn_pinn_sample(p);
            for (i = 0; i < p->pde.n; ++i) est += p->pde.sqrt_g[i];
            est /= p->pde.n;
            acc += (est - st.area) * (est - st.area);
        }
        rms[k] = sqrt(acc / reps);
        impinn_pinn_destroy(p);
    }
    /* 4x the points: error / 2 (1/sqrt(N)), within sampling noise of 200 repetitions */
    CHECK(rms[0] / rms[1] > 1.6 && rms[0] / rms[1] < 2.5);
    CHECK(rms[1] / rms[2] > 1.6 && rms[1] / rms[2] < 2.5);
}

static void pinn_flat_scene_step_evaluates_no_geometry(void)
{
    impinn_scene s;
    impinn_counters cnt;
    impinn_pinn *p = NULL;
    impinn_pinn_config c = pinn_small_config();
    impinn_scene_init_flat(&s);
    memset(&cnt, 0, sizeof cnt);
    s.counters = &cnt;
    CHECK(impinn_pinn_create(&p, &s, &c, NULL) == IMPINN_OK);
    if (!p) return;
    CHECK(impinn_pinn_step(p, NULL, NULL) == IMPINN_OK);
    CHECK(cnt.geometry == 0 && cnt.potential == 0 && cnt.grf == 0);
    impinn_pinn_destroy(p);
    /* and a curved scene does evaluate it, once per PDE and boundary point */
    pinn_curved_scene(&s);
    s.counters = &cnt;
    CHECK(impinn_pinn_create(&p, &s, &c, NULL) == IMPINN_OK);
    if (!p) return;
    CHECK(impinn_pinn_step(p, NULL, NULL) == IMPINN_OK);
    CHECK(cnt.geometry == (uint64_t)(c.n_pde + c.n_bc));
    CHECK(cnt.potential == (uint64_t)(c.n_pde + c.n_bc));
    impinn_pinn_destroy(p);
}

/* NaN in the gradient never reaches the weights: the state rolls back and lr halves. */
static void pinn_nan_gradient_rolls_back_and_halves_learning_rate(void)
{
    impinn_scene s;
    impinn_pinn *p = NULL;
    impinn_pinn_config c = pinn_small_config();
    impinn_real before[2000];
    size_t n, i;
    int finite = 1;
    impinn_error e;
    impinn_scene_init_flat(&s);
    CHECK(impinn_pinn_create(&p, &s, &c, NULL) == IMPINN_OK);
    if (!p) return;
    p->test_nan_at = 3; /* the private test hook */
    for (i = 0; i < 3; ++i) CHECK(impinn_pinn_step(p, NULL, NULL) == IMPINN_OK);
    memcpy(before, p->snap_params, p->n_params * sizeof(impinn_real));
    CHECK(impinn_pinn_step(p, NULL, &e) == IMPINN_ERR_NUMERIC);
    CHECK(strstr(e.message, "rolled back to iteration 2") != NULL);
    CHECK(impinn_pinn_iteration(p) == 2);
    CHECK(p->lr_scale == 0.5);
    impinn_pinn_params(p, &n);
    CHECK(memcmp(before, p->params, n * sizeof(impinn_real)) == 0);
    for (i = 0; i < 5; ++i) CHECK(impinn_pinn_step(p, NULL, NULL) == IMPINN_OK);
    for (i = 0; i < n; ++i) finite &= impinn__finite(p->params[i]);
    CHECK(finite);
    impinn_pinn_destroy(p);
}

/* A short seeded float run on a small scene lowers every loss term on a fixed batch. */
static void pinn_short_training_lowers_every_loss_term(void)
{
    impinn_scene s;
    impinn_pinn *p = NULL;
    impinn_pinn_config c = pinn_small_config();
    impinn_losses a, b;
    pinn_curved_scene(&s);
    s.mass_weight = 1.0;
    s.mass_warmup = 0;
    impinn_scene_prepare(&s, NULL);
    c.fourier_m = 16;
    c.width = 24;
    c.n_pde = 256;
    c.n_bc = 64;
    c.n_ic = 128;
    c.lr = 3e-3;
    CHECK(impinn_pinn_create(&p, &s, &c, NULL) == IMPINN_OK);
    if (!p) return;
    impinn_pinn_sample(p);
    impinn_pinn_losses(p, 0, &a);
    CHECK(impinn_pinn_train(p, 300, NULL, NULL, NULL) == IMPINN_OK);
    impinn_pinn_losses(p, 0, &b); /* the batch of the last step */
    CHECK(impinn_pinn_iteration(p) == 300);
    CHECK(b.total < 0.5 * a.total);
    CHECK(b.pde < a.pde);
    CHECK(b.bc < a.bc);
    CHECK(b.ic < a.ic);
    CHECK(b.mass < a.mass);
    impinn_pinn_destroy(p);
}

static void pinn_bad_config_is_rejected_with_named_field(void)
{
    impinn_scene s;
    impinn_pinn *p = (impinn_pinn *)&s; /* must be reset to NULL */
    impinn_pinn_config c = pinn_small_config();
    impinn_error e;
    impinn_scene_init_flat(&s);
    c.width = 0;
    CHECK(impinn_pinn_create(&p, &s, &c, &e) == IMPINN_ERR_RANGE);
    CHECK(p == NULL);
    CHECK(strstr(e.message, "width") != NULL);
    c = pinn_small_config();
    c.lr = NAN;
    CHECK(impinn_pinn_create(&p, &s, &c, &e) == IMPINN_ERR_RANGE);
    CHECK(strstr(e.message, "lr") != NULL);
    c = pinn_small_config();
    c.mass_slices = c.n_pde + 1;
    CHECK(impinn_pinn_create(&p, &s, &c, &e) == IMPINN_ERR_RANGE);
    /* the rule in the user's field names, not the C expression */
    CHECK(strstr(e.message, "1 <= mass_slices <= n_pde") != NULL && !strstr(e.message, "c->"));
}

static void pinn_fast_tanh_is_accurate_to_float_precision_everywhere(void)
{
    double worst = 0;
    int i;
    for (i = -200000; i <= 200000; ++i) {
        float x = (float)(i * 1e-4);
        double d = fabs((double)impinn__tanh_fast(x) - tanh((double)x));
        if (d > worst) worst = d;
    }
    CHECK_NEAR(worst, 0.0, 1.5e-7);
    CHECK(impinn__tanh_fast(1e30f) == 1.0f && impinn__tanh_fast(-1e30f) == -1.0f);
    CHECK(impinn__tanh_fast(0.0f) == 0.0f);
}


static int pinn_same_state(impinn_pinn *a, impinn_pinn *b)
{
    size_t bytes = a->n_params * sizeof(impinn_real);
    return a->n_params == b->n_params && memcmp(a->params, b->params, bytes) == 0 &&
           memcmp(a->adam_m, b->adam_m, bytes) == 0 && memcmp(a->adam_sqrt_v, b->adam_sqrt_v, bytes) == 0 &&
           memcmp(a->B, b->B, (size_t)a->cfg.fourier_m * 3 * sizeof(double)) == 0 &&
           a->iteration == b->iteration && memcmp(&a->rng, &b->rng, sizeof a->rng) == 0;
}

static void pinn_write_bytes(const char *path, const unsigned char *p, size_t n)
{
    FILE *f = fopen(path, "wb");
    if (f) {
        fwrite(p, 1, n, f);
        fclose(f);
    }
}

static void pinn_checkpoint_round_trip_is_bit_exact_and_bad_files_are_rejected(void)
{
    const char *path = "build/tests/pinn_ckpt.bin", *bad = "build/tests/pinn_ckpt_bad.bin";
    impinn_scene s;
    impinn_pinn *p = NULL, *q = NULL, *other = NULL;
    impinn_pinn_config c = pinn_small_config();
    impinn_error e;
    unsigned char *bytes = NULL;
    size_t n = 0;
    impinn_real keep[2000];
    pinn_curved_scene(&s);
    CHECK(impinn_pinn_create(&p, &s, &c, NULL) == IMPINN_OK);
    if (!p) return;
    CHECK(impinn_pinn_train(p, 5, NULL, NULL, NULL) == IMPINN_OK);
    CHECK(impinn_pinn_save(p, path, &e) == IMPINN_OK);
    CHECK(impinn_pinn_load(&q, path, &e) == IMPINN_OK);
    if (q) {
        CHECK(pinn_same_state(p, q));
        CHECK(q->scene.n_wrinkles == 2 && q->scene.wrinkle[1].freq_u == 3.0);
        CHECK(q->cfg.width == c.width && q->cfg.n_pde == c.n_pde);
        impinn_pinn_destroy(q);
        q = NULL;
    }
    CHECK(impinn__read_file(path, 1u << 30, &bytes, &n, NULL) == IMPINN_OK);
    if (bytes && n > 200) {
        bytes[n / 2] ^= 0x10; /* one flipped bit */
        pinn_write_bytes(bad, bytes, n);
        CHECK(impinn_pinn_load(&q, bad, &e) == IMPINN_ERR_FORMAT && q == NULL);
        CHECK(strstr(e.message, "CRC") != NULL && strstr(e.message, bad) != NULL);
        bytes[n / 2] ^= 0x10;
        pinn_write_bytes(bad, bytes, n - 100); /* truncated */
        CHECK(impinn_pinn_load(&q, bad, &e) == IMPINN_ERR_FORMAT && q == NULL);
        pinn_write_bytes(bad, bytes, 5);
        CHECK(impinn_pinn_load(&q, bad, &e) == IMPINN_ERR_FORMAT);
        memcpy(bytes, "NOTACKPT", 8);
        pinn_write_bytes(bad, bytes, n);
        CHECK(impinn_pinn_load(&q, bad, &e) == IMPINN_ERR_FORMAT);
        CHECK(strstr(e.message, "magic") != NULL);
    }
    CHECK(impinn_pinn_load(&q, "build/tests/no_such_checkpoint.bin", &e) == IMPINN_ERR_IO);
    /* restoring into a different architecture fails and leaves the model as it was */
    c.width = 12;
    CHECK(impinn_pinn_create(&other, &s, &c, NULL) == IMPINN_OK);
    if (other) {
        memcpy(keep, other->params, other->n_params * sizeof(impinn_real));
        CHECK(impinn_pinn_restore(other, path, &e) == IMPINN_ERR_MISMATCH);
        CHECK(strstr(e.message, "architecture") != NULL);
        CHECK(memcmp(keep, other->params, other->n_params * sizeof(impinn_real)) == 0);
        CHECK(impinn_pinn_restore(other, bad, &e) == IMPINN_ERR_FORMAT);
        impinn_pinn_destroy(other);
    }
    free(bytes);
    remove(bad);
    impinn_pinn_destroy(p);
}

static void pinn_resume_from_checkpoint_equals_uninterrupted_run(void)
{
    const char *path = "build/tests/pinn_resume.bin";
    impinn_scene s;
    impinn_pinn *a = NULL, *b = NULL, *r = NULL;
    impinn_pinn_config c = pinn_small_config();
    pinn_curved_scene(&s);
    s.mass_weight = 2.0;
    s.mass_warmup = 10;
    impinn_scene_prepare(&s, NULL);
    c.warmup_iters = 4;
    c.decay_rate = 0.9;
    c.decay_steps = 7;
    CHECK(impinn_pinn_create(&a, &s, &c, NULL) == IMPINN_OK);
    CHECK(impinn_pinn_create(&b, &s, &c, NULL) == IMPINN_OK);
    if (!a || !b) return;
    CHECK(impinn_pinn_train(a, 24, NULL, NULL, NULL) == IMPINN_OK);
    CHECK(impinn_pinn_train(b, 11, NULL, NULL, NULL) == IMPINN_OK);
    CHECK(impinn_pinn_save(b, path, NULL) == IMPINN_OK);
    impinn_pinn_destroy(b);
    CHECK(impinn_pinn_load(&r, path, NULL) == IMPINN_OK);
    if (r) {
        CHECK(impinn_pinn_iteration(r) == 11);
        CHECK(impinn_pinn_train(r, 24, NULL, NULL, NULL) == IMPINN_OK);
        CHECK(pinn_same_state(a, r));
        impinn_pinn_destroy(r);
    }
    impinn_pinn_destroy(a);
    remove(path);
}

/* Every line the trainer prints goes to config.log_fn, in order, without its newline. */
typedef struct pinn_log_capture {
    int lines;
    char line[8][512];
} pinn_log_capture;

static void pinn_log_capture_fn(void *user, const char *line)
{
    pinn_log_capture *cap = (pinn_log_capture *)user;
    if (cap->lines < 8) snprintf(cap->line[cap->lines], sizeof cap->line[0], "%s", line);
    cap->lines++;
}

static void pinn_log_silent_fn(void *user, const char *line)
{
    (void)user;
    (void)line;
}

/* Bytes written to file descriptor 2 while training a fresh small model for 6 iterations
   (log_every 2, one injected rollback) with log function fn; -1 where POSIX is missing. */
static long pinn_stderr_bytes_of_training(impinn_log_fn fn, void *user)
{
#ifdef IMPINN__POSIX
    const char *path = "build/tests/pinn_log_stderr.txt";
    impinn_scene s;
    impinn_pinn *p = NULL;
    impinn_pinn_config c = pinn_small_config();
    FILE *f;
    long bytes = -1;
    int saved;
    impinn_scene_init_flat(&s);
    c.log_every = 2;
    c.log_fn = fn;
    c.log_user = user;
    if (impinn_pinn_create(&p, &s, &c, NULL) != IMPINN_OK) return -1;
    p->test_nan_at = 3;
    fflush(stderr);
    saved = dup(2);
    f = fopen(path, "w+");
    if (saved >= 0 && f && dup2(fileno(f), 2) >= 0) {
        impinn_pinn_train(p, 6, NULL, NULL, NULL);
        fflush(stderr);
        dup2(saved, 2);
        fseek(f, 0, SEEK_END);
        bytes = ftell(f);
    }
    if (saved >= 0) close(saved);
    if (f) fclose(f);
    remove(path);
    impinn_pinn_destroy(p);
    return bytes;
#else
    (void)fn;
    (void)user;
    return -1;
#endif
}

/* A host that steps the model itself (impinn_pinn_step, no impinn_pinn_train) gets the same
   progress and rollback lines, without a target or an ETA; a train call's last iteration off
   the log_every grid gets its own line. */
static void pinn_step_alone_logs_progress_and_rollbacks_through_log_fn(void)
{
    impinn_scene s;
    impinn_pinn *p = NULL;
    impinn_pinn_config c = pinn_small_config();
    pinn_log_capture cap;
    int i, numeric = 0;
    memset(&cap, 0, sizeof cap);
    impinn_scene_init_flat(&s);
    c.log_every = 2;
    c.log_fn = pinn_log_capture_fn;
    c.log_user = &cap;
    CHECK(impinn_pinn_create(&p, &s, &c, NULL) == IMPINN_OK);
    if (!p) return;
    p->test_nan_at = 3;
    for (i = 0; i < 8; ++i) numeric += impinn_pinn_step(p, NULL, NULL) == IMPINN_ERR_NUMERIC;
    CHECK(numeric == 1);
    CHECK(impinn_pinn_iteration(p) == 6); /* 8 steps, one rolled back from 3 to 2 */
    CHECK(cap.lines == 4);                /* it 2, the rollback, it 4, it 6 */
    CHECK(strncmp(cap.line[0], "impinn: it 2  loss ", 19) == 0);
    CHECK(strncmp(cap.line[1], "impinn: iteration 3: non-finite loss or gradient; rolled back", 61) ==
          0);
    CHECK(strncmp(cap.line[2], "impinn: it 4  loss ", 19) == 0);
    CHECK(strncmp(cap.line[3], "impinn: it 6  loss ", 19) == 0);
    CHECK(strstr(cap.line[3], " it/s") != NULL && strstr(cap.line[3], "ETA") == NULL);
    CHECK(impinn_pinn_train(p, 7, NULL, NULL, NULL) == IMPINN_OK);
    CHECK(cap.lines == 5);
    CHECK(strncmp(cap.line[4], "impinn: it 7/7  loss ", 21) == 0);
    impinn_pinn_destroy(p);
}

static void pinn_log_callback_receives_every_line_and_a_silent_one_silences(void)
{
    pinn_log_capture cap;
    long quiet, loud;
    memset(&cap, 0, sizeof cap);
    quiet = pinn_stderr_bytes_of_training(pinn_log_capture_fn, &cap);
    /* iteration 2; the poisoned step rolls back to 2 (its line); then 4 and 6 */
    CHECK(cap.lines == 4);
    CHECK(strncmp(cap.line[0], "impinn: it 2/6  loss ", 21) == 0);
    CHECK(strncmp(cap.line[1], "impinn: iteration 3: non-finite loss or gradient; rolled back", 61) ==
          0);
    CHECK(strncmp(cap.line[2], "impinn: it 4/6  loss ", 21) == 0);
    CHECK(strncmp(cap.line[3], "impinn: it 6/6  loss ", 21) == 0);
    CHECK(strstr(cap.line[3], "ETA 0:00") != NULL);
    CHECK(strchr(cap.line[3], '\n') == NULL);
    if (quiet < 0) return; /* no POSIX descriptors: the rest needs them */
    CHECK(quiet == 0);
    CHECK(pinn_stderr_bytes_of_training(pinn_log_silent_fn, NULL) == 0);
    loud = pinn_stderr_bytes_of_training(NULL, NULL); /* the default: stderr */
    CHECK(loud > 0);
}

/* impinn_pinn_eval_grid puts the model on a metric grid: bitwise the values of one
   impinn_pinn_predict call over the grid points (several chunks here), paper and marching
   models; t past a marching model's horizon is its RANGE error. */
static void pinn_eval_grid_equals_predict_point_by_point(void)
{
    enum { N = 13 };
    impinn_scene s;
    impinn_metric_grid g;
    impinn_pinn_config c = pinn_small_config();
    impinn_error e;
    static double uvt[3 * N * N], U[N * N], V[N * N], V2[N * N];
    static impinn_prediction out[N * N];
    int march, i, same;
    pinn_curved_scene(&s);
    CHECK(impinn_metric_grid_create(&g, &s, N, NULL) == IMPINN_OK);
    for (march = 0; march <= 1; ++march) {
        impinn_pinn *p = NULL;
        double t = march ? 0.0 : 0.3 * s.T;
        if (march) impinn_pinn_config_init(&c), c.n_pde = 64, c.n_bc = 16, c.march_pool = 64;
        CHECK(impinn_pinn_create(&p, &s, &c, NULL) == IMPINN_OK);
        if (!p) continue;
        CHECK(p->inf.cap < N * N); /* several blocks */
        if (!march) CHECK(impinn_pinn_train(p, 3, NULL, NULL, NULL) == IMPINN_OK);
        for (i = 0; i < N * N; ++i) uvt[3 * i] = g.u[i], uvt[3 * i + 1] = g.v[i], uvt[3 * i + 2] = t;
        CHECK(impinn_pinn_predict(p, N * N, uvt, 0, out, NULL) == IMPINN_OK);
        CHECK(impinn_pinn_eval_grid(p, &g, t, U, V, &e) == IMPINN_OK);
        CHECK(impinn_pinn_eval_grid(p, &g, t, NULL, V2, NULL) == IMPINN_OK);
        for (same = 1, i = 0; i < N * N; ++i)
            same &= U[i] == out[i].U && V[i] == out[i].V && V2[i] == V[i];
        CHECK(same);
        if (march) {
            CHECK(impinn_pinn_eval_grid(p, &g, 1.0, U, V, &e) == IMPINN_ERR_RANGE);
            CHECK(strstr(e.message, "impinn_pinn_predict") != NULL);
        }
        impinn_pinn_destroy(p);
    }
    CHECK(impinn_pinn_eval_grid(NULL, &g, 0.0, U, V, &e) == IMPINN_ERR_ARGUMENT);
    impinn_metric_grid_destroy(&g);
}

#ifdef IMPINN_DOUBLE
/* SOAP's state of weight matrix l: its factors and bases (impinn__soap's layout). */
static void pinn_soap_layer(impinn_pinn *p, int l, impinn_real **L, impinn_real **R,
                            impinn_real **QL, impinn_real **QR)
{
    impinn_real *at = p->soap;
    int k, o, i;
    for (k = 0;; ++k) {
        impinn__layer_shape(&p->cfg, k, &o, &i);
        if (k == l) break;
        at += 2 * ((size_t)o * o + (size_t)i * i);
    }
    *L = at;
    *R = *L + (size_t)o * o;
    *QL = *R + (size_t)i * i;
    *QR = *QL + (size_t)o * o;
}
#endif

/* max |Q^T Q - I| of an n x n basis. */
static double pinn_orthonormality_gap(int n, const impinn_real *Q)
{
    double gap = 0.0;
    int a, b, k;
    for (a = 0; a < n; ++a)
        for (b = 0; b < n; ++b) {
            double d = 0.0;
            for (k = 0; k < n; ++k) d += (double)Q[k * n + a] * Q[k * n + b];
            d -= a == b;
            if (fabs(d) > gap) gap = fabs(d);
        }
    return gap;
}

/* SOAP's power steps: on a fixed symmetric matrix with known eigenvalues 1, 1/2, 1/4, ...
   (A = V diag V^T, V a product of plane rotations) the basis stays orthonormal and turns into
   A's eigenbasis (Q^T A Q diagonal); on a rank-2 matrix it stays orthonormal (the null space's
   columns are replaced, not left at zero). */
static void pinn_soap_power_steps_find_the_eigenbasis_and_stay_orthonormal(void)
{
    enum { N = 6 };
    impinn_real A[N * N], Q[N * N], T[N * N], T2[N * N], T3[N * N];
    double V[N * N], c[N * N], off = 0.0, diag = 0.0;
    int a, b, k, it;
    for (a = 0; a < N * N; ++a) V[a] = a % (N + 1) == 0;
    for (a = 0; a + 1 < N; ++a) /* V = product of rotations by 0.3 + 0.2 a in planes (a, a+1) */
        for (k = 0; k < N; ++k) {
            double th = 0.3 + 0.2 * a, x = V[k * N + a], y = V[k * N + a + 1];
            V[k * N + a] = cos(th) * x - sin(th) * y;
            V[k * N + a + 1] = sin(th) * x + cos(th) * y;
        }
    for (a = 0; a < N; ++a)
        for (b = 0; b < N; ++b) {
            double d = 0.0;
            for (k = 0; k < N; ++k) d += V[a * N + k] * ldexp(1.0, -k) * V[b * N + k];
            A[a * N + b] = (impinn_real)d;
        }
    for (a = 0; a < N * N; ++a) Q[a] = (impinn_real)(a % (N + 1) == 0);
    for (it = 0; it < 200; ++it) impinn__soap_orth(N, A, Q, T, T2, T3, c);
    CHECK_NEAR(pinn_orthonormality_gap(N, Q), 0.0, sizeof(impinn_real) == 4 ? 1e-6 : 1e-12);
    for (a = 0; a < N; ++a) /* Q^T A Q */
        for (b = 0; b < N; ++b) {
            double d = 0.0;
            int i, j;
            for (i = 0; i < N; ++i)
                for (j = 0; j < N; ++j) d += (double)Q[i * N + a] * A[i * N + j] * Q[j * N + b];
            if (a == b) diag += fabs(d);
            else if (fabs(d) > off) off = fabs(d);
        }
    CHECK(off < (sizeof(impinn_real) == 4 ? 1e-5 : 1e-9) * diag);
    for (a = 0; a < N; ++a) /* rank 2: A = x x^T + y y^T */
        for (b = 0; b < N; ++b)
            A[a * N + b] = (impinn_real)((1.0 + a) * (1.0 + b) + sin(1.0 + a) * sin(1.0 + b));
    for (it = 0; it < 3; ++it) impinn__soap_orth(N, A, Q, T, T2, T3, c);
    CHECK_NEAR(pinn_orthonormality_gap(N, Q), 0.0, sizeof(impinn_real) == 4 ? 1e-6 : 1e-12);
}

/* A SOAP step is Adam in the rotated basis: with the model's own bases QL, QR after a step
   (soap_every = 1 refreshes them before they are used), its weights, first moment and rotated
   second moment equal a naive double-precision evaluation of
     M = b1 M0 + (1 - b1) G,  G' = QL^T G QR,  S = sqrt(b2 S0^2 + (1 - b2) G'^2),
     W = W0 - lr QL [(QL^T M QR) / bc1 / (S / sqrt(bc2) + eps)] QR^T
   (the library's GEMMs against plain loops), on every layer, at the third step. */
static void pinn_soap_step_is_adam_in_the_rotated_basis(void)
{
#ifdef IMPINN_DOUBLE
    impinn_scene s;
    impinn_pinn *p = NULL;
    impinn_pinn_config c = pinn_small_config();
    static double W0[4000], M0[4000], S0[4000], M[2000], Gp[2000], Mp[2000], D[2000];
    double worst = 0.0, scale = 0.0;
    size_t n;
    int l;
    pinn_curved_scene(&s);
    c.soap_every = 1;
    c.lr = 1e-2;
    CHECK(impinn_pinn_create(&p, &s, &c, NULL) == IMPINN_OK);
    if (!p) return;
    CHECK(impinn_pinn_train(p, 2, NULL, NULL, NULL) == IMPINN_OK);
    n = p->n_params;
    CHECK(n <= 4000);
    if (n > 4000) return;
    memcpy(W0, p->params, n * sizeof(double));
    memcpy(M0, p->adam_m, n * sizeof(double));
    memcpy(S0, p->adam_sqrt_v, n * sizeof(double));
    CHECK(impinn_pinn_step(p, NULL, NULL) == IMPINN_OK);
    for (l = 0; l <= c.depth; ++l) {
        const double t = 3.0, bc1 = 1 - pow(c.beta1, t), bc2 = 1 - pow(c.beta2, t);
        const double *G = p->grad + p->offset[l];
        const size_t off = p->offset[l];
        impinn_real *L, *R, *QL, *QR;
        double smax = 0.0, mmax = 0.0, sgap = 0.0, mgap = 0.0;
        int o, in, a, b, i, j;
        impinn__layer_shape(&c, l, &o, &in);
        pinn_soap_layer(p, l, &L, &R, &QL, &QR);
        CHECK(pinn_orthonormality_gap(o, QL) < 1e-12 && pinn_orthonormality_gap(in, QR) < 1e-12);
        for (a = 0; a < o * in; ++a) M[a] = c.beta1 * M0[off + a] + (1 - c.beta1) * G[a];
        for (a = 0; a < o; ++a) /* G' and m' */
            for (b = 0; b < in; ++b) {
                double g = 0.0, m = 0.0;
                for (i = 0; i < o; ++i)
                    for (j = 0; j < in; ++j) {
                        g += QL[i * o + a] * G[i * in + j] * QR[j * in + b];
                        m += QL[i * o + a] * M[i * in + j] * QR[j * in + b];
                    }
                Gp[a * in + b] = g;
                Mp[a * in + b] = m;
            }
        for (a = 0; a < o * in; ++a) { /* moments to 1e-12 of the layer's largest */
            double S = sqrt(c.beta2 * S0[off + a] * S0[off + a] + (1 - c.beta2) * Gp[a] * Gp[a]);
            if (S > smax) smax = S;
            if (fabs(M[a]) > mmax) mmax = fabs(M[a]);
            if (fabs(p->adam_sqrt_v[off + a] - S) > sgap) sgap = fabs(p->adam_sqrt_v[off + a] - S);
            if (fabs(p->adam_m[off + a] - M[a]) > mgap) mgap = fabs(p->adam_m[off + a] - M[a]);
            Mp[a] = Mp[a] / bc1 / (S / sqrt(bc2) + c.adam_eps);
        }
        CHECK(sgap <= 1e-12 * smax && mgap <= 1e-12 * mmax);
        for (a = 0; a < o; ++a) /* the step back in W's basis */
            for (b = 0; b < in; ++b) {
                double d = 0.0;
                for (i = 0; i < o; ++i)
                    for (j = 0; j < in; ++j) d += QL[a * o + i] * Mp[i * in + j] * QR[b * in + j];
                D[a * in + b] = W0[off + a * in + b] - c.lr * d;
            }
        for (a = 0; a < o * in; ++a) {
            double e = fabs(p->params[off + a] - D[a]);
            if (e > worst) worst = e;
            if (fabs(W0[off + a] - D[a]) > scale) scale = fabs(W0[off + a] - D[a]);
        }
    }
    CHECK(scale > 1e-4); /* the step moved the weights */
    /* directions where G' is at rounding level divide two rounding-level numbers (over eps):
       1e-7 of the step, where a wrong rotation or moment would be of its order */
    CHECK_NEAR(worst, 0.0, 1e-6 * scale);
    impinn_pinn_destroy(p);
#endif
}

/* A SOAP model saves its factors and bases: a resumed run equals the uninterrupted one bit
   for bit. */
static void pinn_soap_checkpoint_resumes_bit_exactly(void)
{
    const char *path = "build/tests/pinn_soap.bin";
    impinn_scene s;
    impinn_pinn *a = NULL, *b = NULL, *r = NULL;
    impinn_pinn_config c = pinn_small_config();
    pinn_curved_scene(&s);
    c.soap_every = 3;
    c.soap_beta = 0.9;
    CHECK(impinn_pinn_create(&a, &s, &c, NULL) == IMPINN_OK);
    CHECK(impinn_pinn_create(&b, &s, &c, NULL) == IMPINN_OK);
    if (!a || !b) return;
    CHECK(impinn_pinn_train(a, 20, NULL, NULL, NULL) == IMPINN_OK);
    CHECK(impinn_pinn_train(b, 10, NULL, NULL, NULL) == IMPINN_OK);
    CHECK(impinn_pinn_save(b, path, NULL) == IMPINN_OK);
    impinn_pinn_destroy(b);
    CHECK(impinn_pinn_load(&r, path, NULL) == IMPINN_OK);
    if (r) {
        CHECK(r->cfg.soap_every == 3 && r->cfg.soap_beta == 0.9 && r->soap_n == a->soap_n);
        CHECK(impinn_pinn_train(r, 20, NULL, NULL, NULL) == IMPINN_OK);
        CHECK(pinn_same_state(a, r));
        CHECK(memcmp(a->soap, r->soap, a->soap_n * sizeof(impinn_real)) == 0);
        impinn_pinn_destroy(r);
    }
    impinn_pinn_destroy(a);
    remove(path);
}

static void suite_pinn(void)
{
    RUN(pinn_fast_tanh_is_accurate_to_float_precision_everywhere);
    RUN(pinn_param_count_matches_paper_82690);
#ifdef IMPINN_DOUBLE
    RUN(pinn_jets_match_finite_differences_on_cloth);
    RUN(pinn_pde_loss_gradient_matches_finite_differences);
    RUN(pinn_neumann_loss_gradient_matches_finite_differences);
    RUN(pinn_initial_loss_gradient_matches_finite_differences);
    RUN(pinn_mass_loss_gradient_matches_finite_differences);
    RUN(pinn_total_loss_gradient_matches_finite_differences);
    RUN(pinn_causal_windowed_gradient_matches_finite_differences);
    RUN(pinn_multi_chunk_gradient_matches_finite_differences);
#endif
    RUN(pinn_chunk_size_changes_results_only_by_round_off);
    RUN(pinn_fast_sincos_matches_libm);
    RUN(pinn_batched_geometry_matches_impinn_geometry);
    RUN(pinn_training_is_bit_identical_run_to_run_and_across_threads);
    RUN(pinn_adam_first_and_second_steps_match_hand_computation);
    RUN(pinn_monte_carlo_area_error_shrinks_like_inverse_sqrt_n);
    RUN(pinn_flat_scene_step_evaluates_no_geometry);
    RUN(pinn_nan_gradient_rolls_back_and_halves_learning_rate);
    RUN(pinn_log_callback_receives_every_line_and_a_silent_one_silences);
    RUN(pinn_step_alone_logs_progress_and_rollbacks_through_log_fn);
    RUN(pinn_eval_grid_equals_predict_point_by_point);
    RUN(pinn_short_training_lowers_every_loss_term);
    RUN(pinn_bad_config_is_rejected_with_named_field);
    RUN(pinn_checkpoint_round_trip_is_bit_exact_and_bad_files_are_rejected);
    RUN(pinn_resume_from_checkpoint_equals_uninterrupted_run);
    RUN(pinn_soap_power_steps_find_the_eigenbasis_and_stay_orthonormal);
    RUN(pinn_soap_step_is_adam_in_the_rotated_basis);
    RUN(pinn_soap_checkpoint_resumes_bit_exactly);
}
