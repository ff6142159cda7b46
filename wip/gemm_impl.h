/* The reference loop, the built-in blocked GEMM, the cblas wrapper and the IMPINN_GEMM choice.

   Built-in kernel (Goto/BLIS scheme, row-major):
     C rows are cut into super blocks of MO rows (their A rows and C rows stay in L2), K into
     equal chunks of at most KC, N into blocks of NC columns. Per (chunk, block) the slice
     op(B)[kc x nc] is packed into NR-wide zero-padded panels, and the micro-kernel computes
     an MR x NR register tile of C, reading A in place (rows, or columns when transA; the
     portable build packs row panels) and B from the panel. Edge tiles run the same kernel on
     a packed A edge panel and/or a local C tile. So every C element gets the same operations
     wherever it lies: with acc_q = sum over p in chunk q, in order of p (fused multiply-add),
       C = alpha acc_0 + beta C,  then  C = alpha acc_q + C  for q = 1, 2, ...
     and the result does not depend on how rows are split between threads. Workspace: at most
     about 62 KiB of stack (float, AVX-512), no heap. Very small N (<= 8, A not transposed:
     the output head) takes dot products along K instead, 4 rows x 2 columns at a time. */

IMPINN_DEF void impinn_gemm_naive(int transA, int transB, int M, int N, int K, impinn_real alpha,
                                  const impinn_real *A, int lda, const impinn_real *B, int ldb,
                                  impinn_real beta, impinn_real *C, int ldc)
{
    int i, j, p;
    for (i = 0; i < M; ++i) {
        for (j = 0; j < N; ++j) {
            double acc = 0.0, c;
            for (p = 0; p < K; ++p) {
                double a = transA ? A[(size_t)p * lda + i] : A[(size_t)i * lda + p];
                double b = transB ? B[(size_t)j * ldb + p] : B[(size_t)p * ldb + j];
                acc += a * b;
            }
            /* beta == 0: C is not read (it may hold NaN) */
            c = beta == 0 ? 0.0 : (double)beta * (double)C[(size_t)i * ldc + j];
            C[(size_t)i * ldc + j] = (impinn_real)((double)alpha * acc + c);
        }
    }
}

/* C = beta C for an M x N block (K = 0 or alpha = 0); beta == 0 writes zeros without reading. */
static void impinn__gemm_scale(int M, int N, impinn_real beta, impinn_real *C, int ldc)
{
    int i, j;
    for (i = 0; i < M; ++i) {
        impinn_real *c = C + (size_t)i * ldc;
        if (beta == 0)
            for (j = 0; j < N; ++j) c[j] = 0;
        else if (beta != 1)
            for (j = 0; j < N; ++j) c[j] *= beta;
    }
}

/* ---- Instruction set and register blocking -------------------------------------------- */

#if defined(__AVX512F__) && defined(__FMA__)
#define IMPINN__GEMM_ISA 2
#define IMPINN__GEMM_BUILTIN_NAME "builtin-avx512"
#elif defined(__AVX2__) && defined(__FMA__)
#define IMPINN__GEMM_ISA 1
#define IMPINN__GEMM_BUILTIN_NAME "builtin-avx2"
#else
#define IMPINN__GEMM_ISA 0
#define IMPINN__GEMM_BUILTIN_NAME "builtin"
#endif

#if IMPINN__GEMM_ISA
#include <immintrin.h>
#endif

/* INLINE: the kernel body, specialized at each call. NOINLINE: the two drivers, whose ~60 and
   ~32 KiB stack buffers must not add up in one inlined frame. */
#if defined(__GNUC__) || defined(__clang__)
#define IMPINN__GEMM_INLINE static inline __attribute__((always_inline))
#define IMPINN__GEMM_NOINLINE static __attribute__((noinline))
#elif defined(_MSC_VER)
#define IMPINN__GEMM_INLINE static __forceinline
#define IMPINN__GEMM_NOINLINE static __declspec(noinline)
#else
#define IMPINN__GEMM_INLINE static
#define IMPINN__GEMM_NOINLINE static
#endif

/* impinn__v: one SIMD register of reals, VL lanes. A micro-tile is MR rows x NR = 2 VL
   columns: AVX-512 14 x 2 accumulators (28 of 32 zmm), AVX2 6 x 2 (12 of 16 ymm). */
