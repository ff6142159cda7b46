/* ------------------------------------------------------------------------------------------
   5. SFEM reference
   ------------------------------------------------------------------------------------------ */

IMPINN_DEF void impinn_sfem_options_defaults(impinn_sfem_options *opt)
{
    memset(opt, 0, sizeof *opt);
    opt->n = 200;
    opt->dt = 1.0;
    opt->delaunay = 1;
    opt->consistent_mass = 0;
    opt->scheme = IMPINN_SFEM_IMEX;
    opt->mollify = 1e-6;
    opt->cg_tol = 1e-10;
    opt->cg_max_iter = 1000;
    opt->mass_fix = 1;
    opt->extrapolate = 4;
}

/* Kahan's Heron: accurate for needles and caps. Returns 0 when the lengths violate a triangle
   inequality (or are not finite), so callers test area > 0. */
static double impinn__tri_area(double a, double b, double c)
{
    double t, p;
    if (a < b) { t = a; a = b; b = t; }
    if (b < c) { t = b; b = c; c = t; }
    if (a < b) { t = a; a = b; b = t; }
    p = (a + (b + c)) * (c - (a - b)) * (c + (a - b)) * (a + (b - c));
    return p > 0.0 ? 0.25 * sqrt(p) : 0.0; /* a NaN p also gives 0 */
}

/* cot of the angle opposite a in the triangle (a, b, c) of area A > 0. */
static double impinn__cot(double a, double b, double c, double A)
{
    return (b * b + c * c - a * a) / (4.0 * A);
}

/* An edge weight counts as negative below -1e-12 (1 + |cot a| + |cot b|): cot 90 deg is
   round-off, not a sign. The same test decides flips, so flipping terminates. */
static int impinn__weight_negative(double cot_a, double cot_b)
{
    return cot_a + cot_b < -1e-12 * (1.0 + fabs(cot_a) + fabs(cot_b));
}

/* Triangulation with intrinsic lengths: corner c of triangle t is slot 3t + c, its opposite
   edge runs from corner c+1 to corner c+2, len[slot] is that edge's length and twin[slot]
   the slot of the same edge in the neighbouring triangle (-1 on the boundary). */
typedef struct impinn__itri {
    int nv, ntri;
    int *vert, *twin;
    double *len;
} impinn__itri;

static int impinn__next3(int slot) { return slot % 3 == 2 ? slot - 2 : slot + 1; }

static double impinn__slot_area(const impinn__itri *m, int t)
{
    return impinn__tri_area(m->len[3 * t], m->len[3 * t + 1], m->len[3 * t + 2]);
}

/* cot of the angle at the corner of `slot` (opposite its edge). */
static double impinn__slot_cot(const impinn__itri *m, int slot)
{
    int t = slot / 3, s1 = impinn__next3(slot), s2 = impinn__next3(s1);
    double A = impinn__slot_area(m, t);
    return impinn__cot(m->len[slot], m->len[s1], m->len[s2], A);
}

/* Pair every slot with its twin: bucket the edges by their smaller vertex (counting sort),
   then match inside each bucket. O(edges). Returns 0 on allocation failure. */
static int impinn__itri_link(impinn__itri *m)
{
    int ns = 3 * m->ntri, s, v;
    int *start = IMPINN__CAST(int *, impinn__calloc((size_t)m->nv + 1, sizeof(int)));
    int *fill = IMPINN__CAST(int *, impinn__calloc((size_t)m->nv + 1, sizeof(int)));
    int *bucket = IMPINN__CAST(int *, impinn__calloc((size_t)ns, sizeof(int)));
    if (!start || !fill || !bucket) {
        IMPINN_FREE(start);
        IMPINN_FREE(fill);
        IMPINN_FREE(bucket);
        return 0;
    }
    for (s = 0; s < ns; ++s) {
        int a = m->vert[impinn__next3(s)], b = m->vert[impinn__next3(impinn__next3(s))];
        start[(a < b ? a : b) + 1]++;
        m->twin[s] = -1;
    }
    for (v = 0; v < m->nv; ++v) start[v + 1] += start[v];
    for (s = 0; s < ns; ++s) {
        int a = m->vert[impinn__next3(s)], b = m->vert[impinn__next3(impinn__next3(s))];
        int lo = a < b ? a : b;
        bucket[start[lo] + fill[lo]++] = s;
    }
    for (v = 0; v < m->nv; ++v) {
        int p, q;
        for (p = start[v]; p < start[v + 1]; ++p) {
            int sp = bucket[p], ap = m->vert[impinn__next3(sp)];
            int bp = m->vert[impinn__next3(impinn__next3(sp))];
            if (m->twin[sp] >= 0) continue;
            for (q = p + 1; q < start[v + 1]; ++q) {
                int sq = bucket[q], aq = m->vert[impinn__next3(sq)];
                int bq = m->vert[impinn__next3(impinn__next3(sq))];
                if (m->twin[sq] < 0 && aq == bp && bq == ap) {
                    m->twin[sp] = sq;
                    m->twin[sq] = sp;
                    break;
                }
            }
        }
    }
    IMPINN_FREE(start);
    IMPINN_FREE(fill);
    IMPINN_FREE(bucket);
    return 1;
}

/* Mollification: eps = max(0, max over corners of delta - (l_i + l_j - l_k)) added to every
   length makes every triangle inequality hold with margin delta (adding eps to all three
   lengths raises each l_i + l_j - l_k by eps). Returns eps. */
IMPINN__PRIVATE double impinn__mollify(double *len, int ntri, double delta)
{
    double eps = 0.0;
    int t, c;
    for (t = 0; t < ntri; ++t) {
        const double *l = len + 3 * t;
        for (c = 0; c < 3; ++c) {
            double slack = l[(c + 1) % 3] + l[(c + 2) % 3] - l[c];
            if (delta - slack > eps) eps = delta - slack;
        }
    }
    if (eps > 0.0)
        for (t = 0; t < 3 * ntri; ++t) len[t] += eps;
    return eps;
}

/* Flip the interior edge of `slot` (triangle t = (k, i, j), its corner k opposite the edge
   i-j; twin triangle (l, j, i)). The two triangles are laid out in the plane, i at the origin
   and j on the positive x axis, k above, l below; the new edge is k-l. Afterwards
   t = (k, i, l) and t2 = (l, j, k), both counter-clockwise. The two triangles may share more
   than the edge i-j (k = l around a vertex of degree 2, as intrinsic triangulations allow):
   a twin that is one of the four outer slots of the pair is renamed to its new slot, so the
   gluing survives. Returns 0 and changes nothing when the edge cannot flip: both sides in
   one triangle, or a new triangle that would have no area in floating point (a sliver). */
static int impinn__itri_flip(impinn__itri *m, int slot)
{
    int t = slot / 3, so = m->twin[slot], t2 = so / 3;
    int s1 = impinn__next3(slot), s2 = impinn__next3(s1);
    int o1 = impinn__next3(so), o2 = impinn__next3(o1);
    int k = m->vert[slot], i = m->vert[s1], j = m->vert[s2], l = m->vert[so];
    double lij = m->len[slot], ljk = m->len[s1], lki = m->len[s2];
    double lil = m->len[o1], llj = m->len[o2];
    double At = impinn__slot_area(m, t), At2 = impinn__slot_area(m, t2);
    double xk = (lij * lij + lki * lki - ljk * ljk) / (2.0 * lij), yk = 2.0 * At / lij;
    double xl = (lij * lij + lil * lil - llj * llj) / (2.0 * lij), yl = -2.0 * At2 / lij;
    double lkl = sqrt((xk - xl) * (xk - xl) + (yk - yl) * (yk - yl));
    int a = 3 * t, b = 3 * t2, q, r;
    int olds[4], news[4], tw[4]; /* the outer edges i-l, k-i, j-k, l-j: old and new slots */
    if (t == t2 || !(impinn__tri_area(lil, lkl, lki) > 0.0) ||
        !(impinn__tri_area(ljk, lkl, llj) > 0.0))
        return 0;
    olds[0] = o1; olds[1] = s2; olds[2] = s1; olds[3] = o2;
    news[0] = a; news[1] = a + 2; news[2] = b; news[3] = b + 2;
    for (q = 0; q < 4; ++q) {
        tw[q] = m->twin[olds[q]];
        for (r = 0; r < 4; ++r)
            if (tw[q] == olds[r]) {
                tw[q] = news[r];
                break;
            }
    }
    /* t = (k, i, l): opposite k is i-l, opposite i is l-k (new), opposite l is k-i */
    m->vert[a] = k; m->vert[a + 1] = i; m->vert[a + 2] = l;
    m->len[a] = lil; m->len[a + 1] = lkl; m->len[a + 2] = lki;
    /* t2 = (l, j, k): opposite l is j-k, opposite j is k-l (new), opposite k is l-j */
    m->vert[b] = l; m->vert[b + 1] = j; m->vert[b + 2] = k;
    m->len[b] = ljk; m->len[b + 1] = lkl; m->len[b + 2] = llj;
    m->twin[a + 1] = b + 1;
    m->twin[b + 1] = a + 1;
    for (q = 0; q < 4; ++q) {
        m->twin[news[q]] = tw[q];
        if (tw[q] >= 0) m->twin[tw[q]] = news[q];
    }
    return 1;
}

