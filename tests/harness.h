/* Minimal test harness: CHECK* macros record failures with file:line; RUN runs one test.
   Test code may keep global counters (the library may not). */
#ifndef IMPINN_TEST_HARNESS_H
#define IMPINN_TEST_HARNESS_H
#include <math.h>
#include <stdio.h>
#include <string.h>

static int harness_passed, harness_failed, harness_current_failed;
static const char *harness_filter;

static void harness_report(const char *file, int line, const char *what)
{
    if (harness_current_failed < 5) printf("    FAIL %s:%d: %s\n", file, line, what);
    harness_current_failed++;
}

#define CHECK(cond)                                                  \
    do {                                                             \
        if (!(cond)) harness_report(__FILE__, __LINE__, #cond);      \
    } while (0)

/* |a - b| <= tol, printing both values on failure. */
#define CHECK_NEAR(a, b, tol)                                                             \
    do {                                                                                  \
        double ha_ = (double)(a), hb_ = (double)(b), ht_ = (double)(tol);                 \
        if (!(fabs(ha_ - hb_) <= ht_)) {                                                  \
            char hm_[256];                                                                \
            snprintf(hm_, sizeof hm_, "%s = %.9g vs %s = %.9g (tol %.3g)", #a, ha_, #b,   \
                     hb_, ht_);                                                           \
            harness_report(__FILE__, __LINE__, hm_);                                      \
        }                                                                                 \
    } while (0)

/* |a - b| <= rtol * max(|b|, floor) */
#define CHECK_REL(a, b, rtol, floor_)                                                     \
    CHECK_NEAR(a, b, (rtol) * (fabs((double)(b)) > (floor_) ? fabs((double)(b)) : (floor_)))

typedef void (*harness_fn)(void);

static void harness_run(const char *name, harness_fn fn)
{
    if (harness_filter && !strstr(name, harness_filter)) return;
    harness_current_failed = 0;
    fn();
    if (harness_current_failed) {
        printf("FAIL %s\n", name);
        harness_failed++;
    } else {
        printf("ok   %s\n", name);
        harness_passed++;
    }
    fflush(stdout);
}
#define RUN(fn) harness_run(#fn, fn)
#endif