#if IMPINN__GEMM_ISA == 2 && defined(IMPINN_DOUBLE)
typedef __m512d impinn__v;
#define IMPINN__VL 8
#define IMPINN__VLOAD _mm512_loadu_pd
#define IMPINN__VSTORE _mm512_storeu_pd
#define IMPINN__VSET1 _mm512_set1_pd
#define IMPINN__VFMA _mm512_fmadd_pd
#define IMPINN__VMUL _mm512_mul_pd
#define IMPINN__VZERO _mm512_setzero_pd
#define IMPINN__VHSUM impinn__gemm_hsum
/* Lane sum by a fixed tree. (_mm512_reduce_add_* trips -Wmaybe-uninitialized in g++ 12; the
   zero-masked extracts below have no undefined source operand.) */
IMPINN__GEMM_INLINE double impinn__gemm_hsum(__m512d v)
{
    __m256d h = _mm256_add_pd(_mm512_maskz_extractf64x4_pd(0xF, v, 0),
                              _mm512_maskz_extractf64x4_pd(0xF, v, 1));
    __m128d s = _mm_add_pd(_mm256_castpd256_pd128(h), _mm256_extractf128_pd(h, 1));
    return _mm_cvtsd_f64(_mm_add_sd(s, _mm_unpackhi_pd(s, s)));
}
#elif IMPINN__GEMM_ISA == 2
typedef __m512 impinn__v;
#define IMPINN__VL 16
#define IMPINN__VLOAD _mm512_loadu_ps
#define IMPINN__VSTORE _mm512_storeu_ps
#define IMPINN__VSET1 _mm512_set1_ps
#define IMPINN__VFMA _mm512_fmadd_ps
#define IMPINN__VMUL _mm512_mul_ps
#define IMPINN__VZERO _mm512_setzero_ps
#define IMPINN__VHSUM impinn__gemm_hsum
IMPINN__GEMM_INLINE float impinn__gemm_hsum(__m512 v) /* see the double version */
{
    __m128 lo = _mm_add_ps(_mm512_maskz_extractf32x4_ps(0xF, v, 0),
                           _mm512_maskz_extractf32x4_ps(0xF, v, 1));
    __m128 hi = _mm_add_ps(_mm512_maskz_extractf32x4_ps(0xF, v, 2),
                           _mm512_maskz_extractf32x4_ps(0xF, v, 3));
    __m128 s = _mm_add_ps(lo, hi);
    s = _mm_add_ps(s, _mm_movehl_ps(s, s));
    return _mm_cvtss_f32(_mm_add_ss(s, _mm_shuffle_ps(s, s, 1)));
}
#elif IMPINN__GEMM_ISA == 1 && defined(IMPINN_DOUBLE)
typedef __m256d impinn__v;
#define IMPINN__VL 4
#define IMPINN__VLOAD _mm256_loadu_pd
#define IMPINN__VSTORE _mm256_storeu_pd
#define IMPINN__VSET1 _mm256_set1_pd
#define IMPINN__VFMA _mm256_fmadd_pd
#define IMPINN__VMUL _mm256_mul_pd
#define IMPINN__VZERO _mm256_setzero_pd
#define IMPINN__VHSUM impinn__gemm_hsum
IMPINN__GEMM_INLINE double impinn__gemm_hsum(__m256d v)
{
    __m128d s = _mm_add_pd(_mm256_castpd256_pd128(v), _mm256_extractf128_pd(v, 1));
    return _mm_cvtsd_f64(_mm_add_sd(s, _mm_unpackhi_pd(s, s)));
}
#elif IMPINN__GEMM_ISA == 1
typedef __m256 impinn__v;
#define IMPINN__VL 8
#define IMPINN__VLOAD _mm256_loadu_ps
#define IMPINN__VSTORE _mm256_storeu_ps
#define IMPINN__VSET1 _mm256_set1_ps
#define IMPINN__VFMA _mm256_fmadd_ps
#define IMPINN__VMUL _mm256_mul_ps
#define IMPINN__VZERO _mm256_setzero_ps
#define IMPINN__VHSUM impinn__gemm_hsum
IMPINN__GEMM_INLINE float impinn__gemm_hsum(__m256 v)
{
    __m128 s = _mm_add_ps(_mm256_castps256_ps128(v), _mm256_extractf128_ps(v, 1));
    s = _mm_add_ps(s, _mm_movehl_ps(s, s));
    return _mm_cvtss_f32(_mm_add_ss(s, _mm_shuffle_ps(s, s, 1)));
}
#else
typedef impinn_real impinn__v; /* portable: one lane (used by the dot-product path) */
#define IMPINN__VL 1
#define IMPINN__VLOAD(p) (*(p))
#define IMPINN__VFMA(x, y, z) ((x) * (y) + (z))
#define IMPINN__VZERO() ((impinn_real)0)
#define IMPINN__VHSUM(x) (x)
#endif

