/* GEMM: the built-in kernel and the compiled backend (impinn_gemm) against a reference computed
   in double from the same inputs. Every element must lie within the rounding bound
   (K + 4) eps (|alpha| sum_p |op(A)(i,p) op(B)(p,j)| + |beta C(i,j)|), the padding columns of C
   (ldc > N) must be untouched, and no NaN may appear when beta = 0 and C holds NaN. The
   padding of A and B holds NaN, so reading outside the widths shows up as a wrong result. */
#include <float.h>
#include <stdlib.h>
#ifdef _OPENMP
#include <omp.h>
#endif

typedef void (*gemm_test_fn)(int, int, int, int, int, impinn_real, const impinn_real *, int,
                             const impinn_real *, int, impinn_real, impinn_real *, int);

#define GEMM_EPS (sizeof(impinn_real) == sizeof(float) ? (double)FLT_EPSILON : DBL_EPSILON)
#define GEMM_PAD_SENTINEL 777.0

static void gemm_fill(impinn_real *x, size_t n, uint64_t seed)
{
    impinn_rng r;
    size_t i;
    impinn_rng_seed(&r, seed);
    for (i = 0; i < n; ++i) x[i] = (impinn_real)(2.0 * impinn_rng_uniform(&r) - 1.0);
}

/* A stored matrix rows x cols with row stride ld: cols..ld-1 of every row set to `pad`. */
static impinn_real *gemm_matrix(int rows, int cols, int ld, uint64_t seed, double pad)
{
    size_t n = (size_t)rows * ld + 1, i;
    impinn_real *m = (impinn_real *)malloc(n * sizeof *m);
    int r, c;
    if (!m) return NULL;
    gemm_fill(m, n, seed);
    for (r = 0; r < rows; ++r)
        for (c = cols; c < ld; ++c) m[(size_t)r * ld + c] = (impinn_real)pad;
    for (i = (size_t)rows * ld; i < n; ++i) m[i] = (impinn_real)pad;
    return m;
}

/* Runs fn on one case, compares with the double reference; returns the number of bad entries
   (and reports the first). nan_c: C starts as NaN (needs beta == 0). */
static int gemm_check(const char *what, gemm_test_fn fn, int ta, int tb, int M, int N, int K,
                      int pad, double alpha, double beta, int nan_c)
{
    int lda = (ta ? M : K) + pad, ldb = (tb ? K : N) + pad, ldc = N + pad;
    int arows = ta ? K : M, brows = tb ? N : K, i, j, p, bad = 0;
    double nanv = strtod("nan", NULL);
    impinn_real *A = gemm_matrix(arows, ta ? M : K, lda, 11, nanv);
    impinn_real *B = gemm_matrix(brows, tb ? K : N, ldb, 12, nanv);
    impinn_real *C = gemm_matrix(M, N, ldc, 13, GEMM_PAD_SENTINEL);
    impinn_real *C0 = gemm_matrix(M, N, ldc, 13, GEMM_PAD_SENTINEL);
    CHECK(A && B && C && C0);
    if (!A || !B || !C || !C0) goto done;
    if (nan_c)
        for (i = 0; i < M; ++i)
            for (j = 0; j < N; ++j) C[(size_t)i * ldc + j] = (impinn_real)nanv;
    fn(ta, tb, M, N, K, (impinn_real)alpha, A, lda, B, ldb, (impinn_real)beta, C, ldc);
    for (i = 0; i < M; ++i) {
        for (j = 0; j < ldc; ++j) {
            double got = C[(size_t)i * ldc + j], ref = 0, mag = 0, tol;
            if (j >= N) { /* padding: untouched */
                if (got != GEMM_PAD_SENTINEL && bad++ == 0)
                    CHECK_NEAR(got, GEMM_PAD_SENTINEL, 0);
                continue;
            }
            for (p = 0; p < K; ++p) {
                double a = ta ? A[(size_t)p * lda + i] : A[(size_t)i * lda + p];
                double b = tb ? B[(size_t)j * ldb + p] : B[(size_t)p * ldb + j];
                ref += a * b;
                mag += fabs(a * b);
            }
            ref *= alpha;
            mag *= fabs(alpha);
            if (beta != 0) {
                ref += beta * (double)C0[(size_t)i * ldc + j];
                mag += fabs(beta * (double)C0[(size_t)i * ldc + j]);
            }
            tol = (K + 4) * GEMM_EPS * mag + 1e-300;
            if (!(fabs(got - ref) <= tol) && bad++ == 0) {
                printf("    %s: ta=%d tb=%d M=%d N=%d K=%d pad=%d alpha=%g beta=%g, C(%d,%d):\n",
                       what, ta, tb, M, N, K, pad, alpha, beta, i, j);
                CHECK_NEAR(got, ref, tol);
            }
        }
    }
done:
    free(A);
    free(B);
    free(C);
    free(C0);
    return bad;
}

