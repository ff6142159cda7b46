/* Time-marching (section 5, "Time-marching"): gradients of the window losses, the hard
   initial condition, grad-norm weights, window edges, checkpoints and resume. */

/* The recipe at a size that trains in milliseconds: m 8, 2 x 8, 64 PDE and 16 boundary
   points, a pool of 256, 3 iterations a window (test_march.c and test_inverse.c). */
static void march_small_config(impinn_pinn_config *c)
{
    impinn_pinn_config_init(c);
    c->fourier_m = 8;
    c->width = 8;
    c->depth = 2;
    c->n_pde = 64;
    c->n_bc = 16;
    c->mass_slices = 4;
    c->march_pool = 256;
    c->march_iters = 3;
}

/* A small marching model on the default cloth (every effect on, mass loss included), with
   front sampling `focus` and the state inputs when `state`. */
static impinn_pinn *march_model_with(int hard_ic, double causal_eps, double focus, int state)
{
    impinn_scene s;
    impinn_pinn_config c;
    impinn_pinn *p = NULL;
    impinn_scene_init_cloth(&s, NULL);
    march_small_config(&c);
    c.n_ic = 16;
    c.hard_ic = hard_ic;
    c.causal_eps = causal_eps;
    c.gradnorm_every = 2;
    c.march_focus = focus;
    c.march_state = state;
    CHECK(impinn_pinn_create(&p, &s, &c, NULL) == IMPINN_OK);
    return p;
}

static impinn_pinn *march_model(int hard_ic, double causal_eps)
{
    return march_model_with(hard_ic, causal_eps, 0.0, 0);
}

/* Some training in window 0, then window 1 with a non-zero head: U_1 comes from a network. */
static void march_into_window_1(impinn_pinn *p)
{
    size_t n, i;
    impinn_real *w = impinn_pinn_params(p, &n);
    for (i = 0; i < n; ++i) w[i] += (impinn_real)(0.05 * sin(1.0 + (double)i));
    CHECK(impinn_pinn_train(p, 4, NULL, NULL, NULL) == IMPINN_OK); /* 3 + 1: window 1 */
}

#ifdef IMPINN_DOUBLE
/* Max |central difference - gradient| over every 5th parameter, relative to max |gradient|. */
static double march_gradient_gap(impinn_pinn *p)
{
    size_t n, i;
    impinn_real *w = impinn_pinn_params(p, &n);
    const impinn_real *g;
    impinn_losses L;
    double gap = 0.0, gmax = 0.0;
    impinn_pinn_sample(p);
    impinn_pinn_losses(p, 1, &L);
    g = impinn_pinn_grad(p, NULL);
    for (i = 0; i < n; i += 5) {
        const impinn_real keep = w[i];
        const double h = 1e-6, gi = g[i];
        double lp, lm;
        w[i] = keep + (impinn_real)h;
        impinn_pinn_losses(p, 0, &L);
        lp = L.total;
        w[i] = keep - (impinn_real)h;
        impinn_pinn_losses(p, 0, &L);
        lm = L.total;
        w[i] = keep;
        impinn_pinn_losses(p, 1, &L); /* the gradient array again */
        g = impinn_pinn_grad(p, NULL);
        if (fabs((lp - lm) / (2 * h) - gi) > gap) gap = fabs((lp - lm) / (2 * h) - gi);
        if (fabs(gi) > gmax) gmax = fabs(gi);
    }
    return gmax > 0 ? gap / gmax : 1.0;
}
#endif

static void march_window_loss_gradients_match_finite_differences(void)
{
#ifdef IMPINN_DOUBLE
    int hard;
    for (hard = 0; hard <= 1; ++hard) { /* hard: PDE, Neumann, mass; soft: also the IC loss */
        impinn_pinn *p = march_model(hard, 0.0);
        if (!p) return;
        march_into_window_1(p);
        CHECK(p->win == 1);
        CHECK_NEAR(march_gradient_gap(p), 0.0, 1e-6);
        impinn_pinn_destroy(p);
    }
#endif
}

#ifdef IMPINN_DOUBLE
/* d/du (dir 0) or d/dv (dir 1) of the model's U (sp 0) or V at (u, v, t), by second-order
   differences of its predictions: central inside [0, 1], one-sided at an edge. */
static double march_fd_slope(impinn_pinn *p, double u, double v, double t, int dir, int sp)
{
    const double h = 1e-5, x = dir ? v : u;
    const double off[3][3] = {{-h, 0, h}, {0, h, 2 * h}, {0, -h, -2 * h}};
    const double wt[3][3] = {{-1, 0, 1}, {-3, 4, -1}, {3, -4, 1}}; /* over 2h */
    const int k = x - h < 0 ? 1 : x + h > 1 ? 2 : 0;
    double sum = 0.0;
    int j;
    for (j = 0; j < 3; ++j) {
        double q[3];
        impinn_prediction r;
        q[0] = u + (dir ? 0 : off[k][j]);
        q[1] = v + (dir ? off[k][j] : 0);
        q[2] = t;
        CHECK(impinn_pinn_predict(p, 1, q, 0, &r, NULL) == IMPINN_OK);
        sum += wt[k][j] * (sp ? r.V : r.U);
    }
    return sum / (2 * h);
}
#endif

/* The marching Neumann loss (window 1, hard initial condition, the cloth, whose initial
   condition has a boundary flux): the mean over the boundary batch of f_U^2 + f_V^2 with
   f = (flux(U(s)) - (1 - rho s) flux(U_1)) / (s D sigma), rho = 1 - exp(-D / neumann_relax)
   (0 when off: the flux of the increment alone), flux = a d_u + b d_v with the metric row at
   the point and the slopes from differences of the model's predictions at t = e + s D and at
   e (U_1); on one model and batch, off and on, and the relaxation changes the loss by more
   than 1%. neumann_relax_from just past the window's start gives the loss without the
   relaxation exactly, at the start the loss with it. With the relaxation on the loss
   gradients still match central differences, and without the hard condition (U = N) it is
   ignored. */
static void march_neumann_loss_is_the_flux_decay_by_differences(void)
{
#ifdef IMPINN_DOUBLE
    const double taus[2] = {0.0, 5.0};
    double loss[2] = {0, 0}, e, D;
    impinn_scene sc;
    impinn_pinn_config cfg;
    impinn_pinn *p = NULL;
    int c, i, sp;
    impinn_scene_init_cloth(&sc, NULL);
    march_small_config(&cfg);
    CHECK(impinn_pinn_create(&p, &sc, &cfg, NULL) == IMPINN_OK);
    if (!p) return;
    march_into_window_1(p);
    CHECK(p->win == 1);
    impinn_pinn_sample(p);
    for (i = 0; i < p->bc.n; ++i) p->bc.tau[i] = 0.1 + 0.8 * (i + 0.5) / p->bc.n; /* s */
    e = p->wins[1].e;
    D = p->wins[1].D;
    for (c = 0; c < 2; ++c) {
        impinn_losses L;
        const double rho = taus[c] > 0 ? 1.0 - exp(-D / taus[c]) : 0.0;
        double want = 0.0;
        p->cfg.neumann_relax = taus[c];
        impinn_pinn_losses(p, 0, &L);
        for (i = 0; i < p->bc.n; ++i) {
            const double u = p->bc.u[i], v = p->bc.v[i], s = p->bc.tau[i];
            for (sp = 0; sp < 2; ++sp) {
                const double fs = p->bc.a[i] * march_fd_slope(p, u, v, e + s * D, 0, sp) +
                                  p->bc.b[i] * march_fd_slope(p, u, v, e + s * D, 1, sp);
                const double f0 = p->bc.a[i] * march_fd_slope(p, u, v, e, 0, sp) +
                                  p->bc.b[i] * march_fd_slope(p, u, v, e, 1, sp);
                const double f = (fs - (1.0 - rho * s) * f0) / (s * D * p->wins[1].sigma[sp]);
                want += f * f;
            }
        }
        want /= p->bc.n;
        CHECK_NEAR(L.bc / want, 1.0, 1e-5);
        loss[c] = L.bc;
    }
    CHECK(fabs(loss[1] / loss[0] - 1.0) > 0.01);
    { /* neumann_relax_from: off in a window that starts before it, on in one starting at it */
        impinn_losses L;
        p->cfg.neumann_relax_from = e + 1e-9;
        impinn_pinn_losses(p, 0, &L);
        CHECK(L.bc == loss[0]);
        p->cfg.neumann_relax_from = e;
        impinn_pinn_losses(p, 0, &L);
        CHECK(L.bc == loss[1]);
    }
    CHECK_NEAR(march_gradient_gap(p), 0.0, 1e-6); /* relaxation on (the last case) */
    impinn_pinn_destroy(p);
    p = march_model(0, 0.0); /* soft condition: the flux of U = N itself */
    if (!p) return;
    march_into_window_1(p);
    impinn_pinn_sample(p);
    for (c = 0; c < 2; ++c) {
        impinn_losses L;
        p->cfg.neumann_relax = taus[c];
        impinn_pinn_losses(p, 0, &L);
        loss[c] = L.bc;
    }
    CHECK(loss[0] > 0 && loss[1] == loss[0]);
    impinn_pinn_destroy(p);
#endif
}