/* Weight-sign census: negative edges (interior and boundary) and the smallest weight. */
static void impinn__itri_census(const impinn__itri *m, int *neg, int *neg_boundary,
                                double *min_w)
{
    int s, ns = 3 * m->ntri;
    *neg = *neg_boundary = 0;
    *min_w = HUGE_VAL;
    for (s = 0; s < ns; ++s) {
        int o = m->twin[s];
        double ca, cb, w;
        if (o >= 0 && o < s) continue; /* each interior edge once */
        ca = impinn__slot_cot(m, s);
        cb = o >= 0 ? impinn__slot_cot(m, o) : 0.0;
        w = 0.5 * (ca + cb);
        if (w < *min_w) *min_w = w;
        if (impinn__weight_negative(ca, cb)) {
            (*neg)++;
            if (o < 0) (*neg_boundary)++;
        }
    }
}

/* The smallest weight, boundary edges counted as 0 (clamped) when negative. */
static double impinn__itri_min_interior(const impinn__itri *m)
{
    int s, ns = 3 * m->ntri;
    double min_w = HUGE_VAL;
    for (s = 0; s < ns; ++s) {
        int o = m->twin[s];
        double w;
        if (o >= 0 && o < s) continue;
        w = 0.5 * (impinn__slot_cot(m, s) + (o >= 0 ? impinn__slot_cot(m, o) : 0.0));
        if (o < 0 && w < 0.0) w = 0.0;
        if (w < min_w) min_w = w;
    }
    return min_w;
}

/* Fisher-Springborn-Bobenko-Schroder: a stack of slots to check; a non-Delaunay interior
   edge (cot alpha + cot beta < 0) is flipped and the four edges around it are re-checked.
   `mark` says a slot is on the stack (slots change meaning after a flip, but every slot on
   the stack is re-examined with its current edge, so nothing is missed). Returns the number
   of flips, or -1 (no memory) / -2 (no termination within the cap). */
static long impinn__itri_delaunay(impinn__itri *m)
{
    int ns = 3 * m->ntri, top = 0, s;
    long flips = 0, cap = 64L * ns + 1000;
    int *stack = IMPINN__CAST(int *, impinn__calloc((size_t)ns, sizeof(int)));
    unsigned char *mark = IMPINN__CAST(unsigned char *, impinn__calloc((size_t)ns, 1));
    if (!stack || !mark) {
        IMPINN_FREE(stack);
        IMPINN_FREE(mark);
        return -1;
    }
    for (s = ns - 1; s >= 0; --s) {
        stack[top++] = s;
        mark[s] = 1;
    }
    while (top > 0) {
        int o, a, b, q[4], e;
        s = stack[--top];
        mark[s] = 0;
        o = m->twin[s];
        if (o < 0) continue;
        if (!impinn__weight_negative(impinn__slot_cot(m, s), impinn__slot_cot(m, o))) continue;
        if (!impinn__itri_flip(m, s)) continue; /* stays negative: counted in the quality */
        if (++flips > cap) {
            flips = -2;
            break;
        }
        a = 3 * (s / 3);
        b = 3 * (o / 3);
        q[0] = a; q[1] = a + 2; q[2] = b; q[3] = b + 2;
        for (e = 0; e < 4; ++e) {
            int qe = q[e], tw = m->twin[qe];
            if (tw >= 0 && mark[tw]) continue; /* its twin slot is already queued */
            if (!mark[qe]) {
                mark[qe] = 1;
                stack[top++] = qe; /* fits: each slot is on the stack at most once */
            }
        }
    }
    IMPINN_FREE(stack);
    IMPINN_FREE(mark);
    return flips;
}

/* Sort a short row by column (insertion sort), carrying two value arrays along. */
static void impinn__sort_row(int *col, double *a, double *b, int len)
{
    int p, q;
    for (p = 1; p < len; ++p) {
        int c = col[p];
        double va = a[p], vb = b[p];
        for (q = p - 1; q >= 0 && col[q] > c; --q) {
            col[q + 1] = col[q];
            a[q + 1] = a[q];
            b[q + 1] = b[q];
        }
        col[q + 1] = c;
        a[q + 1] = va;
        b[q + 1] = vb;
    }
}

/* Assemble K (CSR off-diagonal + diagonal), the lumped mass and, when asked, the consistent
   mass from the intrinsic triangulation. K_diag is -(row sum of K_off) summed in row order,
   so K 1 == 0 in floating point exactly when the product sums in the same order. */
static impinn_result impinn__sfem_assemble(impinn_sfem *s, const impinn__itri *m,
                                           impinn_error *err)
{
    int nv = m->nv, t, c, v, p, nnz = 0;
    size_t cap = (size_t)6 * (size_t)m->ntri;
    int *cnt = IMPINN__CAST(int *, impinn__calloc((size_t)nv + 1, sizeof(int)));
    int *tcol = IMPINN__CAST(int *, impinn__calloc(cap, sizeof(int)));
    double *tk = IMPINN__CAST(double *, impinn__calloc(cap, sizeof(double)));
    double *tm = IMPINN__CAST(double *, impinn__calloc(cap, sizeof(double)));
    int *fill = IMPINN__CAST(int *, impinn__calloc((size_t)nv + 1, sizeof(int)));
    impinn_result r = IMPINN_OK;
    if (!cnt || !tcol || !tk || !tm || !fill) {
        r = impinn__fail(err, IMPINN_ERR_NOMEM, "impinn_sfem_init: out of memory assembling K");
        goto done;
    }
    /* directed entries of every non-loop edge, bucketed by row */
    for (t = 0; t < m->ntri; ++t)
        for (c = 0; c < 3; ++c) {
            int a = m->vert[3 * t + (c + 1) % 3], b = m->vert[3 * t + (c + 2) % 3];
            if (a == b) continue;
            cnt[a + 1]++;
            cnt[b + 1]++;
        }
    for (v = 0; v < nv; ++v) cnt[v + 1] += cnt[v];
    for (t = 0; t < m->ntri; ++t) {
        double A = impinn__slot_area(m, t);
        for (c = 0; c < 3; ++c) {
            int sl = 3 * t + c, a = m->vert[3 * t + (c + 1) % 3], b = m->vert[3 * t + (c + 2) % 3];
            double w = 0.5 * impinn__slot_cot(m, sl);
            if (m->twin[sl] < 0 && w < 0.0 && s->opt.delaunay == 1) { /* see quality.clamped */
                w = 0.0;
                s->quality.clamped++;
            }
            s->mass[m->vert[sl]] += A / 3.0;
            if (s->M_diag) s->M_diag[m->vert[sl]] += A / 6.0;
            if (a == b) {
                if (s->M_diag) s->M_diag[a] += A / 6.0; /* both loop entries are diagonal */
                continue;                               /* K: +w - w on the diagonal = 0 */
            }
            p = cnt[a] + fill[a]++;
            tcol[p] = b; tk[p] = -w; tm[p] = A / 12.0;
            p = cnt[b] + fill[b]++;
            tcol[p] = a; tk[p] = -w; tm[p] = A / 12.0;
        }
    }
    /* sort, merge duplicates, compact */
    s->row_ptr = IMPINN__CAST(int *, impinn__calloc((size_t)nv + 1, sizeof(int)));
    if (!s->row_ptr) {
        r = impinn__fail(err, IMPINN_ERR_NOMEM, "impinn_sfem_init: out of memory (row_ptr)");
        goto done;
    }
    for (v = 0; v < nv; ++v) {
        int b0 = cnt[v], len = cnt[v + 1] - cnt[v], q;
        impinn__sort_row(tcol + b0, tk + b0, tm + b0, len);
        s->row_ptr[v] = nnz;
        for (q = 0; q < len; ++q) {
            if (nnz > s->row_ptr[v] && tcol[b0 + q] == tcol[nnz - 1]) { /* compaction moves left */
                tk[nnz - 1] += tk[b0 + q];
                tm[nnz - 1] += tm[b0 + q];
            } else {
                tcol[nnz] = tcol[b0 + q];
                tk[nnz] = tk[b0 + q];
                tm[nnz] = tm[b0 + q];
                nnz++;
            }
        }
    }
    s->row_ptr[nv] = nnz;
    s->nnz = nnz;
    s->col = IMPINN__CAST(int *, impinn__calloc((size_t)nnz, sizeof(int)));
    s->K_off = IMPINN__CAST(double *, impinn__calloc((size_t)nnz, sizeof(double)));
    if (s->M_diag) s->M_off = IMPINN__CAST(double *, impinn__calloc((size_t)nnz, sizeof(double)));
    if (!s->col || !s->K_off || (s->M_diag && !s->M_off)) {
        r = impinn__fail(err, IMPINN_ERR_NOMEM, "impinn_sfem_init: out of memory (CSR)");
        goto done;
    }
    memcpy(s->col, tcol, (size_t)nnz * sizeof(int));
    memcpy(s->K_off, tk, (size_t)nnz * sizeof(double));
    if (s->M_off) memcpy(s->M_off, tm, (size_t)nnz * sizeof(double));
    for (v = 0; v < nv; ++v) {
        double sum = 0.0;
        for (p = s->row_ptr[v]; p < s->row_ptr[v + 1]; ++p) sum += s->K_off[p];
        s->K_diag[v] = -sum;
    }
done:
    IMPINN_FREE(cnt);
    IMPINN_FREE(tcol);
    IMPINN_FREE(tk);
    IMPINN_FREE(tm);
    IMPINN_FREE(fill);
    return r;
}

