static void suite_gemm(void) {}
