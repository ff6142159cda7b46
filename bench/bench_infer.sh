#!/bin/sh
# The inverse problem (impinn.h section 7): how well each method recovers the coefficients
# of a pattern, against the number of observations per time and their noise, with seconds.
#   sh bench/bench_infer.sh [--quick] [--pinn MINUTES] [--independent] [--out DIR]
# Observations: build/observe at F0 0.042, k 0.0615, Du 2.3e-5, Dv 0.9e-5 (the cloth's are
# 0.04, 0.06, 2e-5, 1e-5), V only at t = 100, 200, 300, 400, 500, made on a finer mesh and
# step (n = 300, dt = 0.25, SBDF2) than the fit's (n = 200, dt = 1, SBDF2). Rows: 100, 1000
# and 10000 points per time x noise 0, 1% and 5% with --method sfem; --pinn M adds the PINN
# on 1000 points and 1% noise with --minutes M (the target command has M = 30). Prints a
# markdown table: each estimate's relative error and, in brackets, the error over its
# reported spread (<= 3 is honest), then seconds. --quick: 100 points and 1% noise only.
# --independent: the observations come from build/fd_truth (finite volumes and RK4, n = 257,
# dt = 0.1: a solver that is not the project's) instead of build/observe.
cd "$(dirname "$0")/.." || exit 1
B=${IMPINN_BIN:-build}
out=bench/results/infer
quick=0
pinn=0
independent=0
src=obs # observation files: obs_*.csv, or fd_*.csv from fd_truth, so neither reuses the other's
while [ $# -gt 0 ]; do
    case $1 in
    --quick) quick=1 ;;
    --pinn) pinn=$2; shift ;;
    --independent) independent=1; src=fd ;;
    --out) out=$2; shift ;;
    *) echo "usage: sh bench/bench_infer.sh [--quick] [--pinn MINUTES] [--independent] [--out DIR]" >&2
       exit 2 ;;
    esac
    shift
done
mkdir -p "$out" || exit 1
truth="--set F0=0.042 --set k=0.0615 --set Du=2.3e-5 --set Dv=0.9e-5"
counts="100 1000 10000"
noises="0 0.01 0.05"
[ "$quick" = 1 ] && counts=100 && noises=0.01
# observe FILE POINTS NOISE: the observations, by the project's SFEM or (--independent) by fd_truth
observe() {
    if [ "$independent" = 1 ]; then
        "$B/fd_truth" $truth --n 257 --dt 0.1 --obs "$1" --points "$2" --noise "$3" --seed 7
    else
        "$B/observe" "$1" $truth --points "$2" --noise "$3" --n 300 --dt 0.25 --seed 7
    fi
}
# row METHOD POINTS NOISE DIR SECONDS: one markdown line from DIR/params.csv
row() {
    awk -F, -v m="$1" -v p="$2" -v z="$3" -v s="$5" '
        BEGIN { t["F0"] = 0.042; t["k"] = 0.0615; t["Du"] = 2.3e-5; t["Dv"] = 0.9e-5 }
        NR > 1 { e = $2 / t[$1] - 1; r = $3 > 0 ? (e < 0 ? -e : e) * t[$1] / $3 : -1
                 line = line sprintf(" %+.2f%% (%.1f) |", 100 * e, r) }
        END { printf "| %s | %d | %g%% |%s %.0f |\n", m, p, 100 * z, line, s }' "$4/params.csv"
}
echo "| method | points per time | noise | F0 | k | Du | Dv | seconds |"
echo "| --- | --- | --- | --- | --- | --- | --- | --- |"
for n in $counts; do
    for z in $noises; do
        obs=$out/${src}_${n}_$z.csv
        observe "$obs" "$n" "$z" >/dev/null || exit 1
        t0=$(date +%s)
        "$B/infer" "$obs" --method sfem --out "$out/sfem_${n}_$z" >"$out/sfem_${n}_$z.log" 2>&1 ||
            { echo "infer failed: $out/sfem_${n}_$z.log" >&2; exit 1; }
        row sfem "$n" "$z" "$out/sfem_${n}_$z" $(($(date +%s) - t0))
    done
done
if [ "$pinn" != 0 ]; then
    obs=$out/${src}_1000_0.01.csv
    [ -f "$obs" ] || observe "$obs" 1000 0.01 >/dev/null || exit 1
    t0=$(date +%s)
    "$B/infer" "$obs" --minutes "$pinn" --out "$out/pinn_$pinn" >"$out/pinn_$pinn.log" 2>&1 ||
        { echo "infer failed: $out/pinn_$pinn.log" >&2; exit 1; }
    row "pinn $pinn min" 1000 0.01 "$out/pinn_$pinn" $(($(date +%s) - t0))
fi
