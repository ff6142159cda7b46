/* ------------------------------------------------------------------------------------------
   5. IM-PINN
   ------------------------------------------------------------------------------------------ */

/* Jet channels, in this order, as row blocks of every activation matrix: row c*n + i holds
   channel c of point i (n points in the chunk). PDE sets carry 5, boundary sets 3, initial
   sets 1. */
enum { IMPINN__CH_VAL = 0, IMPINN__CH_U = 1, IMPINN__CH_V = 2, IMPINN__CH_T = 3, IMPINN__CH_L = 4 };

/* Points pass the network in chunks of at most this many points (a PDE set with mass or
   causal slices in chunks of whole slices). The activations of a chunk live in one workspace
   (8 MB at the paper size, whatever the batch) that stays in cache from the forward pass to
   the backward pass; layer products are (channels x chunk points) x width GEMMs. Results
   depend on the chunk size only through the order of sums (fixed: runs are reproducible). */
#ifndef IMPINN_PINN_CHUNK
#define IMPINN_PINN_CHUNK 256
#endif

/* Chunks are split into this many groups of about equal work, each accumulating its own
   gradient (summed in group order at the end), so results never depend on which thread ran
   which group, nor on the thread count. With OpenMP, up to min(threads, groups) threads run
   groups at once (dynamic schedule: a thread slowed by other load takes fewer groups). */
#ifndef IMPINN_PINN_GROUPS
#define IMPINN_PINN_GROUPS 8
#endif

/* Elementwise loops run over blocks of exactly IMPINN__VB elements (then one shorter block):
   a loop with a constant trip count that is a multiple of the vector length is what gcc -O2
   (its "very cheap" cost model) vectorizes; restrict tells it the rows do not overlap. */
#define IMPINN__VB 16
#if defined(__cplusplus)
#define IMPINN__NOALIAS __restrict
#else
#define IMPINN__NOALIAS restrict
#endif
#if defined(__GNUC__) || defined(__clang__)
#define IMPINN__INLINE static inline __attribute__((always_inline))
#elif defined(_MSC_VER)
#define IMPINN__INLINE static __forceinline
#else
#define IMPINN__INLINE static inline
#endif

/* Optional threads (compile with -fopenmp): groups of chunks run in parallel (above); loops
   over independent points (geometry, and inside a chunk when it runs alone) are split
   statically; sums over points stay serial. */
#ifdef _OPENMP
#include <omp.h>
#define IMPINN__PRAGMA(x) _Pragma(#x)
#define IMPINN__OMP_FOR(cond)                                                                  \
    IMPINN__PRAGMA(omp parallel for schedule(static) if ((cond) && !omp_in_parallel()))
#else
#define IMPINN__OMP_FOR(cond)
#endif
/* Elements (points x channels x columns) below which a loop is not worth a parallel region. */
#define IMPINN__OMP_MIN 32768

/* One batch of points with its per-point geometry and its outputs. */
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
    impinn_real *Y, *Ybar;      /* softplus outputs (U, V) with their jets and their adjoints:
                                   row c n + i, 2 columns */
} impinn__pointset;

/* The activations of one chunk: rows = channels x points, at most 5 x p->chunk. */
typedef struct impinn__work {
    impinn_real *X;           /* Fourier features, rows x 2m */
    impinn_real **Z, **H;     /* per hidden layer: pre- and post-activation, rows x width */
    impinn_real *Zo, *Yo;     /* head: pre-activation and softplus output, rows x 2 */
    impinn_real *Zbar, *Hbar; /* backward scratch, rows x max(width, 2) */
    impinn_pinn_timings t;    /* time spent with this workspace (one thread at a time) */
} impinn__work;

/* One chunk of an evaluation: points [i0, i1) of a set (IMPINN__SET_*), holding the PDE time
   slices [s0, s1) when the PDE set is sliced. */
typedef struct impinn__task {
    int kind, i0, i1, s0, s1;
} impinn__task;
enum { IMPINN__SET_PDE = 0, IMPINN__SET_BC = 1, IMPINN__SET_IC = 2 };