#define IMPINN__SFEM_HIST 5 /* longest extrapolation history */
/* Workspace: pair vectors (component 0 = U, 1 = V), each component a block of nv values with
   halo_ zeros on both sides, so the stencil reads x[i +- (n+1)] without bounds tests. */
enum {
    IMPINN__SW_X,                                     /* solution / initial guess */
    IMPINN__SW_H0,                                    /* extrapolation history (a ring) */
    IMPINN__SW_B = IMPINN__SW_H0 + IMPINN__SFEM_HIST, /* right-hand side */
    IMPINN__SW_R, IMPINN__SW_P, IMPINN__SW_Q,         /* CG residual, direction, A p */
    IMPINN__SW_D, IMPINN__SW_ID,                      /* diagonal of A and its inverse */
    IMPINN__SW_E,                                     /* balance weights m + dt m c */
    IMPINN__SW_COUNT
};
static double *impinn__sw(const impinn_sfem *s, int k, int c)
{
    size_t vs = (size_t)s->nv + 2 * (size_t)s->halo_;
    return s->w_ + (size_t)k * 2 * vs + (size_t)c * vs + (size_t)s->halo_;
}
/* Offset array o of a stencil (stride nv + halo_, halo_ zeros in front). */
static double *impinn__st(const impinn_sfem *s, double *base, int o)
{
    return base + (size_t)o * ((size_t)s->nv + (size_t)s->halo_) + (size_t)s->halo_;
}

#if defined(__cplusplus) && (defined(__GNUC__) || defined(__clang__))
#define IMPINN__RESTRICT __restrict__
#elif defined(__cplusplus)
#define IMPINN__RESTRICT
#else
#define IMPINN__RESTRICT restrict
#endif

IMPINN_DEF void impinn_sfem_free(impinn_sfem *s)
{
    if (!s) return;
    IMPINN_FREE(s->z);
    IMPINN_FREE(s->F);
    IMPINN_FREE(s->U);
    IMPINN_FREE(s->V);
    IMPINN_FREE(s->mass);
    IMPINN_FREE(s->K_diag);
    IMPINN_FREE(s->row_ptr);
    IMPINN_FREE(s->col);
    IMPINN_FREE(s->K_off);
    IMPINN_FREE(s->M_diag);
    IMPINN_FREE(s->M_off);
    IMPINN_FREE(s->tri);
    IMPINN_FREE(s->w_);
    IMPINN_FREE(s->ks_);
    IMPINN_FREE(s->ms_);
    IMPINN_FREE(s->as_);
    IMPINN_FREE(s->rem_row_);
    IMPINN_FREE(s->rem_col_);
    IMPINN_FREE(s->rem_k_);
    IMPINN_FREE(s->rem_m_);
    memset(s, 0, sizeof *s);
}

/* Split the CSR off-diagonal into the symmetric stencil K_(i,i+o), o in {1, n-1, n, n+1}
   (every lifted-grid edge and most flipped ones), stored once for i < i+o, and a remainder
   (long intrinsic edges, both directions, sorted by row). lag_ = the largest |i - j|. */
static impinn_result impinn__sfem_split(impinn_sfem *s, impinn_error *err)
{
    const int n = s->n, nv = s->nv;
    size_t cs;
    int i, e, o, nrem = 0, lag = 0, q;
    s->off_[0] = 1;
    s->off_[1] = n - 1;
    s->off_[2] = n;
    s->off_[3] = n + 1;
    s->halo_ = n + 1;
    cs = (size_t)nv + (size_t)s->halo_;
    s->ks_ = IMPINN__CAST(double *, impinn__calloc(4 * cs, sizeof(double)));
    if (s->M_off) s->ms_ = IMPINN__CAST(double *, impinn__calloc(4 * cs, sizeof(double)));
    if (s->M_off) s->as_ = IMPINN__CAST(double *, impinn__calloc(8 * cs, sizeof(double)));
    if (!s->ks_ || (s->M_off && (!s->ms_ || !s->as_)))
        return impinn__fail(err, IMPINN_ERR_NOMEM, "impinn_sfem_init: out of memory (stencil)");
    for (q = 0; q < 4; ++q) s->as_key_[q] = -1.0; /* nothing built yet */
    for (i = 0; i < nv; ++i)
        for (e = s->row_ptr[i]; e < s->row_ptr[i + 1]; ++e) {
            int d = s->col[e] - i, hit = 0;
            if (d > lag) lag = d;
            if (-d > lag) lag = -d;
            for (o = 0; o < 4; ++o) hit |= d == s->off_[o] || -d == s->off_[o];
            if (!hit) nrem++;
        }
    s->lag_ = lag;
    s->nrem_ = nrem;
    s->rem_row_ = IMPINN__CAST(int *, impinn__calloc((size_t)nrem, sizeof(int)));
    s->rem_col_ = IMPINN__CAST(int *, impinn__calloc((size_t)nrem, sizeof(int)));
    s->rem_k_ = IMPINN__CAST(double *, impinn__calloc((size_t)nrem, sizeof(double)));
    s->rem_m_ = IMPINN__CAST(double *, impinn__calloc((size_t)nrem, sizeof(double)));
    if (!s->rem_row_ || !s->rem_col_ || !s->rem_k_ || !s->rem_m_)
        return impinn__fail(err, IMPINN_ERR_NOMEM, "impinn_sfem_init: out of memory (stencil)");
    nrem = 0;
    for (i = 0; i < nv; ++i)
        for (e = s->row_ptr[i]; e < s->row_ptr[i + 1]; ++e) {
            int d = s->col[e] - i, hit = -1;
            for (o = 3; o >= 0; --o) /* n = 2 has 1 == n - 1: the first match wins */
                if (d == s->off_[o] || -d == s->off_[o]) hit = o;
            if (hit >= 0) {
                if (d > 0) { /* the mirror entry (j, i) carries the same value */
                    impinn__st(s, s->ks_, hit)[i] = s->K_off[e];
                    if (s->ms_) impinn__st(s, s->ms_, hit)[i] = s->M_off[e];
                }
                continue;
            }
            s->rem_row_[nrem] = i;
            s->rem_col_[nrem] = s->col[e];
            s->rem_k_[nrem] = s->K_off[e];
            s->rem_m_[nrem] = s->M_off ? s->M_off[e] : 0.0;
            nrem++;
        }
    return IMPINN_OK;
}

static impinn_result impinn__sfem_check_options(const impinn_sfem_options *o, impinn_error *err)
{
    if (o->n < 2 || o->n > 4096)
        return impinn__fail(err, IMPINN_ERR_RANGE,
                            "impinn_sfem_init: n = %d vertices per side (need 2..4096)", o->n);
    if (!impinn__finite(o->dt) || o->dt <= 0.0)
        return impinn__fail(err, IMPINN_ERR_RANGE,
                            "impinn_sfem_init: time step dt = %g (need a finite dt > 0)", o->dt);
    if (o->delaunay < 0 || o->delaunay > 2)
        return impinn__fail(err, IMPINN_ERR_RANGE, "impinn_sfem_init: delaunay = %d (need 0..2)",
                            o->delaunay);
    if (o->scheme != IMPINN_SFEM_IMEX && o->scheme != IMPINN_SFEM_LINEARIZED)
        return impinn__fail(err, IMPINN_ERR_RANGE, "impinn_sfem_init: unknown scheme %d",
                            (int)o->scheme);
    if (!impinn__finite(o->mollify) || o->mollify > 0.1)
        return impinn__fail(err, IMPINN_ERR_RANGE,
                            "impinn_sfem_init: mollify = %g (need finite, <= 0.1; <= 0 is off)",
                            o->mollify);
    if (!impinn__finite(o->cg_tol) || o->cg_tol <= 0.0 || o->cg_tol >= 1.0)
        return impinn__fail(err, IMPINN_ERR_RANGE,
                            "impinn_sfem_init: cg_tol = %g (need 0 < tol < 1)", o->cg_tol);
    if (o->extrapolate < 0 || o->extrapolate > IMPINN__SFEM_HIST)
        return impinn__fail(err, IMPINN_ERR_RANGE,
                            "impinn_sfem_init: extrapolate = %d (need 0..%d)", o->extrapolate,
                            IMPINN__SFEM_HIST);
    if (o->cg_max_iter < 1)
        return impinn__fail(err, IMPINN_ERR_RANGE, "impinn_sfem_init: cg_max_iter = %d (need >= 1)",
                            o->cg_max_iter);
    return IMPINN_OK;
}