/* impinn_gemm is the built-in kernel itself in builtin builds (no need to test it twice). */
static int gemm_backend_is_builtin(void)
{
    return strncmp(impinn_gemm_backend(), "builtin", 7) == 0;
}

/* Both the built-in kernel and the compiled backend on one case, all four transposes. */
static void gemm_check_both(int M, int N, int K, int pad, double alpha, double beta, int nan_c)
{
    int t;
    for (t = 0; t < 4; ++t) {
        CHECK(gemm_check("builtin", impinn_gemm_builtin, t & 1, t >> 1, M, N, K, pad, alpha, beta,
                         nan_c) == 0);
        if (!gemm_backend_is_builtin())
            CHECK(gemm_check("impinn_gemm", impinn_gemm, t & 1, t >> 1, M, N, K, pad, alpha,
                             beta, nan_c) == 0);
    }
}

static void gemm_naive_matches_hand_computed_2x3_times_3x2(void)
{
    /* [1 2 3; 4 5 6] [7 8; 9 10; 11 12] = [58 64; 139 154] */
    const impinn_real A[6] = {1, 2, 3, 4, 5, 6}, B[6] = {7, 8, 9, 10, 11, 12};
    const impinn_real At[6] = {1, 4, 2, 5, 3, 6}, Bt[6] = {7, 9, 11, 8, 10, 12};
    impinn_real C[4] = {1, 2, 3, 4}, D[4];
    impinn_gemm_naive(0, 0, 2, 2, 3, 1, A, 3, B, 2, 0, D, 2);
    CHECK(D[0] == 58 && D[1] == 64 && D[2] == 139 && D[3] == 154);
    impinn_gemm_naive(1, 1, 2, 2, 3, 1, At, 2, Bt, 3, 0, D, 2);
    CHECK(D[0] == 58 && D[1] == 64 && D[2] == 139 && D[3] == 154);
    impinn_gemm_naive(0, 0, 2, 2, 3, 0.5, A, 3, B, 2, -2, C, 2); /* 0.5 AB - 2 C */
    CHECK(C[0] == 27 && C[1] == 28 && C[2] == (impinn_real)63.5 && C[3] == 69);
}

static void gemm_1x1x1_all_transposes_and_scalars(void)
{
    gemm_check_both(1, 1, 1, 0, 1.0, 0.0, 0);
    gemm_check_both(1, 1, 1, 2, 0.5, -1.25, 0);
    gemm_check_both(1, 1, 1, 1, -1.0, 1.0, 0);
}

static void gemm_prime_shapes_all_transposes_alpha_beta(void)
{
    gemm_check_both(7, 13, 29, 3, 0.5, -1.25, 0);
    gemm_check_both(131, 67, 257, 1, 0.5, -1.25, 0);
    gemm_check_both(131, 67, 257, 0, -1.25, 1.0, 0);
    gemm_check_both(3, 131, 7, 2, 1.0, 0.5, 0);
}

/* Shapes one below, at and above every block size of the kernel, its small-N threshold and
   its K chunks, so every edge path (M, N and K remainders, super blocks) runs. */
static void gemm_non_multiples_of_every_block_size(void)
{
    const int MR = IMPINN__GEMM_MR, NR = IMPINN__GEMM_NR, NC = IMPINN__GEMM_NC;
    const int KC = IMPINN__GEMM_KC, SN = IMPINN__GEMM_SMALL_N, DK = (int)IMPINN__GEMM_DOT_KC;
    const int ms[] = {1, MR - 1, MR, MR + 1, 2 * MR + 3};
    const int ns[] = {1, 2, SN, SN + 1, NR - 1, NR + 1, NC + NR + 1};
    const int ks[] = {1, KC - 1, KC + 1, 2 * KC + 3};
    int a, b, c;
    for (a = 0; a < 5; ++a)
        for (b = 0; b < 7; ++b)
            for (c = 0; c < 4; ++c) gemm_check_both(ms[a], ns[b], ks[c], 1, 0.5, -1.25, 0);
    gemm_check_both(37, 3, DK + 5, 2, 1.0, 0.5, 0); /* small N, more than one K chunk */
    gemm_check_both(2 * MR + 1, SN, 2 * DK + 1, 0, -1.0, 0.0, 0);
}

