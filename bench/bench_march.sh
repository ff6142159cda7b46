#!/bin/sh
# What the time-marching recipe buys: train + score for each row, one at a time (a row owns
# the core it runs on; run two rows side by side only on an idle machine with >= 2 cores).
#   sh bench/bench_march.sh ROW...      rows: run recipe10 recipe30 long30 ablation screen300
# Each row writes bench/results/march/<name>.txt (the train summary and the score table);
# screen300 writes bench/results/long_horizon/s300_<name>.txt. Budgets are wall-clock, so
# numbers depend on the machine; the table in README says which. screen300 is equal work
# instead (400 iterations a window to t = 300, one thread a run), so its errors do not depend
# on the machine or its load; it also diagnoses two of its models (build/march_diagnose).
set -u
B=${IMPINN_BIN:-build}
R=bench/results/march
W=${TMPDIR:-/tmp}/impinn_bench_march
mkdir -p "$R" "$W"
row() { # NAME UNTIL MINUTES [train flags...]
    name=$1 until=$2 minutes=$3
    shift 3
    "$B/train" --until "$until" --minutes "$minutes" --out "$W/$name" "$@" >"$W/$name.log" 2>&1
    {
        echo "# build/train --until $until --minutes $minutes $*"
        grep '^train:' "$W/$name.log" | grep -v 'window .* done'
        "$B/score" "$W/$name/model.ckpt" 0 25 100 250 500 1000 2000
    } >"$R/$name.txt" 2>&1
    tail -n 8 "$R/$name.txt"
}
work_row() { # NAME [train flags...]: t <= 300 at 400 iterations a window, one thread
    name=$1
    shift
    OMP_NUM_THREADS=1 "$B/train" --until 300 --iters 400 --out "$W/$name" "$@" \
        >"$W/$name.log" 2>&1
    {
        echo "# OMP_NUM_THREADS=1 build/train --until 300 --iters 400 $*"
        grep '^train:' "$W/$name.log" | grep -v 'window .* done'
        OMP_NUM_THREADS=1 "$B/score" "$W/$name/model.ckpt" 100 200 300
    } >"bench/results/long_horizon/s300_$name.txt" 2>&1
    tail -n 4 "bench/results/long_horizon/s300_$name.txt"
}
diagnose() { # NAME: where the residual of screen300's model NAME lives
    "$B/march_diagnose" "$W/$1/model.ckpt" 100 300 >"bench/results/long_horizon/s300_$1_diagnose.txt" 2>&1
}
for r in "$@"; do
    case $r in
    run) row run 100 4 ;;                       # make run's budget
    recipe10) row recipe10 500 10 ;;
    recipe30) row recipe30 500 30 ;;            # the command
    long30) row long30 2000 30 ;;
    ablation)                                   # t <= 100 in 4 minutes, one change each
        row abl_soft_ic 100 4 --set hard_ic=0 --set n_ic=512
        row abl_no_gradnorm 100 4 --set gradnorm_every=0
        row abl_no_time_scale 100 4 --set fourier_sigma_t=8
        row abl_no_decay 100 4 --set decay_rate=1
        row abl_no_warmup 100 4 --set warmup_iters=0
        row abl_causal_1 100 4 --set causal_eps=1
        row abl_paper 100 4 --paper ;;
    screen300)                                  # equal work, one change each
        mkdir -p bench/results/long_horizon
        work_row base
        work_row pool64k --set march_pool=65536
        work_row pool64k_sigma5 --set march_pool=65536 --set fourier_sigma=5
        work_row lr1e2 --set lr=1e-2
        work_row no_decay --set decay_rate=1
        work_row beta2_099 --set beta2=0.99
        work_row width128 --set width=128
        diagnose base
        diagnose pool64k ;;
    *) echo "bench_march: unknown row '$r'" >&2; exit 2 ;;
    esac
done