/* Mesh, quality, matrices. */
static impinn_result impinn__sfem_build(impinn_sfem *s, const impinn_scene *scene,
                                        impinn_error *err)
{
    int n = s->n, nv = s->nv, i, j, t, c;
    double h = 1.0 / (n - 1), mean_len = 0.0, min_ang = HUGE_VAL, max_ang = 0.0, area = 0.0;
    impinn__itri m;
    impinn_result r = IMPINN_OK;
    long flips = 0;
    m.nv = nv;
    m.ntri = 2 * (n - 1) * (n - 1);
    m.vert = IMPINN__CAST(int *, impinn__calloc((size_t)3 * m.ntri, sizeof(int)));
    m.twin = IMPINN__CAST(int *, impinn__calloc((size_t)3 * m.ntri, sizeof(int)));
    m.len = IMPINN__CAST(double *, impinn__calloc((size_t)3 * m.ntri, sizeof(double)));
    if (!m.vert || !m.twin || !m.len) {
        r = impinn__fail(err, IMPINN_ERR_NOMEM, "impinn_sfem_init: out of memory (mesh, n = %d)",
                         n);
        goto done;
    }
    for (j = 0; j < n; ++j)
        for (i = 0; i < n; ++i) {
            double hh[6], u = i * h, v = j * h;
            impinn_height(scene, u, v, hh);
            if (!impinn__finite(hh[0])) {
                r = impinn__fail(err, IMPINN_ERR_NUMERIC,
                                 "impinn_sfem_init: height z(%g, %g) = %g is not finite", u, v,
                                 hh[0]);
                goto done;
            }
            s->z[j * n + i] = hh[0];
            s->F[j * n + i] = impinn_feed_rate(scene, u, v);
        }
    /* two triangles a cell, split along (i,j)-(i+1,j+1); lengths are 3D chords */
    for (j = 0, t = 0; j < n - 1; ++j)
        for (i = 0; i < n - 1; ++i) {
            int a = j * n + i, b = a + 1, cc = a + n + 1, d = a + n, k2, q;
            int tv[2][3];
            tv[0][0] = a; tv[0][1] = b; tv[0][2] = cc;
            tv[1][0] = a; tv[1][1] = cc; tv[1][2] = d;
            for (k2 = 0; k2 < 2; ++k2, ++t)
                for (q = 0; q < 3; ++q) {
                    int p0 = tv[k2][(q + 1) % 3], p1 = tv[k2][(q + 2) % 3];
                    double du = h * (p0 % n - p1 % n), dv = h * (p0 / n - p1 / n);
                    double dz = s->z[p0] - s->z[p1];
                    m.vert[3 * t + q] = tv[k2][q];
                    m.len[3 * t + q] = sqrt(du * du + dv * dv + dz * dz);
                    mean_len += m.len[3 * t + q];
                }
        }
    mean_len /= 3.0 * m.ntri;
    if (!impinn__itri_link(&m)) {
        r = impinn__fail(err, IMPINN_ERR_NOMEM, "impinn_sfem_init: out of memory (adjacency)");
        goto done;
    }
    if (s->opt.mollify > 0.0)
        s->quality.mollify_eps = impinn__mollify(m.len, m.ntri, s->opt.mollify * mean_len);
    for (t = 0; t < m.ntri; ++t) {
        const double *l = m.len + 3 * t;
        double A = impinn__slot_area(&m, t);
        if (!(A > 0.0) || !impinn__finite(A)) {
            int a = m.vert[3 * t];
            r = impinn__fail(err, IMPINN_ERR_NUMERIC,
                             "impinn_sfem_init: triangle %d at (u,v) = (%g, %g) is degenerate "
                             "(edge lengths %.17g, %.17g, %.17g); enable mollification "
                             "(opt.mollify > 0) or use a smoother surface", t, (a % n) * h,
                             (a / n) * h, l[0], l[1], l[2]);
            goto done;
        }
    }
    {
        int neg, negb;
        double mw;
        impinn__itri_census(&m, &neg, &negb, &mw);
        s->quality.negative_lifted = neg;
    }
    if (s->opt.delaunay) {
        flips = impinn__itri_delaunay(&m);
        if (flips == -1) {
            r = impinn__fail(err, IMPINN_ERR_NOMEM, "impinn_sfem_init: out of memory (flips)");
            goto done;
        }
        if (flips == -2) {
            r = impinn__fail(err, IMPINN_ERR_NUMERIC,
                             "impinn_sfem_init: intrinsic Delaunay flips did not terminate");
            goto done;
        }
    }
    s->quality.flips = (int)flips;
    impinn__itri_census(&m, &s->quality.negative_weights, &s->quality.negative_boundary,
                        &s->quality.min_weight);
    if (s->opt.delaunay == 1) { /* the boundary weights that will be clamped to 0 */
        s->quality.negative_weights -= s->quality.negative_boundary;
        if (s->quality.negative_boundary > 0 && s->quality.min_weight < 0.0)
            s->quality.min_weight = impinn__itri_min_interior(&m);
    }
    for (t = 0; t < m.ntri; ++t) {
        double A = impinn__slot_area(&m, t);
        area += A;
        for (c = 0; c < 3; ++c) {
            const double *l = m.len + 3 * t;
            double a = l[c], b = l[(c + 1) % 3], cc = l[(c + 2) % 3];
            double ang = atan2(4.0 * A, b * b + cc * cc - a * a) * (180.0 / IMPINN__PI);
            if (ang < min_ang) min_ang = ang;
            if (ang > max_ang) max_ang = ang;
        }
    }
    s->quality.vertices = nv;
    s->quality.triangles = m.ntri;
    s->quality.min_angle_deg = min_ang;
    s->quality.max_angle_deg = max_ang;
    s->quality.area = area;
    if ((r = impinn__sfem_assemble(s, &m, err)) != IMPINN_OK) goto done;
    if ((r = impinn__sfem_split(s, err)) != IMPINN_OK) goto done;
    s->quality.edges = s->nnz / 2;
    s->ntri = m.ntri;
    s->tri = m.vert;
    m.vert = NULL;
    for (i = 0; i < nv; ++i)
        if (!impinn__finite(s->K_diag[i]) || !(s->mass[i] > 0.0)) {
            r = impinn__fail(err, IMPINN_ERR_NUMERIC,
                             "impinn_sfem_init: vertex %d: stiffness or mass not finite", i);
            goto done;
        }
done:
    IMPINN_FREE(m.vert);
    IMPINN_FREE(m.twin);
    IMPINN_FREE(m.len);
    return r;
}