static void gemm_zero_sizes_leave_c_or_scale_it(void)
{
    impinn_real A[4] = {1, 2, 3, 4}, B[4] = {1, 2, 3, 4}, C[4] = {5, 6, 7, 8};
    gemm_test_fn fns[2];
    int f;
    fns[0] = impinn_gemm_builtin;
    fns[1] = impinn_gemm;
    for (f = 0; f < 2; ++f) {
        C[0] = 5, C[1] = 6, C[2] = 7, C[3] = 8;
        fns[f](0, 0, 0, 1, 2, 1, A, 2, B, 1, 0, C, 1); /* M = 0: nothing */
        fns[f](1, 1, 1, 0, 2, 1, A, 1, B, 2, 0, C, 1); /* N = 0: nothing */
        CHECK(C[0] == 5);
        fns[f](0, 0, 2, 2, 0, 1, A, 1, B, 2, 0.5, C, 2); /* K = 0: C = beta C */
        CHECK(C[0] == (impinn_real)2.5 && C[1] == 3 && C[2] == (impinn_real)3.5 && C[3] == 4);
    }
    gemm_check_both(5, 4, 0, 1, 1.0, -1.25, 0);
    gemm_check_both(5, 4, 0, 1, 1.0, 0.0, 1); /* K = 0, beta = 0, C = NaN: zeros */
}

static void gemm_leading_dimensions_larger_than_width(void)
{
    gemm_check_both(29, 45, 33, 7, 1.0, 0.0, 0);
    gemm_check_both(64, 64, 64, 16, 0.5, 1.0, 0);
    gemm_check_both(40, 5, 70, 3, 1.0, -1.25, 0); /* small-N path */
}

static void gemm_beta_zero_never_reads_c_full_of_nan(void)
{
    gemm_check_both(1, 1, 1, 1, 1.0, 0.0, 1);
    gemm_check_both(131, 67, 257, 2, 0.5, 0.0, 1);
    gemm_check_both(57, 2, 300, 1, 1.0, 0.0, 1);
    gemm_check_both(31, 100, 450, 1, -1.25, 0.0, 1); /* several K chunks */
}

static void gemm_alpha_zero_gives_beta_c(void)
{
    gemm_check_both(9, 20, 11, 1, 0.0, -1.25, 0);
    gemm_check_both(9, 20, 11, 1, 0.0, 0.0, 1);
}

/* The network's layers at 1000 points: forward (W^T), input and weight gradients, the
   256-wide first layer and the 2-wide output head, overwriting and accumulating into C. */
static void gemm_layer_shapes_1000_points_match_reference(void)
{
    static const int cases[][5] = {
        /* ta, tb, M, N, K */
        {0, 1, 1000, 128, 128}, {0, 0, 1000, 128, 128}, {1, 0, 128, 128, 1000},
        {0, 1, 1000, 128, 256}, {1, 0, 128, 256, 1000}, {0, 1, 1000, 2, 128},
        {0, 0, 1000, 128, 2},   {1, 0, 2, 128, 1000},   {1, 1, 128, 128, 1000},
    };
    int c;
    for (c = 0; c < (int)(sizeof cases / sizeof cases[0]); ++c) {
        const int *s = cases[c];
        CHECK(gemm_check("builtin", impinn_gemm_builtin, s[0], s[1], s[2], s[3], s[4], 0, 1.0,
                         0.0, 1) == 0);
        CHECK(gemm_check("builtin", impinn_gemm_builtin, s[0], s[1], s[2], s[3], s[4], 0, -1.0,
                         1.0, 0) == 0);
        if (!gemm_backend_is_builtin())
            CHECK(gemm_check("impinn_gemm", impinn_gemm, s[0], s[1], s[2], s[3], s[4], 0, 1.0,
                             0.0, 1) == 0);
    }
}

/* Computing a band of rows on its own (A and C offset, as a thread does) gives bit-identical
   rows: the result cannot depend on how rows are split between threads. */