/* Front sampling (march_focus): the importance-weighted losses keep exact gradients. */
static void march_focused_loss_gradients_match_finite_differences(void)
{
#ifdef IMPINN_DOUBLE
    impinn_pinn *p = march_model_with(1, 0.0, 0.6, 0);
    if (!p) return;
    march_into_window_1(p);
    CHECK(p->win == 1 && p->pcdf != NULL);
    CHECK_NEAR(march_gradient_gap(p), 0.0, 1e-6);
    impinn_pinn_destroy(p);
#endif
}

/* Front sampling draws pool points by the rate at the window's start and weights them by
   1 / (n P): its PDE loss estimates the same pool mean as uniform draws (the means over 300
   batches of two estimators agree), while the draws crowd onto the fast points: the tenth of
   the pool with the largest sampling probability gets several times its uniform share. */
static int march_desc(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x < y) - (x > y);
}

static void march_front_sampling_is_unbiased_and_concentrates_on_fast_points(void)
{
    impinn_pinn *uni = march_model_with(1, 0.0, 0.0, 0);
    impinn_pinn *foc = march_model_with(1, 0.0, 0.6, 0);
    double mu = 0.0, mf = 0.0, *pr = NULL, cut, share = 0.0;
    int it, i, np, top, hits = 0, draws = 0;
    if (!uni || !foc) goto done;
    np = foc->pool.n;
    top = np / 10;
    pr = (double *)malloc(sizeof(double) * (size_t)np);
    if (!pr) goto done;
    for (i = 0; i < np; ++i) pr[i] = foc->pcdf[i] - (i ? foc->pcdf[i - 1] : 0.0);
    qsort(pr, (size_t)np, sizeof *pr, march_desc);
    cut = pr[top - 1];
    for (i = 0; i < top; ++i) share += pr[i];
    for (it = 0; it < 300; ++it) {
        impinn_losses L;
        impinn_pinn_sample(uni);
        impinn_pinn_losses(uni, 0, &L);
        mu += L.pde / 300;
        impinn_pinn_sample(foc);
        impinn_pinn_losses(foc, 0, &L);
        mf += L.pde / 300;
        for (i = 0; i < foc->pde.n; ++i, ++draws) {
            int q = foc->pidx[i];
            hits += foc->pcdf[q] - (q ? foc->pcdf[q - 1] : 0.0) >= cut;
        }
    }
    CHECK_REL(mf, mu, 0.08, 0.0);
    CHECK_REL((double)hits / draws, share, 0.15, 0.0); /* drawn as often as P says */
    CHECK(share > 3.0 * top / np);
done:
    free(pr);
    impinn_pinn_destroy(uni);
    impinn_pinn_destroy(foc);
}

/* The sampling CDF is rebuilt from the pool's state at every window edge and when a loaded
   model's pools are replayed, so a focused model resumes bit for bit (nothing about it is
   stored). */
static void march_focused_model_resumes_bit_exactly(void)
{
    const char *path = "build/tests/march_focus.ckpt";
    impinn_pinn *a = march_model_with(1, 0.0, 0.5, 0), *b = NULL;
    size_t n;
    if (!a) return;
    march_into_window_1(a);
    CHECK(impinn_pinn_train(a, 5, NULL, NULL, NULL) == IMPINN_OK);
    CHECK(impinn_pinn_save(a, path, NULL) == IMPINN_OK);
    CHECK(impinn_pinn_load(&b, path, NULL) == IMPINN_OK);
    if (b) {
        CHECK(impinn_pinn_get_config(b)->march_focus == 0.5);
        impinn__pool_ready(b); /* what the first training call does */
        CHECK(memcmp(a->pcdf, b->pcdf, sizeof(double) * (size_t)a->pool.n) == 0);
        CHECK(impinn_pinn_train(a, 12, NULL, NULL, NULL) == IMPINN_OK);
        CHECK(impinn_pinn_train(b, 12, NULL, NULL, NULL) == IMPINN_OK);
        impinn_pinn_params(a, &n);
        CHECK(memcmp(impinn_pinn_params(a, NULL), impinn_pinn_params(b, NULL),
                     n * sizeof(impinn_real)) == 0);
    }
    impinn_pinn_destroy(a);
    impinn_pinn_destroy(b);
    remove(path);
}

/* The U_0 jets in closed form against central differences of impinn_initial_condition. */
static void march_initial_condition_jets_match_finite_differences(void)
{
    impinn_scene s;
    const double pts[3][2] = {{0.31, 0.47}, {0.52, 0.18}, {0.07, 0.93}}, h = 1e-4;
    int k, sp;
    impinn_scene_init_cloth(&s, NULL);
    for (k = 0; k < 3; ++k) {
        const double u = pts[k][0], v = pts[k][1];
        double f[3][3][2];
        impinn__jet j[2];
        int a, b;
        for (a = 0; a < 3; ++a)
            for (b = 0; b < 3; ++b)
                impinn_initial_condition(&s, u + (a - 1) * h, v + (b - 1) * h, &f[a][b][0],
                                         &f[a][b][1]);
        impinn__ic_jets(&s, u, v, j);
        for (sp = 0; sp < 2; ++sp) {
            CHECK_NEAR(j[sp].f, f[1][1][sp], 1e-14);
            CHECK_NEAR(j[sp].u, (f[2][1][sp] - f[0][1][sp]) / (2 * h), 1e-5);
            CHECK_NEAR(j[sp].v, (f[1][2][sp] - f[1][0][sp]) / (2 * h), 1e-5);
            CHECK_REL(j[sp].uu, (f[2][1][sp] - 2 * f[1][1][sp] + f[0][1][sp]) / (h * h), 1e-3, 1.0);
            CHECK_REL(j[sp].vv, (f[1][2][sp] - 2 * f[1][1][sp] + f[1][0][sp]) / (h * h), 1e-3, 1.0);
            CHECK_REL(j[sp].uv, (f[2][2][sp] - f[2][0][sp] - f[0][2][sp] + f[0][0][sp]) / (4 * h * h),
                      1e-3, 1.0);
        }
    }
}

/* At t = 0 the hard condition gives the scene's IC exactly (values) and its Delta_M from the
   closed-form jets, whatever the weights. */
static void march_hard_ic_reproduces_the_initial_state_at_s_0(void)
{
    impinn_pinn *p = march_model(1, 0.0);
    double uvt[9] = {0.31, 0.47, 0.0, 0.52, 0.18, 0.0, 0.07, 0.93, 0.0};
    impinn_prediction out[3];
    int k;
    if (!p) return;
    march_into_window_1(p); /* trained weights in window 0 */
    CHECK(impinn_pinn_predict(p, 3, uvt, 1, out, NULL) == IMPINN_OK);
    for (k = 0; k < 3; ++k) {
        double U0, V0;
        impinn__jet j[2];
        impinn_geom g;
        impinn_initial_condition(impinn_pinn_scene(p), uvt[3 * k], uvt[3 * k + 1], &U0, &V0);
        impinn__ic_jets(impinn_pinn_scene(p), uvt[3 * k], uvt[3 * k + 1], j);
        impinn_geometry(impinn_pinn_scene(p), uvt[3 * k], uvt[3 * k + 1], &g);
        CHECK_NEAR(out[k].U, U0, 1e-15);
        CHECK_NEAR(out[k].V, V0, 1e-15);
        /* Delta_M = g^ij f_ij - c (z_u f_u + z_v f_v) (section 4) */
        CHECK_REL(out[k].lap_U,
                  g.gi11 * j[0].uu + 2 * g.gi12 * j[0].uv + g.gi22 * j[0].vv -
                      g.lb_c * (g.zu * j[0].u + g.zv * j[0].v),
                  1e-9, 1.0);
    }
    impinn_pinn_destroy(p);
}