IMPINN_DEF impinn_result impinn_sfem_init(impinn_sfem *out, const impinn_scene *scene,
                                          const impinn_sfem_options *opt, impinn_error *err)
{
    impinn_sfem_options o;
    impinn_sfem tmp, *s = &tmp;
    impinn_result r;
    size_t nv;
    int i;
    if (!out || !scene)
        return impinn__fail(err, IMPINN_ERR_ARGUMENT, "impinn_sfem_init: NULL argument");
    if (opt) o = *opt;
    else impinn_sfem_options_defaults(&o);
    if ((r = impinn__sfem_check_options(&o, err)) != IMPINN_OK) return r;
    if (!impinn__finite(scene->Du) || !impinn__finite(scene->Dv) || scene->Du < 0.0 ||
        scene->Dv < 0.0 || !impinn__finite(scene->k) || scene->k < 0.0 ||
        !impinn__finite(scene->F0) || scene->F0 < 0.0)
        return impinn__fail(err, IMPINN_ERR_RANGE,
                            "impinn_sfem_init: scene Du = %g, Dv = %g, F0 = %g, k = %g (need "
                            "finite and >= 0)", scene->Du, scene->Dv, scene->F0, scene->k);
    if (!impinn__finite(scene->T) || scene->T <= 0.0)
        return impinn__fail(err, IMPINN_ERR_RANGE,
                            "impinn_sfem_init: scene T = %g (need a finite T > 0)", scene->T);
    memset(s, 0, sizeof *s);
    s->opt = o;
    s->n = o.n;
    s->nv = o.n * o.n;
    nv = (size_t)s->nv;
    s->Du = scene->Du;
    s->Dv = scene->Dv;
    s->k = scene->k;
    s->halo_ = o.n + 1;
    for (i = 0; i < IMPINN__SFEM_HIST; ++i) s->hist_[i] = i;
    s->z = IMPINN__CAST(double *, impinn__calloc(nv, sizeof(double)));
    s->F = IMPINN__CAST(double *, impinn__calloc(nv, sizeof(double)));
    s->U = IMPINN__CAST(double *, impinn__calloc(nv, sizeof(double)));
    s->V = IMPINN__CAST(double *, impinn__calloc(nv, sizeof(double)));
    s->mass = IMPINN__CAST(double *, impinn__calloc(nv, sizeof(double)));
    s->K_diag = IMPINN__CAST(double *, impinn__calloc(nv, sizeof(double)));
    if (o.consistent_mass) s->M_diag = IMPINN__CAST(double *, impinn__calloc(nv, sizeof(double)));
    s->w_ = IMPINN__CAST(double *, impinn__calloc((nv + 2 * (size_t)s->halo_) * 2 *
                                                      IMPINN__SW_COUNT, sizeof(double)));
    if (!s->z || !s->F || !s->U || !s->V || !s->mass || !s->K_diag || !s->w_ ||
        (o.consistent_mass && !s->M_diag)) {
        impinn_sfem_free(s);
        return impinn__fail(err, IMPINN_ERR_NOMEM, "impinn_sfem_init: out of memory (n = %d)",
                            o.n);
    }
    if ((r = impinn__sfem_build(s, scene, err)) != IMPINN_OK) {
        impinn_sfem_free(s);
        return r;
    }
    for (i = 0; i < s->nv; ++i) {
        double h = 1.0 / (s->n - 1);
        impinn_initial_condition(scene, (i % s->n) * h, (i / s->n) * h, &s->U[i], &s->V[i]);
    }
    s->mass0 = 0.0;
    for (i = 0; i < s->nv; ++i) s->mass0 += s->mass[i] * s->U[i];
    *out = tmp;
    impinn__ok(err);
    return IMPINN_OK;
}

/* The pair operator A_c = diag(D_c) + scale_c (stencil_c + remainder_c), c = 0, 1. Lumped
   mass: stencil_c = K for both and scale_c = dt D_c. Consistent: stencil_c = a_c M + b_c K
   (built once per (a, b)) and scale_c = 1. Remainder values: ra_c M + rb_c K. */
typedef struct impinn__op {
    const double *D[2];
    double *st[2]; /* base of the 4 offset arrays */
    double scale[2], ra[2], rb[2];
} impinn__op;

static void impinn__sfem_op(impinn_sfem *s, const double a[2], const double b[2], impinn__op *op)
{
    int c, o, i;
    for (c = 0; c < 2; ++c) {
        op->D[c] = impinn__sw(s, IMPINN__SW_D, c);
        op->ra[c] = s->M_off ? a[c] : 0.0;
        op->rb[c] = b[c];
        if (!s->M_off) {
            op->st[c] = s->ks_;
            op->scale[c] = b[c];
            continue;
        }
        op->st[c] = s->as_ + (size_t)c * 4 * ((size_t)s->nv + (size_t)s->halo_);
        op->scale[c] = 1.0;
        if (s->as_key_[2 * c] != a[c] || s->as_key_[2 * c + 1] != b[c]) {
            for (o = 0; o < 4; ++o) {
                double *dst = impinn__st(s, op->st[c], o);
                const double *km = impinn__st(s, s->ks_, o), *mm = impinn__st(s, s->ms_, o);
                for (i = 0; i < s->nv; ++i) dst[i] = a[c] * mm[i] + b[c] * km[i];
            }
            s->as_key_[2 * c] = a[c];
            s->as_key_[2 * c + 1] = b[c];
        }
    }
}

/* y = A_c x on rows [lo, hi) of one component; returns sum x_i y_i over those rows. The four
   offset arrays give K_(i,i+o) and, read at i - o, K_(i,i-o) (symmetry). */
static double impinn__sfem_rows(const impinn_sfem *s, const impinn__op *op, int c, int lo, int hi,
                                const double *IMPINN__RESTRICT x, double *IMPINN__RESTRICT y)
{
    const double *IMPINN__RESTRICT d = op->D[c];
    const double *IMPINN__RESTRICT k0 = impinn__st(s, op->st[c], 0);
    const double *IMPINN__RESTRICT k1 = impinn__st(s, op->st[c], 1);
    const double *IMPINN__RESTRICT k2 = impinn__st(s, op->st[c], 2);
    const double *IMPINN__RESTRICT k3 = impinn__st(s, op->st[c], 3);
    const int o0 = s->off_[0], o1 = s->off_[1], o2 = s->off_[2], o3 = s->off_[3];
    const double sc = op->scale[c];
    double dot = 0.0, part[8] = {0, 0, 0, 0, 0, 0, 0, 0};
    int i, l;
    /* blocks of 8 with 8 partial sums: a fixed trip count that -O2 vectorizes */
    for (i = lo; i + 8 <= hi; i += 8)
        for (l = 0; l < 8; ++l) {
            const int j = i + l;
            double acc = k0[j] * x[j + o0] + k0[j - o0] * x[j - o0] + k1[j] * x[j + o1] +
                         k1[j - o1] * x[j - o1] + k2[j] * x[j + o2] + k2[j - o2] * x[j - o2] +
                         k3[j] * x[j + o3] + k3[j - o3] * x[j - o3];
            double yj = d[j] * x[j] + sc * acc;
            y[j] = yj;
            part[l] += x[j] * yj;
        }
    for (; i < hi; ++i) {
        double acc = k0[i] * x[i + o0] + k0[i - o0] * x[i - o0] + k1[i] * x[i + o1] +
                     k1[i - o1] * x[i - o1] + k2[i] * x[i + o2] + k2[i - o2] * x[i - o2] +
                     k3[i] * x[i + o3] + k3[i - o3] * x[i - o3];
        double yi = d[i] * x[i] + sc * acc;
        y[i] = yi;
        dot += x[i] * yi;
    }
    for (l = 0; l < 8; ++l) dot += part[l];
    return dot;
}

/* x += al p, r -= al q; returns r.r and r.D^-1 r (blocked like impinn__sfem_rows). */
static void impinn__sfem_axpy2(int nv, double al, const double *IMPINN__RESTRICT p,
                               const double *IMPINN__RESTRICT q,
                               const double *IMPINN__RESTRICT iD, double *IMPINN__RESTRICT x,
                               double *IMPINN__RESTRICT r, double out[2])
{
    double a8[8] = {0, 0, 0, 0, 0, 0, 0, 0}, b8[8] = {0, 0, 0, 0, 0, 0, 0, 0};
    double rr = 0.0, rz = 0.0;
    int i, l;
    for (i = 0; i + 8 <= nv; i += 8)
        for (l = 0; l < 8; ++l) {
            const int j = i + l;
            double rj = r[j] - al * q[j];
            x[j] += al * p[j];
            r[j] = rj;
            a8[l] += rj * rj;
            b8[l] += rj * rj * iD[j];
        }
    for (; i < nv; ++i) {
        double ri = r[i] - al * q[i];
        x[i] += al * p[i];
        r[i] = ri;
        rr += ri * ri;
        rz += ri * ri * iD[i];
    }
    for (l = 0; l < 8; ++l) {
        rr += a8[l];
        rz += b8[l];
    }
    out[0] = rr;
    out[1] = rz;
}

/* q_c = A_c p_c for the active components, returning p.q per component. With `update`, the
   CG direction p = D^-1 r + beta p is formed in the same sweep: blocks of rows are updated
   lag_ rows ahead of the product, so every p_j a row reads is already new (one pass over
   memory instead of two). The remainder entries are applied per block, after the stencil. */
static void impinn__sfem_matvec(const impinn_sfem *s, const impinn__op *op, const int act[2],
                                int update, const double be[2], double pq[2])
{
    enum { BS = 512 };
    const int nv = s->nv, L = update ? s->lag_ : 0;
    int c, i0;
    for (c = 0; c < 2; ++c) {
        double *P = impinn__sw(s, IMPINN__SW_P, c), *Q = impinn__sw(s, IMPINN__SW_Q, c);
        const double *R = impinn__sw(s, IMPINN__SW_R, c), *iD = impinn__sw(s, IMPINN__SW_ID, c);
        const double ra = op->ra[c], rb = op->rb[c], b = be[c];
        double dot = 0.0;
        int cur = 0;
        pq[c] = 0.0;
        if (!act[c]) continue;
        for (i0 = 0; i0 < nv + L; i0 += BS) {
            int lo = i0 - L, hi = i0 - L + BS, i;
            if (update) {
                int uh = i0 + BS < nv ? i0 + BS : nv;
                int l;
                for (i = i0; i + 8 <= uh; i += 8) /* fixed trip count: vectorized at -O2 */
                    for (l = 0; l < 8; ++l) P[i + l] = iD[i + l] * R[i + l] + b * P[i + l];
                for (; i < uh; ++i) P[i] = iD[i] * R[i] + b * P[i];
            }
            if (lo < 0) lo = 0;
            if (hi > nv) hi = nv;
            if (lo >= hi) continue;
            dot += impinn__sfem_rows(s, op, c, lo, hi, P, Q);
            for (; cur < s->nrem_ && s->rem_row_[cur] < hi; ++cur) {
                int r = s->rem_row_[cur];
                double v = (ra * s->rem_m_[cur] + rb * s->rem_k_[cur]) * P[s->rem_col_[cur]];
                Q[r] += v;
                dot += P[r] * v;
            }
        }
        pq[c] = dot;
    }
}