static void gemm_builtin_row_bands_are_bit_identical_to_full_product(void)
{
    static const int cases[][5] = {
        {0, 1, 300, 96, 200}, {1, 0, 300, 96, 200}, {0, 0, 300, 5, 1500}, {1, 1, 77, 40, 400}};
    int c;
    for (c = 0; c < 4; ++c) {
        int ta = cases[c][0], tb = cases[c][1], M = cases[c][2], N = cases[c][3];
        int K = cases[c][4], lda = ta ? M : K, ldb = tb ? K : N, r0 = 5, r1 = M - 9;
        impinn_real *A = gemm_matrix(ta ? K : M, lda, lda, 21, 0);
        impinn_real *B = gemm_matrix(tb ? N : K, ldb, ldb, 22, 0);
        impinn_real *C = gemm_matrix(M, N, N, 23, 0), *D = gemm_matrix(M, N, N, 23, 0);
        CHECK(A && B && C && D);
        if (A && B && C && D) {
            impinn_gemm_builtin(ta, tb, M, N, K, 0.5, A, lda, B, ldb, -1.25, C, N);
            impinn_gemm_builtin(ta, tb, r1 - r0, N, K, 0.5, ta ? A + r0 : A + (size_t)r0 * lda,
                                lda, B, ldb, -1.25, D + (size_t)r0 * N, N);
            CHECK(memcmp(C + (size_t)r0 * N, D + (size_t)r0 * N,
                         (size_t)(r1 - r0) * N * sizeof *C) == 0);
            gemm_fill(D, (size_t)M * N, 23); /* the same call again: the same bits */
            impinn_gemm_builtin(ta, tb, M, N, K, 0.5, A, lda, B, ldb, -1.25, D, N);
            CHECK(memcmp(C, D, (size_t)M * N * sizeof *C) == 0);
        }
        free(A);
        free(B);
        free(C);
        free(D);
    }
}

#ifdef _OPENMP
static void gemm_builtin_one_and_two_threads_give_same_bits(void)
{
    /* t = 0: C[1000 x 128] = A[1000 x 300] B^T, B 128 x 300; t = 1: C[300 x 128] = A^T B,
       A 1000 x 300, B 1000 x 128 */
    int saved = omp_get_max_threads(), t;
    impinn_real *A = gemm_matrix(1000, 300, 300, 31, 0), *B = gemm_matrix(1000, 300, 300, 32, 0);
    impinn_real *C1 = gemm_matrix(1000, 128, 128, 0, 0), *C2 = gemm_matrix(1000, 128, 128, 0, 0);
    CHECK(A && B && C1 && C2);
    for (t = 0; t < 2 && A && B && C1 && C2; ++t) {
        int M = t ? 300 : 1000, K = t ? 1000 : 300, ldb = t ? 128 : 300;
        omp_set_num_threads(1);
        impinn_gemm_builtin(t, !t, M, 128, K, 1, A, 300, B, ldb, 0, C1, 128);
        omp_set_num_threads(2);
        impinn_gemm_builtin(t, !t, M, 128, K, 1, A, 300, B, ldb, 0, C2, 128);
        CHECK(memcmp(C1, C2, (size_t)M * 128 * sizeof *C1) == 0);
    }
    omp_set_num_threads(saved);
    free(A);
    free(B);
    free(C1);
    free(C2);
}
#endif

static void gemm_backend_name_matches_build(void)
{
    const char *want;
#if defined(IMPINN_USE_CBLAS)
    want = "cblas";
#elif defined(__AVX512F__) && defined(__FMA__)
    want = "builtin-avx512";
#elif defined(__AVX2__) && defined(__FMA__)
    want = "builtin-avx2";
#else
    want = "builtin";
#endif
    CHECK(strcmp(impinn_gemm_backend(), want) == 0);
}

static void suite_gemm(void)
{
    RUN(gemm_naive_matches_hand_computed_2x3_times_3x2);
    RUN(gemm_1x1x1_all_transposes_and_scalars);
    RUN(gemm_prime_shapes_all_transposes_alpha_beta);
    RUN(gemm_non_multiples_of_every_block_size);
    RUN(gemm_zero_sizes_leave_c_or_scale_it);
    RUN(gemm_leading_dimensions_larger_than_width);
    RUN(gemm_beta_zero_never_reads_c_full_of_nan);
    RUN(gemm_alpha_zero_gives_beta_c);
    RUN(gemm_layer_shapes_1000_points_match_reference);
    RUN(gemm_builtin_row_bands_are_bit_identical_to_full_product);
#ifdef _OPENMP
    RUN(gemm_builtin_one_and_two_threads_give_same_bits);
#endif
    RUN(gemm_backend_name_matches_build);
}