/* impinn_pinn_pool lists the points where the window scales are measured: at s = 0 the RMS
   over them of the PDE rate of the initial state, Du Delta_M U_0 + R_U (from predictions), is
   sigma_U of window 0; the paper's formulation has no pool. */
static void march_pool_holds_the_points_of_the_window_scales(void)
{
    impinn_pinn *p = march_model(1, 0.0), *q = NULL;
    impinn_pinn_config c;
    impinn_scene s;
    impinn_window_info w;
    impinn_prediction *out;
    const double *u = NULL, *v = NULL;
    double *uvt, su = 0.0, sv = 0.0;
    int n, i;
    if (!p) return;
    n = impinn_pinn_pool(p, &u, &v);
    CHECK(n == 256 && u && v);
    uvt = (double *)calloc(3 * (size_t)n, sizeof(double));
    out = (impinn_prediction *)calloc((size_t)n, sizeof *out);
    if (!uvt || !out) {
        CHECK(!"out of memory");
        free(uvt), free(out), impinn_pinn_destroy(p);
        return;
    }
    for (i = 0; i < n; ++i) {
        CHECK(u[i] >= 0 && u[i] <= 1 && v[i] >= 0 && v[i] <= 1);
        uvt[3 * i] = u[i], uvt[3 * i + 1] = v[i], uvt[3 * i + 2] = 0.0;
    }
    CHECK(impinn_pinn_predict(p, (size_t)n, uvt, 1, out, NULL) == IMPINN_OK);
    for (i = 0; i < n; ++i) {
        const impinn_scene *sc = impinn_pinn_scene(p);
        const double F = impinn_feed_rate(sc, u[i], v[i]), U = out[i].U, V = out[i].V;
        const double fu = sc->Du * out[i].lap_U - U * V * V + F * (1 - U);
        const double fv = sc->Dv * out[i].lap_V + U * V * V - (F + sc->k) * V;
        su += fu * fu, sv += fv * fv;
    }
    CHECK(impinn_pinn_window(p, &w, NULL) == IMPINN_OK);
    CHECK(w.scale_U > 1e-4 && w.scale_V > 1e-4); /* above the floor: measured, not clamped */
    CHECK_REL(sqrt(su / n), w.scale_U, 1e-9, 0.0);
    CHECK_REL(sqrt(sv / n), w.scale_V, 1e-9, 0.0);
    impinn_scene_init_cloth(&s, NULL);
    impinn_pinn_config_init_paper(&c);
    c.fourier_m = 4, c.width = 4, c.depth = 1, c.n_pde = 16, c.n_bc = 4, c.n_ic = 4;
    c.mass_slices = 4;
    CHECK(impinn_pinn_create(&q, &s, &c, NULL) == IMPINN_OK);
    CHECK(impinn_pinn_pool(q, &u, &v) == 0 && !u && !v);
    CHECK(impinn_pinn_pool(NULL, &u, &v) == 0 && !u && !v);
    free(uvt);
    free(out);
    impinn_pinn_destroy(q);
    impinn_pinn_destroy(p);
}

/* U is continuous across a window edge: window k at s = 1 is window k+1's U_k+1, also in its
   jets, and the time derivative is finite on both sides. */
static void march_predict_is_continuous_across_a_window_edge(void)
{
    impinn_pinn *p = march_model(1, 0.0);
    impinn_window_info w;
    double e1, uvt[6];
    impinn_prediction out[2];
    if (!p) return;
    march_into_window_1(p);
    CHECK(impinn_pinn_window(p, &w, NULL) == IMPINN_OK);
    e1 = w.t_start;
    CHECK(e1 == impinn_march_edge(impinn_pinn_get_config(p), impinn_pinn_scene(p)->T, 1));
    uvt[0] = uvt[3] = 0.4;
    uvt[1] = uvt[4] = 0.6;
    uvt[2] = e1 * (1 - 1e-12); /* window 0, s -> 1 */
    uvt[5] = e1;               /* window 1, s = 0 */
    CHECK(impinn_pinn_predict(p, 2, uvt, 1, out, NULL) == IMPINN_OK);
    CHECK_NEAR(out[0].U, out[1].U, 1e-9);
    CHECK_NEAR(out[0].V, out[1].V, 1e-9);
    CHECK_REL(out[0].lap_U, out[1].lap_U, 1e-6, 1e-3);
    CHECK(out[0].U != 1.0 || out[0].V != 0.0);
    /* beyond the horizon: refused, naming it */
    {
        impinn_error e;
        uvt[2] = w.horizon + 1.0;
        CHECK(impinn_pinn_predict(p, 1, uvt, 0, out, &e) == IMPINN_ERR_RANGE);
        CHECK(strstr(e.message, "trained span") != NULL);
    }
    impinn_pinn_destroy(p);
}

/* The weights after one update from unit weights: w_i = m + (1 - m) clamp(sum |g| / (n |g_i|)),
   with each term's gradient computed alone here. */
static void march_gradnorm_weights_match_hand_computation(void)
{
    impinn_pinn *p = march_model(0, 0.0);
    double norm[4], sum = 0.0, m;
    int t;
    if (!p) return;
    march_into_window_1(p);
    m = p->cfg.gradnorm_momentum;
    impinn_pinn_sample(p);
    for (t = 0; t < 4; ++t) p->gn_w[t] = 1.0;
    for (t = 0; t < 4; ++t) {
        size_t n, i;
        const impinn_real *g;
        double q = 0.0;
        impinn_losses L;
        p->term_mask = 1 << t;
        impinn_pinn_losses(p, 1, &L);
        g = impinn_pinn_grad(p, &n);
        for (i = 0; i < n; ++i) q += (double)g[i] * g[i];
        norm[t] = sqrt(q);
        sum += norm[t];
    }
    p->term_mask = -1;
    impinn__gradnorm(p);
    for (t = 0; t < 4; ++t) {
        double w = sum / (4 * norm[t]);
        w = w < 0.1 ? 0.1 : w > 10 ? 10 : w;
        CHECK_REL(p->gn_w[t], m + (1 - m) * w, 1e-6, 1e-6);
    }
    impinn_pinn_destroy(p);
}

/* A marching checkpoint holds every window: load it mid-window, and training goes on
   exactly as the uninterrupted run (weights and predictions bit-identical). */
static void march_checkpoint_round_trip_and_mid_march_resume_are_bit_exact(void)
{
    const char *path = "build/tests/march.ckpt";
    impinn_pinn *a = march_model(1, 0.0), *b = NULL;
    double uvt[6] = {0.3, 0.3, 1.0, 0.7, 0.2, 0.0};
    impinn_prediction oa[2], ob[2];
    size_t n;
    impinn_window_info wa, wb;
    if (!a) return;
    march_into_window_1(a);
    CHECK(impinn_pinn_train(a, 5, NULL, NULL, NULL) == IMPINN_OK); /* window 1, iteration 2 */
    CHECK(impinn_pinn_save(a, path, NULL) == IMPINN_OK);
    CHECK(impinn_pinn_load(&b, path, NULL) == IMPINN_OK);
    if (!b) {
        impinn_pinn_destroy(a);
        return;
    }
    CHECK(impinn_pinn_train(a, 12, NULL, NULL, NULL) == IMPINN_OK); /* on into window 3 */
    CHECK(impinn_pinn_train(b, 12, NULL, NULL, NULL) == IMPINN_OK);
    CHECK(impinn_pinn_window(a, &wa, NULL) == IMPINN_OK);
    CHECK(impinn_pinn_window(b, &wb, NULL) == IMPINN_OK);
    CHECK(wa.index == 3 && wb.index == 3 && wa.iterations == wb.iterations);
    impinn_pinn_params(a, &n);
    CHECK(memcmp(impinn_pinn_params(a, NULL), impinn_pinn_params(b, NULL),
                 n * sizeof(impinn_real)) == 0);
    CHECK(memcmp(wa.weights, wb.weights, sizeof wa.weights) == 0);
    uvt[2] = wa.horizon;
    CHECK(impinn_pinn_predict(a, 2, uvt, 1, oa, NULL) == IMPINN_OK);
    CHECK(impinn_pinn_predict(b, 2, uvt, 1, ob, NULL) == IMPINN_OK);
    CHECK(memcmp(oa, ob, sizeof oa) == 0);
    /* restore into a fresh model of the same configuration gives the same state */
    {
        impinn_pinn *c = march_model(1, 0.0);
        CHECK(impinn_pinn_save(a, path, NULL) == IMPINN_OK);
        CHECK(c && impinn_pinn_restore(c, path, NULL) == IMPINN_OK);
        if (c) {
            CHECK(impinn_pinn_predict(c, 2, uvt, 1, ob, NULL) == IMPINN_OK);
            CHECK(memcmp(oa, ob, sizeof oa) == 0);
        }
        impinn_pinn_destroy(c);
    }
    impinn_pinn_destroy(a);
    impinn_pinn_destroy(b);
    remove(path);
}

