/* ------------------------------------------------------------------------------------------
   5. IM-PINN
   ------------------------------------------------------------------------------------------ */

/* Jet channels, in this order, as row blocks of every activation matrix: row c*n + i holds
   channel c of point i. PDE sets carry 5, boundary sets 3, initial sets 1. */
enum { IMPINN__CH_VAL = 0, IMPINN__CH_U = 1, IMPINN__CH_V = 2, IMPINN__CH_T = 3, IMPINN__CH_L = 4 };

/* One batch of points with its per-point geometry and its activations. */
typedef struct impinn__pointset {
    int cap, n, nch; /* capacity, points in use, channels */
    int curved;      /* per-point metric present (else the identity metric is implied) */
    double *u, *v, *tau;
    double *gi11, *gi12, *gi22; /* inverse metric */
    double *cu, *cv;            /* lb_c * z_u, lb_c * z_v: the first-order part of Delta_M */
    double *sqrt_g, *F;         /* area element, feed rate */
    double *a, *b;              /* boundary: conormal row (g^k1, g^k2); initial: U0, V0;
                                   PDE: a = slice mass means, b = r_V per point */
    double *res, *w;            /* PDE: r_U per point; causal weight per slice */
    impinn_real *X;             /* Fourier features, rows x 2m */
    impinn_real **Z, **H;       /* per layer: pre- and post-activation, rows x width */
    impinn_real *Y, *Ybar;      /* softplus outputs (U, V) and their adjoints, rows x 2 */
} impinn__pointset;

struct impinn_pinn {
    impinn_scene scene;
    impinn_pinn_config cfg;
    size_t n_params;
    size_t *offset;     /* start of layer l's W in params; b follows W */
    double *B;          /* Fourier matrix m x 3 (as drawn, N(0, sigma^2)) */
    double *B2pi;       /* 2 pi B */
    impinn_real *params, *grad, *adam_m, *adam_v;
    impinn_real *snap_params, *snap_m, *snap_v; /* last good state (divergence guard) */
    int64_t snap_iteration;
    int64_t iteration;
    double lr_scale; /* halved on every rollback */
    int consecutive_rollbacks;
    int nan_injected; /* the test hook fires once */
    impinn_rng rng;
    impinn__pointset pde, bc, ic, inf;
    impinn_real *Zbar, *Hbar; /* backward scratch, max rows x max(2m, width) */
    int *perm;                /* sampler scratch */
};

IMPINN_DEF void impinn_pinn_config_default(impinn_pinn_config *c)
{
    memset(c, 0, sizeof *c);
    c->fourier_m = 128;
    c->fourier_sigma = 10.0;
    c->depth = 4;
    c->width = 128;
    c->n_pde = 8192;
    c->n_bc = 2048;
    c->n_ic = 2048;
    c->mass_slices = 32;
    c->sampler = IMPINN_SAMPLER_STRATIFIED;
    c->w_pde = 1.0;
    c->w_bc = 1.0;
    c->w_ic = 1.0;
    c->lr = 1e-3;
    c->beta1 = 0.9;
    c->beta2 = 0.999;
    c->adam_eps = 1e-8;
    c->warmup_iters = 0;
    c->decay_rate = 1.0;
    c->decay_steps = 1000;
    c->clip_norm = 0.0;
    c->seed = 1;
    c->log_every = 0;
    c->max_rollbacks = 5;
    c->inject_nan_at = -1;
    c->t_start = 0.0;
    c->t_end = 0.0;
    c->causal_eps = 0.0;
    c->ic_fn = NULL;
    c->ic_user = NULL;
}

IMPINN_DEF size_t impinn_pinn_param_count(const impinn_pinn_config *c)
{
    size_t m2 = 2 * (size_t)c->fourier_m, w = (size_t)c->width;
    return m2 * w + w + (size_t)(c->depth - 1) * (w * w + w) + 2 * w + 2;
}