/* Jacobi-PCG on the pair of SPD systems A_c x_c = b_c (in the X, B, D, ID slots of the
   workspace), X holding the initial guess. Component c is skipped when want[c] is 0 and
   stops on its own at ||r_c|| <= tol ||b_c||. Returns 0, or 1 on a breakdown (p.Ap <= 0:
   not SPD, or NaN). */
static int impinn__sfem_cg2(impinn_sfem *s, const impinn__op *op, const int want[2],
                            int iters[2], double resid[2])
{
    const int nv = s->nv, maxit = s->opt.cg_max_iter;
    const double tol2 = s->opt.cg_tol * s->opt.cg_tol;
    double bb[2] = {0, 0}, rr[2] = {0, 0}, rz[2] = {0, 0}, pq[2], be[2] = {0, 0};
    int act[2], it, c, i, bad = 0;
    /* r = b - A x0 (Q = A X via the P slot's kernel: X is copied nowhere, the op reads P) */
    for (c = 0; c < 2; ++c) {
        act[c] = want[c];
        iters[c] = 0;
        if (act[c]) memcpy(impinn__sw(s, IMPINN__SW_P, c), impinn__sw(s, IMPINN__SW_X, c),
                           (size_t)nv * sizeof(double));
    }
    impinn__sfem_matvec(s, op, act, 0, be, pq);
    for (c = 0; c < 2; ++c) {
        const double *B = impinn__sw(s, IMPINN__SW_B, c), *Q = impinn__sw(s, IMPINN__SW_Q, c);
        const double *iD = impinn__sw(s, IMPINN__SW_ID, c);
        double *R = impinn__sw(s, IMPINN__SW_R, c), *P = impinn__sw(s, IMPINN__SW_P, c);
        double *X = impinn__sw(s, IMPINN__SW_X, c);
        if (!act[c]) continue;
        for (i = 0; i < nv; ++i) {
            double r = B[i] - Q[i];
            R[i] = r;
            P[i] = r * iD[i];
            bb[c] += B[i] * B[i];
            rr[c] += r * r;
            rz[c] += r * r * iD[i];
        }
        if (bb[c] == 0.0) { /* b = 0: x = 0 is the solution */
            for (i = 0; i < nv; ++i) X[i] = R[i] = P[i] = 0.0;
            rr[c] = rz[c] = 0.0;
        }
        act[c] = rr[c] > tol2 * bb[c];
    }
    for (it = 0; it < maxit && (act[0] || act[1]); ++it) {
        impinn__sfem_matvec(s, op, act, it > 0, be, pq);
        for (c = 0; c < 2; ++c) {
            const double *Q = impinn__sw(s, IMPINN__SW_Q, c), *P = impinn__sw(s, IMPINN__SW_P, c);
            const double *iD = impinn__sw(s, IMPINN__SW_ID, c);
            double *R = impinn__sw(s, IMPINN__SW_R, c), *X = impinn__sw(s, IMPINN__SW_X, c);
            double al, rrn, rzn, sums[2];
            if (!act[c]) continue;
            if (!(pq[c] > 0.0)) {
                bad = 1;
                act[c] = 0;
                continue;
            }
            al = rz[c] / pq[c];
            impinn__sfem_axpy2(nv, al, P, Q, iD, X, R, sums);
            rrn = sums[0];
            rzn = sums[1];
            iters[c]++;
            be[c] = rz[c] > 0.0 ? rzn / rz[c] : 0.0;
            rr[c] = rrn;
            rz[c] = rzn;
            if (rr[c] <= tol2 * bb[c]) act[c] = 0;
        }
    }
    for (c = 0; c < 2; ++c) resid[c] = bb[c] > 0.0 ? sqrt(rr[c] / bb[c]) : 0.0;
    return bad;
}

/* One step of length dt (see the section comment for the two schemes). */
static impinn_result impinn__sfem_one_step(impinn_sfem *s, double dt, impinn_error *err)
{
    const int nv = s->nv, lin = s->opt.scheme == IMPINN_SFEM_LINEARIZED;
    const double k = s->k, t_start = impinn_seconds();
    double *X0 = impinn__sw(s, IMPINN__SW_X, 0), *X1 = impinn__sw(s, IMPINN__SW_X, 1);
    double *B0 = impinn__sw(s, IMPINN__SW_B, 0), *B1 = impinn__sw(s, IMPINN__SW_B, 1);
    double *D0 = impinn__sw(s, IMPINN__SW_D, 0), *D1 = impinn__sw(s, IMPINN__SW_D, 1);
    double *I0 = impinn__sw(s, IMPINN__SW_ID, 0), *I1 = impinn__sw(s, IMPINN__SW_ID, 1);
    double *E0 = impinn__sw(s, IMPINN__SW_E, 0), *E1 = impinn__sw(s, IMPINN__SW_E, 1);
    const double *Md = s->M_diag ? s->M_diag : s->mass;
    const int want[2] = {1, 1};
    double a[2] = {1.0, 1.0}, bk[2], target[2] = {0, 0}, ex[2] = {0, 0}, sE[2] = {0, 0};
    double shift[2] = {0, 0}, wk[IMPINN__SFEM_HIST + 1], sR = 0.0, sA = 0.0;
    double *H[IMPINN__SFEM_HIST][2];
    int depth;
    impinn__op op;
    int i, bad, c;
    bk[0] = dt * s->Du;
    bk[1] = dt * s->Dv;
    /* Lagrange extrapolation of X at t + dt from the history X^n, X^(n-1), ... at times
       tau_0 = 0, tau_1 = -h_1, tau_2 = -h_1 - h_2, ...: w_k = prod_(m != k) (dt - tau_m) /
       (tau_k - tau_m). The history slots are a ring (hist_[0] is X^(n-1)). */
    depth = s->prev_valid_ < s->opt.extrapolate ? s->prev_valid_ : s->opt.extrapolate;
    {
        double tau[IMPINN__SFEM_HIST + 1];
        int kk, mm;
        tau[0] = 0.0;
        for (kk = 1; kk <= depth; ++kk) tau[kk] = tau[kk - 1] - s->hdt_[kk - 1];
        for (kk = 0; kk <= depth; ++kk) {
            wk[kk] = 1.0;
            for (mm = 0; mm <= depth; ++mm)
                if (mm != kk) wk[kk] *= (dt - tau[mm]) / (tau[kk] - tau[mm]);
        }
        for (kk = 0; kk < IMPINN__SFEM_HIST; ++kk) {
            H[kk][0] = impinn__sw(s, IMPINN__SW_H0 + s->hist_[kk], 0);
            H[kk][1] = impinn__sw(s, IMPINN__SW_H0 + s->hist_[kk], 1);
        }
    }
    /* pass 1: explicit parts, right-hand sides, diagonals, initial guess. rd is the implicit
       reaction on the diagonal (lumped), E = m + rd the weights of the balance
       sum_i E_i x_i = sum_i m_i X^n_i + sum_i (explicit part)_i that the step must satisfy. */
    for (i = 0; i < nv; ++i) {
        const double u = s->U[i], v = s->V[i], f = s->F[i], mi = s->mass[i];
        const double uvv = u * v * v;
        double x0, x1, rd0 = 0.0, rd1 = 0.0;
        if (!lin) {
            const double Ru = -uvv + f * (1.0 - u), Rv = uvv - (f + k) * v;
            x0 = mi * dt * Ru;
            x1 = mi * dt * Rv;
            sR += mi * Ru;
            sA += mi * fabs(Ru);
        } else {
            x0 = mi * dt * f;
            x1 = mi * dt * uvv;
            rd0 = mi * dt * (v * v + f);
            rd1 = mi * dt * (f + k);
        }
        target[0] += mi * u + x0;
        target[1] += mi * v + x1;
        B0[i] = s->M_off ? x0 : x0 + mi * u;
        B1[i] = s->M_off ? x1 : x1 + mi * v;
        E0[i] = mi + rd0;
        E1[i] = mi + rd1;
        D0[i] = Md[i] + rd0 + bk[0] * s->K_diag[i];
        D1[i] = Md[i] + rd1 + bk[1] * s->K_diag[i];
        I0[i] = 1.0 / D0[i];
        I1[i] = 1.0 / D1[i];
        {
            double g0 = wk[0] * u, g1 = wk[0] * v;
            for (c = 0; c < depth; ++c) {
                g0 += wk[c + 1] * H[c][0][i];
                g1 += wk[c + 1] * H[c][1][i];
            }
            X0[i] = g0;
            X1[i] = g1;
        }
        sE[0] += E0[i];
        sE[1] += E1[i];
    }
    if (s->M_off) { /* B += M_c X^n (consistent mass) */
        const int *rp = s->row_ptr, *col = s->col;
        for (i = 0; i < nv; ++i) {
            double m0 = s->M_diag[i] * s->U[i], m1 = s->M_diag[i] * s->V[i];
            int e;
            for (e = rp[i]; e < rp[i + 1]; ++e) {
                m0 += s->M_off[e] * s->U[col[e]];
                m1 += s->M_off[e] * s->V[col[e]];
            }
            B0[i] += m0;
            B1[i] += m1;
        }
    }
    impinn__sfem_op(s, a, bk, &op);
    bad = impinn__sfem_cg2(s, &op, want, s->last_iters, s->last_resid);
    /* exact balance: shift x_c by the constant that makes sum E x = target (K 1 = 0, so the
       shift changes A x only by E-weighted constants) */
    for (i = 0; i < nv; ++i) { /* E > 0: a NaN or Inf anywhere in X shows in ex */
        ex[0] += E0[i] * X0[i];
        ex[1] += E1[i] * X1[i];
    }
    if (s->opt.mass_fix)
        for (c = 0; c < 2; ++c) shift[c] = (target[c] - ex[c]) / sE[c];
    if (bad || !impinn__finite(ex[0]) || !impinn__finite(ex[1]) || !impinn__finite(shift[0]) ||
        !impinn__finite(shift[1]))
        return impinn__fail(err, IMPINN_ERR_NUMERIC,
                            "impinn_sfem_step: t = %g: %s; state kept at the start of the step",
                            s->t, bad ? "CG breakdown (matrix not positive definite)"
                                      : "the fields became NaN or Inf");
    /* the oldest history slot receives X^n and becomes hist_[0] */
    {
        int oldest = s->hist_[IMPINN__SFEM_HIST - 1], q;
        for (q = IMPINN__SFEM_HIST - 1; q > 0; --q) {
            s->hist_[q] = s->hist_[q - 1];
            s->hdt_[q] = s->hdt_[q - 1];
        }
        s->hist_[0] = oldest;
        s->hdt_[0] = dt;
        H[0][0] = impinn__sw(s, IMPINN__SW_H0 + oldest, 0);
        H[0][1] = impinn__sw(s, IMPINN__SW_H0 + oldest, 1);
    }
    for (i = 0; i < nv; ++i) {
        double un = X0[i] + shift[0], vn = X1[i] + shift[1];
        if (lin) {
            const double v = s->V[i], f = s->F[i], Ru = f - (v * v + f) * un;
            sR += s->mass[i] * Ru;
            sA += s->mass[i] * fabs(Ru);
        }
        H[0][0][i] = s->U[i];
        H[0][1][i] = s->V[i];
        s->U[i] = un;
        s->V[i] = vn;
    }
    s->reaction += dt * sR;
    s->reaction_abs += dt * sA;
    if (s->prev_valid_ < IMPINN__SFEM_HIST) s->prev_valid_++;
    s->t += dt;
    s->steps++;
    s->total_iters += s->last_iters[0] + s->last_iters[1];
    s->last_step_seconds = impinn_seconds() - t_start;
    s->total_step_seconds += s->last_step_seconds;
    return IMPINN_OK;
}