/* The advance API: next_window refuses past the last window and on a paper model. */
static void march_window_api_refuses_bad_requests_with_named_errors(void)
{
    impinn_pinn *p = march_model(1, 0.0), *q = NULL;
    impinn_scene s;
    impinn_pinn_config c;
    impinn_error e;
    impinn_window_info w;
    if (!p) return;
    CHECK(impinn_pinn_window(p, &w, NULL) == IMPINN_OK);
    CHECK(w.index == 0 && w.t_start == 0.0 && w.t_end == 2.0 && w.horizon == 0.0);
    CHECK(w.count == impinn__march_count(impinn_pinn_get_config(p), impinn_pinn_scene(p)->T));
    CHECK(impinn_march_edge(impinn_pinn_get_config(p), 2000.0, w.count) == 2000.0);
    while (p->win + 1 < p->nwin) CHECK(impinn_pinn_next_window(p, NULL) == IMPINN_OK);
    CHECK(impinn_pinn_next_window(p, &e) == IMPINN_ERR_RANGE);
    CHECK(strstr(e.message, "already ends at T") != NULL);
    impinn_scene_init_cloth(&s, NULL);
    impinn_pinn_config_init_paper(&c);
    c.n_pde = 64;
    c.n_bc = c.n_ic = 16;
    c.fourier_m = 4;
    c.width = 4;
    c.depth = 1;
    CHECK(impinn_pinn_create(&q, &s, &c, NULL) == IMPINN_OK);
    CHECK(impinn_pinn_next_window(q, &e) == IMPINN_ERR_ARGUMENT);
    CHECK(impinn_pinn_window(q, &w, &e) == IMPINN_ERR_ARGUMENT);
    CHECK(impinn_pinn_set_window(p, 0.0, 1.0, NULL, NULL, &e) == IMPINN_ERR_ARGUMENT);
    impinn_pinn_destroy(q);
    q = NULL;
    c.march = 1;
    c.march_max = 1.0; /* shorter than march_first = 2 */
    CHECK(impinn_pinn_create(&q, &s, &c, &e) == IMPINN_ERR_RANGE);
    CHECK(strstr(e.message, "march_max") != NULL);
    impinn_pinn_destroy(p);
}

/* Files of the earlier formats load as the paper's formulation (v0.2.0 and v0.1.0 wrote them),
   and each is answered over all of [0, T]. */
static void march_version_1_and_2_checkpoints_load_as_the_paper_formulation(void)
{
    const char *files[] = {"tests/fuzz/corpus_checkpoint/v2_flat_trained.ckpt",
                           "tests/fuzz/corpus_checkpoint/v2_cloth_two_blocks_two_ranks.ckpt",
                           "tests/fuzz/corpus_checkpoint/v1_flat_trained.ckpt"};
    size_t k;
    for (k = 0; k < sizeof files / sizeof files[0]; ++k) {
        impinn_pinn *p = NULL;
        impinn_error e;
        double uvt[3] = {0.5, 0.5, 0.0};
        impinn_prediction o;
        CHECK(impinn_pinn_load(&p, files[k], &e) == IMPINN_OK);
        if (!p) continue;
        CHECK(impinn_pinn_get_config(p)->march == 0);
        uvt[2] = impinn_pinn_scene(p)->T;
        CHECK(impinn_pinn_predict(p, 1, uvt, 1, &o, NULL) == IMPINN_OK);
        CHECK(impinn_pinn_window(p, NULL, NULL) == IMPINN_ERR_ARGUMENT);
        impinn_pinn_destroy(p);
    }
}

/* The paper's formulation is unchanged by marching: the losses after five steps of a small
   paper-configuration model, as v0.2.0 computed them (double build, same seed). */
static void march_paper_configuration_still_gives_the_v0_2_numbers(void)
{
#ifdef IMPINN_DOUBLE
    impinn_scene s;
    impinn_pinn_config c;
    impinn_pinn *p = NULL;
    impinn_losses L;
    int i;
    impinn_scene_init_cloth(&s, NULL);
    impinn_pinn_config_init_paper(&c);
    c.fourier_m = 16;
    c.width = 16;
    c.depth = 2;
    c.n_pde = 256;
    c.n_bc = c.n_ic = 64;
    c.mass_slices = 8;
    CHECK(impinn_pinn_create(&p, &s, &c, NULL) == IMPINN_OK);
    if (!p) return;
    for (i = 0; i < 5; ++i) CHECK(impinn_pinn_step(p, &L, NULL) == IMPINN_OK);
    CHECK_REL(L.total, 444.45809319689261, 1e-9, 0.0);
    CHECK_REL(L.pde, 0.66174432675084283, 1e-9, 0.0);
    CHECK_REL(L.bc, 443.01413677422994, 1e-9, 0.0);
    CHECK_REL(L.ic, 0.78184391755335847, 1e-9, 0.0);
    impinn_pinn_destroy(p);
#endif
}

/* impinn_pinn_config_set reaches int and double fields by name and refuses the rest. */
static void march_config_set_names_fields_and_refuses_unknown_ones(void)
{
    impinn_pinn_config c, keep;
    impinn_error e;
    impinn_pinn_config_init(&c);
    CHECK(impinn_pinn_config_set(&c, "width", 96.7, NULL) == IMPINN_OK && c.width == 96);
    CHECK(impinn_pinn_config_set(&c, "causal_eps", 0.25, NULL) == IMPINN_OK &&
          c.causal_eps == 0.25);
    CHECK(impinn_pinn_config_set(&c, "hard_ic", 0, NULL) == IMPINN_OK && c.hard_ic == 0);
    keep = c;
    CHECK(impinn_pinn_config_set(&c, "widht", 3, &e) == IMPINN_ERR_ARGUMENT);
    CHECK(strstr(e.message, "pinn.widht") != NULL);
    CHECK(impinn_pinn_config_set(&c, "lr", NAN, &e) == IMPINN_ERR_ARGUMENT);
    CHECK(impinn_pinn_config_set(&c, "depth", 1e10, &e) == IMPINN_ERR_ARGUMENT);
    CHECK(impinn_pinn_config_set(&c, "seed", 1, &e) == IMPINN_ERR_ARGUMENT); /* not a number field */
    CHECK(memcmp(&c, &keep, sizeof c) == 0);
}

/* impinn_pinn_march with an iteration budget: windows [0, 2] and [2, 5] at 3 iterations each,
   then the model answers up to t = 5; a second call has nothing left to do. */
static void march_budgeted_loop_trains_each_window_to_its_budget(void)
{
    impinn_pinn *p = march_model(1, 0.0);
    impinn_window_info w;
    impinn_error e;
    if (!p) return;
    CHECK(impinn_pinn_march(p, 5.0, 0.0, 3, NULL, NULL, NULL) == IMPINN_OK);
    CHECK(impinn_pinn_window(p, &w, NULL) == IMPINN_OK);
    CHECK(w.index == 1 && w.iterations == 3 && w.horizon == 5.0);
    CHECK(impinn_pinn_iteration(p) == 6);
    CHECK(impinn_pinn_march(p, 5.0, 0.0, 3, NULL, NULL, NULL) == IMPINN_OK);
    CHECK(impinn_pinn_iteration(p) == 6);
    CHECK(impinn_pinn_march(p, 5.0, 0.0, 0, NULL, NULL, &e) == IMPINN_ERR_ARGUMENT);
    CHECK(impinn_pinn_march(p, 1e9, 1.0, 0, NULL, NULL, &e) == IMPINN_ERR_ARGUMENT);
    CHECK(strstr(e.message, "t_until") != NULL);
    impinn_pinn_destroy(p);
}