static impinn_result impinn__check_config(const impinn_pinn_config *c, impinn_error *err)
{
    impinn_result r;
#define IMPINN__RULE(field, lo, hi)                                                            \
    if ((r = impinn__check_range(err, "pinn." #field, (double)c->field, lo, hi,                \
                                 #lo " <= " #field " <= " #hi)) != IMPINN_OK)                 \
        return r
    IMPINN__RULE(fourier_m, 1, 4096);
    IMPINN__RULE(fourier_sigma, 0, 1e4);
    IMPINN__RULE(depth, 1, 64);
    IMPINN__RULE(width, 1, 4096);
    IMPINN__RULE(n_pde, 1, 4194304);
    IMPINN__RULE(n_bc, 0, 4194304);
    IMPINN__RULE(n_ic, 0, 4194304);
    IMPINN__RULE(mass_slices, 1, c->n_pde);
    IMPINN__RULE(sampler, 0, 1);
    IMPINN__RULE(w_pde, 0, 1e12);
    IMPINN__RULE(w_bc, 0, 1e12);
    IMPINN__RULE(w_ic, 0, 1e12);
    IMPINN__RULE(lr, 1e-12, 10);
    IMPINN__RULE(beta1, 0, 0.999999);
    IMPINN__RULE(beta2, 0, 0.99999999);
    IMPINN__RULE(adam_eps, 1e-30, 1);
    IMPINN__RULE(warmup_iters, 0, 1e9);
    IMPINN__RULE(decay_rate, 1e-6, 1);
    IMPINN__RULE(decay_steps, 1, 1e9);
    IMPINN__RULE(clip_norm, 0, 1e12);
    IMPINN__RULE(log_every, 0, 1e9);
    IMPINN__RULE(max_rollbacks, 0, 1000);
    IMPINN__RULE(t_start, 0, 1e9);
    IMPINN__RULE(t_end, 0, 1e9);
    IMPINN__RULE(causal_eps, 0, 1e12);
#undef IMPINN__RULE
    return IMPINN_OK;
}

static void impinn__pointset_free(impinn__pointset *ps, int depth)
{
    int l;
    double **d[] = {&ps->u, &ps->v, &ps->tau, &ps->gi11, &ps->gi12, &ps->gi22, &ps->cu,
                    &ps->cv, &ps->sqrt_g, &ps->F, &ps->a, &ps->b, &ps->res, &ps->w};
    size_t i;
    for (i = 0; i < sizeof d / sizeof d[0]; ++i) {
        IMPINN_FREE(*d[i]);
        *d[i] = NULL;
    }
    if (ps->Z)
        for (l = 0; l <= depth; ++l) IMPINN_FREE(ps->Z[l]);
    if (ps->H)
        for (l = 0; l < depth; ++l) IMPINN_FREE(ps->H[l]);
    IMPINN_FREE(ps->Z);
    IMPINN_FREE(ps->H);
    IMPINN_FREE(ps->X);
    IMPINN_FREE(ps->Y);
    IMPINN_FREE(ps->Ybar);
    memset(ps, 0, sizeof *ps);
}

static int impinn__pointset_alloc(impinn__pointset *ps, int cap, int nch,
                                  const impinn_pinn_config *c)
{
    size_t rows = (size_t)cap * (size_t)nch, w = (size_t)c->width;
    int l, ok = 1;
    double **d[] = {&ps->u, &ps->v, &ps->tau, &ps->gi11, &ps->gi12, &ps->gi22, &ps->cu,
                    &ps->cv, &ps->sqrt_g, &ps->F, &ps->a, &ps->b, &ps->res, &ps->w};
    size_t i;
    memset(ps, 0, sizeof *ps);
    ps->cap = cap;
    ps->nch = nch;
    for (i = 0; i < sizeof d / sizeof d[0]; ++i)
        ok &= (*d[i] = IMPINN__CAST(double *, impinn__calloc((size_t)cap, sizeof(double)))) != 0;
    ps->Z = IMPINN__CAST(impinn_real **, impinn__calloc((size_t)c->depth + 1, sizeof(void *)));
    ps->H = IMPINN__CAST(impinn_real **, impinn__calloc((size_t)c->depth, sizeof(void *)));
    if (!ps->Z || !ps->H) return 0;
    for (l = 0; l < c->depth; ++l) {
        ok &= (ps->Z[l] = IMPINN__CAST(impinn_real *, impinn__calloc(rows * w, sizeof(impinn_real)))) != 0;
        ok &= (ps->H[l] = IMPINN__CAST(impinn_real *, impinn__calloc(rows * w, sizeof(impinn_real)))) != 0;
    }
    ok &= (ps->Z[c->depth] = IMPINN__CAST(impinn_real *, impinn__calloc(rows * 2, sizeof(impinn_real)))) != 0;
    ok &= (ps->X = IMPINN__CAST(impinn_real *, impinn__calloc(rows * 2 * (size_t)c->fourier_m,
                                                               sizeof(impinn_real)))) != 0;
    ok &= (ps->Y = IMPINN__CAST(impinn_real *, impinn__calloc(rows * 2, sizeof(impinn_real)))) != 0;
    ok &= (ps->Ybar = IMPINN__CAST(impinn_real *, impinn__calloc(rows * 2, sizeof(impinn_real)))) != 0;
    return ok;
}

IMPINN_DEF void impinn_pinn_destroy(impinn_pinn *p)
{
    if (!p) return;
    impinn__pointset_free(&p->pde, p->cfg.depth);
    impinn__pointset_free(&p->bc, p->cfg.depth);
    impinn__pointset_free(&p->ic, p->cfg.depth);
    impinn__pointset_free(&p->inf, p->cfg.depth);
    IMPINN_FREE(p->offset);
    IMPINN_FREE(p->B);
    IMPINN_FREE(p->B2pi);
    IMPINN_FREE(p->params);
    IMPINN_FREE(p->grad);
    IMPINN_FREE(p->adam_m);
    IMPINN_FREE(p->adam_v);
    IMPINN_FREE(p->snap_params);
    IMPINN_FREE(p->snap_m);
    IMPINN_FREE(p->snap_v);
    IMPINN_FREE(p->Zbar);
    IMPINN_FREE(p->Hbar);
    IMPINN_FREE(p->perm);
    IMPINN_FREE(p);
}

#define IMPINN__INFER_CHUNK 512

IMPINN_DEF impinn_result impinn_pinn_create(impinn_pinn **out, const impinn_scene *scene,
                                            const impinn_pinn_config *config, impinn_error *err)
{
    impinn_pinn *p;
    impinn_result r;
    const impinn_pinn_config *c = config;
    size_t P, rows, cols, i, off;
    int l, ok = 1, maxn;
    if (out) *out = NULL;
    if (!out || !scene || !config)
        return impinn__fail(err, IMPINN_ERR_ARGUMENT, "impinn_pinn_create: NULL argument");
    if ((r = impinn__check_config(config, err)) != IMPINN_OK) return r;
    p = IMPINN__CAST(impinn_pinn *, impinn__calloc(1, sizeof *p));
    if (!p) return impinn__fail(err, IMPINN_ERR_NOMEM, "impinn_pinn_create: out of memory");
    p->scene = *scene;
    p->scene.counters = scene->counters;
    if ((r = impinn_scene_prepare(&p->scene, err)) != IMPINN_OK) {
        IMPINN_FREE(p);
        return r;
    }
    p->cfg = *config;
    P = impinn_pinn_param_count(c);
    p->n_params = P;
    p->offset = IMPINN__CAST(size_t *, impinn__calloc((size_t)c->depth + 1, sizeof(size_t)));
    p->B = IMPINN__CAST(double *, impinn__calloc((size_t)c->fourier_m * 3, sizeof(double)));
    p->B2pi = IMPINN__CAST(double *, impinn__calloc((size_t)c->fourier_m * 3, sizeof(double)));
    p->params = IMPINN__CAST(impinn_real *, impinn__calloc(P, sizeof(impinn_real)));
    p->grad = IMPINN__CAST(impinn_real *, impinn__calloc(P, sizeof(impinn_real)));
    p->adam_m = IMPINN__CAST(impinn_real *, impinn__calloc(P, sizeof(impinn_real)));
    p->adam_v = IMPINN__CAST(impinn_real *, impinn__calloc(P, sizeof(impinn_real)));
    p->snap_params = IMPINN__CAST(impinn_real *, impinn__calloc(P, sizeof(impinn_real)));
    p->snap_m = IMPINN__CAST(impinn_real *, impinn__calloc(P, sizeof(impinn_real)));
    p->snap_v = IMPINN__CAST(impinn_real *, impinn__calloc(P, sizeof(impinn_real)));
    maxn = c->n_pde;
    if (c->n_bc > maxn) maxn = c->n_bc;
    if (c->n_ic > maxn) maxn = c->n_ic;
    p->perm = IMPINN__CAST(int *, impinn__calloc((size_t)maxn * 3, sizeof(int)));
    ok = p->offset && p->B && p->B2pi && p->params && p->grad && p->adam_m && p->adam_v &&
         p->snap_params && p->snap_m && p->snap_v && p->perm;
    ok = ok && impinn__pointset_alloc(&p->pde, c->n_pde, 5, c);
    ok = ok && impinn__pointset_alloc(&p->bc, c->n_bc > 0 ? c->n_bc : 1, 3, c);
    ok = ok && impinn__pointset_alloc(&p->ic, c->n_ic > 0 ? c->n_ic : 1, 1, c);
    ok = ok && impinn__pointset_alloc(&p->inf, IMPINN__INFER_CHUNK, 5, c);
    rows = (size_t)c->n_pde * 5;
    if ((size_t)c->n_bc * 3 > rows) rows = (size_t)c->n_bc * 3;
    if ((size_t)c->n_ic > rows) rows = (size_t)c->n_ic;
    if ((size_t)IMPINN__INFER_CHUNK * 5 > rows) rows = (size_t)IMPINN__INFER_CHUNK * 5;
    cols = 2 * (size_t)c->fourier_m > (size_t)c->width ? 2 * (size_t)c->fourier_m
                                                         : (size_t)c->width;
    if (ok) {
        p->Zbar = IMPINN__CAST(impinn_real *, impinn__calloc(rows * cols, sizeof(impinn_real)));
        p->Hbar = IMPINN__CAST(impinn_real *, impinn__calloc(rows * cols, sizeof(impinn_real)));
        ok = p->Zbar && p->Hbar;
    }
    if (!ok) {
        impinn_pinn_destroy(p);
        return impinn__fail(err, IMPINN_ERR_NOMEM,
                            "impinn_pinn_create: out of memory for %zu parameters and %zu rows",
                            P, rows);
    }
    /* Layer offsets; B and Xavier-uniform weights from the seed, biases zero. */
    impinn_rng_seed(&p->rng, c->seed);
    for (i = 0; i < (size_t)c->fourier_m * 3; ++i) {
        p->B[i] = c->fourier_sigma * impinn_rng_normal(&p->rng);
        p->B2pi[i] = 2.0 * IMPINN__PI * p->B[i];
    }
    off = 0;
    for (l = 0; l <= c->depth; ++l) {
        size_t in = l == 0 ? 2 * (size_t)c->fourier_m : (size_t)c->width;
        size_t outn = l == c->depth ? 2 : (size_t)c->width;
        double a = sqrt(6.0 / (double)(in + outn));
        p->offset[l] = off;
        for (i = 0; i < in * outn; ++i)
            p->params[off + i] = (impinn_real)(a * (2.0 * impinn_rng_uniform(&p->rng) - 1.0));
        off += in * outn + outn;
    }
    IMPINN_ASSERT(off == P);
    p->lr_scale = 1.0;
    memcpy(p->snap_params, p->params, P * sizeof(impinn_real));
    *out = p;
    impinn__ok(err);
    return IMPINN_OK;
}

IMPINN_DEF const impinn_scene *impinn_pinn_scene(const impinn_pinn *p) { return &p->scene; }
IMPINN_DEF const impinn_pinn_config *impinn_pinn_get_config(const impinn_pinn *p)
{
    return &p->cfg;
}
IMPINN_DEF impinn_real *impinn_pinn_params(impinn_pinn *p, size_t *n)
{
    if (n) *n = p->n_params;
    return p->params;
}
IMPINN_DEF const impinn_real *impinn_pinn_grad(const impinn_pinn *p, size_t *n)
{
    if (n) *n = p->n_params;
    return p->grad;
}
IMPINN_DEF int64_t impinn_pinn_iteration(const impinn_pinn *p) { return p->iteration; }

/* --- geometry and sampling ---------------------------------------------------------------- */

/* Per-point metric data for points [0, n) of a set whose u, v are filled. */
static void impinn__pointset_geometry(const impinn_scene *s, impinn__pointset *ps)
{
    int i;
    ps->curved = (s->effects & IMPINN_EFFECT_CURVED) != 0;
    for (i = 0; i < ps->n; ++i) {
        if (ps->curved) {
            impinn_geom g;
            impinn_geometry(s, ps->u[i], ps->v[i], &g);
            ps->gi11[i] = g.gi11;
            ps->gi12[i] = g.gi12;
            ps->gi22[i] = g.gi22;
            ps->cu[i] = g.lb_c * g.zu;
            ps->cv[i] = g.lb_c * g.zv;
            ps->sqrt_g[i] = g.sqrt_g;
        } else {
            ps->gi11[i] = ps->gi22[i] = ps->sqrt_g[i] = 1.0;
            ps->gi12[i] = ps->cu[i] = ps->cv[i] = 0.0;
        }
        ps->F[i] = impinn_feed_rate(s, ps->u[i], ps->v[i]);
    }
}

/* perm[0..n) = a random permutation of 0..n-1 (Fisher-Yates). */
static void impinn__permutation(impinn_rng *rng, int *perm, int n)
{
    int i;
    for (i = 0; i < n; ++i) perm[i] = i;
    for (i = n - 1; i > 0; --i) {
        int j = (int)(impinn_rng_uniform(rng) * (i + 1)), t = perm[i];
        perm[i] = perm[j];
        perm[j] = t;
    }
}

/* n draws in [0, 1): i.i.d. uniform, or one per stratum [k/n, (k+1)/n) in random order. */
static void impinn__draw(impinn_pinn *p, double *x, int n, int stride)
{
    int i;
    if (p->cfg.sampler == IMPINN_SAMPLER_STRATIFIED) {
        impinn__permutation(&p->rng, p->perm, n);
        for (i = 0; i < n; ++i)
            x[(size_t)i * stride] = (p->perm[i] + impinn_rng_uniform(&p->rng)) / n;
    } else {
        for (i = 0; i < n; ++i) x[(size_t)i * stride] = impinn_rng_uniform(&p->rng);
    }
}

static int impinn__mass_on(const impinn_pinn *p)
{
    return (p->scene.effects & IMPINN_EFFECT_MASS) != 0;
}

/* PDE points come in S time slices when a slice-wise term (mass, causality) needs them. */
static int impinn__sliced(const impinn_pinn *p)
{
    return impinn__mass_on(p) || p->cfg.causal_eps > 0.0;
}

/* The training window as tau = t / T. */
static void impinn__window(const impinn_pinn *p, double *lo, double *hi)
{
    double T = p->scene.T, t1 = p->cfg.t_end > 0.0 ? p->cfg.t_end : T;
    *lo = p->cfg.t_start / T;
    *hi = t1 / T;
}

IMPINN_DEF impinn_result impinn_pinn_set_window(impinn_pinn *p, double t_start, double t_end,
                                                impinn_ic_fn ic_fn, void *ic_user,
                                                impinn_error *err)
{
    if (!p) return impinn__fail(err, IMPINN_ERR_ARGUMENT, "impinn_pinn_set_window: NULL model");
    if (!impinn__finite(t_start) || !impinn__finite(t_end) || t_start < 0.0 ||
        t_end <= t_start || t_end > p->scene.T)
        return impinn__fail(err, IMPINN_ERR_RANGE,
                            "impinn_pinn_set_window: window [%g, %g] is not inside [0, T = %g]",
                            t_start, t_end, p->scene.T);
    p->cfg.t_start = t_start;
    p->cfg.t_end = t_end;
    p->cfg.ic_fn = ic_fn;
    p->cfg.ic_user = ic_user;
    impinn__ok(err);
    return IMPINN_OK;
}

IMPINN_DEF void impinn_pinn_sample(impinn_pinn *p)
{
    impinn__pointset *ps = &p->pde;
    int i, S = p->cfg.mass_slices;
    double lo, hi;
    impinn__window(p, &lo, &hi);
    /* PDE points: space-filling (u, v); sliced: S slices share one time each, increasing. */
    ps->n = p->cfg.n_pde;
    impinn__draw(p, ps->u, ps->n, 1);
    impinn__draw(p, ps->v, ps->n, 1);
    if (impinn__sliced(p)) {
        double *slice_t = ps->res; /* scratch until the residuals are computed */
        for (i = 0; i < S; ++i) {
            double x = impinn_rng_uniform(&p->rng);
            if (p->cfg.sampler == IMPINN_SAMPLER_STRATIFIED) x = (i + x) / S;
            slice_t[i] = lo + (hi - lo) * x;
        }
        if (p->cfg.sampler != IMPINN_SAMPLER_STRATIFIED) { /* sort (insertion; S is small) */
            for (i = 1; i < S; ++i) {
                double x = slice_t[i];
                int j = i - 1;
                for (; j >= 0 && slice_t[j] > x; --j) slice_t[j + 1] = slice_t[j];
                slice_t[j + 1] = x;
            }
        }
        for (i = 0; i < ps->n; ++i) ps->tau[i] = slice_t[(int)((int64_t)i * S / ps->n)];
    } else {
        impinn__draw(p, ps->tau, ps->n, 1);
        for (i = 0; i < ps->n; ++i) ps->tau[i] = lo + (hi - lo) * ps->tau[i];
    }
    impinn__pointset_geometry(&p->scene, ps);

    /* Boundary points: the four edges in turn, position and time space-filling. */
    ps = &p->bc;
    ps->n = p->cfg.n_bc;
    if (ps->n > 0) {
        impinn__draw(p, ps->a, ps->n, 1);
        impinn__draw(p, ps->tau, ps->n, 1);
        for (i = 0; i < ps->n; ++i) {
            int side = i & 3;
            ps->tau[i] = lo + (hi - lo) * ps->tau[i];
            double s = ps->a[i];
            ps->u[i] = side == 0 ? 0.0 : side == 1 ? 1.0 : s;
            ps->v[i] = side == 2 ? 0.0 : side == 3 ? 1.0 : s;
        }
        impinn__pointset_geometry(&p->scene, ps);
        for (i = 0; i < ps->n; ++i) { /* conormal row: g^1j on u = 0, 1; g^2j on v = 0, 1 */
            int uside = (i & 3) < 2;
            ps->a[i] = uside ? ps->gi11[i] : ps->gi12[i];
            ps->b[i] = uside ? ps->gi12[i] : ps->gi22[i];
        }
    }

    /* Initial points: (u, v) space-filling at tau = 0 with the scene's initial condition. */
    ps = &p->ic;
    ps->n = p->cfg.n_ic;
    if (ps->n > 0) {
        impinn__draw(p, ps->u, ps->n, 1);
        impinn__draw(p, ps->v, ps->n, 1);
        ps->curved = 0; /* one channel: the metric is never used */
        for (i = 0; i < ps->n; ++i) {
            ps->tau[i] = lo;
            if (p->cfg.ic_fn) p->cfg.ic_fn(p->cfg.ic_user, ps->u[i], ps->v[i], &ps->a[i], &ps->b[i]);
            else impinn_initial_condition(&p->scene, ps->u[i], ps->v[i], &ps->a[i], &ps->b[i]);
        }
    }
}

/* --- forward ------------------------------------------------------------------------------ */

/* Fourier features with their jets. Feature j has phase a = 2 pi B_j . x, linear in x, so
   d_c cos a = -sin a b_c, L cos a = -cos a Q(b), likewise sin (b = 2 pi B_j). */
static void impinn__features(const impinn_pinn *p, impinn__pointset *ps)
{
    const int m = p->cfg.fourier_m, n = ps->n, nch = ps->nch;
    const size_t cols = 2 * (size_t)m;
    int i, j;
    for (i = 0; i < n; ++i) {
        impinn_real *x0 = ps->X + (size_t)i * cols;
        for (j = 0; j < m; ++j) {
            const double *b = p->B2pi + 3 * j;
            double a = b[0] * ps->u[i] + b[1] * ps->v[i] + b[2] * ps->tau[i];
            double c = cos(a), s = sin(a);
            x0[j] = (impinn_real)c;
            x0[m + j] = (impinn_real)s;
            if (nch >= 3) {
                impinn_real *xu = x0 + (size_t)n * cols, *xv = xu + (size_t)n * cols;
                xu[j] = (impinn_real)(-s * b[0]);
                xu[m + j] = (impinn_real)(c * b[0]);
                xv[j] = (impinn_real)(-s * b[1]);
                xv[m + j] = (impinn_real)(c * b[1]);
            }
            if (nch == 5) {
                impinn_real *xt = x0 + 3 * (size_t)n * cols, *xl = xt + (size_t)n * cols;
                double q = ps->gi11[i] * b[0] * b[0] + 2.0 * ps->gi12[i] * b[0] * b[1] +
                           ps->gi22[i] * b[1] * b[1];
                xt[j] = (impinn_real)(-s * b[2]);
                xt[m + j] = (impinn_real)(c * b[2]);
                xl[j] = (impinn_real)(-c * q);
                xl[m + j] = (impinn_real)(-s * q);
            }
        }
    }
}

/* The derivatives of an activation at a: d[0] = phi, d[1..3] = phi', phi'', phi'''.
   tanh: t = 1 - y^2, phi' = t, phi'' = -2 y t, phi''' = -2 t (t - 2 y^2).
   softplus, stable for any a: phi = max(a, 0) + log1p(exp(-|a|)), s = sigmoid(a),
   phi' = s, phi'' = s (1 - s), phi''' = s (1 - s)(1 - 2 s). */
static void impinn__activation(int softplus, double a, double d[4])
{
    if (softplus) {
        double e = exp(-fabs(a)), s = a >= 0 ? 1.0 / (1.0 + e) : e / (1.0 + e);
        d[0] = (a > 0 ? a : 0.0) + log1p(e);
        d[1] = s;
        d[2] = s * (1.0 - s);
        d[3] = d[2] * (1.0 - 2.0 * s);
    } else {
        double y = tanh(a), t = 1.0 - y * y;
        d[0] = y;
        d[1] = t;
        d[2] = -2.0 * y * t;
        d[3] = -2.0 * t * (t - 2.0 * y * y);
    }
}

/* tanh for float rows that the compiler can vectorize (libm's tanhf is a scalar call):
   tanh|x| = 1 - 2 / (e^{2|x|} + 1), e^y = 2^n e^r with n = round(y / ln 2), |r| <= ln2 / 2,
   e^r by its degree-6 Taylor polynomial (relative error < 2e-7), 2^n from the exponent bits.
   Absolute error <= 1.2e-7 on all of R (tested). The double build keeps libm's tanh. */
IMPINN__PRIVATE float impinn__tanh_fast(float x)
{
    float y = fabsf(x) * 2.0f, e, r, poly;
    int32_t n;
    uint32_t bits;
    y = y < 40.0f ? y : 40.0f; /* tanh(20) = 1 in float; keeps 2^n finite */
    n = (int32_t)(y * 1.44269504f + 0.5f);
    r = y - (float)n * 0.693145751953125f - (float)n * 1.428606765330187e-6f;
    poly = 1.0f + r * (1.0f + r * (0.5f + r * (1.6666667e-1f + r * (4.1666668e-2f +
                                                                   r * (8.3333338e-3f +
                                                                        r * 1.3888889e-3f)))));
    bits = (uint32_t)(n + 127) << 23;
    memcpy(&e, &bits, sizeof e);
    e *= poly;
    y = 1.0f - 2.0f / (e + 1.0f);
    return x < 0 ? -y : y;
}
#ifdef IMPINN_DOUBLE
#define IMPINN__TANH(x) tanh(x)
#else
#define IMPINN__TANH(x) impinn__tanh_fast(x)
#endif

/* Channel c of point i in a (channels * n) x width jet matrix. */
#define IMPINN__ROW(M, c, i) ((M) + ((size_t)(c) * n + (size_t)(i)) * (size_t)width)

/* Activation jets, rows of `width` columns:  y = phi(a), y_c = phi' a_c,
   L y = phi' L a + phi'' Q(a),  Q(a) = g^11 a_u^2 + 2 g^12 a_u a_v + g^22 a_v^2.
   tanh works in impinn_real over whole rows (vectorizable); softplus (the 2-wide head) in
   double through impinn__activation. */
static void impinn__act_forward(int softplus, const impinn__pointset *ps, int width,
                                const impinn_real *Z, impinn_real *H)
{
    const int n = ps->n, nch = ps->nch;
    int i, k;
    for (i = 0; i < n; ++i) {
        const impinn_real g11 = (impinn_real)(ps->curved ? ps->gi11[i] : 1.0);
        const impinn_real g12 = (impinn_real)(ps->curved ? 2.0 * ps->gi12[i] : 0.0);
        const impinn_real g22 = (impinn_real)(ps->curved ? ps->gi22[i] : 1.0);
        const impinn_real *z0 = IMPINN__ROW(Z, 0, i);
        impinn_real *h0 = IMPINN__ROW(H, 0, i);
        if (softplus) {
            for (k = 0; k < width; ++k) {
                double d[4];
                impinn__activation(1, z0[k], d);
                h0[k] = (impinn_real)d[0];
                if (nch >= 3) {
                    double au = IMPINN__ROW(Z, 1, i)[k], av = IMPINN__ROW(Z, 2, i)[k];
                    IMPINN__ROW(H, 1, i)[k] = (impinn_real)(d[1] * au);
                    IMPINN__ROW(H, 2, i)[k] = (impinn_real)(d[1] * av);
                    if (nch == 5) {
                        double q = g11 * au * au + g12 * au * av + g22 * av * av;
                        IMPINN__ROW(H, 3, i)[k] = (impinn_real)(d[1] * IMPINN__ROW(Z, 3, i)[k]);
                        IMPINN__ROW(H, 4, i)[k] =
                            (impinn_real)(d[1] * IMPINN__ROW(Z, 4, i)[k] + d[2] * q);
                    }
                }
            }
            continue;
        }
        for (k = 0; k < width; ++k) h0[k] = IMPINN__TANH(z0[k]);
        if (nch >= 3) {
            const impinn_real *zu = IMPINN__ROW(Z, 1, i), *zv = IMPINN__ROW(Z, 2, i);
            impinn_real *hu = IMPINN__ROW(H, 1, i), *hv = IMPINN__ROW(H, 2, i);
            if (nch == 5) {
                const impinn_real *zt = IMPINN__ROW(Z, 3, i), *zl = IMPINN__ROW(Z, 4, i);
                impinn_real *ht = IMPINN__ROW(H, 3, i), *hl = IMPINN__ROW(H, 4, i);
                for (k = 0; k < width; ++k) {
                    impinn_real y = h0[k], t = 1 - y * y, au = zu[k], av = zv[k];
                    impinn_real q = g11 * au * au + g12 * au * av + g22 * av * av;
                    hu[k] = t * au;
                    hv[k] = t * av;
                    ht[k] = t * zt[k];
                    hl[k] = t * (zl[k] - 2 * y * q);
                }
            } else {
                for (k = 0; k < width; ++k) {
                    impinn_real y = h0[k], t = 1 - y * y;
                    hu[k] = t * zu[k];
                    hv[k] = t * zv[k];
                }
            }
        }
    }
}

/* Reverse of impinn__act_forward: given the adjoints Hb of (y, y_c, L y), the adjoints Zb of
   (a, a_c, L a):  Zb_c = Hb_c phi' + Hb_L phi'' dQ/da_c,  Zb_L = Hb_L phi',
   Zb = Hb phi' + sum_c Hb_c phi'' a_c + Hb_L (phi'' L a + phi''' Q).
   For tanh every derivative follows from the stored y = H (no tanh is recomputed). */
static void impinn__act_backward(int softplus, const impinn__pointset *ps, int width,
                                 const impinn_real *Z, const impinn_real *H,
                                 const impinn_real *Hb, impinn_real *Zb)
{
    const int n = ps->n, nch = ps->nch;
    int i, k;
    for (i = 0; i < n; ++i) {
        const impinn_real g11 = (impinn_real)(ps->curved ? ps->gi11[i] : 1.0);
        const impinn_real g12 = (impinn_real)(ps->curved ? ps->gi12[i] : 0.0);
        const impinn_real g22 = (impinn_real)(ps->curved ? ps->gi22[i] : 1.0);
        const impinn_real *z0 = IMPINN__ROW(Z, 0, i), *y0 = IMPINN__ROW(H, 0, i);
        const impinn_real *b0 = IMPINN__ROW(Hb, 0, i);
        impinn_real *o0 = IMPINN__ROW(Zb, 0, i);
        if (nch == 1) {
            for (k = 0; k < width; ++k) {
                double d[4];
                if (softplus) impinn__activation(1, z0[k], d);
                else d[1] = 1 - (double)y0[k] * y0[k];
                o0[k] = (impinn_real)(b0[k] * d[1]);
            }
            continue;
        }
        {
            const impinn_real *zu = IMPINN__ROW(Z, 1, i), *zv = IMPINN__ROW(Z, 2, i);
            const impinn_real *bu = IMPINN__ROW(Hb, 1, i), *bv = IMPINN__ROW(Hb, 2, i);
            impinn_real *ou = IMPINN__ROW(Zb, 1, i), *ov = IMPINN__ROW(Zb, 2, i);
            const int five = nch == 5;
            const impinn_real *zt = five ? IMPINN__ROW(Z, 3, i) : NULL;
            const impinn_real *zl = five ? IMPINN__ROW(Z, 4, i) : NULL;
            const impinn_real *bt = five ? IMPINN__ROW(Hb, 3, i) : NULL;
            const impinn_real *bl = five ? IMPINN__ROW(Hb, 4, i) : NULL;
            impinn_real *ot = five ? IMPINN__ROW(Zb, 3, i) : NULL;
            impinn_real *ol = five ? IMPINN__ROW(Zb, 4, i) : NULL;
            for (k = 0; k < width; ++k) {
                impinn_real d1, d2, d3, au = zu[k], av = zv[k], hu = bu[k], hv = bv[k], zb;
                if (softplus) {
                    double d[4];
                    impinn__activation(1, z0[k], d);
                    d1 = (impinn_real)d[1];
                    d2 = (impinn_real)d[2];
                    d3 = (impinn_real)d[3];
                } else {
                    impinn_real y = y0[k], t = 1 - y * y;
                    d1 = t;
                    d2 = -2 * y * t;
                    d3 = -2 * t * (t - 2 * y * y);
                }
                zb = b0[k] * d1 + d2 * (hu * au + hv * av);
                if (five) {
                    impinn_real hl = bl[k], at = zt[k];
                    impinn_real q = g11 * au * au + 2 * g12 * au * av + g22 * av * av;
                    ou[k] = hu * d1 + hl * d2 * 2 * (g11 * au + g12 * av);
                    ov[k] = hv * d1 + hl * d2 * 2 * (g12 * au + g22 * av);
                    zb += d2 * bt[k] * at + hl * (d2 * zl[k] + d3 * q);
                    ot[k] = bt[k] * d1;
                    ol[k] = hl * d1;
                } else {
                    ou[k] = hu * d1;
                    ov[k] = hv * d1;
                }
                o0[k] = zb;
            }
        }
    }
}

/* Network forward over all channels of a set: one GEMM per layer over nch * n rows. */
static void impinn__forward(const impinn_pinn *p, impinn__pointset *ps)
{
    const impinn_pinn_config *c = &p->cfg;
    const int rows = ps->nch * ps->n;
    const impinn_real *in_act = ps->X;
    int l, in = 2 * c->fourier_m, i, k;
    impinn__features(p, ps);
    for (l = 0; l <= c->depth; ++l) {
        const int out = l == c->depth ? 2 : c->width;
        const impinn_real *W = p->params + p->offset[l], *b = W + (size_t)out * in;
        impinn_real *Z = ps->Z[l];
        IMPINN_GEMM(0, 1, rows, out, in, (impinn_real)1, in_act, in, W, in, (impinn_real)0, Z,
                    out);
        for (i = 0; i < ps->n; ++i) /* the bias moves only the value channel */
            for (k = 0; k < out; ++k) Z[(size_t)i * out + k] += b[k];
        if (l < c->depth) {
            impinn__act_forward(0, ps, out, Z, ps->H[l]);
            in_act = ps->H[l];
        } else {
            impinn__act_forward(1, ps, out, Z, ps->Y);
        }
        in = out;
    }
}

/* Reverse pass from ps->Ybar, accumulating into p->grad (dW over all channels in one GEMM). */
static void impinn__backward(impinn_pinn *p, impinn__pointset *ps)
{
    const impinn_pinn_config *c = &p->cfg;
    const int rows = ps->nch * ps->n;
    int l, i, k;
    impinn__act_backward(1, ps, 2, ps->Z[c->depth], ps->Y, ps->Ybar, p->Zbar);
    for (l = c->depth; l >= 0; --l) {
        const int in = l == 0 ? 2 * c->fourier_m : c->width, out = l == c->depth ? 2 : c->width;
        const impinn_real *prev = l == 0 ? ps->X : ps->H[l - 1];
        const impinn_real *W = p->params + p->offset[l];
        impinn_real *dW = p->grad + p->offset[l], *db = dW + (size_t)out * in;
        IMPINN_GEMM(1, 0, out, in, rows, (impinn_real)1, p->Zbar, out, prev, in, (impinn_real)1,
                    dW, in);
        for (i = 0; i < ps->n; ++i)
            for (k = 0; k < out; ++k) db[k] += p->Zbar[(size_t)i * out + k];
        if (l == 0) break; /* the Fourier features have no parameters */
        IMPINN_GEMM(0, 0, rows, in, out, (impinn_real)1, p->Zbar, out, W, in, (impinn_real)0,
                    p->Hbar, in);
        impinn__act_backward(0, ps, in, ps->Z[l - 1], ps->H[l - 1], p->Hbar, p->Zbar);
    }
}

/* --- losses ------------------------------------------------------------------------------- */

/* Output channel c of point i, species s (0 = U, 1 = V). */
#define IMPINN__OUT(ps, arr, c, i, s) ((ps)->arr[((size_t)(c) * (ps)->n + (i)) * 2 + (s)])

static double impinn__mass_weight_at(const impinn_pinn *p, int64_t it)
{
    const impinn_scene *s = &p->scene;
    if (!impinn__mass_on(p)) return 0.0;
    if (s->mass_warmup <= 0 || it >= s->mass_warmup) return s->mass_weight;
    return s->mass_weight * (double)it / (double)s->mass_warmup;
}

/* PDE, mass and causal terms of the PDE set; with want_grad, the output adjoints in Ybar. */
static void impinn__loss_pde(impinn_pinn *p, int want_grad, double lambda_mass,
                             impinn_losses *L)
{
    impinn__pointset *ps = &p->pde;
    const impinn_scene *s = &p->scene;
    const int n = ps->n, S = impinn__sliced(p) ? p->cfg.mass_slices : 1;
    const int mass_on = impinn__mass_on(p);
    const double invT = 1.0 / s->T, wp = p->cfg.w_pde, eps = p->cfg.causal_eps;
    double sum = 0.0, msum = 0.0, weighted = 0.0, before = 0.0;
    int i, slice, lo, hi;
    for (i = 0; i < n; ++i) {
        double U = IMPINN__OUT(ps, Y, 0, i, 0), V = IMPINN__OUT(ps, Y, 0, i, 1);
        double lapU = IMPINN__OUT(ps, Y, 4, i, 0) - (ps->cu[i] * IMPINN__OUT(ps, Y, 1, i, 0) +
                                                     ps->cv[i] * IMPINN__OUT(ps, Y, 2, i, 0));
        double lapV = IMPINN__OUT(ps, Y, 4, i, 1) - (ps->cu[i] * IMPINN__OUT(ps, Y, 1, i, 1) +
                                                     ps->cv[i] * IMPINN__OUT(ps, Y, 2, i, 1));
        double uvv = U * V * V, F = ps->F[i];
        double rU = IMPINN__OUT(ps, Y, 3, i, 0) * invT - s->Du * lapU + uvv - F * (1.0 - U);
        double rV = IMPINN__OUT(ps, Y, 3, i, 1) * invT - s->Dv * lapV - uvv + (F + s->k) * V;
        sum += rU * rU + rV * rV;
        ps->res[i] = rU;
        ps->b[i] = rV;
    }
    L->pde = sum / n;
    /* Per slice s (points [lo, hi)):
         mass   m_s = (1/n_s) sum_i sqrt(g_i) r_U,i,   L_mass = (1/S) sum_s m_s^2
         causal w_s = exp(-eps sum_{k<s} L_k),  L_k = mean of r_U^2 + r_V^2 over slice k,
                weighted pde = (1/S) sum_s w_s L_s  (w_s held constant: no gradient through it)
       m_s is kept in ps->a[s] and w_s in ps->w[s] for the gradient. */
    L->causal_min = 1.0;
    for (slice = 0, lo = 0; slice < S; ++slice, lo = hi) {
        double acc = 0.0, sq = 0.0;
        hi = (int)(((int64_t)slice + 1) * n / S);
        for (i = lo; i < hi; ++i) {
            acc += ps->sqrt_g[i] * ps->res[i];
            sq += ps->res[i] * ps->res[i] + ps->b[i] * ps->b[i];
        }
        sq = hi > lo ? sq / (hi - lo) : 0.0;
        ps->a[slice] = hi > lo ? acc / (hi - lo) : 0.0;
        ps->w[slice] = eps > 0.0 ? exp(-eps * before) : 1.0;
        if (ps->w[slice] < L->causal_min) L->causal_min = ps->w[slice];
        msum += ps->a[slice] * ps->a[slice];
        weighted += ps->w[slice] * sq;
        before += sq;
    }
    L->mass = mass_on ? msum / S : 0.0;
    L->pde_weighted = eps > 0.0 ? weighted / S : L->pde;
    if (!want_grad) return;
    for (slice = 0, lo = 0; slice < S; ++slice, lo = hi) {
        hi = (int)(((int64_t)slice + 1) * n / S);
        for (i = lo; i < hi; ++i) {
            double U = IMPINN__OUT(ps, Y, 0, i, 0), V = IMPINN__OUT(ps, Y, 0, i, 1), F = ps->F[i];
            double scale = eps > 0.0 ? wp * ps->w[slice] * 2.0 / ((double)(hi - lo) * S)
                                     : wp * 2.0 / n;
            double gU = scale * ps->res[i], gV = scale * ps->b[i];
            if (mass_on && lambda_mass > 0.0)
                gU += lambda_mass * 2.0 * ps->a[slice] * ps->sqrt_g[i] / ((double)(hi - lo) * S);
            /* d r_U: U_tau/T, -Du L U, +Du (cu U_u + cv U_v), U (V^2 + F), V 2UV; likewise r_V */
            IMPINN__OUT(ps, Ybar, 0, i, 0) = (impinn_real)(gU * (V * V + F) - gV * V * V);
            IMPINN__OUT(ps, Ybar, 0, i, 1) =
                (impinn_real)(gU * 2.0 * U * V + gV * (F + s->k - 2.0 * U * V));
            IMPINN__OUT(ps, Ybar, 1, i, 0) = (impinn_real)(s->Du * ps->cu[i] * gU);
            IMPINN__OUT(ps, Ybar, 1, i, 1) = (impinn_real)(s->Dv * ps->cu[i] * gV);
            IMPINN__OUT(ps, Ybar, 2, i, 0) = (impinn_real)(s->Du * ps->cv[i] * gU);
            IMPINN__OUT(ps, Ybar, 2, i, 1) = (impinn_real)(s->Dv * ps->cv[i] * gV);
            IMPINN__OUT(ps, Ybar, 3, i, 0) = (impinn_real)(gU * invT);
            IMPINN__OUT(ps, Ybar, 3, i, 1) = (impinn_real)(gV * invT);
            IMPINN__OUT(ps, Ybar, 4, i, 0) = (impinn_real)(-s->Du * gU);
            IMPINN__OUT(ps, Ybar, 4, i, 1) = (impinn_real)(-s->Dv * gV);
        }
    }
}

/* Neumann loss: conormal fluxes f = a psi_u + b psi_v with (a, b) the metric row. */
static double impinn__loss_bc(impinn_pinn *p, int want_grad)
{
    impinn__pointset *ps = &p->bc;
    const int n = ps->n;
    const double w = p->cfg.w_bc;
    double sum = 0.0;
    int i, sp;
    for (i = 0; i < n; ++i) {
        for (sp = 0; sp < 2; ++sp) {
            double f = ps->a[i] * IMPINN__OUT(ps, Y, 1, i, sp) + ps->b[i] * IMPINN__OUT(ps, Y, 2, i, sp);
            sum += f * f;
            if (want_grad) {
                IMPINN__OUT(ps, Ybar, 0, i, sp) = 0;
                IMPINN__OUT(ps, Ybar, 1, i, sp) = (impinn_real)(w * 2.0 * f * ps->a[i] / n);
                IMPINN__OUT(ps, Ybar, 2, i, sp) = (impinn_real)(w * 2.0 * f * ps->b[i] / n);
            }
        }
    }
    return sum / n;
}

static double impinn__loss_ic(impinn_pinn *p, int want_grad)
{
    impinn__pointset *ps = &p->ic;
    const int n = ps->n;
    const double w = p->cfg.w_ic;
    double sum = 0.0;
    int i;
    for (i = 0; i < n; ++i) {
        double eU = IMPINN__OUT(ps, Y, 0, i, 0) - ps->a[i], eV = IMPINN__OUT(ps, Y, 0, i, 1) - ps->b[i];
        sum += eU * eU + eV * eV;
        if (want_grad) {
            IMPINN__OUT(ps, Ybar, 0, i, 0) = (impinn_real)(w * 2.0 * eU / n);
            IMPINN__OUT(ps, Ybar, 0, i, 1) = (impinn_real)(w * 2.0 * eV / n);
        }
    }
    return sum / n;
}

IMPINN_DEF void impinn_pinn_evaluate(impinn_pinn *p, int want_grad, impinn_losses *out)
{
    const impinn_pinn_config *c = &p->cfg;
    impinn_losses L;
    double lambda = impinn__mass_weight_at(p, p->iteration), norm = 0.0;
    size_t i;
    memset(&L, 0, sizeof L);
    if (want_grad) memset(p->grad, 0, p->n_params * sizeof(impinn_real));
    L.mass_weight = lambda;
    if (c->w_pde > 0.0 || lambda > 0.0) {
        impinn__forward(p, &p->pde);
        impinn__loss_pde(p, want_grad, lambda, &L);
        if (want_grad) impinn__backward(p, &p->pde);
    }
    if (c->w_bc > 0.0 && p->bc.n > 0) {
        impinn__forward(p, &p->bc);
        L.bc = impinn__loss_bc(p, want_grad);
        if (want_grad) impinn__backward(p, &p->bc);
    }
    if (c->w_ic > 0.0 && p->ic.n > 0) {
        impinn__forward(p, &p->ic);
        L.ic = impinn__loss_ic(p, want_grad);
        if (want_grad) impinn__backward(p, &p->ic);
    }
    L.total = c->w_pde * L.pde_weighted + c->w_bc * L.bc + c->w_ic * L.ic + lambda * L.mass;
    if (want_grad) {
        for (i = 0; i < p->n_params; ++i) norm += (double)p->grad[i] * p->grad[i];
        L.grad_norm = sqrt(norm);
    }
    if (out) *out = L;
}

/* --- optimizer and trainer ---------------------------------------------------------------- */

static double impinn__lr_at(const impinn_pinn *p, int64_t it)
{
    const impinn_pinn_config *c = &p->cfg;
    double warm = c->warmup_iters > 0 && it < c->warmup_iters
                      ? (double)(it + 1) / (double)c->warmup_iters
                      : 1.0;
    return c->lr * warm * pow(c->decay_rate, (double)it / (double)c->decay_steps) * p->lr_scale;
}

/* Adam with bias correction: m = b1 m + (1 - b1) g, v = b2 v + (1 - b2) g^2,
   theta -= lr (m / (1 - b1^t)) / (sqrt(v / (1 - b2^t)) + eps), t = iteration + 1. */
static void impinn__adam(impinn_pinn *p, double lr, double gscale)
{
    const impinn_pinn_config *c = &p->cfg;
    const double t = (double)(p->iteration + 1);
    const double bc1 = 1.0 - pow(c->beta1, t), bc2 = 1.0 - pow(c->beta2, t);
    const double b1 = c->beta1, b2 = c->beta2, eps = c->adam_eps;
    size_t i;
    for (i = 0; i < p->n_params; ++i) {
        double g = p->grad[i] * gscale;
        double m = b1 * p->adam_m[i] + (1.0 - b1) * g;
        double v = b2 * p->adam_v[i] + (1.0 - b2) * g * g;
        p->adam_m[i] = (impinn_real)m;
        p->adam_v[i] = (impinn_real)v;
        p->params[i] -= (impinn_real)(lr * (m / bc1) / (sqrt(v / bc2) + eps));
    }
}

static void impinn__snapshot(impinn_pinn *p, int restore)
{
    size_t bytes = p->n_params * sizeof(impinn_real);
    if (restore) {
        memcpy(p->params, p->snap_params, bytes);
        memcpy(p->adam_m, p->snap_m, bytes);
        memcpy(p->adam_v, p->snap_v, bytes);
        p->iteration = p->snap_iteration;
    } else {
        memcpy(p->snap_params, p->params, bytes);
        memcpy(p->snap_m, p->adam_m, bytes);
        memcpy(p->snap_v, p->adam_v, bytes);
        p->snap_iteration = p->iteration;
    }
}

IMPINN_DEF impinn_result impinn_pinn_step(impinn_pinn *p, impinn_losses *out, impinn_error *err)
{
    impinn_losses L;
    double scale = 1.0;
    int64_t it = p->iteration;
    impinn_pinn_sample(p);
    impinn_pinn_evaluate(p, 1, &L);
    if (p->cfg.inject_nan_at >= 0 && it == p->cfg.inject_nan_at && !p->nan_injected) {
        p->nan_injected = 1;
        p->grad[0] = (impinn_real)NAN;
        L.grad_norm = NAN;
    }
    L.lr = impinn__lr_at(p, it);
    if (out) *out = L;
    if (!impinn__finite(L.total) || !impinn__finite(L.grad_norm)) {
        /* Never let NaN/Inf reach the weights: back to the state before the last update. */
        int64_t back = p->snap_iteration;
        impinn__snapshot(p, 1);
        p->lr_scale *= 0.5;
        if (++p->consecutive_rollbacks > p->cfg.max_rollbacks)
            return impinn__fail(err, IMPINN_ERR_DIVERGED,
                                "training diverged: %d consecutive non-finite iterations "
                                "(last at iteration %lld)",
                                p->consecutive_rollbacks, (long long)it);
        return impinn__fail(err, IMPINN_ERR_NUMERIC,
                            "iteration %lld: non-finite loss or gradient; rolled back to "
                            "iteration %lld, learning rate scaled to %g",
                            (long long)it, (long long)back, p->lr_scale);
    }
    p->consecutive_rollbacks = 0;
    impinn__snapshot(p, 0);
    if (p->cfg.clip_norm > 0.0 && L.grad_norm > p->cfg.clip_norm)
        scale = p->cfg.clip_norm / L.grad_norm;
    impinn__adam(p, L.lr, scale);
    p->iteration++;
    impinn__ok(err);
    return IMPINN_OK;
}

static void impinn__progress_line(const impinn_progress *pr, double rate)
{
    const impinn_losses *L = &pr->losses;
    double eta = rate > 0 ? (double)(pr->target - pr->iteration) / rate : 0.0;
    fprintf(stderr,
            "impinn: it %lld/%lld  loss %.3e  pde %.3e  bc %.3e  ic %.3e  mass %.3e (x%.3g)  "
            "lr %.2e  %.2f it/s  ETA %d:%02d\n",
            (long long)pr->iteration, (long long)pr->target, L->total, L->pde, L->bc, L->ic,
            L->mass, L->mass_weight, L->lr, rate, (int)(eta / 60), (int)eta % 60);
}

IMPINN_DEF impinn_result impinn_pinn_train(impinn_pinn *p, int64_t iterations,
                                           impinn_progress_fn callback, void *user,
                                           impinn_error *err)
{
    double t0 = impinn_seconds();
    int64_t start = p->iteration;
    if (iterations < 0)
        return impinn__fail(err, IMPINN_ERR_ARGUMENT, "impinn_pinn_train: iterations < 0");
    while (p->iteration < iterations) {
        impinn_progress pr;
        impinn_result r = impinn_pinn_step(p, &pr.losses, err);
        if (r == IMPINN_ERR_DIVERGED) return r;
        pr.iteration = p->iteration;
        pr.target = iterations;
        pr.seconds = impinn_seconds() - t0;
        pr.rolled_back = r != IMPINN_OK;
        if (p->cfg.log_every > 0) {
            if (pr.rolled_back) fprintf(stderr, "impinn: %s\n", err ? err->message : "rolled back");
            if (p->iteration % p->cfg.log_every == 0 || p->iteration == iterations) {
                double done = (double)(p->iteration - start);
                impinn__progress_line(&pr, pr.seconds > 0 ? done / pr.seconds : 0.0);
            }
        }
        if (callback && callback(&pr, user))
            return impinn__fail(err, IMPINN_ERR_INTERRUPTED,
                                "training stopped by the callback at iteration %lld",
                                (long long)p->iteration);
    }
    impinn__ok(err);
    return IMPINN_OK;
}

IMPINN_DEF impinn_result impinn_pinn_predict(impinn_pinn *p, size_t n, const double *uvt,
                                             int derivatives, impinn_sample *out,
                                             impinn_error *err)
{
    impinn__pointset *ps;
    const impinn_scene *s;
    size_t start, i;
    if (!p || (n && (!uvt || !out)))
        return impinn__fail(err, IMPINN_ERR_ARGUMENT, "impinn_pinn_predict: NULL argument");
    ps = &p->inf;
    s = &p->scene;
    for (i = 0; i < n; ++i) {
        const double *x = uvt + 3 * i;
        if (!impinn__finite(x[0]) || !impinn__finite(x[1]) || !impinn__finite(x[2]))
            return impinn__fail(err, IMPINN_ERR_ARGUMENT,
                                "impinn_pinn_predict: point %zu is not finite", i);
    }
    ps->nch = derivatives ? 5 : 1;
    for (start = 0; start < n; start += IMPINN__INFER_CHUNK) {
        int k, cnt = (int)(n - start < IMPINN__INFER_CHUNK ? n - start : IMPINN__INFER_CHUNK);
        ps->n = cnt;
        for (k = 0; k < cnt; ++k) {
            const double *x = uvt + 3 * (start + k);
            ps->u[k] = x[0];
            ps->v[k] = x[1];
            ps->tau[k] = x[2] / s->T;
        }
        if (derivatives) impinn__pointset_geometry(s, ps);
        else ps->curved = 0;
        impinn__forward(p, ps);
        for (k = 0; k < cnt; ++k) {
            impinn_sample *o = out + start + k;
            o->U = IMPINN__OUT(ps, Y, 0, k, 0);
            o->V = IMPINN__OUT(ps, Y, 0, k, 1);
            o->U_t = o->V_t = o->lap_U = o->lap_V = 0.0;
            if (derivatives) {
                o->U_t = IMPINN__OUT(ps, Y, 3, k, 0) / s->T;
                o->V_t = IMPINN__OUT(ps, Y, 3, k, 1) / s->T;
                o->lap_U = IMPINN__OUT(ps, Y, 4, k, 0) - (ps->cu[k] * IMPINN__OUT(ps, Y, 1, k, 0) +
                                                          ps->cv[k] * IMPINN__OUT(ps, Y, 2, k, 0));
                o->lap_V = IMPINN__OUT(ps, Y, 4, k, 1) - (ps->cu[k] * IMPINN__OUT(ps, Y, 1, k, 1) +
                                                          ps->cv[k] * IMPINN__OUT(ps, Y, 2, k, 1));
            }
        }
    }
    impinn__ok(err);
    return IMPINN_OK;
}

/* --- checkpoints -------------------------------------------------------------------------- */

/* Little-endian byte stream writer/reader over a buffer; the reader flags overruns. */
typedef struct impinn__bytes {
    unsigned char *p;
    size_t n, cap, pos;
    int bad;
} impinn__bytes;

static void impinn__put(impinn__bytes *b, uint64_t x, int nbytes)
{
    int i;
    if (b->n + (size_t)nbytes > b->cap) {
        b->bad = 1;
        return;
    }
    for (i = 0; i < nbytes; ++i) b->p[b->n++] = (unsigned char)(x >> (8 * i));
}

static void impinn__put_f64(impinn__bytes *b, double x)
{
    uint64_t u;
    memcpy(&u, &x, 8);
    impinn__put(b, u, 8);
}

static uint64_t impinn__get(impinn__bytes *b, int nbytes)
{
    uint64_t x = 0;
    int i;
    if (b->pos + (size_t)nbytes > b->n) {
        b->bad = 1;
        return 0;
    }
    for (i = 0; i < nbytes; ++i) x |= (uint64_t)b->p[b->pos++] << (8 * i);
    return x;
}

static double impinn__get_f64(impinn__bytes *b)
{
    uint64_t u = impinn__get(b, 8);
    double x;
    memcpy(&x, &u, 8);
    return x;
}

#define IMPINN__CKPT_MAGIC "IMPINNCK"
#define IMPINN__CKPT_VERSION 1u

/* The configuration fields, in file order: 12 int32, 13 float64, the seed. The initial
   condition callback is code, not data: a loaded model has the scene's (set it again with
   impinn_pinn_set_window). */
static void impinn__ckpt_config(impinn__bytes *b, impinn_pinn_config *c, int write)
{
    int *ints[] = {&c->fourier_m,    &c->depth,       &c->width,      &c->n_pde,
                   &c->n_bc,         &c->n_ic,        &c->mass_slices, NULL,
                   &c->warmup_iters, &c->decay_steps, &c->log_every,  &c->max_rollbacks};
    double *reals[] = {&c->fourier_sigma, &c->w_pde,    &c->w_bc,       &c->w_ic,
                       &c->lr,            &c->beta1,    &c->beta2,      &c->adam_eps,
                       &c->decay_rate,    &c->clip_norm, &c->t_start,   &c->t_end,
                       &c->causal_eps};
    size_t i;
    for (i = 0; i < 12; ++i) {
        if (write) impinn__put(b, (uint32_t)(ints[i] ? *ints[i] : (int)c->sampler), 4);
        else {
            int v = (int)(int32_t)(uint32_t)impinn__get(b, 4);
            if (ints[i]) *ints[i] = v;
            else c->sampler = v == 1 ? IMPINN_SAMPLER_STRATIFIED : IMPINN_SAMPLER_UNIFORM;
        }
    }
    for (i = 0; i < 13; ++i) {
        if (write) impinn__put_f64(b, *reals[i]);
        else *reals[i] = impinn__get_f64(b);
    }
    if (write) impinn__put(b, c->seed, 8);
    else c->seed = impinn__get(b, 8);
}

IMPINN_DEF impinn_result impinn_pinn_save(const impinn_pinn *p, const char *path,
                                          impinn_error *err)
{
    impinn__bytes b;
    impinn__outfile f;
    impinn_pinn_config cfg;
    impinn_result r;
    size_t text_len, i, m3;
    if (!p || !path) return impinn__fail(err, IMPINN_ERR_ARGUMENT, "impinn_pinn_save: NULL argument");
    text_len = impinn_scene_to_text(&p->scene, NULL, 0);
    m3 = (size_t)p->cfg.fourier_m * 3;
    memset(&b, 0, sizeof b);
    b.cap = 8 + 4 + 12 * 4 + 13 * 8 + 8 + 8 + 8 + 32 + 8 + 4 + text_len + 1 + 8 * m3 +
            24 * p->n_params + 4;
    b.p = IMPINN__CAST(unsigned char *, impinn__alloc(b.cap));
    if (!b.p) return impinn__fail(err, IMPINN_ERR_NOMEM, "%s: out of memory for checkpoint", path);
    memcpy(b.p, IMPINN__CKPT_MAGIC, 8);
    b.n = 8;
    impinn__put(&b, IMPINN__CKPT_VERSION, 4);
    cfg = p->cfg;
    impinn__ckpt_config(&b, &cfg, 1);
    impinn__put(&b, (uint64_t)p->iteration, 8);
    impinn__put_f64(&b, p->lr_scale);
    for (i = 0; i < 4; ++i) impinn__put(&b, p->rng.s[i], 8);
    impinn__put(&b, (uint64_t)p->n_params, 8);
    impinn__put(&b, (uint32_t)text_len, 4);
    impinn_scene_to_text(&p->scene, (char *)b.p + b.n, b.cap - b.n);
    b.n += text_len;
    for (i = 0; i < m3; ++i) impinn__put_f64(&b, p->B[i]);
    for (i = 0; i < p->n_params; ++i) impinn__put_f64(&b, p->params[i]);
    for (i = 0; i < p->n_params; ++i) impinn__put_f64(&b, p->adam_m[i]);
    for (i = 0; i < p->n_params; ++i) impinn__put_f64(&b, p->adam_v[i]);
    impinn__put(&b, impinn_crc32(b.p, b.n), 4);
    IMPINN_ASSERT(!b.bad);
    if ((r = impinn__outfile_open(&f, path, err)) != IMPINN_OK) {
        IMPINN_FREE(b.p);
        return r;
    }
    if (fwrite(b.p, 1, b.n, f.f) != b.n) {
        impinn__outfile_abort(&f);
        IMPINN_FREE(b.p);
        return impinn__fail(err, IMPINN_ERR_IO, "%s: write failed", path);
    }
    IMPINN_FREE(b.p);
    return impinn__outfile_commit(&f, err);
}

/* Read a whole file (at most `limit` bytes) into memory. */
static impinn_result impinn__read_file(const char *path, size_t limit, unsigned char **out,
                                       size_t *size, impinn_error *err)
{
    FILE *f;
    long len;
    unsigned char *buf;
    *out = NULL;
    if (!path) return impinn__fail(err, IMPINN_ERR_ARGUMENT, "file path is NULL");
    f = fopen(path, "rb");
    if (!f) return impinn__fail(err, IMPINN_ERR_IO, "%s: cannot open", path);
    if (fseek(f, 0, SEEK_END) != 0 || (len = ftell(f)) < 0 || fseek(f, 0, SEEK_SET) != 0) {
        fclose(f);
        return impinn__fail(err, IMPINN_ERR_IO, "%s: cannot determine the size", path);
    }
    if ((unsigned long)len > limit) {
        fclose(f);
        return impinn__fail(err, IMPINN_ERR_FORMAT, "%s: %ld bytes is larger than the %zu allowed",
                            path, len, limit);
    }
    buf = IMPINN__CAST(unsigned char *, impinn__alloc((size_t)len + 1));
    if (!buf) {
        fclose(f);
        return impinn__fail(err, IMPINN_ERR_NOMEM, "%s: out of memory", path);
    }
    if (fread(buf, 1, (size_t)len, f) != (size_t)len) {
        fclose(f);
        IMPINN_FREE(buf);
        return impinn__fail(err, IMPINN_ERR_IO, "%s: read failed", path);
    }
    fclose(f);
    buf[len] = 0;
    *out = buf;
    *size = (size_t)len;
    return IMPINN_OK;
}

IMPINN_DEF impinn_result impinn_pinn_load(impinn_pinn **out, const char *path, impinn_error *err)
{
    impinn__bytes b;
    impinn_pinn_config cfg;
    impinn_scene *scene = NULL;
    impinn_pinn *p = NULL;
    impinn_result r;
    uint32_t version, crc_file, text_len;
    uint64_t nparams, rng[4];
    int64_t iteration;
    double lr_scale;
    size_t i, m3;
    char *text = NULL;
    if (out) *out = NULL;
    if (!out) return impinn__fail(err, IMPINN_ERR_ARGUMENT, "impinn_pinn_load: out is NULL");
    memset(&b, 0, sizeof b);
    if ((r = impinn__read_file(path, (size_t)1 << 31, &b.p, &b.n, err)) != IMPINN_OK) return r;
    if (b.n < 8 + 4 + 4 || memcmp(b.p, IMPINN__CKPT_MAGIC, 8) != 0) {
        r = impinn__fail(err, IMPINN_ERR_FORMAT, "%s: not an impinn checkpoint (bad magic)", path);
        goto done;
    }
    crc_file = (uint32_t)b.p[b.n - 4] | (uint32_t)b.p[b.n - 3] << 8 |
               (uint32_t)b.p[b.n - 2] << 16 | (uint32_t)b.p[b.n - 1] << 24;
    if (impinn_crc32(b.p, b.n - 4) != crc_file) {
        r = impinn__fail(err, IMPINN_ERR_FORMAT, "%s: CRC mismatch (corrupt or truncated file)",
                         path);
        goto done;
    }
    b.n -= 4;
    b.pos = 8;
    version = (uint32_t)impinn__get(&b, 4);
    if (version != IMPINN__CKPT_VERSION) {
        r = impinn__fail(err, IMPINN_ERR_FORMAT, "%s: checkpoint version %u, this build reads %u",
                         path, version, IMPINN__CKPT_VERSION);
        goto done;
    }
    impinn_pinn_config_default(&cfg);
    impinn__ckpt_config(&b, &cfg, 0);
    iteration = (int64_t)impinn__get(&b, 8);
    lr_scale = impinn__get_f64(&b);
    for (i = 0; i < 4; ++i) rng[i] = impinn__get(&b, 8);
    nparams = impinn__get(&b, 8);
    text_len = (uint32_t)impinn__get(&b, 4);
    if (b.bad || text_len > b.n - b.pos) {
        r = impinn__fail(err, IMPINN_ERR_FORMAT, "%s: truncated header", path);
        goto done;
    }
    if ((r = impinn__check_config(&cfg, err)) != IMPINN_OK) {
        r = impinn__fail(err, IMPINN_ERR_FORMAT, "%s: bad configuration: %s", path,
                         err ? err->message : "");
        goto done;
    }
    if (nparams != impinn_pinn_param_count(&cfg) || iteration < 0 || !impinn__finite(lr_scale)) {
        r = impinn__fail(err, IMPINN_ERR_FORMAT, "%s: inconsistent sizes or state", path);
        goto done;
    }
    text = IMPINN__CAST(char *, impinn__alloc((size_t)text_len + 1));
    scene = IMPINN__CAST(impinn_scene *, impinn__alloc(sizeof *scene));
    if (!text || !scene) {
        r = impinn__fail(err, IMPINN_ERR_NOMEM, "%s: out of memory", path);
        goto done;
    }
    memcpy(text, b.p + b.pos, text_len);
    text[text_len] = 0;
    b.pos += text_len;
    impinn_scene_defaults(scene);
    if ((r = impinn_scene_parse(scene, text, path, err)) != IMPINN_OK) goto done;
    m3 = (size_t)cfg.fourier_m * 3;
    if (b.n - b.pos != 8 * (m3 + 3 * (size_t)nparams)) {
        r = impinn__fail(err, IMPINN_ERR_FORMAT, "%s: payload size does not match the header",
                         path);
        goto done;
    }
    if ((r = impinn_pinn_create(&p, scene, &cfg, err)) != IMPINN_OK) goto done;
    for (i = 0; i < m3; ++i) {
        p->B[i] = impinn__get_f64(&b);
        p->B2pi[i] = 2.0 * IMPINN__PI * p->B[i];
    }
    for (i = 0; i < p->n_params; ++i) p->params[i] = (impinn_real)impinn__get_f64(&b);
    for (i = 0; i < p->n_params; ++i) p->adam_m[i] = (impinn_real)impinn__get_f64(&b);
    for (i = 0; i < p->n_params; ++i) p->adam_v[i] = (impinn_real)impinn__get_f64(&b);
    p->iteration = iteration;
    p->lr_scale = lr_scale;
    for (i = 0; i < 4; ++i) p->rng.s[i] = rng[i];
    impinn__snapshot(p, 0);
    *out = p;
    p = NULL;
    impinn__ok(err);
    r = IMPINN_OK;
done:
    impinn_pinn_destroy(p);
    IMPINN_FREE(scene);
    IMPINN_FREE(text);
    IMPINN_FREE(b.p);
    return r;
}

IMPINN_DEF impinn_result impinn_pinn_restore(impinn_pinn *p, const char *path, impinn_error *err)
{
    impinn_pinn *q = NULL;
    impinn_result r;
    size_t bytes;
    if (!p) return impinn__fail(err, IMPINN_ERR_ARGUMENT, "impinn_pinn_restore: model is NULL");
    if ((r = impinn_pinn_load(&q, path, err)) != IMPINN_OK) return r;
    if (q->cfg.fourier_m != p->cfg.fourier_m || q->cfg.depth != p->cfg.depth ||
        q->cfg.width != p->cfg.width) {
        r = impinn__fail(err, IMPINN_ERR_MISMATCH,
                         "%s: architecture m %d, %d x %d does not match the model's m %d, %d x %d",
                         path, q->cfg.fourier_m, q->cfg.depth, q->cfg.width, p->cfg.fourier_m,
                         p->cfg.depth, p->cfg.width);
        impinn_pinn_destroy(q);
        return r;
    }
    bytes = p->n_params * sizeof(impinn_real);
    memcpy(p->B, q->B, (size_t)p->cfg.fourier_m * 3 * sizeof(double));
    memcpy(p->B2pi, q->B2pi, (size_t)p->cfg.fourier_m * 3 * sizeof(double));
    memcpy(p->params, q->params, bytes);
    memcpy(p->adam_m, q->adam_m, bytes);
    memcpy(p->adam_v, q->adam_v, bytes);
    p->iteration = q->iteration;
    p->lr_scale = q->lr_scale;
    p->rng = q->rng;
    p->consecutive_rollbacks = 0;
    impinn__snapshot(p, 0);
    impinn_pinn_destroy(q);
    impinn__ok(err);
    return IMPINN_OK;
}
