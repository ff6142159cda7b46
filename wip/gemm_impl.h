/* placeholder: replaced by the GEMM work */
IMPINN_DEF void impinn_gemm_naive(int transA, int transB, int M, int N, int K, impinn_real alpha,
                                  const impinn_real *A, int lda, const impinn_real *B, int ldb,
                                  impinn_real beta, impinn_real *C, int ldc)
{
    int i, j, p;
    for (i = 0; i < M; ++i)
        for (j = 0; j < N; ++j) {
            double acc = 0.0;
            for (p = 0; p < K; ++p) {
                double a = transA ? A[(size_t)p * lda + i] : A[(size_t)i * lda + p];
                double b = transB ? B[(size_t)j * ldb + p] : B[(size_t)p * ldb + j];
                acc += a * b;
            }
            C[(size_t)i * ldc + j] = (impinn_real)(alpha * acc + (beta == 0 ? 0.0 : beta * C[(size_t)i * ldc + j]));
        }
}
IMPINN_DEF void impinn_gemm_builtin(int transA, int transB, int M, int N, int K, impinn_real alpha,
                                    const impinn_real *A, int lda, const impinn_real *B, int ldb,
                                    impinn_real beta, impinn_real *C, int ldc)
{
    impinn_gemm_naive(transA, transB, M, N, K, alpha, A, lda, B, ldb, beta, C, ldc);
}
#ifndef IMPINN_GEMM
#define IMPINN_GEMM impinn_gemm_builtin
#define IMPINN__GEMM_NAME "builtin"
#endif
#ifndef IMPINN__GEMM_NAME
#define IMPINN__GEMM_NAME "user"
#endif
IMPINN_DEF void impinn_gemm(int transA, int transB, int M, int N, int K, impinn_real alpha,
                            const impinn_real *A, int lda, const impinn_real *B, int ldb,
                            impinn_real beta, impinn_real *C, int ldc)
{
    IMPINN_GEMM(transA, transB, M, N, K, alpha, A, lda, B, ldb, beta, C, ldc);
}
IMPINN_DEF const char *impinn_gemm_backend(void) { return IMPINN__GEMM_NAME; }