/* The learning rates of a march, one per iteration, with each one's window iteration. */
typedef struct lr_log {
    impinn_pinn *p;
    int n;
    double lr[64];
    int64_t it[64];
} lr_log;

static int record_lr(const impinn_progress *pr, void *user)
{
    lr_log *l = (lr_log *)user;
    if (l->n < 64) l->lr[l->n] = pr->losses.lr, l->it[l->n++] = l->p->win_iter - 1;
    return 0;
}

/* lr 3e-3 min(1, (it + 1) / warmup) 0.5^(it / (decay_steps x)), the documented schedule. */
static double schedule(const impinn_pinn_config *c, int64_t it, double x)
{
    const double warm = it < c->warmup_iters ? (double)(it + 1) / c->warmup_iters : 1.0;
    return c->lr * warm * pow(c->decay_rate, (double)it / (c->decay_steps * x));
}

/* decay_budget: a march of B = 4 decay_budget iterations a window decays 4 times slower, one of
   B <= decay_budget (or impinn_pinn_train alone) as written, and decay_budget = 0 never
   stretches; checked against the schedule's closed form at every iteration. */
static void march_decay_budget_stretches_the_schedule_over_the_window_budget(void)
{
    static const struct { int budget, iters; double x; } cases[] = {
        {5, 20, 4.0}, {5, 5, 1.0}, {5, 3, 1.0}, {0, 20, 1.0}};
    int k, i;
    for (k = 0; k < 4; ++k) {
        impinn_scene s;
        impinn_pinn_config c;
        lr_log l;
        impinn_scene_init_flat(&s);
        march_small_config(&c);
        c.march_iters = 0;
        c.warmup_iters = 2;
        c.decay_steps = 3;
        c.decay_budget = cases[k].budget;
        l.p = NULL;
        l.n = 0;
        CHECK(impinn_pinn_create(&l.p, &s, &c, NULL) == IMPINN_OK);
        if (!l.p) return;
        CHECK(impinn_pinn_march(l.p, 5.0, 0.0, cases[k].iters, record_lr, &l, NULL) == IMPINN_OK);
        CHECK(l.n == 2 * cases[k].iters || l.n == 64);
        for (i = 0; i < l.n; ++i)
            CHECK_NEAR(l.lr[i] / schedule(&c, l.it[i], cases[k].x), 1.0, 1e-12);
        /* after the march, training goes on with the plain schedule */
        CHECK(impinn_pinn_train(l.p, impinn_pinn_iteration(l.p) + 1, record_lr, &l, NULL) ==
              IMPINN_OK);
        if (l.n < 64) CHECK_NEAR(l.lr[l.n - 1] / schedule(&c, l.it[l.n - 1], 1.0), 1.0, 1e-12);
        impinn_pinn_destroy(l.p);
    }
}

/* Version 10 and 11 files (v0.15 and v0.16, written by those releases' build/train: the v9
   fixture's small marching model on the flat square, 3 iterations of window 0, SOAP; the v11
   one with neumann_relax = 30) load with the Neumann residual they were trained with
   (neumann_relax 0 and 30, neumann_relax_from 0) and march on; saved as the current version
   (with both records changed) and loaded again they keep the records and their weights bit
   for bit. */
static void march_version_10_and_11_checkpoints_load_with_their_neumann_residual(void)
{
    static const struct {
        const char *file;
        double relax;
    } olds[2] = {{"tests/fuzz/corpus_checkpoint/v10_march_flat_soap_small.ckpt", 0.0},
                 {"tests/fuzz/corpus_checkpoint/v11_march_flat_soap_small.ckpt", 30.0}};
    const char *path = "build/tests/march_v10_v11_to_current.ckpt";
    int k;
    for (k = 0; k < 2; ++k) {
        impinn_pinn *p = NULL, *q = NULL;
        CHECK(impinn_pinn_load(&p, olds[k].file, NULL) == IMPINN_OK);
        if (!p) return;
        CHECK(p->cfg.neumann_relax == olds[k].relax && p->cfg.neumann_relax_from == 0.0);
        CHECK(p->cfg.soap_every == 2 && p->cfg.march_pool == 64 && p->cfg.width == 4);
        CHECK(impinn_pinn_iteration(p) == 3 && p->win == 0);
        p->cfg.log_every = 0;
        CHECK(impinn_pinn_march(p, 2.0, 0.0, 40, NULL, NULL, NULL) == IMPINN_OK);
        p->cfg.neumann_relax = 30.0 + k; /* the new records round-trip */
        p->cfg.neumann_relax_from = 50.0 + k;
        CHECK(impinn_pinn_save(p, path, NULL) == IMPINN_OK);
        CHECK(impinn_pinn_load(&q, path, NULL) == IMPINN_OK);
        if (q) {
            CHECK(q->cfg.neumann_relax == 30.0 + k && q->cfg.neumann_relax_from == 50.0 + k);
            CHECK(impinn_pinn_iteration(q) == 40);
            CHECK(memcmp(p->params, q->params, p->n_params * sizeof(impinn_real)) == 0);
            impinn_pinn_destroy(q);
        }
        impinn_pinn_destroy(p);
    }
    remove(path);
}

/* A version 9 file (v0.12, written by that release's build/train: a small marching model on
   the flat square, 3 iterations of window 0, SOAP) loads with decay_budget = 0, the schedule
   it was trained with, and marches on with the plain schedule; saved as the current version
   and loaded again it keeps decay_budget = 0 and its weights, bit for bit. */
static void march_version_9_checkpoint_loads_without_the_decay_budget_and_trains_on(void)
{
    const char *path = "build/tests/march_v9_to_current.ckpt";
    impinn_pinn *p = NULL, *q = NULL;
    lr_log l;
    int i;
    CHECK(impinn_pinn_load(&p, "tests/fuzz/corpus_checkpoint/v9_march_flat_soap_small.ckpt",
                           NULL) == IMPINN_OK);
    if (!p) return;
    CHECK(p->cfg.decay_budget == 0 && p->cfg.soap_every == 2 && p->cfg.march_pool == 64);
    CHECK(p->cfg.width == 4 && impinn_pinn_iteration(p) == 3 && p->win == 0);
    p->cfg.log_every = 0; /* build/train's progress lines stay out of the test log */
    l.p = p;
    l.n = 0;
    CHECK(impinn_pinn_march(p, 2.0, 0.0, 40, record_lr, &l, NULL) == IMPINN_OK);
    CHECK(l.n == 37 && l.it[0] == 3);
    for (i = 0; i < l.n; ++i) CHECK_NEAR(l.lr[i] / schedule(&p->cfg, l.it[i], 1.0), 1.0, 1e-12);
    CHECK(impinn_pinn_save(p, path, NULL) == IMPINN_OK);
    CHECK(impinn_pinn_load(&q, path, NULL) == IMPINN_OK);
    if (q) {
        CHECK(q->cfg.decay_budget == 0 && impinn_pinn_iteration(q) == 40);
        CHECK(memcmp(p->params, q->params, p->n_params * sizeof(impinn_real)) == 0);
        impinn_pinn_destroy(q);
    }
    impinn_pinn_destroy(p);
    remove(path);
}

/* A small model with the state inputs (march_state): N_k also reads U_k and V_k. */
static impinn_pinn *march_state_model(void) { return march_model_with(1, 0.0, 0.0, 1); }

/* Hard and soft initial conditions with the state inputs (the soft one feeds them to the
   IC set too); the tests above run the default, without. */
static void march_state_loss_gradients_match_finite_differences(void)
{
#ifdef IMPINN_DOUBLE
    int hard;
    for (hard = 0; hard <= 1; ++hard) {
        impinn_pinn *p = march_model_with(hard, 0.0, 0.0, 1);
        if (!p) return;
        march_into_window_1(p);
        CHECK(p->win == 1 && p->pde.sx != NULL);
        CHECK_NEAR(march_gradient_gap(p), 0.0, 1e-6);
        impinn_pinn_destroy(p);
    }
#endif
}