struct impinn_pinn {
    impinn_scene scene;
    impinn_pinn_config cfg;
    size_t n_params;
    size_t *offset;     /* start of layer l's W in params; b follows W */
    double *B;          /* Fourier matrix m x 3 (as drawn, N(0, sigma^2)) */
    double *Bf;         /* derived, 6 rows of m: 2 pi B_j1, 2 pi B_j2, 2 pi B_j3 (bu, bv, bt),
                           bu^2, 2 bu bv, bv^2 (the metric form of feature j) */
    impinn_real *params, *grad, *adam_m, *adam_v;
    impinn_real *snap_params, *snap_m, *snap_v; /* last good state (divergence guard) */
    int64_t snap_iteration;
    int64_t iteration;
    double lr_scale; /* halved on every rollback */
    int consecutive_rollbacks;
    int nan_injected; /* the test hook fires once */
    impinn_rng rng;
    impinn__pointset pde, bc, ic, inf;
    int chunk;                /* points per chunk (capacity of a workspace) */
    int nwork;                /* workspaces: one per thread that may run chunks at once */
    impinn__work *work;
    impinn_real *ggrad;       /* IMPINN_PINN_GROUPS gradients, n_params each */
    impinn__task *tasks;      /* the chunks of one evaluation, and their loss sums */
    double *task_sum;
    int max_tasks;
    int *perm;                /* sampler scratch */
    impinn_pinn_timings timing;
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

static void impinn__pointset_free(impinn__pointset *ps)
{
    double **d[] = {&ps->u, &ps->v, &ps->tau, &ps->gi11, &ps->gi12, &ps->gi22, &ps->cu,
                    &ps->cv, &ps->sqrt_g, &ps->F, &ps->a, &ps->b, &ps->res, &ps->w};
    size_t i;
    for (i = 0; i < sizeof d / sizeof d[0]; ++i) {
        IMPINN_FREE(*d[i]);
        *d[i] = NULL;
    }
    IMPINN_FREE(ps->Y);
    IMPINN_FREE(ps->Ybar);
    memset(ps, 0, sizeof *ps);
}

static int impinn__pointset_alloc(impinn__pointset *ps, int cap, int nch)
{
    size_t rows = (size_t)cap * (size_t)nch;
    int ok = 1;
    double **d[] = {&ps->u, &ps->v, &ps->tau, &ps->gi11, &ps->gi12, &ps->gi22, &ps->cu,
                    &ps->cv, &ps->sqrt_g, &ps->F, &ps->a, &ps->b, &ps->res, &ps->w};
    size_t i;
    memset(ps, 0, sizeof *ps);
    ps->cap = cap;
    ps->nch = nch;
    for (i = 0; i < sizeof d / sizeof d[0]; ++i)
        ok &= (*d[i] = IMPINN__CAST(double *, impinn__calloc((size_t)cap, sizeof(double)))) != 0;
    ok &= (ps->Y = IMPINN__CAST(impinn_real *, impinn__calloc(rows * 2, sizeof(impinn_real)))) != 0;
    ok &= (ps->Ybar = IMPINN__CAST(impinn_real *, impinn__calloc(rows * 2, sizeof(impinn_real)))) != 0;
    return ok;
}

static void impinn__work_free(impinn__work *w, int depth)
{
    int l;
    if (w->Z)
        for (l = 0; l < depth; ++l) IMPINN_FREE(w->Z[l]);
    if (w->H)
        for (l = 0; l < depth; ++l) IMPINN_FREE(w->H[l]);
    IMPINN_FREE(w->Z);
    IMPINN_FREE(w->H);
    IMPINN_FREE(w->X);
    IMPINN_FREE(w->Zo);
    IMPINN_FREE(w->Yo);
    IMPINN_FREE(w->Zbar);
    IMPINN_FREE(w->Hbar);
    memset(w, 0, sizeof *w);
}

/* Workspace for chunks of `rows` rows (5 channels x chunk points). */
static int impinn__work_alloc(impinn__work *w, size_t rows, const impinn_pinn_config *c)
{
    size_t wd = (size_t)c->width, m2 = 2 * (size_t)c->fourier_m, cols = wd > 2 ? wd : 2;
    int l, ok = 1;
    memset(w, 0, sizeof *w);
    w->Z = IMPINN__CAST(impinn_real **, impinn__calloc((size_t)c->depth, sizeof(void *)));
    w->H = IMPINN__CAST(impinn_real **, impinn__calloc((size_t)c->depth, sizeof(void *)));
    if (!w->Z || !w->H) return 0;
    for (l = 0; l < c->depth; ++l) {
        ok &= (w->Z[l] = IMPINN__CAST(impinn_real *, impinn__calloc(rows * wd, sizeof(impinn_real)))) != 0;
        ok &= (w->H[l] = IMPINN__CAST(impinn_real *, impinn__calloc(rows * wd, sizeof(impinn_real)))) != 0;
    }
    ok &= (w->X = IMPINN__CAST(impinn_real *, impinn__calloc(rows * m2, sizeof(impinn_real)))) != 0;
    ok &= (w->Zo = IMPINN__CAST(impinn_real *, impinn__calloc(rows * 2, sizeof(impinn_real)))) != 0;
    ok &= (w->Yo = IMPINN__CAST(impinn_real *, impinn__calloc(rows * 2, sizeof(impinn_real)))) != 0;
    ok &= (w->Zbar = IMPINN__CAST(impinn_real *, impinn__calloc(rows * cols, sizeof(impinn_real)))) != 0;
    ok &= (w->Hbar = IMPINN__CAST(impinn_real *, impinn__calloc(rows * cols, sizeof(impinn_real)))) != 0;
    return ok;
}

IMPINN_DEF void impinn_pinn_destroy(impinn_pinn *p)
{
    if (!p) return;
    impinn__pointset_free(&p->pde);
    impinn__pointset_free(&p->bc);
    impinn__pointset_free(&p->ic);
    impinn__pointset_free(&p->inf);
    if (p->work) {
        int k;
        for (k = 0; k < p->nwork; ++k) impinn__work_free(&p->work[k], p->cfg.depth);
    }
    IMPINN_FREE(p->work);
    IMPINN_FREE(p->ggrad);
    IMPINN_FREE(p->tasks);
    IMPINN_FREE(p->task_sum);
    IMPINN_FREE(p->offset);
    IMPINN_FREE(p->B);
    IMPINN_FREE(p->Bf);
    IMPINN_FREE(p->params);
    IMPINN_FREE(p->grad);
    IMPINN_FREE(p->adam_m);
    IMPINN_FREE(p->adam_v);
    IMPINN_FREE(p->snap_params);
    IMPINN_FREE(p->snap_m);
    IMPINN_FREE(p->snap_v);
    IMPINN_FREE(p->perm);
    IMPINN_FREE(p);
}

/* The feature rows derived from B (after drawing or loading it). */
static void impinn__fourier_derive(impinn_pinn *p)
{
    const int m = p->cfg.fourier_m;
    double *bu = p->Bf, *bv = bu + m, *bt = bv + m, *quu = bt + m, *quv = quu + m;
    double *qvv = quv + m;
    int j;
    for (j = 0; j < m; ++j) {
        bu[j] = 2.0 * IMPINN__PI * p->B[3 * j];
        bv[j] = 2.0 * IMPINN__PI * p->B[3 * j + 1];
        bt[j] = 2.0 * IMPINN__PI * p->B[3 * j + 2];
        quu[j] = bu[j] * bu[j];
        quv[j] = 2.0 * bu[j] * bv[j];
        qvv[j] = bv[j] * bv[j];
    }
}

IMPINN_DEF impinn_result impinn_pinn_create(impinn_pinn **out, const impinn_scene *scene,
                                            const impinn_pinn_config *config, impinn_error *err)
{
    impinn_pinn *p;
    impinn_result r;
    const impinn_pinn_config *c = config;
    size_t P, i, off;
    int l, ok = 1, maxn, chunk, slice, k;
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
    p->Bf = IMPINN__CAST(double *, impinn__calloc((size_t)c->fourier_m * 6, sizeof(double)));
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
    /* Chunk capacity: IMPINN_PINN_CHUNK points (fewer when every set is smaller), and at
       least the largest PDE time slice, ceil(n_pde / S), since slices are never split. */
    chunk = IMPINN_PINN_CHUNK > 0 ? IMPINN_PINN_CHUNK : 1;
    if (chunk > maxn) chunk = maxn;
    slice = (c->n_pde + c->mass_slices - 1) / c->mass_slices;
    if (slice > chunk) chunk = slice;
    p->chunk = chunk;
#ifdef _OPENMP
    p->nwork = omp_get_max_threads();
#else
    p->nwork = 1;
#endif
    if (p->nwork > IMPINN_PINN_GROUPS) p->nwork = IMPINN_PINN_GROUPS;
    if (p->nwork < 1) p->nwork = 1;
    /* chunks: at most S sliced PDE chunks or ceil(n / chunk) per set */
    p->max_tasks = c->mass_slices + (c->n_pde + chunk - 1) / chunk + (c->n_bc + chunk - 1) / chunk +
                   (c->n_ic + chunk - 1) / chunk + 3;
    p->work = IMPINN__CAST(impinn__work *, impinn__calloc((size_t)p->nwork, sizeof(impinn__work)));
    p->ggrad = IMPINN__CAST(impinn_real *, impinn__calloc(P * IMPINN_PINN_GROUPS, sizeof(impinn_real)));
    p->tasks = IMPINN__CAST(impinn__task *,
                            impinn__calloc((size_t)p->max_tasks, sizeof(impinn__task)));
    p->task_sum = IMPINN__CAST(double *, impinn__calloc((size_t)p->max_tasks, sizeof(double)));
    ok = p->offset && p->B && p->Bf && p->params && p->grad && p->adam_m && p->adam_v &&
         p->snap_params && p->snap_m && p->snap_v && p->perm && p->work && p->ggrad &&
         p->tasks && p->task_sum;
    ok = ok && impinn__pointset_alloc(&p->pde, c->n_pde, 5);
    ok = ok && impinn__pointset_alloc(&p->bc, c->n_bc > 0 ? c->n_bc : 1, 3);
    ok = ok && impinn__pointset_alloc(&p->ic, c->n_ic > 0 ? c->n_ic : 1, 1);
    ok = ok && impinn__pointset_alloc(&p->inf, chunk, 5);
    for (k = 0; k < p->nwork && ok; ++k)
        ok = impinn__work_alloc(&p->work[k], (size_t)chunk * 5, c);
    if (!ok) {
        impinn_pinn_destroy(p);
        return impinn__fail(err, IMPINN_ERR_NOMEM,
                            "impinn_pinn_create: out of memory for %zu parameters and %d points",
                            P, maxn);
    }
    /* Layer offsets; B and Xavier-uniform weights from the seed, biases zero. */
    impinn_rng_seed(&p->rng, c->seed);
    for (i = 0; i < (size_t)c->fourier_m * 3; ++i)
        p->B[i] = c->fourier_sigma * impinn_rng_normal(&p->rng);
    impinn__fourier_derive(p);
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

IMPINN_DEF void impinn_pinn_get_timings(const impinn_pinn *p, impinn_pinn_timings *out)
{
    if (p && out) *out = p->timing;
}
IMPINN_DEF void impinn_pinn_reset_timings(impinn_pinn *p)
{
    if (p) memset(&p->timing, 0, sizeof p->timing);
}

/* --- vectorizable sin and cos ------------------------------------------------------------- */

/* sin x and cos x in double for |x| <= 1e6, to about 1 ulp of 1 (error <= 2.3e-16, tested):
   k = nearest integer to x / (pi/2) by the 1.5 * 2^52 rounding trick (its low bits are k mod 4),
   r = x - k pi/2 in two parts (Cody-Waite; pio2_1 has 33 bits, so k pio2_1 is exact for
   |k| < 2^20), then the fdlibm minimax polynomials on |r| <= pi/4,
     sin r = r + r^3 (S1 + z S2 + ... + z^5 S6),  cos r = 1 - z/2 + z^2 (C1 + ... + z^5 C6),
   z = r^2, and the quadrant k mod 4 swaps and negates them with bit masks (no branches, so
   the compiler vectorizes it). Larger or non-finite |x| go to libm (impinn__sincos_block). */
IMPINN__INLINE void impinn__sincos1(double x, double *s, double *c)
{
    const double M = 6755399441055744.0; /* 1.5 * 2^52 */
    double t = x * 6.36619772367581382433e-01 + M, k = t - M, z, sp, cp;
    double r = (x - k * 1.57079632673412561417e+00) - k * 6.07710050650619224932e-11;
    uint64_t tb, sb, cb, odd, sv, cv;
    z = r * r;
    sp = r + r * z * (-1.66666666666666324348e-01 +
                      z * (8.33333333332248946124e-03 +
                           z * (-1.98412698298579493134e-04 +
                                z * (2.75573137070700676789e-06 +
                                     z * (-2.50507602534068634195e-08 +
                                          z * 1.58969099521155010221e-10)))));
    cp = 1.0 - 0.5 * z +
         z * z * (4.16666666666666019037e-02 +
                  z * (-1.38888888888741095749e-03 +
                       z * (2.48015872894767294178e-05 +
                            z * (-2.75573143513906633035e-07 +
                                 z * (2.08757232129817482790e-09 +
                                      z * -1.13596475577881948265e-11)))));
    memcpy(&tb, &t, 8);
    memcpy(&sb, &sp, 8);
    memcpy(&cb, &cp, 8);
    odd = (uint64_t)0 - (tb & 1); /* k odd: sin x = +-cos r, cos x = -+sin r */
    sv = ((cb & odd) | (sb & ~odd)) ^ ((tb & 2) << 62);       /* k = 2, 3: sin x < 0 */
    cv = ((sb & odd) | (cb & ~odd)) ^ (((tb + 1) & 2) << 62); /* k = 1, 2: cos x < 0 */
    memcpy(s, &sv, 8);
    memcpy(c, &cv, 8);
}

/* s[j], c[j] = sin, cos of x[j] for j < len (len <= IMPINN__VB; a constant at hot call sites). */
IMPINN__INLINE void impinn__sincos_block(int len, const double *IMPINN__NOALIAS x,
                                         double *IMPINN__NOALIAS s, double *IMPINN__NOALIAS c)
{
    int j, bad = 0;
    for (j = 0; j < len; ++j) impinn__sincos1(x[j], &s[j], &c[j]);
    for (j = 0; j < len; ++j) bad |= !(fabs(x[j]) <= 1e6);
    if (bad)
        for (j = 0; j < len; ++j)
            if (!(fabs(x[j]) <= 1e6)) {
                s[j] = sin(x[j]);
                c[j] = cos(x[j]);
            }
}

/* The public-facing check of the kernel above (tests): sin and cos of x. */
IMPINN__PRIVATE void impinn__sincos(double x, double *s, double *c)
{
    impinn__sincos_block(1, &x, s, c);
}

/* --- geometry and sampling ---------------------------------------------------------------- */

/* impinn_geometry (section 4) for len <= VB points at once: the heights of impinn_height by
   the same formulas in the same order of sums, with impinn__sincos_block for the modes (the
   cost: every GRF mode at every point), then impinn_geometry_from_height point by point. */
IMPINN__INLINE void impinn__geometry_block(int len, const impinn_scene *s,
                                           const double *IMPINN__NOALIAS u,
                                           const double *IMPINN__NOALIAS v,
                                           impinn__pointset *ps, int i0)
{
    const double tp = 2.0 * IMPINN__PI, pi = IMPINN__PI;
    double h0[IMPINN__VB], h1[IMPINN__VB], h2[IMPINN__VB], h3[IMPINN__VB], h4[IMPINN__VB];
    double h5[IMPINN__VB], x1[IMPINN__VB], x2[IMPINN__VB], s1[IMPINN__VB], c1[IMPINN__VB];
    double s2[IMPINN__VB], c2[IMPINN__VB];
    int j, k;
    for (j = 0; j < len; ++j) h0[j] = h1[j] = h2[j] = h3[j] = h4[j] = h5[j] = 0.0;
    if (s->effects & IMPINN_EFFECT_WRINKLES) {
        for (k = 0; k < s->n_wrinkles; ++k) {
            const impinn_wrinkle *w = &s->wrinkle[k];
            const double a = tp * w->freq_u, b = tp * w->freq_v, A = w->amplitude;
            for (j = 0; j < len; ++j) {
                x1[j] = a * u[j] + w->phase;
                x2[j] = b * v[j];
            }
            impinn__sincos_block(len, x1, s1, c1); /* su, cu */
            impinn__sincos_block(len, x2, s2, c2); /* sv, cv */
            for (j = 0; j < len; ++j) {
                h0[j] += A * s1[j] * c2[j];
                h1[j] += A * a * c1[j] * c2[j];
                h2[j] -= A * b * s1[j] * s2[j];
                h3[j] -= A * a * a * s1[j] * c2[j];
                h4[j] -= A * a * b * c1[j] * s2[j];
                h5[j] -= A * b * b * s1[j] * c2[j];
            }
        }
    }
    if (s->effects & IMPINN_EFFECT_GRF) {
        const double cg = s->grf_sigma * sqrt(2.0 / s->grf_modes);
        for (k = 0; k < s->grf_modes; ++k) {
            const double ku = tp * s->grf_kx[k], kv = tp * s->grf_ky[k], th = s->grf_theta[k];
            for (j = 0; j < len; ++j) x1[j] = ku * u[j] + kv * v[j] + th;
            impinn__sincos_block(len, x1, s1, c1);
            for (j = 0; j < len; ++j) {
                const double cs = cg * c1[j], sn = cg * s1[j];
                h0[j] += cs;
                h1[j] -= ku * sn;
                h2[j] -= kv * sn;
                h3[j] -= ku * ku * cs;
                h4[j] -= ku * kv * cs;
                h5[j] -= kv * kv * cs;
            }
        }
    }
    if (s->effects & IMPINN_EFFECT_SAG) {
        const double d = -s->sag;
        for (j = 0; j < len; ++j) {
            x1[j] = pi * u[j];
            x2[j] = pi * v[j];
        }
        impinn__sincos_block(len, x1, s1, c1);
        impinn__sincos_block(len, x2, s2, c2);
        for (j = 0; j < len; ++j) {
            h0[j] += d * s1[j] * s2[j];
            h1[j] += d * pi * c1[j] * s2[j];
            h2[j] += d * pi * s1[j] * c2[j];
            h3[j] -= d * pi * pi * s1[j] * s2[j];
            h4[j] += d * pi * pi * c1[j] * c2[j];
            h5[j] -= d * pi * pi * s1[j] * s2[j];
        }
    }
    for (j = 0; j < len; ++j) { /* the metric from the heights: section 4's own formulas */
        double h[6];
        impinn_geom g;
        h[0] = h0[j];
        h[1] = h1[j];
        h[2] = h2[j];
        h[3] = h3[j];
        h[4] = h4[j];
        h[5] = h5[j];
        impinn_geometry_from_height(h, &g);
        ps->gi11[i0 + j] = g.gi11;
        ps->gi12[i0 + j] = g.gi12;
        ps->gi22[i0 + j] = g.gi22;
        ps->cu[i0 + j] = g.lb_c * g.zu;
        ps->cv[i0 + j] = g.lb_c * g.zv;
        ps->sqrt_g[i0 + j] = g.sqrt_g;
    }
}

/* F = F0 (1 + eps cos(2 pi p u) sin(2 pi q v)) (impinn_feed_rate) for len <= VB points. */
IMPINN__INLINE void impinn__feed_block(int len, const impinn_scene *s,
                                       const double *IMPINN__NOALIAS u,
                                       const double *IMPINN__NOALIAS v,
                                       double *IMPINN__NOALIAS F)
{
    double x1[IMPINN__VB], x2[IMPINN__VB], s1[IMPINN__VB], c1[IMPINN__VB], s2[IMPINN__VB];
    double c2[IMPINN__VB];
    const double a = 2.0 * IMPINN__PI * s->potential_p, b = 2.0 * IMPINN__PI * s->potential_q;
    int j;
    for (j = 0; j < len; ++j) {
        x1[j] = a * u[j];
        x2[j] = b * v[j];
    }
    impinn__sincos_block(len, x1, s1, c1);
    impinn__sincos_block(len, x2, s2, c2);
    for (j = 0; j < len; ++j) F[j] = s->F0 * (1.0 + s->potential_eps * (c1[j] * s2[j]));
}

/* Per-point metric data and feed rate for points [0, n) of a set whose u, v are filled. The
   scene's counters advance as if impinn_geometry and impinn_feed_rate ran per point. */
static void impinn__pointset_geometry(impinn_pinn *p, impinn__pointset *ps)
{
    const impinn_scene *s = &p->scene;
    const int n = ps->n, nb = (n + IMPINN__VB - 1) / IMPINN__VB;
    const int pot = (s->effects & IMPINN_EFFECT_POTENTIAL) != 0;
    double t0 = impinn_seconds();
    int blk;
    ps->curved = (s->effects & IMPINN_EFFECT_CURVED) != 0;
    IMPINN__OMP_FOR(ps->curved && n >= 256)
    for (blk = 0; blk < nb; ++blk) {
        const int i = blk * IMPINN__VB, len = n - i < IMPINN__VB ? n - i : IMPINN__VB;
        int j;
        if (ps->curved) {
            if (len == IMPINN__VB)
                impinn__geometry_block(IMPINN__VB, s, ps->u + i, ps->v + i, ps, i);
            else
                impinn__geometry_block(len, s, ps->u + i, ps->v + i, ps, i);
        } else {
            for (j = i; j < i + len; ++j) {
                ps->gi11[j] = ps->gi22[j] = ps->sqrt_g[j] = 1.0;
                ps->gi12[j] = ps->cu[j] = ps->cv[j] = 0.0;
            }
        }
        if (!pot) {
            for (j = i; j < i + len; ++j) ps->F[j] = s->F0;
        } else if (len == IMPINN__VB) {
            impinn__feed_block(IMPINN__VB, s, ps->u + i, ps->v + i, ps->F + i);
        } else {
            impinn__feed_block(len, s, ps->u + i, ps->v + i, ps->F + i);
        }
    }
    if (s->counters) {
        impinn_counters *cn = s->counters;
        if (ps->curved) {
            cn->geometry += (uint64_t)n;
            if (s->effects & IMPINN_EFFECT_WRINKLES) cn->wrinkles += (uint64_t)n * s->n_wrinkles;
            if (s->effects & IMPINN_EFFECT_GRF) cn->grf += (uint64_t)n * s->grf_modes;
            if (s->effects & IMPINN_EFFECT_SAG) cn->sag += (uint64_t)n;
        }
        if (pot) cn->potential += (uint64_t)n;
    }
    p->timing.geometry += impinn_seconds() - t0;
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
    double lo, hi, t0 = impinn_seconds(), geo0 = p->timing.geometry;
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
    impinn__pointset_geometry(p, ps);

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
        impinn__pointset_geometry(p, ps);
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
        for (i = 0; i < ps->n; ++i) ps->tau[i] = lo;
        if (p->cfg.ic_fn) { /* the user's callback: called from this thread only */
            for (i = 0; i < ps->n; ++i)
                p->cfg.ic_fn(p->cfg.ic_user, ps->u[i], ps->v[i], &ps->a[i], &ps->b[i]);
        } else { /* pure function of the point: points in parallel */
            const impinn_scene *sc = &p->scene;
            IMPINN__OMP_FOR(ps->n >= 256)
            for (i = 0; i < ps->n; ++i)
                impinn_initial_condition(sc, ps->u[i], ps->v[i], &ps->a[i], &ps->b[i]);
        }
    }
    p->timing.sampling += impinn_seconds() - t0 - (p->timing.geometry - geo0);
}


/* --- forward ------------------------------------------------------------------------------ */

/* Points [i0, i0 + n) of a set, as one chunk: row c n + k of a chunk matrix holds channel c
   of point i0 + k. */
typedef struct impinn__chunk {
    const impinn__pointset *ps;
    int i0, n, nch;
} impinn__chunk;

/* The inverse metric of chunk point k (g12 as stored, not doubled). */
static void impinn__chunk_metric(const impinn__chunk *ch, int k, impinn_real *g11,
                                 impinn_real *g12, impinn_real *g22)
{
    const impinn__pointset *ps = ch->ps;
    *g11 = (impinn_real)(ps->curved ? ps->gi11[ch->i0 + k] : 1.0);
    *g12 = (impinn_real)(ps->curved ? ps->gi12[ch->i0 + k] : 0.0);
    *g22 = (impinn_real)(ps->curved ? ps->gi22[ch->i0 + k] : 1.0);
}

/* Fourier features of one point, frequencies [j0, j0 + len). Feature j has phase
   a = b . x with b = 2 pi B_j, linear in x = (u, v, tau), so
     d_c cos a = -sin a b_c,  d_c sin a = cos a b_c,
     L cos a = -cos a Q(b),   L sin a = -sin a Q(b),  Q(b) = g^11 b_u^2 + 2 g^12 b_u b_v + g^22 b_v^2.
   x points at the point's value row (cos part; sin part at + m); channel rows follow at
   multiples of cs. Every store loop reads only local arrays (nothing can alias). */
IMPINN__INLINE void impinn__feature_block(int len, const double *Bf, int m, int j0, double u,
                                          double v, double tau, double g11, double g12,
                                          double g22, int nch, impinn_real *x, size_t cs)
{
    const double *bu = Bf + j0, *bv = bu + m, *bt = bv + m, *quu = bt + m, *quv = quu + m;
    const double *qvv = quv + m;
    double ph[IMPINN__VB], sn[IMPINN__VB], cn[IMPINN__VB], f[IMPINN__VB];
    impinn_real *row;
    int j, c;
    for (j = 0; j < len; ++j) ph[j] = bu[j] * u + bv[j] * v + bt[j] * tau;
    impinn__sincos_block(len, ph, sn, cn);
    row = x + j0;
    for (j = 0; j < len; ++j) row[j] = (impinn_real)cn[j];
    row += m;
    for (j = 0; j < len; ++j) row[j] = (impinn_real)sn[j];
    for (c = 1; c < nch; ++c) {
        /* f = b_u, b_v, b_tau for c = 1, 2, 3: (-sin a f, cos a f); c = 4: Q, (-cos a Q, -sin a Q) */
        const double *src = c == 1 ? bu : c == 2 ? bv : bt;
        if (c < 4)
            for (j = 0; j < len; ++j) f[j] = src[j];
        else
            for (j = 0; j < len; ++j) f[j] = g11 * quu[j] + g12 * quv[j] + g22 * qvv[j];
        row = x + (size_t)c * cs + j0;
        if (c < 4) {
            for (j = 0; j < len; ++j) row[j] = (impinn_real)(-sn[j] * f[j]);
            row += m;
            for (j = 0; j < len; ++j) row[j] = (impinn_real)(cn[j] * f[j]);
        } else {
            for (j = 0; j < len; ++j) row[j] = (impinn_real)(-cn[j] * f[j]);
            row += m;
            for (j = 0; j < len; ++j) row[j] = (impinn_real)(-sn[j] * f[j]);
        }
    }
}

static void impinn__features(const impinn_pinn *p, impinn__work *wk, const impinn__chunk *ch)
{
    const int m = p->cfg.fourier_m, n = ch->n, nch = ch->nch;
    const size_t cols = 2 * (size_t)m, cs = (size_t)n * cols;
    const impinn__pointset *ps = ch->ps;
    double t0 = impinn_seconds();
    int k;
    IMPINN__OMP_FOR(cs * (size_t)nch >= IMPINN__OMP_MIN)
    for (k = 0; k < n; ++k) {
        const int i = ch->i0 + k;
        const double g11 = ps->curved ? ps->gi11[i] : 1.0, g12 = ps->curved ? ps->gi12[i] : 0.0;
        const double g22 = ps->curved ? ps->gi22[i] : 1.0;
        impinn_real *x = wk->X + (size_t)k * cols;
        int j0;
        for (j0 = 0; j0 + IMPINN__VB <= m; j0 += IMPINN__VB)
            impinn__feature_block(IMPINN__VB, p->Bf, m, j0, ps->u[i], ps->v[i], ps->tau[i], g11,
                                  g12, g22, nch, x, cs);
        if (j0 < m)
            impinn__feature_block(m - j0, p->Bf, m, j0, ps->u[i], ps->v[i], ps->tau[i], g11, g12,
                                  g22, nch, x, cs);
    }
    wk->t.features += impinn_seconds() - t0;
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
   Absolute error <= 1.2e-7 on all of R (tested). 2|x| is clamped to 40 (tanh(20) = 1 in float;
   keeps 2^n finite) on the bits: for y >= 0 (NaN included) the bit order is the number order,
   and an integer min has none of the branches or NaN rules that stop vectorization. The
   double build keeps libm's tanh. */
IMPINN__INLINE float impinn__tanh_fast(float x)
{
    float y = fabsf(x) * 2.0f, e, r, poly;
    int32_t n;
    uint32_t bits;
    memcpy(&bits, &y, sizeof bits);
    bits = bits < 0x42200000u ? bits : 0x42200000u; /* 40.0f */
    memcpy(&y, &bits, sizeof y);
    n = (int32_t)(y * 1.44269504f + 0.5f);
    r = y - (float)n * 0.693145751953125f - (float)n * 1.428606765330187e-6f;
    poly = 1.0f + r * (1.0f + r * (0.5f + r * (1.6666667e-1f + r * (4.1666668e-2f +
                                                                   r * (8.3333338e-3f +
                                                                        r * 1.3888889e-3f)))));
    bits = (uint32_t)(n + 127) << 23;
    memcpy(&e, &bits, sizeof e);
    e *= poly;
    y = 1.0f - 2.0f / (e + 1.0f);
    return x != x ? x : copysignf(y, x); /* NaN must propagate (a select: still vectorizes) */
}
#ifdef IMPINN_DOUBLE
#define IMPINN__TANH(x) tanh(x)
#else
#define IMPINN__TANH(x) impinn__tanh_fast(x)
#endif

/* tanh jets of one point, columns [0, len) (rows already offset):
     y = tanh(a + bias),  t = 1 - y^2,  y_c = t a_c (c = u, v, tau),
     L y = t L a + phi'' Q(a) = t (L a - 2 y Q(a)),  Q(a) = g^11 a_u^2 + 2 g^12 a_u a_v + g^22 a_v^2
   (g2 = 2 g^12). nch = 1, 3 or 5 at each call site. */
IMPINN__INLINE void impinn__tanh_fwd_block(
    int len, int nch, const impinn_real *IMPINN__NOALIAS bias,
    const impinn_real *IMPINN__NOALIAS z0, const impinn_real *IMPINN__NOALIAS zu,
    const impinn_real *IMPINN__NOALIAS zv, const impinn_real *IMPINN__NOALIAS zt,
    const impinn_real *IMPINN__NOALIAS zl, impinn_real *IMPINN__NOALIAS h0,
    impinn_real *IMPINN__NOALIAS hu, impinn_real *IMPINN__NOALIAS hv,
    impinn_real *IMPINN__NOALIAS ht, impinn_real *IMPINN__NOALIAS hl, impinn_real g11,
    impinn_real g2, impinn_real g22)
{
    int j;
    if (nch == 5) {
        for (j = 0; j < len; ++j) {
            impinn_real y = IMPINN__TANH(z0[j] + bias[j]), t = 1 - y * y, au = zu[j], av = zv[j];
            impinn_real q = g11 * au * au + g2 * au * av + g22 * av * av;
            h0[j] = y;
            hu[j] = t * au;
            hv[j] = t * av;
            ht[j] = t * zt[j];
            hl[j] = t * (zl[j] - 2 * y * q);
        }
    } else if (nch == 3) {
        for (j = 0; j < len; ++j) {
            impinn_real y = IMPINN__TANH(z0[j] + bias[j]), t = 1 - y * y;
            h0[j] = y;
            hu[j] = t * zu[j];
            hv[j] = t * zv[j];
        }
    } else {
        for (j = 0; j < len; ++j) h0[j] = IMPINN__TANH(z0[j] + bias[j]);
    }
}

/* Channel c of chunk point k in a (channels * n) x width chunk matrix. */
#define IMPINN__ROW(M, c, k) ((M) + ((size_t)(c) * n + (size_t)(k)) * (size_t)width)

static void impinn__tanh_forward(impinn__work *wk, const impinn__chunk *ch, int width,
                                 const impinn_real *bias, const impinn_real *Z, impinn_real *H)
{
    const int n = ch->n, nch = ch->nch;
    double t0 = impinn_seconds();
    int k;
    IMPINN__OMP_FOR((size_t)n * nch * width >= IMPINN__OMP_MIN)
    for (k = 0; k < n; ++k) {
        const int c3 = nch >= 3, c5 = nch == 5;
        const impinn_real *z0 = IMPINN__ROW(Z, 0, k), *zu = c3 ? IMPINN__ROW(Z, 1, k) : z0;
        const impinn_real *zv = c3 ? IMPINN__ROW(Z, 2, k) : z0, *zt = c5 ? IMPINN__ROW(Z, 3, k) : z0;
        const impinn_real *zl = c5 ? IMPINN__ROW(Z, 4, k) : z0;
        impinn_real *h0 = IMPINN__ROW(H, 0, k), *hu = c3 ? IMPINN__ROW(H, 1, k) : NULL;
        impinn_real *hv = c3 ? IMPINN__ROW(H, 2, k) : NULL, *ht = c5 ? IMPINN__ROW(H, 3, k) : NULL;
        impinn_real *hl = c5 ? IMPINN__ROW(H, 4, k) : NULL;
        impinn_real g11, g12, g22;
        int j = 0;
        impinn__chunk_metric(ch, k, &g11, &g12, &g22);
        g12 *= 2;
#define IMPINN__FWD(len, nc)                                                                   \
    impinn__tanh_fwd_block(len, nc, bias + j, z0 + j, zu + j, zv + j, zt + j, zl + j, h0 + j,   \
                           c3 ? hu + j : NULL, c3 ? hv + j : NULL, c5 ? ht + j : NULL,          \
                           c5 ? hl + j : NULL, g11, g12, g22)
        if (nch == 5) {
            for (; j + IMPINN__VB <= width; j += IMPINN__VB) IMPINN__FWD(IMPINN__VB, 5);
            if (j < width) IMPINN__FWD(width - j, 5);
        } else if (nch == 3) {
            for (; j + IMPINN__VB <= width; j += IMPINN__VB) IMPINN__FWD(IMPINN__VB, 3);
            if (j < width) IMPINN__FWD(width - j, 3);
        } else {
            for (; j + IMPINN__VB <= width; j += IMPINN__VB) IMPINN__FWD(IMPINN__VB, 1);
            if (j < width) IMPINN__FWD(width - j, 1);
        }
#undef IMPINN__FWD
    }
    wk->t.jets += impinn_seconds() - t0;
}

/* Reverse of impinn__tanh_fwd_block: given the adjoints b of (y, y_c, L y), the adjoints o of
   (a, a_c, L a), every derivative from the stored y (no tanh is recomputed), d1..d3 as in
   impinn__activation:
     o_c = b_c d1 + b_L d2 dQ/da_c  (dQ/da_u = 2 (g^11 a_u + g^12 a_v), likewise v),
     o_tau = b_tau d1,  o_L = b_L d1,
     o = b d1 + d2 (b_u a_u + b_v a_v + b_tau a_tau) + b_L (d2 L a + d3 Q). */
IMPINN__INLINE void impinn__tanh_bwd_block(
    int len, int nch, const impinn_real *IMPINN__NOALIAS y0,
    const impinn_real *IMPINN__NOALIAS zu, const impinn_real *IMPINN__NOALIAS zv,
    const impinn_real *IMPINN__NOALIAS zt, const impinn_real *IMPINN__NOALIAS zl,
    const impinn_real *IMPINN__NOALIAS b0, const impinn_real *IMPINN__NOALIAS bu,
    const impinn_real *IMPINN__NOALIAS bv, const impinn_real *IMPINN__NOALIAS bt,
    const impinn_real *IMPINN__NOALIAS bl, impinn_real *IMPINN__NOALIAS o0,
    impinn_real *IMPINN__NOALIAS ou, impinn_real *IMPINN__NOALIAS ov,
    impinn_real *IMPINN__NOALIAS ot, impinn_real *IMPINN__NOALIAS ol, impinn_real g11,
    impinn_real g12, impinn_real g22)
{
    int j;
    if (nch == 5) {
        for (j = 0; j < len; ++j) {
            impinn_real y = y0[j], t = 1 - y * y, d1 = t, d2 = -2 * y * t;
            impinn_real d3 = -2 * t * (t - 2 * y * y), au = zu[j], av = zv[j], hu = bu[j];
            impinn_real hv = bv[j], hl = bl[j], ht = bt[j];
            impinn_real zb = b0[j] * d1 + d2 * (hu * au + hv * av);
            impinn_real q = g11 * au * au + 2 * g12 * au * av + g22 * av * av;
            ou[j] = hu * d1 + hl * d2 * 2 * (g11 * au + g12 * av);
            ov[j] = hv * d1 + hl * d2 * 2 * (g12 * au + g22 * av);
            zb += d2 * ht * zt[j] + hl * (d2 * zl[j] + d3 * q);
            ot[j] = ht * d1;
            ol[j] = hl * d1;
            o0[j] = zb;
        }
    } else if (nch == 3) {
        for (j = 0; j < len; ++j) {
            impinn_real y = y0[j], t = 1 - y * y, d2 = -2 * y * t, hu = bu[j], hv = bv[j];
            o0[j] = b0[j] * t + d2 * (hu * zu[j] + hv * zv[j]);
            ou[j] = hu * t;
            ov[j] = hv * t;
        }
    } else {
        for (j = 0; j < len; ++j) o0[j] = b0[j] * (1 - y0[j] * y0[j]);
    }
}

static void impinn__tanh_backward(impinn__work *wk, const impinn__chunk *ch, int width,
                                  const impinn_real *Z, const impinn_real *H,
                                  const impinn_real *Hb, impinn_real *Zb)
{
    const int n = ch->n, nch = ch->nch;
    double t0 = impinn_seconds();
    int k;
    IMPINN__OMP_FOR((size_t)n * nch * width >= IMPINN__OMP_MIN)
    for (k = 0; k < n; ++k) {
        const int c3 = nch >= 3, c5 = nch == 5;
        const impinn_real *y0 = IMPINN__ROW(H, 0, k), *b0 = IMPINN__ROW(Hb, 0, k);
        const impinn_real *zu = c3 ? IMPINN__ROW(Z, 1, k) : y0, *zv = c3 ? IMPINN__ROW(Z, 2, k) : y0;
        const impinn_real *zt = c5 ? IMPINN__ROW(Z, 3, k) : y0, *zl = c5 ? IMPINN__ROW(Z, 4, k) : y0;
        const impinn_real *bu = c3 ? IMPINN__ROW(Hb, 1, k) : b0, *bv = c3 ? IMPINN__ROW(Hb, 2, k) : b0;
        const impinn_real *bt = c5 ? IMPINN__ROW(Hb, 3, k) : b0, *bl = c5 ? IMPINN__ROW(Hb, 4, k) : b0;
        impinn_real *o0 = IMPINN__ROW(Zb, 0, k), *ou = c3 ? IMPINN__ROW(Zb, 1, k) : NULL;
        impinn_real *ov = c3 ? IMPINN__ROW(Zb, 2, k) : NULL, *ot = c5 ? IMPINN__ROW(Zb, 3, k) : NULL;
        impinn_real *ol = c5 ? IMPINN__ROW(Zb, 4, k) : NULL;
        impinn_real g11, g12, g22;
        int j = 0;
        impinn__chunk_metric(ch, k, &g11, &g12, &g22);
#define IMPINN__BWD(len, nc)                                                                   \
    impinn__tanh_bwd_block(len, nc, y0 + j, zu + j, zv + j, zt + j, zl + j, b0 + j, bu + j,     \
                           bv + j, bt + j, bl + j, o0 + j, c3 ? ou + j : NULL,                  \
                           c3 ? ov + j : NULL, c5 ? ot + j : NULL, c5 ? ol + j : NULL, g11,     \
                           g12, g22)
        if (nch == 5) {
            for (; j + IMPINN__VB <= width; j += IMPINN__VB) IMPINN__BWD(IMPINN__VB, 5);
            if (j < width) IMPINN__BWD(width - j, 5);
        } else if (nch == 3) {
            for (; j + IMPINN__VB <= width; j += IMPINN__VB) IMPINN__BWD(IMPINN__VB, 3);
            if (j < width) IMPINN__BWD(width - j, 3);
        } else {
            for (; j + IMPINN__VB <= width; j += IMPINN__VB) IMPINN__BWD(IMPINN__VB, 1);
            if (j < width) IMPINN__BWD(width - j, 1);
        }
#undef IMPINN__BWD
    }
    wk->t.jets += impinn_seconds() - t0;
}

IMPINN__INLINE void impinn__add_block(int len, const impinn_real *IMPINN__NOALIAS src,
                                      impinn_real *IMPINN__NOALIAS dst)
{
    int j;
    for (j = 0; j < len; ++j) dst[j] += src[j];
}

/* db += sum over the chunk's points of the value rows of Zb (in point order). */
static void impinn__bias_grad(impinn__work *wk, int n, int width, const impinn_real *Zb,
                              impinn_real *db)
{
    double t0 = impinn_seconds();
    int k, j;
    for (k = 0; k < n; ++k) {
        const impinn_real *row = Zb + (size_t)k * width;
        for (j = 0; j + IMPINN__VB <= width; j += IMPINN__VB)
            impinn__add_block(IMPINN__VB, row + j, db + j);
        if (j < width) impinn__add_block(width - j, row + j, db + j);
    }
    wk->t.jets += impinn_seconds() - t0;
}

/* Softplus head (2 columns) in double through impinn__activation:
     y = phi(a), y_c = phi' a_c, L y = phi' L a + phi'' Q(a). */
static void impinn__softplus_forward(const impinn__chunk *ch, const impinn_real *Z,
                                     impinn_real *H)
{
    const int n = ch->n, nch = ch->nch, width = 2;
    int k, s;
    for (k = 0; k < n; ++k) {
        impinn_real g11, g12, g22;
        impinn__chunk_metric(ch, k, &g11, &g12, &g22);
        for (s = 0; s < 2; ++s) {
            double d[4];
            impinn__activation(1, IMPINN__ROW(Z, 0, k)[s], d);
            IMPINN__ROW(H, 0, k)[s] = (impinn_real)d[0];
            if (nch >= 3) {
                double au = IMPINN__ROW(Z, 1, k)[s], av = IMPINN__ROW(Z, 2, k)[s];
                IMPINN__ROW(H, 1, k)[s] = (impinn_real)(d[1] * au);
                IMPINN__ROW(H, 2, k)[s] = (impinn_real)(d[1] * av);
                if (nch == 5) {
                    double q = g11 * au * au + 2.0 * g12 * au * av + g22 * av * av;
                    IMPINN__ROW(H, 3, k)[s] = (impinn_real)(d[1] * IMPINN__ROW(Z, 3, k)[s]);
                    IMPINN__ROW(H, 4, k)[s] =
                        (impinn_real)(d[1] * IMPINN__ROW(Z, 4, k)[s] + d[2] * q);
                }
            }
        }
    }
}

/* Reverse of impinn__softplus_forward (the formulas of impinn__tanh_bwd_block with the softplus
   derivatives). */
static void impinn__softplus_backward(const impinn__chunk *ch, const impinn_real *Z,
                                      const impinn_real *Hb, impinn_real *Zb)
{
    const int n = ch->n, nch = ch->nch, width = 2;
    int k, s;
    for (k = 0; k < n; ++k) {
        impinn_real g11r, g12r, g22r;
        double g11, g12, g22;
        impinn__chunk_metric(ch, k, &g11r, &g12r, &g22r);
        g11 = g11r;
        g12 = g12r;
        g22 = g22r;
        for (s = 0; s < 2; ++s) {
            double d[4], zb;
            impinn__activation(1, IMPINN__ROW(Z, 0, k)[s], d);
            zb = IMPINN__ROW(Hb, 0, k)[s] * d[1];
            if (nch >= 3) {
                double au = IMPINN__ROW(Z, 1, k)[s], av = IMPINN__ROW(Z, 2, k)[s];
                double hu = IMPINN__ROW(Hb, 1, k)[s], hv = IMPINN__ROW(Hb, 2, k)[s];
                zb += d[2] * (hu * au + hv * av);
                if (nch == 5) {
                    double hl = IMPINN__ROW(Hb, 4, k)[s], ht = IMPINN__ROW(Hb, 3, k)[s];
                    double q = g11 * au * au + 2 * g12 * au * av + g22 * av * av;
                    IMPINN__ROW(Zb, 1, k)[s] =
                        (impinn_real)(hu * d[1] + hl * d[2] * 2 * (g11 * au + g12 * av));
                    IMPINN__ROW(Zb, 2, k)[s] =
                        (impinn_real)(hv * d[1] + hl * d[2] * 2 * (g12 * au + g22 * av));
                    zb += d[2] * ht * IMPINN__ROW(Z, 3, k)[s] +
                          hl * (d[2] * IMPINN__ROW(Z, 4, k)[s] + d[3] * q);
                    IMPINN__ROW(Zb, 3, k)[s] = (impinn_real)(ht * d[1]);
                    IMPINN__ROW(Zb, 4, k)[s] = (impinn_real)(hl * d[1]);
                } else {
                    IMPINN__ROW(Zb, 1, k)[s] = (impinn_real)(hu * d[1]);
                    IMPINN__ROW(Zb, 2, k)[s] = (impinn_real)(hv * d[1]);
                }
            }
            IMPINN__ROW(Zb, 0, k)[s] = (impinn_real)zb;
        }
    }
}
#undef IMPINN__ROW

/* IMPINN_GEMM with alpha = 1, timed. */
static void impinn__gemm(impinn__work *wk, int ta, int tb, int M, int N, int K,
                         const impinn_real *A, int lda, const impinn_real *B, int ldb,
                         impinn_real beta, impinn_real *C, int ldc)
{
    double t0 = impinn_seconds();
    IMPINN_GEMM(ta, tb, M, N, K, (impinn_real)1, A, lda, B, ldb, beta, C, ldc);
    wk->t.gemm += impinn_seconds() - t0;
}

/* Output channel c of point i, species s (0 = U, 1 = V), in a set's Y or Ybar. */
#define IMPINN__OUT(ps, arr, c, i, s) ((ps)->arr[((size_t)(c) * (ps)->n + (i)) * 2 + (s)])

/* Network forward over all channels of a chunk: one GEMM per layer over nch * n rows; the
   outputs go to the set's Y. Activations stay in wk for impinn__backward. */
static void impinn__forward(const impinn_pinn *p, impinn__work *wk, const impinn__chunk *ch)
{
    const impinn_pinn_config *c = &p->cfg;
    const int rows = ch->nch * ch->n, w = c->width;
    const impinn_real *in_act = wk->X, *W, *b;
    const impinn__pointset *ps = ch->ps;
    int l, in = 2 * c->fourier_m, k, ci;
    double t0;
    impinn__features(p, wk, ch);
    for (l = 0; l < c->depth; ++l) {
        W = p->params + p->offset[l];
        b = W + (size_t)w * in;
        impinn__gemm(wk, 0, 1, rows, w, in, in_act, in, W, in, (impinn_real)0, wk->Z[l], w);
        impinn__tanh_forward(wk, ch, w, b, wk->Z[l], wk->H[l]);
        in_act = wk->H[l];
        in = w;
    }
    W = p->params + p->offset[c->depth];
    b = W + (size_t)2 * in;
    impinn__gemm(wk, 0, 1, rows, 2, in, in_act, in, W, in, (impinn_real)0, wk->Zo, 2);
    t0 = impinn_seconds();
    for (k = 0; k < ch->n; ++k) { /* the bias moves only the value channel */
        wk->Zo[2 * k] += b[0];
        wk->Zo[2 * k + 1] += b[1];
    }
    impinn__softplus_forward(ch, wk->Zo, wk->Yo);
    for (ci = 0; ci < ch->nch; ++ci)
        memcpy(&IMPINN__OUT(ps, Y, ci, ch->i0, 0), wk->Yo + (size_t)ci * ch->n * 2,
               (size_t)ch->n * 2 * sizeof(impinn_real));
    wk->t.jets += impinn_seconds() - t0;
}

/* Reverse pass of the chunk from the set's Ybar, accumulating into grad (dW over all
   channels in one GEMM per layer). Needs the activations of impinn__forward on this chunk. */
static void impinn__backward(const impinn_pinn *p, impinn__work *wk, const impinn__chunk *ch,
                             impinn_real *grad)
{
    const impinn_pinn_config *c = &p->cfg;
    const int rows = ch->nch * ch->n, w = c->width, d = c->depth;
    const impinn__pointset *ps = ch->ps;
    impinn_real *dW, *db;
    int l, k, ci;
    double t0 = impinn_seconds();
    for (ci = 0; ci < ch->nch; ++ci) /* Yo (free now) holds the chunk's output adjoints */
        memcpy(wk->Yo + (size_t)ci * ch->n * 2, &IMPINN__OUT(ps, Ybar, ci, ch->i0, 0),
               (size_t)ch->n * 2 * sizeof(impinn_real));
    impinn__softplus_backward(ch, wk->Zo, wk->Yo, wk->Zbar);
    dW = grad + p->offset[d];
    db = dW + (size_t)2 * w;
    for (k = 0; k < ch->n; ++k) {
        db[0] += wk->Zbar[2 * k];
        db[1] += wk->Zbar[2 * k + 1];
    }
    wk->t.jets += impinn_seconds() - t0;
    impinn__gemm(wk, 1, 0, 2, w, rows, wk->Zbar, 2, wk->H[d - 1], w, (impinn_real)1, dW, w);
    impinn__gemm(wk, 0, 0, rows, w, 2, wk->Zbar, 2, p->params + p->offset[d], w, (impinn_real)0,
                 wk->Hbar, w);
    for (l = d - 1; l >= 0; --l) {
        const int in = l == 0 ? 2 * c->fourier_m : w;
        const impinn_real *prev = l == 0 ? wk->X : wk->H[l - 1];
        impinn__tanh_backward(wk, ch, w, wk->Z[l], wk->H[l], wk->Hbar, wk->Zbar);
        dW = grad + p->offset[l];
        db = dW + (size_t)w * in;
        impinn__gemm(wk, 1, 0, w, in, rows, wk->Zbar, w, prev, in, (impinn_real)1, dW, in);
        impinn__bias_grad(wk, ch->n, w, wk->Zbar, db);
        if (l == 0) break; /* the Fourier features have no parameters */
        impinn__gemm(wk, 0, 0, rows, in, w, wk->Zbar, w, p->params + p->offset[l], in,
                     (impinn_real)0, wk->Hbar, in);
    }
}

/* --- losses ------------------------------------------------------------------------------- */

static double impinn__mass_weight_at(const impinn_pinn *p, int64_t it)
{
    const impinn_scene *s = &p->scene;
    if (!impinn__mass_on(p)) return 0.0;
    if (s->mass_warmup <= 0 || it >= s->mass_warmup) return s->mass_weight;
    return s->mass_weight * (double)it / (double)s->mass_warmup;
}

/* End of time slice `slice` of the PDE set (slices [0, S) partition the points in order). */
static int impinn__slice_end(const impinn_pinn *p, int slice)
{
    const int S = impinn__sliced(p) ? p->cfg.mass_slices : 1;
    return (int)(((int64_t)slice + 1) * p->pde.n / S);
}

/* Running causal sums over the slices of one evaluation (in slice order). */
typedef struct impinn__causal_sums {
    double weighted, before, min_w;
} impinn__causal_sums;

/* PDE, mass and causal terms of PDE points [i0, i1), which hold the whole slices [s0, s1)
   when the set is sliced; with want_grad, the output adjoints in Ybar.
     r_U = U_t - Du Delta_M U + U V^2 - F (1 - U),  r_V = V_t - Dv Delta_M V - U V^2 + (F + k) V
   Per slice s (points [lo, hi)):
     mass   m_s = (1/n_s) sum_i sqrt(g_i) r_U,i,   L_mass = (1/S) sum_s m_s^2
     causal w_s = exp(-eps sum_{k<s} L_k),  L_k = mean of r_U^2 + r_V^2 over slice k,
            weighted pde = (1/S) sum_s w_s L_s  (w_s held constant: no gradient through it)
   m_s is kept in ps->a[s] and w_s in ps->w[s]. With causality the chunks come in slice order,
   so w_s is known when its chunk is reached. Returns the chunk's sum of r_U^2 + r_V^2. */
static double impinn__loss_pde(impinn_pinn *p, int i0, int i1, int s0, int s1, int want_grad,
                               double lambda_mass, impinn__causal_sums *acc)
{
    impinn__pointset *ps = &p->pde;
    const impinn_scene *s = &p->scene;
    const int n = ps->n, S = impinn__sliced(p) ? p->cfg.mass_slices : 1;
    const int mass_on = impinn__mass_on(p), sliced = impinn__sliced(p);
    const double invT = 1.0 / s->T, wp = p->cfg.w_pde, eps = p->cfg.causal_eps;
    double sum = 0.0;
    int i, slice, lo, hi;
    for (i = i0; i < i1; ++i) {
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
    if (!sliced) {
        s0 = 0;
        s1 = 0; /* one slice of the whole set: no slice-wise term, nothing to do per slice */
    }
    for (slice = s0, lo = i0; slice < s1; ++slice, lo = hi) {
        double ma = 0.0, sq = 0.0;
        hi = impinn__slice_end(p, slice);
        for (i = lo; i < hi; ++i) {
            ma += ps->sqrt_g[i] * ps->res[i];
            sq += ps->res[i] * ps->res[i] + ps->b[i] * ps->b[i];
        }
        sq = hi > lo ? sq / (hi - lo) : 0.0;
        ps->a[slice] = hi > lo ? ma / (hi - lo) : 0.0;
        ps->w[slice] = eps > 0.0 ? exp(-eps * acc->before) : 1.0;
        if (ps->w[slice] < acc->min_w) acc->min_w = ps->w[slice];
        acc->weighted += ps->w[slice] * sq;
        acc->before += sq;
    }
    if (!want_grad) return sum;
    for (slice = s0, lo = i0; lo < i1; ++slice, lo = hi) {
        hi = sliced ? impinn__slice_end(p, slice) : i1;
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
    return sum;
}

/* Neumann loss of points [i0, i1): conormal fluxes f = a psi_u + b psi_v with (a, b) the
   metric row; returns the chunk's sum of f_U^2 + f_V^2. */
static double impinn__loss_bc(impinn_pinn *p, int i0, int i1, int want_grad)
{
    impinn__pointset *ps = &p->bc;
    const int n = ps->n;
    const double w = p->cfg.w_bc;
    double sum = 0.0;
    int i, sp;
    for (i = i0; i < i1; ++i) {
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
    return sum;
}

/* Initial loss of points [i0, i1): returns the chunk's sum of e_U^2 + e_V^2. */
static double impinn__loss_ic(impinn_pinn *p, int i0, int i1, int want_grad)
{
    impinn__pointset *ps = &p->ic;
    const int n = ps->n;
    const double w = p->cfg.w_ic;
    double sum = 0.0;
    int i;
    for (i = i0; i < i1; ++i) {
        double eU = IMPINN__OUT(ps, Y, 0, i, 0) - ps->a[i], eV = IMPINN__OUT(ps, Y, 0, i, 1) - ps->b[i];
        sum += eU * eU + eV * eV;
        if (want_grad) {
            IMPINN__OUT(ps, Ybar, 0, i, 0) = (impinn_real)(w * 2.0 * eU / n);
            IMPINN__OUT(ps, Ybar, 0, i, 1) = (impinn_real)(w * 2.0 * eV / n);
        }
    }
    return sum;
}

static impinn__pointset *impinn__set(impinn_pinn *p, int kind)
{
    return kind == IMPINN__SET_PDE ? &p->pde : kind == IMPINN__SET_BC ? &p->bc : &p->ic;
}

/* Appends the chunks of one set to t (sliced PDE: whole slices, as many as fit in a chunk,
   at least one); returns their count. */
static int impinn__plan(impinn_pinn *p, int kind, impinn__task *t)
{
    const impinn__pointset *ps = impinn__set(p, kind);
    const int sliced = kind == IMPINN__SET_PDE && impinn__sliced(p);
    const int S = sliced ? p->cfg.mass_slices : 1;
    int n = 0, i0, i1, s0 = 0, s1 = 0;
    for (i0 = 0; i0 < ps->n; i0 = i1, s0 = s1, ++n) {
        if (sliced) {
            s1 = s0 + 1;
            while (s1 < S && impinn__slice_end(p, s1) - i0 <= p->chunk) ++s1;
            i1 = impinn__slice_end(p, s1 - 1);
        } else {
            i1 = ps->n - i0 < p->chunk ? ps->n : i0 + p->chunk;
        }
        t[n].kind = kind;
        t[n].i0 = i0;
        t[n].i1 = i1;
        t[n].s0 = s0;
        t[n].s1 = s1;
    }
    return n;
}

/* One chunk: forward, its loss terms, and (want_grad) backward into grad while its
   activations are still in cache. Returns the chunk's loss sum. */
static double impinn__run_task(impinn_pinn *p, impinn__work *wk, const impinn__task *t,
                               int want_grad, double lambda, impinn__causal_sums *acc,
                               impinn_real *grad)
{
    impinn__chunk ch;
    double sum, t0;
    ch.ps = impinn__set(p, t->kind);
    ch.i0 = t->i0;
    ch.n = t->i1 - t->i0;
    ch.nch = ch.ps->nch;
    impinn__forward(p, wk, &ch);
    t0 = impinn_seconds();
    if (t->kind == IMPINN__SET_PDE)
        sum = impinn__loss_pde(p, t->i0, t->i1, t->s0, t->s1, want_grad, lambda, acc);
    else if (t->kind == IMPINN__SET_BC)
        sum = impinn__loss_bc(p, t->i0, t->i1, want_grad);
    else
        sum = impinn__loss_ic(p, t->i0, t->i1, want_grad);
    wk->t.loss += impinn_seconds() - t0;
    if (want_grad) impinn__backward(p, wk, &ch, grad);
    return sum;
}

static double impinn__task_rows(impinn_pinn *p, const impinn__task *t)
{
    return (double)(t->i1 - t->i0) * impinn__set(p, t->kind)->nch;
}

IMPINN__INLINE void impinn__sum_block(int len, const impinn_real *IMPINN__NOALIAS src,
                                      impinn_real *IMPINN__NOALIAS dst)
{
    int j;
    for (j = 0; j < len; ++j) dst[j] += src[j];
}

/* The workspaces' times into the model's (summed over threads). */
static void impinn__merge_timings(impinn_pinn *p)
{
    int k;
    for (k = 0; k < p->nwork; ++k) {
        impinn_pinn_timings *a = &p->timing, *b = &p->work[k].t;
        a->features += b->features;
        a->gemm += b->gemm;
        a->jets += b->jets;
        a->loss += b->loss;
        memset(b, 0, sizeof *b);
    }
}

IMPINN_DEF void impinn_pinn_evaluate(impinn_pinn *p, int want_grad, impinn_losses *out)
{
    enum { G = IMPINN_PINN_GROUPS };
    const impinn_pinn_config *c = &p->cfg;
    const size_t P = p->n_params;
    const int S = impinn__sliced(p) ? c->mass_slices : 1;
    impinn_losses L;
    impinn__causal_sums acc;
    double lambda = impinn__mass_weight_at(p, p->iteration), norm = 0.0, rows = 0, cum = 0, t0;
    double sums[3] = {0, 0, 0};
    int nt = 0, npde = 0, first = 0, gb[G + 1], k, g, nth = 1;
    size_t i;
    memset(&L, 0, sizeof L);
    memset(&acc, 0, sizeof acc);
    acc.min_w = 1.0;
    if (want_grad) memset(p->grad, 0, P * sizeof(impinn_real));
    L.mass_weight = lambda;
    if (c->w_pde > 0.0 || lambda > 0.0) nt = npde = impinn__plan(p, IMPINN__SET_PDE, p->tasks);
    if (c->w_bc > 0.0 && p->bc.n > 0) nt += impinn__plan(p, IMPINN__SET_BC, p->tasks + nt);
    if (c->w_ic > 0.0 && p->ic.n > 0) nt += impinn__plan(p, IMPINN__SET_IC, p->tasks + nt);
    IMPINN_ASSERT(nt <= p->max_tasks);
    /* Causal weights need the slices before: those chunks run in order, alone (threads only
       inside each chunk), straight into p->grad. */
    if (c->causal_eps > 0.0) {
        for (k = 0; k < npde; ++k)
            p->task_sum[k] = impinn__run_task(p, &p->work[0], &p->tasks[k], want_grad, lambda,
                                              &acc, p->grad);
        first = npde;
    }
    /* The others in G groups of consecutive chunks of about equal rows (channels x points):
       group g holds the chunks whose middle row lies in [g, g + 1) * rows / G. */
    for (k = first; k < nt; ++k) rows += impinn__task_rows(p, &p->tasks[k]);
    for (g = 0, k = first; g < G; ++g) {
        gb[g] = k;
        while (k < nt && cum + 0.5 * impinn__task_rows(p, &p->tasks[k]) < rows * (g + 1) / G)
            cum += impinn__task_rows(p, &p->tasks[k++]);
    }
    gb[G] = nt;
#ifdef _OPENMP
    nth = omp_get_max_threads() < p->nwork ? omp_get_max_threads() : p->nwork;
#pragma omp parallel for schedule(dynamic, 1) num_threads(nth) if (nth > 1)
#endif
    for (g = 0; g < G; ++g) {
        impinn__causal_sums none;
#ifdef _OPENMP
        impinn__work *wk = &p->work[omp_get_thread_num()];
#else
        impinn__work *wk = &p->work[0];
#endif
        impinn_real *gg = p->ggrad + (size_t)g * P;
        int q;
        memset(&none, 0, sizeof none);
        none.min_w = 1.0;
        if (want_grad && gb[g] < gb[g + 1]) memset(gg, 0, P * sizeof(impinn_real));
        for (q = gb[g]; q < gb[g + 1]; ++q)
            p->task_sum[q] = impinn__run_task(p, wk, &p->tasks[q], want_grad, lambda, &none, gg);
    }
    (void)nth;
    t0 = impinn_seconds();
    if (want_grad) /* group gradients in group order */
        for (g = 0; g < G; ++g) {
            const impinn_real *gg = p->ggrad + (size_t)g * P;
            if (gb[g] == gb[g + 1]) continue;
            for (i = 0; i + IMPINN__VB <= P; i += IMPINN__VB)
                impinn__sum_block(IMPINN__VB, gg + i, p->grad + i);
            if (i < P) impinn__sum_block((int)(P - i), gg + i, p->grad + i);
        }
    for (k = 0; k < nt; ++k) sums[p->tasks[k].kind] += p->task_sum[k]; /* in chunk order */
    if (npde > 0) {
        L.pde = sums[IMPINN__SET_PDE] / p->pde.n;
        if (impinn__mass_on(p)) {
            double msum = 0.0;
            for (k = 0; k < S; ++k) msum += p->pde.a[k] * p->pde.a[k];
            L.mass = msum / S;
        }
        L.pde_weighted = c->causal_eps > 0.0 ? acc.weighted / S : L.pde;
    }
    L.causal_min = acc.min_w;
    if (p->bc.n > 0) L.bc = sums[IMPINN__SET_BC] / p->bc.n;
    if (p->ic.n > 0) L.ic = sums[IMPINN__SET_IC] / p->ic.n;
    L.total = c->w_pde * L.pde_weighted + c->w_bc * L.bc + c->w_ic * L.ic + lambda * L.mass;
    if (want_grad) {
        for (i = 0; i < P; ++i) norm += (double)p->grad[i] * p->grad[i];
        L.grad_norm = sqrt(norm);
    }
    p->timing.optimizer += impinn_seconds() - t0;
    impinn__merge_timings(p);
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
        double g = p->grad[i] * gscale, r = p->adam_v[i];
        double m = b1 * p->adam_m[i] + (1.0 - b1) * g;
        double v = b2 * r * r + (1.0 - b2) * g * g;
        p->adam_m[i] = (impinn_real)m;
        p->adam_v[i] = (impinn_real)sqrt(v); /* sqrt(v): v overflows float once |g| > 5.8e20 */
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
    double scale = 1.0, t0 = impinn_seconds(), t1;
    int64_t it = p->iteration;
    impinn_pinn_sample(p);
    impinn_pinn_evaluate(p, 1, &L);
    t1 = impinn_seconds();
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
        p->timing.optimizer += impinn_seconds() - t1;
        p->timing.total += impinn_seconds() - t0;
        p->timing.steps++;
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
    p->timing.optimizer += impinn_seconds() - t1;
    p->timing.total += impinn_seconds() - t0;
    p->timing.steps++;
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
    impinn__chunk ch;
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
    ch.ps = ps;
    ch.i0 = 0;
    ch.nch = ps->nch;
    for (start = 0; start < n; start += (size_t)ps->cap) {
        int k, cnt = (int)(n - start < (size_t)ps->cap ? n - start : (size_t)ps->cap);
        ps->n = cnt;
        for (k = 0; k < cnt; ++k) {
            const double *x = uvt + 3 * (start + k);
            ps->u[k] = x[0];
            ps->v[k] = x[1];
            ps->tau[k] = x[2] / s->T;
        }
        if (derivatives) impinn__pointset_geometry(p, ps);
        else ps->curved = 0;
        ch.n = cnt;
        impinn__forward(p, &p->work[0], &ch);
        impinn__merge_timings(p);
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
    impinn_error cerr;
    int finite = 1;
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
    if (impinn__check_config(&cfg, &cerr) != IMPINN_OK) { /* own record: no overlap */
        r = impinn__fail(err, IMPINN_ERR_FORMAT, "%s: bad configuration: %s", path,
                         cerr.message);
        goto done;
    }
    /* lr_scale only ever halves from 1; 2^53 iterations keep iteration + 1 exact and finite */
    if (nparams != impinn_pinn_param_count(&cfg) || iteration < 0 ||
        iteration > ((int64_t)1 << 53) || !(lr_scale >= 0.0 && lr_scale <= 1.0)) {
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
    for (i = 0; i < m3; ++i) p->B[i] = impinn__get_f64(&b);
    impinn__fourier_derive(p);
    for (i = 0; i < p->n_params; ++i) p->params[i] = (impinn_real)impinn__get_f64(&b);
    for (i = 0; i < p->n_params; ++i) p->adam_m[i] = (impinn_real)impinn__get_f64(&b);
    for (i = 0; i < p->n_params; ++i) p->adam_v[i] = (impinn_real)impinn__get_f64(&b);
    for (i = 0; i < m3; ++i) finite &= impinn__finite(p->B[i]);
    for (i = 0; i < p->n_params; ++i)
        finite &= impinn__finite(p->params[i]) && impinn__finite(p->adam_m[i]) &&
                  impinn__finite(p->adam_v[i]) && p->adam_v[i] >= 0;
    if (!finite) {
        r = impinn__fail(err, IMPINN_ERR_FORMAT,
                         "%s: a Fourier entry, weight or Adam moment is not finite (or a second "
                         "moment is negative)", path);
        goto done;
    }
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
    impinn__fourier_derive(p);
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