#if IMPINN__GEMM_ISA == 2
#define IMPINN__GEMM_MR 14
#define IMPINN__GEMM_ROWS(X) X(0) X(1) X(2) X(3) X(4) X(5) X(6) X(7) X(8) X(9) X(10) X(11) \
    X(12) X(13)
#elif IMPINN__GEMM_ISA == 1
#define IMPINN__GEMM_MR 6
#define IMPINN__GEMM_ROWS(X) X(0) X(1) X(2) X(3) X(4) X(5)
#else
#define IMPINN__GEMM_MR 4 /* portable: 4 x 8 (float) or 4 x 4 (double) scalar accumulators */
#define IMPINN__GEMM_ROWS(X) X(0) X(1) X(2) X(3)
#endif

/* The portable kernel is vectorized (by gcc) only when it reads A by columns: there A's row
   panels are packed too. */
#define IMPINN__GEMM_PACK_ROWS (!IMPINN__GEMM_ISA)

#if IMPINN__GEMM_ISA
#define IMPINN__GEMM_NR (2 * IMPINN__VL)
#elif defined(IMPINN_DOUBLE)
#define IMPINN__GEMM_NR 4
#else
#define IMPINN__GEMM_NR 8
#endif

/* Cache blocking. The packed B slice (KC x NC) is 48 KiB (float) or 32 KiB (double); with the
   A edge panel and a C tile the stack workspace stays near 60 KiB. NC is a multiple of NR. */
#ifdef IMPINN_DOUBLE
#define IMPINN__GEMM_KC 128
#define IMPINN__GEMM_NC 32
#else
#define IMPINN__GEMM_KC 192
#define IMPINN__GEMM_NC 64
#endif
#define IMPINN__GEMM_L2 (384 * 1024) /* bytes of A rows a super block may keep in L2 */
#define IMPINN__GEMM_SMALL_N 8       /* N up to this (and transA = 0): dot-product path */
/* K chunk of the dot-product path when op(B) columns are packed: SMALL_N x DOT_KC = 32 KiB */
#define IMPINN__GEMM_DOT_KC (4096 / sizeof(impinn_real))

/* 64-byte aligned pointer into a stack array that has 64 spare bytes. */
#define IMPINN__GEMM_ALIGN(buf) ((impinn_real *)(((uintptr_t)(buf) + 63) & ~(uintptr_t)63))
#define IMPINN__GEMM_PAD (64 / sizeof(impinn_real))

/* ---- Micro-kernel ---------------------------------------------------------------------
   acc(i,j) = sum_{p<kc} a(i,p) b[p NR + j]  for i < rows, j < NR, with a(i,p) = a[i rsa + p csa]
   c(i,j) = alpha acc + beta c   (beta == 0: c is not read; beta == 1: alpha acc + c).
   rows (<= MR) is a constant at each call site, so unused rows compile away; each row gets the
   same operations whatever `rows` is. */