IMPINN_DEF impinn_result impinn_sfem_step(impinn_sfem *s, int steps, impinn_error *err)
{
    int q;
    impinn_result r;
    if (!s || !s->w_) return impinn__fail(err, IMPINN_ERR_ARGUMENT, "impinn_sfem_step: no solver");
    if (steps < 0)
        return impinn__fail(err, IMPINN_ERR_ARGUMENT, "impinn_sfem_step: steps = %d < 0", steps);
    for (q = 0; q < steps; ++q)
        if ((r = impinn__sfem_one_step(s, s->opt.dt, err)) != IMPINN_OK) return r;
    impinn__ok(err);
    return IMPINN_OK;
}

IMPINN_DEF impinn_result impinn_sfem_advance_to(impinn_sfem *s, double t_end, impinn_error *err)
{
    impinn_result r;
    if (!s || !s->w_)
        return impinn__fail(err, IMPINN_ERR_ARGUMENT, "impinn_sfem_advance_to: no solver");
    if (!impinn__finite(t_end) || t_end < s->t)
        return impinn__fail(err, IMPINN_ERR_ARGUMENT,
                            "impinn_sfem_advance_to: t_end = %g (need finite, >= t = %g)", t_end,
                            s->t);
    /* the last step is shortened to land on t_end; a remainder below 1e-9 dt is dropped so
       round-off in t never costs a tiny extra step */
    while (t_end - s->t > 1e-9 * s->opt.dt) {
        double dt = t_end - s->t < s->opt.dt * (1.0 + 1e-9) ? t_end - s->t : s->opt.dt;
        if ((r = impinn__sfem_one_step(s, dt, err)) != IMPINN_OK) return r;
    }
    s->t = t_end;
    impinn__ok(err);
    return IMPINN_OK;
}

IMPINN_DEF impinn_result impinn_sfem_set_state(impinn_sfem *s, double t, const double *U,
                                               const double *V, impinn_error *err)
{
    int i;
    double m0 = 0.0;
    if (!s || !s->w_ || !U || !V)
        return impinn__fail(err, IMPINN_ERR_ARGUMENT, "impinn_sfem_set_state: NULL argument");
    if (!impinn__finite(t))
        return impinn__fail(err, IMPINN_ERR_ARGUMENT, "impinn_sfem_set_state: t is not finite");
    for (i = 0; i < s->nv; ++i)
        if (!impinn__finite(U[i]) || !impinn__finite(V[i]))
            return impinn__fail(err, IMPINN_ERR_NUMERIC,
                                "impinn_sfem_set_state: vertex %d: U or V is not finite", i);
    for (i = 0; i < s->nv; ++i) {
        s->U[i] = U[i];
        s->V[i] = V[i];
        m0 += s->mass[i] * U[i];
    }
    s->t = t;
    s->mass0 = m0;
    s->reaction = s->reaction_abs = 0.0;
    s->prev_valid_ = 0;
    impinn__ok(err);
    return IMPINN_OK;
}

IMPINN_DEF impinn_sfem_balance impinn_sfem_mass_balance(const impinn_sfem *s)
{
    impinn_sfem_balance b;
    int i;
    memset(&b, 0, sizeof b);
    b.t = s->t;
    for (i = 0; i < s->nv; ++i) {
        b.mass += s->mass[i] * s->U[i];
        b.mass_V += s->mass[i] * s->V[i];
    }
    b.drift = b.mass - s->mass0;
    b.reaction = s->reaction;
    b.residual = b.drift - b.reaction;
    b.residual_rel = s->reaction_abs > 0.0 ? b.residual / s->reaction_abs : 0.0;
    return b;
}

/* Barycentric interpolation in the parametric triangle of the lifted grid: cell (i,j) with
   local (x,y) in [0,1]^2; x >= y is the triangle (a, b, c), else (a, c, d). */
IMPINN_DEF double impinn_sfem_interpolate(const impinn_sfem *s, const double *f, double u,
                                          double v)
{
    const int n = s->n;
    double x, y, fa, fc;
    int i, j, a;
    if (!(u > 0.0)) u = 0.0; /* also maps NaN to 0 */
    if (!(v > 0.0)) v = 0.0;
    if (u > 1.0) u = 1.0;
    if (v > 1.0) v = 1.0;
    x = u * (n - 1);
    y = v * (n - 1);
    i = (int)x;
    j = (int)y;
    if (i > n - 2) i = n - 2;
    if (j > n - 2) j = n - 2;
    x -= i;
    y -= j;
    a = j * n + i;
    fa = f[a];
    fc = f[a + n + 1];
    if (x >= y) return (1.0 - x) * fa + (x - y) * f[a + 1] + y * fc;
    return (1.0 - y) * fa + (y - x) * f[a + n] + x * fc;
}

IMPINN_DEF void impinn_sfem_eval(const impinn_sfem *s, double u, double v, double *U, double *V)
{
    if (U) *U = impinn_sfem_interpolate(s, s->U, u, v);
    if (V) *V = impinn_sfem_interpolate(s, s->V, u, v);
}