/* With state inputs the chain's jets (the inputs' own jets pass through every window) still
   match finite differences of predicted values: U_t in time, Delta_M U = g^ij U_ij -
   c (z_u U_u + z_v U_v) in space, in window 2, whose U_2 comes from two state-fed networks. */
static void march_state_jets_match_finite_differences_in_space_and_time(void)
{
#ifdef IMPINN_DOUBLE
    impinn_pinn *p = march_state_model();
    impinn_window_info w;
    const double h = 1e-4, x0[2][2] = {{0.37, 0.58}, {0.71, 0.22}};
    int k;
    if (!p) return;
    march_into_window_1(p);
    CHECK(impinn_pinn_train(p, 8, NULL, NULL, NULL) == IMPINN_OK); /* window 2, iteration 2 */
    CHECK(impinn_pinn_window(p, &w, NULL) == IMPINN_OK && w.index == 2);
    for (k = 0; k < 2; ++k) {
        const double t = w.t_start + 0.4 * (w.t_end - w.t_start), ht = 1e-5;
        double uvt[3 * 11], f[11][2];
        impinn_prediction jet, val[11];
        impinn_geom g;
        int q, sp;
        const int du[9] = {0, 1, -1, 0, 0, 1, 1, -1, -1}, dv[9] = {0, 0, 0, 1, -1, 1, -1, 1, -1};
        for (q = 0; q < 9; ++q) {
            uvt[3 * q] = x0[k][0] + du[q] * h;
            uvt[3 * q + 1] = x0[k][1] + dv[q] * h;
            uvt[3 * q + 2] = t;
        }
        for (q = 9; q < 11; ++q) {
            uvt[3 * q] = x0[k][0];
            uvt[3 * q + 1] = x0[k][1];
            uvt[3 * q + 2] = t + (q == 9 ? ht : -ht);
        }
        CHECK(impinn_pinn_predict(p, 1, uvt, 1, &jet, NULL) == IMPINN_OK);
        CHECK(impinn_pinn_predict(p, 11, uvt, 0, val, NULL) == IMPINN_OK);
        for (q = 0; q < 11; ++q) f[q][0] = val[q].U, f[q][1] = val[q].V;
        impinn_geometry(impinn_pinn_scene(p), x0[k][0], x0[k][1], &g);
        for (sp = 0; sp < 2; ++sp) {
            const double fu = (f[1][sp] - f[2][sp]) / (2 * h), fv = (f[3][sp] - f[4][sp]) / (2 * h);
            const double fuu = (f[1][sp] - 2 * f[0][sp] + f[2][sp]) / (h * h);
            const double fvv = (f[3][sp] - 2 * f[0][sp] + f[4][sp]) / (h * h);
            const double fuv = (f[5][sp] - f[6][sp] - f[7][sp] + f[8][sp]) / (4 * h * h);
            const double lap = g.gi11 * fuu + 2 * g.gi12 * fuv + g.gi22 * fvv -
                               g.lb_c * (g.zu * fu + g.zv * fv);
            CHECK_NEAR(sp ? jet.V : jet.U, f[0][sp], 1e-12);
            CHECK_REL(sp ? jet.V_t : jet.U_t, (f[9][sp] - f[10][sp]) / (2 * ht), 1e-5, 1e-6);
            CHECK_REL(sp ? jet.lap_V : jet.lap_U, lap, 1e-4, 1e-2);
        }
    }
    impinn_pinn_destroy(p);
#endif
}

/* A state-fed model saves, loads and trains on bit for bit. The state adds two input
   columns (2 x width weights); the paper's formulation (no windows, so no U_k) ignores the
   switch. */
static void march_state_checkpoint_resumes_bit_exactly_and_adds_two_inputs(void)
{
    const char *path = "build/tests/march_state.ckpt";
    impinn_pinn *a = march_state_model(), *b = NULL;
    double uvt[6] = {0.3, 0.3, 0.0, 0.7, 0.2, 0.0};
    impinn_prediction oa[2], ob[2];
    impinn_window_info w;
    size_t n;
    if (!a) return;
    march_into_window_1(a);
    CHECK(impinn_pinn_save(a, path, NULL) == IMPINN_OK);
    CHECK(impinn_pinn_load(&b, path, NULL) == IMPINN_OK);
    if (b) {
        CHECK(impinn_pinn_get_config(b)->march_state == 1);
        CHECK(impinn_pinn_train(a, 11, NULL, NULL, NULL) == IMPINN_OK); /* into window 3 */
        CHECK(impinn_pinn_train(b, 11, NULL, NULL, NULL) == IMPINN_OK);
        impinn_pinn_params(a, &n);
        CHECK(memcmp(impinn_pinn_params(a, NULL), impinn_pinn_params(b, NULL),
                     n * sizeof(impinn_real)) == 0);
        CHECK(impinn_pinn_window(a, &w, NULL) == IMPINN_OK);
        uvt[2] = uvt[5] = w.horizon;
        CHECK(impinn_pinn_predict(a, 2, uvt, 1, oa, NULL) == IMPINN_OK);
        CHECK(impinn_pinn_predict(b, 2, uvt, 1, ob, NULL) == IMPINN_OK);
        CHECK(memcmp(oa, ob, sizeof oa) == 0);
    }
    impinn_pinn_destroy(b);
    impinn_pinn_destroy(a);
    {
        impinn_scene s;
        impinn_pinn_config c;
        impinn_error e;
        impinn_pinn *q = NULL;
        size_t plain;
        impinn_pinn_config_init(&c);
        CHECK(c.march_state == 0);
        plain = impinn_pinn_param_count(&c);
        c.march_state = 1;
        CHECK(impinn_pinn_param_count(&c) == plain + 2 * (size_t)c.width);
        impinn_scene_init_cloth(&s, NULL);
        impinn_pinn_config_init_paper(&c);
        CHECK(c.march_state == 0);
        plain = impinn_pinn_param_count(&c);
        c.march_state = 1;
        CHECK(impinn_pinn_param_count(&c) == plain);
        CHECK(impinn_pinn_create(&q, &s, &c, &e) == IMPINN_OK && q != NULL);
        impinn_pinn_destroy(q);
    }
}

/* A version 6 file (v0.9, written by that release's build/train: a small marching model on the
   flat square) loads with Adam (soap_every = 0, as it was trained), trains on, and saves and
   loads again as the current version. */
static void march_version_6_checkpoint_loads_with_adam_and_trains_on(void)
{
    const char *path = "build/tests/march_v6_to_v7.ckpt";
    impinn_pinn *p = NULL, *q = NULL;
    CHECK(impinn_pinn_load(&p, "tests/fuzz/corpus_checkpoint/v6_march_flat_small.ckpt", NULL) ==
          IMPINN_OK);
    if (!p) return;
    CHECK(p->cfg.soap_every == 0 && p->soap == NULL && p->cfg.march == 1 && p->cfg.width == 4);
    CHECK(impinn_pinn_iteration(p) == 3 && p->cfg.pseudo_tau == 0.0);
    p->cfg.log_every = 0; /* build/train's progress lines stay out of the test log */
    CHECK(impinn_pinn_train(p, 5, NULL, NULL, NULL) == IMPINN_OK);
    CHECK(impinn_pinn_save(p, path, NULL) == IMPINN_OK);
    CHECK(impinn_pinn_load(&q, path, NULL) == IMPINN_OK);
    if (q) {
        CHECK(impinn_pinn_iteration(q) == 5 && q->soap == NULL);
        CHECK(memcmp(p->params, q->params, p->n_params * sizeof(impinn_real)) == 0);
        impinn_pinn_destroy(q);
    }
    impinn_pinn_destroy(p);
    remove(path);
}

/* The pseudo-time term (pseudo_tau): impinn_pinn_losses keeps the loss's own gradient (the
   finite-difference tests above run with the default pseudo_tau), the training gradient adds
   (1 / tau) sum_i g_i dN_i/dtheta with g_i = dL/dr_i (checked against central differences of
   F(theta) = sum_i g_i N_i(theta), g frozen at the start), and a step reports the same loss
   with and without it but moves the weights differently. */