#if IMPINN__GEMM_ISA
IMPINN__GEMM_INLINE void impinn__gemm_kernel(int rows, int kc, const impinn_real *a,
                                             size_t rsa, size_t csa, const impinn_real *b,
                                             impinn_real *c, size_t ldc, impinn_real alpha,
                                             impinn_real beta)
{
    int p;
    impinn__v va;
#define IMPINN__K_DECL(i) impinn__v c##i##l = IMPINN__VZERO(), c##i##h = IMPINN__VZERO();
    IMPINN__GEMM_ROWS(IMPINN__K_DECL)
#undef IMPINN__K_DECL
    for (p = 0; p < kc; ++p) {
        impinn__v b0 = IMPINN__VLOAD(b), b1 = IMPINN__VLOAD(b + IMPINN__VL);
#define IMPINN__K_FMA(i)                                                                      \
    if ((i) < rows) {                                                                         \
        impinn__v ai = IMPINN__VSET1(a[(i) * rsa]);                                           \
        c##i##l = IMPINN__VFMA(ai, b0, c##i##l);                                              \
        c##i##h = IMPINN__VFMA(ai, b1, c##i##h);                                              \
    }
        IMPINN__GEMM_ROWS(IMPINN__K_FMA)
#undef IMPINN__K_FMA
        a += csa;
        b += IMPINN__GEMM_NR;
    }
    va = IMPINN__VSET1(alpha);
    if (beta == 0) {
#define IMPINN__K_ST(i)                                                                       \
    if ((i) < rows) {                                                                         \
        IMPINN__VSTORE(c + (i) * ldc, IMPINN__VMUL(va, c##i##l));                             \
        IMPINN__VSTORE(c + (i) * ldc + IMPINN__VL, IMPINN__VMUL(va, c##i##h));                \
    }
        IMPINN__GEMM_ROWS(IMPINN__K_ST)
#undef IMPINN__K_ST
    } else if (beta == 1) {
#define IMPINN__K_ST(i)                                                                       \
    if ((i) < rows) {                                                                         \
        impinn_real *ci = c + (i) * ldc;                                                      \
        IMPINN__VSTORE(ci, IMPINN__VFMA(va, c##i##l, IMPINN__VLOAD(ci)));                     \
        IMPINN__VSTORE(ci + IMPINN__VL,                                                       \
                       IMPINN__VFMA(va, c##i##h, IMPINN__VLOAD(ci + IMPINN__VL)));            \
    }
        IMPINN__GEMM_ROWS(IMPINN__K_ST)
#undef IMPINN__K_ST
    } else {
        impinn__v vb = IMPINN__VSET1(beta);
#define IMPINN__K_ST(i)                                                                       \
    if ((i) < rows) {                                                                         \
        impinn_real *ci = c + (i) * ldc;                                                      \
        IMPINN__VSTORE(ci, IMPINN__VFMA(va, c##i##l, IMPINN__VMUL(vb, IMPINN__VLOAD(ci))));   \
        IMPINN__VSTORE(ci + IMPINN__VL,                                                       \
                       IMPINN__VFMA(va, c##i##h,                                              \
                                    IMPINN__VMUL(vb, IMPINN__VLOAD(ci + IMPINN__VL))));       \
    }
        IMPINN__GEMM_ROWS(IMPINN__K_ST)
#undef IMPINN__K_ST
    }
}
#else
/* Portable: MR x NR scalar accumulators written out one by one, so that they live in registers
   and the compiler's SLP vectorizer (gcc -O2) packs each row into SIMD registers. */
#ifdef IMPINN_DOUBLE
#define IMPINN__GEMM_COLS(X, i) X(i, 0) X(i, 1) X(i, 2) X(i, 3)
#else
#define IMPINN__GEMM_COLS(X, i) X(i, 0) X(i, 1) X(i, 2) X(i, 3) X(i, 4) X(i, 5) X(i, 6) X(i, 7)
#endif
IMPINN__GEMM_INLINE void impinn__gemm_kernel(int rows, int kc, const impinn_real *a,
                                             size_t rsa, size_t csa, const impinn_real *b,
                                             impinn_real *c, size_t ldc, impinn_real alpha,
                                             impinn_real beta)
{
    int p;
#define IMPINN__K_DECL1(i, j) impinn_real c##i##_##j = 0;
#define IMPINN__K_DECL(i) IMPINN__GEMM_COLS(IMPINN__K_DECL1, i)
    IMPINN__GEMM_ROWS(IMPINN__K_DECL)
    for (p = 0; p < kc; ++p) {
#define IMPINN__K_FMA1(i, j) c##i##_##j += a##i * b[j];
#define IMPINN__K_FMA(i)                                                                      \
    if ((i) < rows) {                                                                         \
        impinn_real a##i = a[(i) * rsa];                                                      \
        IMPINN__GEMM_COLS(IMPINN__K_FMA1, i)                                                  \
    }
        IMPINN__GEMM_ROWS(IMPINN__K_FMA)
        a += csa;
        b += IMPINN__GEMM_NR;
    }
#define IMPINN__K_ROW(i)                                                                      \
    if ((i) < rows) {                                                                         \
        IMPINN__GEMM_COLS(IMPINN__K_ST, i)                                                    \
    }
    if (beta == 0) {
#define IMPINN__K_ST(i, j) c[(i) * ldc + (j)] = alpha * c##i##_##j;
        IMPINN__GEMM_ROWS(IMPINN__K_ROW)
#undef IMPINN__K_ST
    } else if (beta == 1) {
#define IMPINN__K_ST(i, j) c[(i) * ldc + (j)] = alpha * c##i##_##j + c[(i) * ldc + (j)];
        IMPINN__GEMM_ROWS(IMPINN__K_ROW)
#undef IMPINN__K_ST
    } else {
#define IMPINN__K_ST(i, j) c[(i) * ldc + (j)] = alpha * c##i##_##j + beta * c[(i) * ldc + (j)];
        IMPINN__GEMM_ROWS(IMPINN__K_ROW)
#undef IMPINN__K_ST
    }
#undef IMPINN__K_DECL1
#undef IMPINN__K_DECL
#undef IMPINN__K_FMA1
#undef IMPINN__K_FMA
#undef IMPINN__K_ROW
}
#endif

/* The two A layouts the kernel reads: rows (A as stored, a(i,p) = a[i lda + p]) and columns
   (A^T as stored, or a packed edge panel: a(i,p) = a[p lda + i]); edge panels of at most 4
   rows (M = 2 output head, M = 128 = 9 x 14 + 2) run a 4-row kernel. */
static void impinn__gemm_micro_rows(int kc, const impinn_real *a, size_t lda,
                                    const impinn_real *b, impinn_real *c, size_t ldc,
                                    impinn_real alpha, impinn_real beta)
{
    impinn__gemm_kernel(IMPINN__GEMM_MR, kc, a, lda, 1, b, c, ldc, alpha, beta);
}

static void impinn__gemm_micro_cols(int kc, const impinn_real *a, size_t lda,
                                    const impinn_real *b, impinn_real *c, size_t ldc,
                                    impinn_real alpha, impinn_real beta)
{
    impinn__gemm_kernel(IMPINN__GEMM_MR, kc, a, 1, lda, b, c, ldc, alpha, beta);
}

static void impinn__gemm_micro_edge(int mr, int kc, const impinn_real *a, size_t lda,
                                    const impinn_real *b, impinn_real *c, size_t ldc,
                                    impinn_real alpha, impinn_real beta)
{
    if (mr <= 4 && IMPINN__GEMM_MR > 4)
        impinn__gemm_kernel(4, kc, a, 1, lda, b, c, ldc, alpha, beta);
    else
        impinn__gemm_kernel(IMPINN__GEMM_MR, kc, a, 1, lda, b, c, ldc, alpha, beta);
}

/* ---- Packing ------------------------------------------------------------------------- */

/* bp[q][p][jj] = op(B)(p, q NR + jj) for p < kc, q NR + jj < nc, zero beyond nc (panels are
   always NR wide). b points at op(B)(0, 0) of the slice. */
static void impinn__gemm_pack_b(int transB, int kc, int nc, const impinn_real *b, size_t ldb,
                                impinn_real *bp)
{
    const int NR = IMPINN__GEMM_NR;
    int q, p, jj;
    for (q = 0; q < nc; q += NR, bp += (size_t)kc * NR) {
        int nr = nc - q < NR ? nc - q : NR;
        if (!transB) {
            for (p = 0; p < kc; ++p) {
                const impinn_real *src = b + (size_t)p * ldb + q;
                impinn_real *dst = bp + (size_t)p * NR;
                if (nr == NR) { /* constant size: the compiler emits vector moves */
                    memcpy(dst, src, NR * sizeof *dst);
                    continue;
                }
                for (jj = 0; jj < nr; ++jj) dst[jj] = src[jj];
                for (; jj < NR; ++jj) dst[jj] = 0;
            }
        } else {
            /* op(B)(p, j) = b[j ldb + p]: read along rows of B, write panel columns */
            for (jj = 0; jj < nr; ++jj) {
                const impinn_real *src = b + (size_t)(q + jj) * ldb;
                for (p = 0; p < kc; ++p) bp[(size_t)p * NR + jj] = src[p];
            }
            for (; jj < NR; ++jj)
                for (p = 0; p < kc; ++p) bp[(size_t)p * NR + jj] = 0;
        }
    }
}

/* ep[p MR + i] = op(A)(i, p) for i < mr, zero for mr <= i < MR; a points at op(A)(0, 0). */
static void impinn__gemm_pack_a_edge(int transA, int mr, int kc, const impinn_real *a,
                                     size_t lda, impinn_real *ep)
{
    const int MR = IMPINN__GEMM_MR;
    int i, p;
    for (p = 0; p < kc; ++p, ep += MR) {
        for (i = 0; i < mr; ++i) ep[i] = transA ? a[(size_t)p * lda + i] : a[(size_t)i * lda + p];
        for (; i < MR; ++i) ep[i] = 0;
    }
}

/* ---- The blocked product for rows [m0, m1) ------------------------------------------- */

IMPINN__GEMM_NOINLINE void impinn__gemm_blocked(int transA, int transB, int m0, int m1, int N,
                                                int K, impinn_real alpha, const impinn_real *A,
                                                size_t lda, const impinn_real *B, size_t ldb,
                                                impinn_real beta, impinn_real *C, size_t ldc)
{
    enum { MR = IMPINN__GEMM_MR, NR = IMPINN__GEMM_NR, KC = IMPINN__GEMM_KC };
    enum { NC = IMPINN__GEMM_NC, PAD = IMPINN__GEMM_PAD };
    impinn_real bbuf[KC * NC + PAD], ebuf[MR * KC + PAD], tbuf[MR * NR + PAD];
    impinn_real *bp = IMPINN__GEMM_ALIGN(bbuf), *ep = IMPINN__GEMM_ALIGN(ebuf);
    impinn_real *tile = IMPINN__GEMM_ALIGN(tbuf);
    /* K in equal chunks of at most KC: a short last chunk would waste kernel calls */
    int nchunks = (K + KC - 1) / KC, kcu = (K + nchunks - 1) / nchunks;
    int mo = m1 - m0, io, jc, pc, ir, jr, i, j;
    for (i = 0; i < MR * NR; ++i) tile[i] = 0; /* its padding lanes are computed, not stored */
    if (N > NC || nchunks > 1) {
        /* The super block's A slice (mo x kc, reused for every NC block) and, with several K
           chunks, its C rows (mo x N, reused for every chunk) stay in L2. */
        size_t per_row = (size_t)kcu + (nchunks > 1 ? (size_t)N : 0);
        mo = (int)(IMPINN__GEMM_L2 / (per_row * sizeof(impinn_real))) / MR * MR;
        if (mo < 4 * MR) mo = 4 * MR;
    }
    for (io = m0; io < m1; io += mo) {
        int ie = m1 - io < mo ? m1 : io + mo;
        for (pc = 0; pc < K; pc += kcu) {
            int kc = K - pc < kcu ? K - pc : kcu;
            impinn_real bk = pc == 0 ? beta : (impinn_real)1; /* later chunks accumulate */
            int ir_edge = io + (ie - io) / MR * MR; /* the block's last, partial panel */
            if (ir_edge < ie && !IMPINN__GEMM_PACK_ROWS) /* packed once for every NC block */
                impinn__gemm_pack_a_edge(transA, ie - ir_edge, kc,
                                         transA ? A + (size_t)pc * lda + ir_edge
                                                : A + (size_t)ir_edge * lda + pc,
                                         lda, ep);
            for (jc = 0; jc < N; jc += NC) {
                int nc = N - jc < NC ? N - jc : NC;
                impinn__gemm_pack_b(transB, kc, nc,
                                    transB ? B + (size_t)jc * ldb + pc : B + (size_t)pc * ldb + jc,
                                    ldb, bp);
                for (ir = io; ir < ie; ir += MR) {
                    int mr = ie - ir < MR ? ie - ir : MR;
                    const impinn_real *a =
                        transA ? A + (size_t)pc * lda + ir : A + (size_t)ir * lda + pc;
                    int packed = mr < MR || (IMPINN__GEMM_PACK_ROWS && !transA);
                    if (packed && IMPINN__GEMM_PACK_ROWS)
                        impinn__gemm_pack_a_edge(transA, mr, kc, a, lda, ep);
#if IMPINN__GEMM_ISA
                    if (!transA && jc == 0 && ir + 2 * MR <= ie) {
                        /* The next panel's A rows come from memory on the first NC block:
                           ask for them now (a few % on the 57344-row layers). */
                        const char *nx = (const char *)(a + MR * lda);
                        size_t bytes = (size_t)kc * sizeof(impinn_real), row, off;
                        for (row = 0; row < MR; ++row, nx += lda * sizeof(impinn_real))
                            for (off = 0; off < bytes; off += 64)
                                _mm_prefetch(nx + off, _MM_HINT_T0);
                    }
#endif
                    for (jr = 0; jr < nc; jr += NR) {
                        int nr = nc - jr < NR ? nc - jr : NR;
                        const impinn_real *b = bp + (size_t)jr * kc;
                        impinn_real *c = C + (size_t)ir * ldc + jc + jr, *ct = c;
                        size_t ldt = ldc;
                        if (mr < MR || nr < NR) { /* edge: full kernel on a local tile */
                            ct = tile;
                            ldt = NR;
                            if (bk != 0)
                                for (i = 0; i < mr; ++i)
                                    for (j = 0; j < nr; ++j) tile[i * NR + j] = c[i * ldc + j];
                        }
                        if (packed)
                            impinn__gemm_micro_edge(mr, kc, ep, MR, b, ct, ldt, alpha, bk);
                        else if (transA)
                            impinn__gemm_micro_cols(kc, a, lda, b, ct, ldt, alpha, bk);
                        else
                            impinn__gemm_micro_rows(kc, a, lda, b, ct, ldt, alpha, bk);
                        if (ct == tile)
                            for (i = 0; i < mr; ++i)
                                for (j = 0; j < nr; ++j) c[i * ldc + j] = tile[i * NR + j];
                    }
                }
            }
        }
    }
}

/* s[2r + c] = sum_{p<k} a_r[p] b_c[p] for 4 rows a_r and 2 columns b_c (8 accumulators, one
   per FMA in flight), lanes summed by a fixed tree, then the k % VL tail in order. */
static void impinn__gemm_dot4x2(int k, const impinn_real *const *a, const impinn_real *b0,
                                const impinn_real *b1, impinn_real *s)
{
    impinn__v s00 = IMPINN__VZERO(), s01 = IMPINN__VZERO(), s10 = IMPINN__VZERO();
    impinn__v s11 = IMPINN__VZERO(), s20 = IMPINN__VZERO(), s21 = IMPINN__VZERO();
    impinn__v s30 = IMPINN__VZERO(), s31 = IMPINN__VZERO();
    const impinn_real *a0 = a[0], *a1 = a[1], *a2 = a[2], *a3 = a[3];
    int p, r;
    for (p = 0; p + IMPINN__VL <= k; p += IMPINN__VL) {
        impinn__v y0 = IMPINN__VLOAD(b0 + p), y1 = IMPINN__VLOAD(b1 + p), x;
        x = IMPINN__VLOAD(a0 + p);
        s00 = IMPINN__VFMA(x, y0, s00);
        s01 = IMPINN__VFMA(x, y1, s01);
        x = IMPINN__VLOAD(a1 + p);
        s10 = IMPINN__VFMA(x, y0, s10);
        s11 = IMPINN__VFMA(x, y1, s11);
        x = IMPINN__VLOAD(a2 + p);
        s20 = IMPINN__VFMA(x, y0, s20);
        s21 = IMPINN__VFMA(x, y1, s21);
        x = IMPINN__VLOAD(a3 + p);
        s30 = IMPINN__VFMA(x, y0, s30);
        s31 = IMPINN__VFMA(x, y1, s31);
    }
    s[0] = IMPINN__VHSUM(s00);
    s[1] = IMPINN__VHSUM(s01);
    s[2] = IMPINN__VHSUM(s10);
    s[3] = IMPINN__VHSUM(s11);
    s[4] = IMPINN__VHSUM(s20);
    s[5] = IMPINN__VHSUM(s21);
    s[6] = IMPINN__VHSUM(s30);
    s[7] = IMPINN__VHSUM(s31);
    for (; p < k; ++p)
        for (r = 0; r < 4; ++r) {
            s[2 * r] += a[r][p] * b0[p];
            s[2 * r + 1] += a[r][p] * b1[p];
        }
}

/* Small N, A as stored: C(i,j) = alpha dot(A row i, op(B) column j) + beta C(i,j), 4 rows x 2
   columns at a time (edge rows/columns repeat the last one and are not stored). op(B)
   columns are rows of B when transB; else they are packed in chunks of DOT_KC. */
IMPINN__GEMM_NOINLINE void impinn__gemm_small_n(int transB, int m0, int m1, int N, int K,
                                                impinn_real alpha, const impinn_real *A,
                                                size_t lda, const impinn_real *B, size_t ldb,
                                                impinn_real beta, impinn_real *C, size_t ldc)
{
    enum { KD = IMPINN__GEMM_DOT_KC, PAD = IMPINN__GEMM_PAD };
    impinn_real tbuf[IMPINN__GEMM_SMALL_N * KD + PAD], *bt = IMPINN__GEMM_ALIGN(tbuf), s[8];
    int kd = transB ? K : KD, pc, i, j, r, p;
    for (pc = 0; pc < K; pc += kd) {
        int kc = K - pc < kd ? K - pc : kd;
        impinn_real bk = pc == 0 ? beta : (impinn_real)1;
        if (!transB)
            for (p = 0; p < kc; ++p)
                for (j = 0; j < N; ++j) bt[(size_t)j * kc + p] = B[(size_t)(pc + p) * ldb + j];
        for (i = m0; i < m1; i += 4) {
            const impinn_real *a[4];
            for (r = 0; r < 4; ++r) a[r] = A + (size_t)(i + r < m1 ? i + r : m1 - 1) * lda + pc;
            for (j = 0; j < N; j += 2) {
                int j1 = j + 1 < N ? j + 1 : j;
                const impinn_real *b0 = transB ? B + (size_t)j * ldb + pc : bt + (size_t)j * kc;
                const impinn_real *b1 = transB ? B + (size_t)j1 * ldb + pc : bt + (size_t)j1 * kc;
                impinn__gemm_dot4x2(kc, a, b0, b1, s);
                for (r = 0; r < 4 && i + r < m1; ++r) {
                    impinn_real *c = C + (size_t)(i + r) * ldc + j;
                    c[0] = bk == 0 ? alpha * s[2 * r] : alpha * s[2 * r] + bk * c[0];
                    if (j1 == j) continue;
                    c[1] = bk == 0 ? alpha * s[2 * r + 1] : alpha * s[2 * r + 1] + bk * c[1];
                }
            }
        }
    }
}

/* Rows [m0, m1) of C; the path depends only on the shape, never on m0, m1. */
static void impinn__gemm_rows(int transA, int transB, int m0, int m1, int N, int K,
                              impinn_real alpha, const impinn_real *A, size_t lda,
                              const impinn_real *B, size_t ldb, impinn_real beta, impinn_real *C,
                              size_t ldc)
{
    if (!transA && N <= IMPINN__GEMM_SMALL_N) {
        impinn__gemm_small_n(transB, m0, m1, N, K, alpha, A, lda, B, ldb, beta, C, ldc);
        return;
    }
    impinn__gemm_blocked(transA, transB, m0, m1, N, K, alpha, A, lda, B, ldb, beta, C, ldc);
}

#ifdef _OPENMP
#include <omp.h>
#endif

IMPINN_DEF void impinn_gemm_builtin(int transA, int transB, int M, int N, int K, impinn_real alpha,
                                    const impinn_real *A, int lda, const impinn_real *B, int ldb,
                                    impinn_real beta, impinn_real *C, int ldc)
{
    if (M <= 0 || N <= 0) return;
    if (K <= 0 || alpha == 0) { /* op(A) op(B) is not needed (as in BLAS) */
        impinn__gemm_scale(M, N, beta, C, ldc);
        return;
    }
#ifdef _OPENMP
    {
        /* Contiguous MR-aligned row ranges, one per thread, each computed exactly as a serial
           call would: the result is the same for every thread count. */
        int panels = (M + IMPINN__GEMM_MR - 1) / IMPINN__GEMM_MR, nt = omp_get_max_threads(), t;
        if (nt > panels) nt = panels;
        if (2.0 * M * N * K < 4e6 || omp_in_parallel()) nt = 1;
        if (nt > 1) {
#pragma omp parallel for num_threads(nt) schedule(static)
            for (t = 0; t < nt; ++t) {
                int m0 = (int)((long long)panels * t / nt) * IMPINN__GEMM_MR;
                int m1 = (int)((long long)panels * (t + 1) / nt) * IMPINN__GEMM_MR;
                impinn__gemm_rows(transA, transB, m0, m1 < M ? m1 : M, N, K, alpha, A,
                                  (size_t)lda, B, (size_t)ldb, beta, C, (size_t)ldc);
            }
            return;
        }
    }
#endif
    impinn__gemm_rows(transA, transB, 0, M, N, K, alpha, A, (size_t)lda, B, (size_t)ldb, beta, C,
                      (size_t)ldc);
}

/* ---- Backend choice: the user's IMPINN_GEMM, cblas, or the built-in ------------------- */

#if defined(IMPINN_GEMM)
#define IMPINN__GEMM_NAME "user"
#elif defined(IMPINN_USE_CBLAS)
#include <cblas.h>
/* cblas with the empty cases done here (cblas rejects lda = 0 when K = 0). */
static void impinn__gemm_cblas(int transA, int transB, int M, int N, int K, impinn_real alpha,
                               const impinn_real *A, int lda, const impinn_real *B, int ldb,
                               impinn_real beta, impinn_real *C, int ldc)
{
    if (M <= 0 || N <= 0) return;
    if (K <= 0) {
        impinn__gemm_scale(M, N, beta, C, ldc);
        return;
    }
#ifdef IMPINN_DOUBLE
    cblas_dgemm(CblasRowMajor, transA ? CblasTrans : CblasNoTrans,
                transB ? CblasTrans : CblasNoTrans, M, N, K, alpha, A, lda, B, ldb, beta, C, ldc);
#else
    cblas_sgemm(CblasRowMajor, transA ? CblasTrans : CblasNoTrans,
                transB ? CblasTrans : CblasNoTrans, M, N, K, alpha, A, lda, B, ldb, beta, C, ldc);
#endif
}
#define IMPINN_GEMM impinn__gemm_cblas
#define IMPINN__GEMM_NAME "cblas"
#else
#define IMPINN_GEMM impinn_gemm_builtin
#define IMPINN__GEMM_NAME IMPINN__GEMM_BUILTIN_NAME
#endif

IMPINN_DEF void impinn_gemm(int transA, int transB, int M, int N, int K, impinn_real alpha,
                            const impinn_real *A, int lda, const impinn_real *B, int ldb,
                            impinn_real beta, impinn_real *C, int ldc)
{
    IMPINN_GEMM(transA, transB, M, N, K, alpha, A, lda, B, ldb, beta, C, ldc);
}

IMPINN_DEF const char *impinn_gemm_backend(void) { return IMPINN__GEMM_NAME; }
