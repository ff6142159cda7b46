/* The test runner: one translation unit with the implementation and every suite.
   Built in several variants by the Makefile (float, double, C++, static, sanitizers).
   Usage: run [substring]  (runs the tests whose names contain it). Ends with
   "N passed, M failed" and a non-zero exit status on any failure. */
#define IMPINN_IMPLEMENTATION
#include "../impinn.h"
#include "harness.h"

#include "test_core.c"
#include "test_gemm.c"
#include "test_scene.c"
#include "test_geometry.c"
#include "test_pinn.c"
#include "test_output.c"
#include "test_sfem.c"
#include "test_stability.c"
#include "test_stats.c"
#include "test_parallel.c"
#include "test_march.c"
#include "test_inverse.c"

int main(int argc, char **argv)
{
    if (argc > 1) harness_filter = argv[1];
#ifdef IMPINN_DOUBLE
    printf("impinn %s tests, real = double, gemm = %s\n", impinn_version(), impinn_gemm_backend());
#else
    printf("impinn %s tests, real = float, gemm = %s\n", impinn_version(), impinn_gemm_backend());
#endif
    suite_core();
    suite_gemm();
    suite_scene();
    suite_geometry();
    suite_pinn();
    suite_output();
    suite_sfem();
    suite_stability();
    suite_stats();
    suite_parallel();
    suite_march();
    suite_inverse();
    printf("%d passed, %d failed\n", harness_passed, harness_failed);
    return harness_failed ? 1 : 0;
}