static void march_pseudo_time_term_adds_the_residual_weighted_network_gradient(void)
{
#ifdef IMPINN_DOUBLE
    const double tau = 0.25;
    impinn_scene s;
    impinn_pinn_config c;
    impinn_pinn *p = NULL, *q = NULL;
    impinn_losses L, M;
    double *g0, *gu, *gv, gap = 0.0, gmax = 0.0;
    size_t n, i;
    int k;
    impinn_real *w;
    impinn_scene_init_cloth(&s, NULL);
    s.mass_weight = 0.0; /* g_i = 2 w_pde r_i / n: no mass term in dL/dr */
    march_small_config(&c);
    c.pseudo_tau = tau;
    CHECK(impinn_pinn_create(&p, &s, &c, NULL) == IMPINN_OK);
    if (!p) return;
    march_into_window_1(p);
    w = impinn_pinn_params(p, &n);
    g0 = (double *)malloc(n * sizeof *g0);
    gu = (double *)malloc((size_t)p->pde.n * sizeof *gu);
    gv = (double *)malloc((size_t)p->pde.n * sizeof *gv);
    if (!g0 || !gu || !gv) return;
    impinn_pinn_sample(p);
    impinn_pinn_losses(p, 1, &L);
    for (i = 0; i < n; ++i) g0[i] = p->grad[i];
    for (k = 0; k < p->pde.n; ++k) {
        gu[k] = 2.0 * c.w_pde * p->gn_w[0] * p->pde.res[k] / p->pde.n;
        gv[k] = 2.0 * c.w_pde * p->gn_w[1] * p->pde.b[k] / p->pde.n;
    }
    p->pseudo_inv = 1.0 / tau; /* what impinn_pinn_step sets around its gradient */
    impinn_pinn_losses(p, 1, &M);
    p->pseudo_inv = 0.0;
    CHECK(M.total == L.total); /* the term is 0 in value */
    for (i = 0; i < n; i += 3) {
        const impinn_real keep = w[i];
        const double h = 1e-6, added = tau * ((double)p->grad[i] - g0[i]);
        double F[2];
        int side;
        for (side = 0; side < 2; ++side) {
            w[i] = keep + (impinn_real)(side ? -h : h);
            impinn_pinn_losses(p, 0, NULL);
            F[side] = 0.0;
            for (k = 0; k < p->pde.n; ++k)
                F[side] += gu[k] * IMPINN__OUT(&p->pde, Y, 0, k, 0) +
                           gv[k] * IMPINN__OUT(&p->pde, Y, 0, k, 1);
        }
        w[i] = keep;
        if (fabs((F[0] - F[1]) / (2 * h) - added) > gap) gap = fabs((F[0] - F[1]) / (2 * h) - added);
        if (fabs(added) > gmax) gmax = fabs(added);
    }
    CHECK(gmax > 0.0 && gap / gmax < 1e-6);
    impinn_pinn_destroy(p);
    p = NULL;
    /* a step, from two equal models in window 1: the same loss, other weights */
    c.pseudo_tau = 0.0;
    CHECK(impinn_pinn_create(&p, &s, &c, NULL) == IMPINN_OK);
    CHECK(impinn_pinn_create(&q, &s, &c, NULL) == IMPINN_OK);
    if (p && q) {
        march_into_window_1(p);
        march_into_window_1(q);
        p->cfg.pseudo_tau = tau;
        CHECK(impinn_pinn_step(p, &L, NULL) == IMPINN_OK);
        CHECK(impinn_pinn_step(q, &M, NULL) == IMPINN_OK);
        CHECK(L.total == M.total && L.pde_u == M.pde_u && L.bc == M.bc);
        CHECK(memcmp(p->params, q->params, n * sizeof(impinn_real)) != 0);
    }
    impinn_pinn_destroy(q);
    impinn_pinn_destroy(p);
    free(g0);
    free(gu);
    free(gv);
#endif
}

/* A version 7 file (v0.10, written by that release's build/train: a small marching model on
   the flat square, trained with SOAP) loads without the pseudo-time term (pseudo_tau = 0, as
   it was trained) and with its SOAP state, trains on, and saves and loads again (as the
   current version) bit for bit. */
static void march_version_7_checkpoint_loads_without_the_pseudo_term_and_trains_on(void)
{
    const char *path = "build/tests/march_v7_to_current.ckpt";
    impinn_pinn *p = NULL, *q = NULL;
    CHECK(impinn_pinn_load(&p, "tests/fuzz/corpus_checkpoint/v7_march_flat_soap_small.ckpt",
                           NULL) == IMPINN_OK);
    if (!p) return;
    CHECK(p->cfg.pseudo_tau == 0.0 && p->cfg.soap_every == 2 && p->soap != NULL);
    CHECK(p->cfg.march == 1 && p->cfg.width == 4 && impinn_pinn_iteration(p) == 3);
    p->cfg.log_every = 0; /* build/train's progress lines stay out of the test log */
    CHECK(impinn_pinn_train(p, 6, NULL, NULL, NULL) == IMPINN_OK);
    CHECK(impinn_pinn_save(p, path, NULL) == IMPINN_OK);
    CHECK(impinn_pinn_load(&q, path, NULL) == IMPINN_OK);
    if (q) {
        CHECK(impinn_pinn_iteration(q) == 6 && q->cfg.pseudo_tau == 0.0 && q->soap != NULL);
        CHECK(memcmp(p->params, q->params, p->n_params * sizeof(impinn_real)) == 0);
        CHECK(memcmp(p->soap, q->soap, (size_t)p->soap_n * sizeof(impinn_real)) == 0);
        impinn_pinn_destroy(q);
    }
    impinn_pinn_destroy(p);
    remove(path);
}

/* impinn_pinn_rewind: a model trained into window 3 and rewound to window 2 predicts the
   frozen windows 0 and 1 as before and holds window 1's weights; at its first training call
   its pools hold U_2 and its scales those of window 2, bit for bit as a copy trained the same
   way had when it entered window 2; a changed training field takes effect, while a fixed
   field (n_bc), a window outside [1, current] or a model that does not march are refused
   with the model unchanged; rewound, it trains on through the next window edge, and a copy
   saved and loaded right after the rewind trains on to the same weights bit for bit. */
