#!/bin/sh
# The header alone must compile warning-free in every configuration a user may pick:
# C99 and C++, float and double, extern and static, built-in GEMM and a user-defined one.
cc=${CC:-cc}; cxx=${CXX:-g++}
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
printf '#define IMPINN_IMPLEMENTATION\n#include "impinn.h"\nint main(void){return 0;}\n' >"$tmp/t.c"
cat >"$tmp/u.c" <<'X'
#define IMPINN_GEMM my_gemm
#include "impinn.h"
void my_gemm(int ta, int tb, int M, int N, int K, impinn_real al, const impinn_real *A, int lda,
             const impinn_real *B, int ldb, impinn_real be, impinn_real *C, int ldc);
#define IMPINN_IMPLEMENTATION
#include "impinn.h"
void my_gemm(int ta, int tb, int M, int N, int K, impinn_real al, const impinn_real *A, int lda,
             const impinn_real *B, int ldb, impinn_real be, impinn_real *C, int ldc)
{ impinn_gemm_naive(ta, tb, M, N, K, al, A, lda, B, ldb, be, C, ldc); }
int main(void) { return 0; }
X
passed=0; failed=0
check() {
    name=$1; shift
    if out=$("$@" 2>&1); then echo "ok   header_$name"; passed=$((passed + 1));
    else echo "FAIL header_$name"; printf '%s\n' "$out" | head -n 8; failed=$((failed + 1)); fi
}
W="-Wall -Wextra -Werror -I."
for v in "" "-DIMPINN_DOUBLE" "-DIMPINN_STATIC" "-DIMPINN_STATIC -DIMPINN_DOUBLE"; do
    tag=$(echo "c99$v" | sed 's/ *-DIMPINN_/_/g' | tr 'A-Z' 'a-z')
    check "$tag" $cc -std=c99 -pedantic $W $v -c "$tmp/t.c" -o "$tmp/t.o"
    check "cxx_$tag" $cxx -x c++ $W $v -c "$tmp/t.c" -o "$tmp/t.o"
done
check c99_posix $cc -std=c99 -pedantic -D_POSIX_C_SOURCE=200809L $W -c "$tmp/t.c" -o "$tmp/t.o"
check c99_user_gemm $cc -std=c99 -pedantic $W -c "$tmp/u.c" -o "$tmp/u.o"
# README's promise: `cc -O2 -std=c99 your.c -lm` and nothing else (no _POSIX_C_SOURCE) gives a
# wall clock (a child's 1 s sleep is invisible to processor time), folders and atomic saves.
cat >"$tmp/plain.c" <<'X'
#define IMPINN_IMPLEMENTATION
#include "impinn.h"
int main(int argc, char **argv)
{
    char dir[512], png[600];
    double px[4] = {0, 1, 2, 3};
    double t0 = impinn_seconds(), slept;
    impinn_error err;
    if (argc < 2 || system("sleep 1") != 0) return 2;
    slept = impinn_seconds() - t0;
    if (slept < 0.9 || slept > 30) { printf("impinn_seconds saw %g s of a 1 s sleep\n", slept); return 1; }
    snprintf(dir, sizeof dir, "%s/made/by/make_dirs", argv[1]);
    snprintf(png, sizeof png, "%s/p.png", dir);
    if (impinn_make_dirs(dir, &err) != IMPINN_OK ||
        impinn_heatmap_write(png, px, 2, 2, 0, 3, "", &err) != IMPINN_OK) { puts(err.message); return 1; }
    return fopen(png, "rb") ? 0 : 1;
}
X
plain_c99() { $cc -O2 -std=c99 -Wall -Wextra -pedantic -Werror -I. "$tmp/plain.c" -o "$tmp/plain" -lm &&
              "$tmp/plain" "$tmp"; }
check plain_c99_wall_clock_folders_and_saves plain_c99
# The hot elementwise loops (marked "must vectorize" in impinn.h) must stay vectorized: a float
# select once stopped the tanh loops, and the jets ran 4x slower with no test failing. GCC's
# -fopt-info names every loop it vectorized; checked at -O2 for SSE2 and for AVX2 + FMA.
vectorized() {
    opt=$1
    got=$($cc -std=c99 -O2 $opt -I. -fopt-info-vec-optimized -c "$tmp/t.c" -o "$tmp/t.o" 2>&1 |
        sed -n 's/^[^:]*impinn\.h:\([0-9]*\):.*/\1/p' | sort -u)
    for line in $(grep -n "must vectorize" impinn.h | cut -d: -f1); do
        echo "$got" | grep -qx "$line" || { echo "impinn.h:$line is not vectorized ($opt)"; return 1; }
    done
}
if $cc --version 2>/dev/null | grep -qi "gcc\|free software" && [ "$(uname -m)" = x86_64 ]; then
    check vectorized_hot_loops_sse2 vectorized "-mtune=generic"
    check vectorized_hot_loops_avx2 vectorized "-march=x86-64-v3"
else
    echo "skip header_vectorized_hot_loops (needs gcc on x86-64)"
fi
echo "$passed passed, $failed failed"
[ "$failed" -eq 0 ]
