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