static void march_rewind_restarts_a_window_with_the_state_training_made(void)
{
    double uvt[6] = {0.2, 0.7, 0.0, 0.6, 0.3, 0.0}; /* t in windows 0 and 1: below */
    impinn_prediction a[2], b[2];
    const char *path = "build/tests/march_rewound.ckpt";
    impinn_pinn *p = march_model(1, 0.0), *q = march_model(1, 0.0), *paper = NULL, *l = NULL;
    impinn_pinn_config c;
    impinn_scene sc;
    impinn_error err;
    const size_t np = p ? (size_t)p->pool.n * 8 : 0, nb = p ? (size_t)p->bpool.n * 6 : 0;
    size_t bytes;
    if (!p || !q) {
        impinn_pinn_destroy(p);
        impinn_pinn_destroy(q);
        return;
    }
    bytes = p->n_params * sizeof(impinn_real);
    march_into_window_1(p);
    march_into_window_1(q);
    CHECK(impinn_pinn_train(p, 10, NULL, NULL, NULL) == IMPINN_OK && p->win == 3);
    CHECK(impinn_pinn_train(q, 7, NULL, NULL, NULL) == IMPINN_OK && q->win == 2);
    uvt[2] = 0.5 * p->wins[0].D;
    uvt[5] = p->wins[1].e + 0.5 * p->wins[1].D;
    CHECK(impinn_pinn_predict(p, 2, uvt, 0, a, NULL) == IMPINN_OK);
    c = p->cfg;
    c.n_bc = 32;
    CHECK(impinn_pinn_rewind(p, 2, &c, &err) == IMPINN_ERR_ARGUMENT);
    CHECK(strstr(err.message, "pinn.n_bc is fixed") != NULL);
    CHECK(impinn_pinn_rewind(p, 0, NULL, NULL) == IMPINN_ERR_RANGE);
    CHECK(impinn_pinn_rewind(p, 4, NULL, NULL) == IMPINN_ERR_RANGE);
    CHECK(p->win == 3 && p->cfg.n_bc == 16);
    c = p->cfg;
    c.lr *= 0.5;
    c.neumann_relax = 30.0;
    CHECK(impinn_pinn_rewind(p, 2, &c, &err) == IMPINN_OK);
    CHECK(p->win == 2 && p->win_iter == 0 && p->cfg.lr == c.lr && p->cfg.neumann_relax == 30.0);
    CHECK(memcmp(p->params, p->wstore + p->n_params, bytes) == 0);
    CHECK(memcmp(p->wstore, q->wstore, 2 * bytes) == 0);
    CHECK(impinn_pinn_predict(p, 2, uvt, 0, b, NULL) == IMPINN_OK);
    CHECK(memcmp(a, b, sizeof a) == 0);
    impinn__pool_ready(p); /* what the first training call does */
    CHECK(memcmp(p->base, q->base, np * sizeof(double)) == 0);
    CHECK(memcmp(p->bbase, q->bbase, nb * sizeof(double)) == 0);
    CHECK(p->wins[2].sigma[0] == q->wins[2].sigma[0] && p->wins[2].sigma[1] == q->wins[2].sigma[1]);
    CHECK(impinn_pinn_save(p, path, NULL) == IMPINN_OK); /* saved rewound, it resumes exactly */
    CHECK(impinn_pinn_load(&l, path, NULL) == IMPINN_OK);
    CHECK(impinn_pinn_train(p, p->iteration + 4, NULL, NULL, NULL) == IMPINN_OK && p->win == 3);
    if (l) {
        CHECK(l->win == 2 && l->cfg.neumann_relax == 30.0);
        CHECK(impinn_pinn_train(l, l->iteration + 4, NULL, NULL, NULL) == IMPINN_OK);
        CHECK(l->win == 3 && memcmp(p->params, l->params, bytes) == 0);
        impinn_pinn_destroy(l);
    }
    remove(path);
    impinn_scene_init_cloth(&sc, NULL);
    march_small_config(&c);
    c.march = 0;
    CHECK(impinn_pinn_create(&paper, &sc, &c, NULL) == IMPINN_OK);
    CHECK(impinn_pinn_rewind(paper, 1, NULL, NULL) == IMPINN_ERR_ARGUMENT);
    CHECK(impinn_pinn_rewind(NULL, 1, NULL, NULL) == IMPINN_ERR_ARGUMENT);
    impinn_pinn_destroy(paper);
    impinn_pinn_destroy(p);
    impinn_pinn_destroy(q);
}

/* Version 9 stores the window scales, so loading replays nothing: a version 8 file (v0.11,
   written by that release's build/train: a small model on the flat square after one window)
   replays at loading; saved in the current version and loaded again it has the same scales and
   predictions before any replay, its pools are rebuilt at the first training call, and both
   train on to the same weights and the same next window, bit for bit; so does a copy restored
   into a loaded model that had not replayed yet. */
static void march_version_9_stores_the_scales_and_replays_the_pools_when_training_goes_on(void)
{
    const char *path = "build/tests/march_v8_to_v9.ckpt";
    const double uvt[9] = {0.2, 0.7, 1.0, 0.5, 0.5, 3.5, 0.9, 0.1, 5.0};
    impinn_prediction a[3], b[3];
    impinn_pinn *p = NULL, *q = NULL;
    int i;
    CHECK(impinn_pinn_load(&p, "tests/fuzz/corpus_checkpoint/v8_march_flat_soap_two_windows.ckpt",
                           NULL) == IMPINN_OK);
    if (!p) return;
    CHECK(p->cfg.march_pool == 64 && p->win == 1 && p->pool_stale == 0 && p->cfg.soap_every == 2);
    p->cfg.log_every = 0; /* build/train's progress lines stay out of the test log */
    CHECK(impinn_pinn_save(p, path, NULL) == IMPINN_OK);
    CHECK(impinn_pinn_load(&q, path, NULL) == IMPINN_OK);
    if (q) {
        q->cfg.log_every = 0;
        CHECK(q->pool_stale == 1 && q->win == 1);
        CHECK(memcmp(p->wins, q->wins, 2 * sizeof *p->wins) == 0);
        CHECK(memcmp(p->base, q->base, (size_t)p->pool.n * 8 * sizeof(double)) != 0);
        CHECK(impinn_pinn_predict(p, 3, uvt, 1, a, NULL) == IMPINN_OK);
        CHECK(impinn_pinn_predict(q, 3, uvt, 1, b, NULL) == IMPINN_OK);
        CHECK(memcmp(a, b, sizeof a) == 0 && q->pool_stale == 1);
        CHECK(impinn_pinn_train(p, 8, NULL, NULL, NULL) == IMPINN_OK);
        CHECK(impinn_pinn_train(q, 8, NULL, NULL, NULL) == IMPINN_OK);
        CHECK(q->pool_stale == 0);
        CHECK(memcmp(p->base, q->base, (size_t)p->pool.n * 8 * sizeof(double)) == 0);
        CHECK(memcmp(p->bbase, q->bbase, (size_t)p->bpool.n * 6 * sizeof(double)) == 0);
        CHECK(memcmp(p->params, q->params, p->n_params * sizeof(impinn_real)) == 0);
        CHECK(impinn_pinn_next_window(p, NULL) == IMPINN_OK);
        CHECK(impinn_pinn_next_window(q, NULL) == IMPINN_OK);
        CHECK(memcmp(p->base, q->base, (size_t)p->pool.n * 8 * sizeof(double)) == 0);
        for (i = 0; i < 2; ++i) CHECK(p->wins[2].sigma[i] == q->wins[2].sigma[i]);
        impinn_pinn_destroy(q);
    }
    /* restored into a model whose own pools wait for a replay: the restored pools are final */
    q = NULL;
    CHECK(impinn_pinn_load(&q, path, NULL) == IMPINN_OK);
    if (q) {
        q->cfg.log_every = 0;
        CHECK(impinn_pinn_restore(q, path, NULL) == IMPINN_OK && q->pool_stale == 0);
        CHECK(impinn_pinn_train(q, 8, NULL, NULL, NULL) == IMPINN_OK);
        CHECK(impinn_pinn_next_window(q, NULL) == IMPINN_OK);
        CHECK(memcmp(p->base, q->base, (size_t)p->pool.n * 8 * sizeof(double)) == 0);
        impinn_pinn_destroy(q);
    }
    impinn_pinn_destroy(p);
    remove(path);
}

static void suite_march(void)
{
    RUN(march_window_loss_gradients_match_finite_differences);
    RUN(march_neumann_loss_is_the_flux_decay_by_differences);
    RUN(march_initial_condition_jets_match_finite_differences);
    RUN(march_hard_ic_reproduces_the_initial_state_at_s_0);
    RUN(march_pool_holds_the_points_of_the_window_scales);
    RUN(march_predict_is_continuous_across_a_window_edge);
    RUN(march_gradnorm_weights_match_hand_computation);
    RUN(march_checkpoint_round_trip_and_mid_march_resume_are_bit_exact);
    RUN(march_window_api_refuses_bad_requests_with_named_errors);
    RUN(march_rewind_restarts_a_window_with_the_state_training_made);
    RUN(march_version_1_and_2_checkpoints_load_as_the_paper_formulation);
    RUN(march_version_6_checkpoint_loads_with_adam_and_trains_on);
    RUN(march_version_7_checkpoint_loads_without_the_pseudo_term_and_trains_on);
    RUN(march_version_9_stores_the_scales_and_replays_the_pools_when_training_goes_on);
    RUN(march_pseudo_time_term_adds_the_residual_weighted_network_gradient);
    RUN(march_paper_configuration_still_gives_the_v0_2_numbers);
    RUN(march_config_set_names_fields_and_refuses_unknown_ones);
    RUN(march_budgeted_loop_trains_each_window_to_its_budget);
    RUN(march_decay_budget_stretches_the_schedule_over_the_window_budget);
    RUN(march_version_9_checkpoint_loads_without_the_decay_budget_and_trains_on);
    RUN(march_version_10_and_11_checkpoints_load_with_their_neumann_residual);
    RUN(march_focused_loss_gradients_match_finite_differences);
    RUN(march_front_sampling_is_unbiased_and_concentrates_on_fast_points);
    RUN(march_focused_model_resumes_bit_exactly);
    RUN(march_state_loss_gradients_match_finite_differences);
    RUN(march_state_jets_match_finite_differences_in_space_and_time);
    RUN(march_state_checkpoint_resumes_bit_exactly_and_adds_two_inputs);
}