IMPINN_DEF void impinn_sfem_apply(const impinn_sfem *s, double a, double b, const double *x,
                                  double *y)
{
    int i, e;
    for (i = 0; i < s->nv; ++i) {
        double sk = 0.0, sm = 0.0;
        for (e = s->row_ptr[i]; e < s->row_ptr[i + 1]; ++e) {
            sk += s->K_off[e] * x[s->col[e]];
            if (s->M_off) sm += s->M_off[e] * x[s->col[e]];
        }
        y[i] = a * ((s->M_diag ? s->M_diag[i] : s->mass[i]) * x[i] + sm) +
               b * (s->K_diag[i] * x[i] + sk);
    }
}

IMPINN_DEF impinn_result impinn_sfem_solve(impinn_sfem *s, double a, double b, const double *rhs,
                                           double *x, impinn_cg_info *info, impinn_error *err)
{
    double *X, *B, *D, *iD, ac[2], bc[2], res[2];
    const double *Md;
    const int want[2] = {1, 0}; /* component 1 idle */
    impinn__op op;
    int i, its[2], bad;
    if (!s || !s->w_ || !rhs || !x)
        return impinn__fail(err, IMPINN_ERR_ARGUMENT, "impinn_sfem_solve: NULL argument");
    if (!impinn__finite(a) || !impinn__finite(b) || a <= 0.0 || b < 0.0)
        return impinn__fail(err, IMPINN_ERR_ARGUMENT,
                            "impinn_sfem_solve: need a > 0 and b >= 0 (a = %g, b = %g)", a, b);
    X = impinn__sw(s, IMPINN__SW_X, 0);
    B = impinn__sw(s, IMPINN__SW_B, 0);
    D = impinn__sw(s, IMPINN__SW_D, 0);
    iD = impinn__sw(s, IMPINN__SW_ID, 0);
    Md = s->M_diag ? s->M_diag : s->mass;
    for (i = 0; i < s->nv; ++i) {
        X[i] = x[i];
        B[i] = rhs[i];
        D[i] = a * Md[i] + b * s->K_diag[i];
        iD[i] = 1.0 / D[i];
    }
    ac[0] = ac[1] = a;
    bc[0] = bc[1] = b;
    impinn__sfem_op(s, ac, bc, &op);
    bad = impinn__sfem_cg2(s, &op, want, its, res);
    for (i = 0; i < s->nv; ++i) x[i] = X[i];
    if (info) {
        info->iterations = its[0];
        info->residual = res[0];
    }
    /* the step rebuilds X, B, D, ID; the extrapolation history XP is untouched */
    if (bad) return impinn__fail(err, IMPINN_ERR_NUMERIC, "impinn_sfem_solve: CG breakdown");
    impinn__ok(err);
    return IMPINN_OK;
}

/* ------------------------------------------------------------------------------------------
   6. Metrics
   ------------------------------------------------------------------------------------------ */

IMPINN_DEF impinn_result impinn_metric_grid_init(impinn_metric_grid *g, const impinn_scene *scene,
                                                 int n, impinn_error *err)
{
    size_t np;
    int i, j;
    double area = 0.0;
    if (!g || !scene)
        return impinn__fail(err, IMPINN_ERR_ARGUMENT, "impinn_metric_grid_init: NULL argument");
    if (n < 2 || n > 8192)
        return impinn__fail(err, IMPINN_ERR_RANGE,
                            "impinn_metric_grid_init: n = %d cells per side (need 2..8192)", n);
    memset(g, 0, sizeof *g);
    np = (size_t)n * (size_t)n;
    g->u = IMPINN__CAST(double *, impinn__calloc(np, sizeof(double)));
    g->v = IMPINN__CAST(double *, impinn__calloc(np, sizeof(double)));
    g->w = IMPINN__CAST(double *, impinn__calloc(np, sizeof(double)));
    g->F = IMPINN__CAST(double *, impinn__calloc(np, sizeof(double)));
    if (!g->u || !g->v || !g->w || !g->F) {
        impinn_metric_grid_free(g);
        return impinn__fail(err, IMPINN_ERR_NOMEM, "impinn_metric_grid_init: out of memory");
    }
    g->n = n;
    for (j = 0; j < n; ++j)
        for (i = 0; i < n; ++i) {
            size_t p = (size_t)j * n + i;
            impinn_geom geo;
            g->u[p] = (i + 0.5) / n;
            g->v[p] = (j + 0.5) / n;
            impinn_geometry(scene, g->u[p], g->v[p], &geo);
            g->w[p] = geo.sqrt_g / ((double)n * n); /* midpoint rule for dM = W du dv */
            g->F[p] = impinn_feed_rate(scene, g->u[p], g->v[p]);
            area += g->w[p];
        }
    if (!impinn__finite(area)) {
        impinn_metric_grid_free(g);
        return impinn__fail(err, IMPINN_ERR_NUMERIC, "impinn_metric_grid_init: metric not finite");
    }
    g->area = area;
    impinn__ok(err);
    return IMPINN_OK;
}

IMPINN_DEF void impinn_metric_grid_free(impinn_metric_grid *g)
{
    if (!g) return;
    IMPINN_FREE(g->u);
    IMPINN_FREE(g->v);
    IMPINN_FREE(g->w);
    IMPINN_FREE(g->F);
    memset(g, 0, sizeof *g);
}

IMPINN_DEF double impinn_rel_l2(const double *a, const double *b, const impinn_metric_grid *g)
{
    double num = 0.0, den = 0.0;
    size_t p, np = (size_t)g->n * (size_t)g->n;
    for (p = 0; p < np; ++p) {
        double d = a[p] - b[p];
        num += g->w[p] * d * d;
        den += g->w[p] * b[p] * b[p];
    }
    if (num == 0.0) return 0.0;
    return den > 0.0 ? sqrt(num / den) : (num == num ? HUGE_VAL : num);
}

IMPINN_DEF double impinn_metric_integral(const double *f, const impinn_metric_grid *g)
{
    double sum = 0.0;
    size_t p, np = (size_t)g->n * (size_t)g->n;
    for (p = 0; p < np; ++p) sum += g->w[p] * f[p];
    return sum;
}

IMPINN_DEF void impinn_sfem_sample(const impinn_sfem *s, const impinn_metric_grid *g, double *U,
                                   double *V)
{
    size_t p, np = (size_t)g->n * (size_t)g->n;
    for (p = 0; p < np; ++p) {
        if (U) U[p] = impinn_sfem_interpolate(s, s->U, g->u[p], g->v[p]);
        if (V) V[p] = impinn_sfem_interpolate(s, s->V, g->u[p], g->v[p]);
    }
}

IMPINN_DEF void impinn_mass_balance_init(impinn_mass_balance *mb)
{
    if (mb) memset(mb, 0, sizeof *mb);
}

IMPINN_DEF impinn_result impinn_mass_balance_add(impinn_mass_balance *mb,
                                                 const impinn_metric_grid *g, double t,
                                                 const double *U, const double *V,
                                                 impinn_error *err)
{
    double mass = 0.0, R = 0.0, A = 0.0;
    size_t p, np;
    if (!mb || !g || !U || !V || !g->w)
        return impinn__fail(err, IMPINN_ERR_ARGUMENT, "impinn_mass_balance_add: NULL argument");
    if (!impinn__finite(t) || (mb->count > 0 && !(t > mb->t)))
        return impinn__fail(err, IMPINN_ERR_ARGUMENT,
                            "impinn_mass_balance_add: t = %g (need finite and > last t = %g)", t,
                            mb->t);
    np = (size_t)g->n * (size_t)g->n;
    for (p = 0; p < np; ++p) {
        double u = U[p], v = V[p], Ru = -u * v * v + g->F[p] * (1.0 - u);
        mass += g->w[p] * u;
        R += g->w[p] * Ru;
        A += g->w[p] * fabs(Ru);
    }
    if (!impinn__finite(mass) || !impinn__finite(R))
        return impinn__fail(err, IMPINN_ERR_NUMERIC,
                            "impinn_mass_balance_add: t = %g: U or V holds NaN/Inf", t);
    if (mb->count == 0) {
        mb->t0 = t;
        mb->mass0 = mass;
    } else {
        double h = t - mb->t; /* trapezoid in time */
        mb->reaction += 0.5 * h * (R + mb->R_last);
        mb->reaction_abs += 0.5 * h * (A + mb->A_last);
    }
    mb->count++;
    mb->t = t;
    mb->mass = mass;
    mb->drift = mass - mb->mass0;
    mb->residual = mb->drift - mb->reaction;
    mb->residual_rel = mb->reaction_abs > 0.0 ? mb->residual / mb->reaction_abs : 0.0;
    mb->R_last = R;
    mb->A_last = A;
    impinn__ok(err);
    return IMPINN_OK;
}
