#!/bin/sh
# Scaling out on this machine (make mpi first): the seconds of one marching window (the
# recipe, global batch 1024) on 1 and 2 ranks; seconds per training iteration for 1 and 2
# ranks at the paper's batch (strong: the global batch 8192 split; weak: 8192 per rank); and
# seconds per ensemble realization for 1 and 2 ranks. One run, ratios in the same run.
#   sh bench/bench_mpi.sh [--quick]        (--quick: fewer iterations and realizations)
cd "$(dirname "$0")/.." || exit 1
MB=${IMPINN_MPI_BIN:-build_mpi}
iters=40 members=8 witers=300 # witers: a window needs >= 300 iterations to dwarf start-up
[ "$1" = "--quick" ] && iters=10 members=2 witers=150
[ -x "$MB/train_mpi" ] && [ -x "$MB/ensemble" ] && [ -x "$MB/bench_allreduce_mpi" ] || { echo "bench_mpi: run make mpi first" >&2; exit 1; }
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1 OMP_NUM_THREADS=1
tmp=$(mktemp -d "${TMPDIR:-/tmp}/impinn_bench_mpi.XXXXXX") || exit 1
trap 'rm -rf "$tmp"' EXIT
echo "bench_mpi: $(date -u +%Y-%m-%dT%H:%MZ), $(getconf _NPROCESSORS_ONLN) cores" \
     "($(sed -n 's/^model name[^:]*: //p' /proc/cpuinfo | head -n 1)), load" \
     "$(cut -d' ' -f1 /proc/loadavg), $(mpirun --version 2>&1 | head -n 1)"

# train P BATCH: the s/iteration and allreduce lines of train_mpi
train() {
    mpirun -np "$1" --oversubscribe "$MB/train_mpi" --paper --iters "$iters" --batch "$2" \
        --save-every 0 --out "$tmp/t" 2>/dev/null | sed -n 's/^train_mpi: .* s: //p'
}
# window P BATCH: seconds of the first window [0, 2] of the marching recipe, witers iterations
window() {
    mpirun -np "$1" --oversubscribe "$MB/train_mpi" --until 2 --iters "$witers" --batch "$2" \
        --save-every 0 --out "$tmp/w" 2>/dev/null | sed -n 's/^train_mpi: [0-9]* iterations in \([0-9.]*\) s.*/\1/p'
}
w1=$(window 1 1024)
w2=$(window 2 512)
echo "marching, the recipe's window [0, 2], global batch 1024 PDE points, $witers iterations:"
echo "  1 rank  x 1024: $w1 s"
echo "  2 ranks x  512: $w2 s"
awk -v a="$w1" -v b="$w2" 'BEGIN { printf "  2 ranks: %.2fx faster per window\n", a / b }'

s1=$(train 1 8192)
s0=$(train 1 4096)
s2=$(train 2 4096)
s3=$(train 2 8192)
echo "training, paper network (82,690 parameters), n_bc = n_ic = batch / 4, $iters iterations:"
echo "  1 rank  x 4096 (global  4096): $s0"
echo "  1 rank  x 8192 (global  8192): $s1"
echo "  2 ranks x 4096 (global  8192): $s2"
echo "  2 ranks x 8192 (global 16384): $s3"
a=$(echo "$s1" | sed 's/ s\/iteration.*//') b=$(echo "$s2" | sed 's/ s\/iteration.*//')
c=$(echo "$s3" | sed 's/ s\/iteration.*//')
h=$(echo "$s0" | sed 's/ s\/iteration.*//')
awk -v a="$a" -v b="$b" -v c="$c" -v h="$h" 'BEGIN {
    printf "  one rank, t(b) = t0 + c b fitted through b = 4096, 8192: t0 = %.4f s, c = %.3g s per PDE point\n", 2 * h - a, (a - h) / 4096
    printf "  strong scaling (same global batch): %.2fx faster, efficiency %.0f%%\n", a / b, 50 * a / b
    printf "  weak scaling (batch per rank fixed): %.2f of the 1-rank time per iteration, %.2fx the points per second\n", c / a, 2 * a / c }'

echo "  the bare allreduce (bench_allreduce_mpi): $(mpirun -np 2 --oversubscribe "$MB/bench_allreduce_mpi" | sed 's/.*: //')"
echo "  (allreduce above = the hook's wall time, waiting for the slower rank included)"

ensemble() {
    mpirun -np "$1" --oversubscribe "$MB/ensemble" --members "$members" --out "$tmp/e" 2>&1 |
        sed -n 's/^ensemble: \([0-9]* of [0-9]* realizations ok\), /\1, /p'
}
e1=$(ensemble 1)
e2=$(ensemble 2)
echo "ensemble, default cloth, SFEM n = 128, dt = 1, T = 2000, $members realizations:"
echo "  $e1"
echo "  $e2"
w1=$(echo "$e1" | sed 's/.*ranks, \([0-9.]*\) s wall.*/\1/') w2=$(echo "$e2" | sed 's/.*ranks, \([0-9.]*\) s wall.*/\1/')
awk -v a="$w1" -v b="$w2" 'BEGIN { printf "  2 ranks: %.2fx the realizations per second\n", a / b }'
