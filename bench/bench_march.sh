#!/bin/sh
# What the time-marching recipe buys: train + score for each row, one at a time (a row owns
# the core it runs on; run two rows side by side only on an idle machine with >= 2 cores).
#   sh bench/bench_march.sh ROW...      rows: run recipe10 recipe30 long30 ablation screen300 state
#                                       focus30 flat flat2 soap soap30 pseudo pool decay rings
#                                       origin relax
# Each row writes bench/results/march/<name>.txt (the train summary and the score table);
# screen300 writes bench/results/long_horizon/s300_<name>.txt. Budgets are wall-clock, so
# numbers depend on the machine; the table in README says which. screen300 is equal work
# instead (400 iterations a window to t = 300, or as many per time unit, one thread a run), so its errors do not depend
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
equal_row() { # UNTIL FILE "TIMES" NAME ITERS [train flags...]: ITERS iterations a window, one thread
    until=$1 file=$2 times=$3 name=$4 iters=$5
    shift 5
    OMP_NUM_THREADS=1 "$B/train" --until "$until" --iters "$iters" --out "$W/$name" "$@" \
        >"$W/$name.log" 2>&1
    {
        echo "# OMP_NUM_THREADS=1 build/train --until $until --iters $iters $*"
        grep '^train:' "$W/$name.log" | grep -v 'window .* done'
        OMP_NUM_THREADS=1 "$B/score" "$W/$name/model.ckpt" $times
    } >"$file" 2>&1
    tail -n 4 "$file"
}
work_row() { equal_row 300 "bench/results/long_horizon/s300_$1.txt" "100 200 300" "$@"; }
work1000_row() { equal_row 1000 "bench/results/long_horizon/equal_work_$1.txt" "100 500 1000" "$@"; }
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
    screen300)                                  # equal work, one change each (v0.8 recipe)
        mkdir -p bench/results/long_horizon
        S0="--set march_state=0"                # the recipe before state inputs
        work_row base 400 $S0
        work_row pool64k 400 $S0 --set march_pool=65536
        work_row pool64k_sigma5 400 $S0 --set march_pool=65536 --set fourier_sigma=5
        work_row lr1e2 400 $S0 --set lr=1e-2
        work_row no_decay 400 $S0 --set decay_rate=1
        work_row beta2_099 400 $S0 --set beta2=0.99
        work_row width128 400 $S0 --set width=128
        work_row max5 200 $S0 --set march_max=5     # windows of 5: half the steps each
        work_row max20 800 $S0 --set march_max=20   # windows of 20: twice the steps each
        diagnose base
        diagnose pool64k ;;
    state)                                      # state inputs at equal work, by input scale
        # (the 30-minute rows with them: long30 / recipe30 plus --set march_state=1)
        mkdir -p bench/results/long_horizon
        for q in 1 4 10 16 25 60 150; do
            work_row state$q 400 --set march_state=1 --set state_scale=$q
        done
        work_row state16_seed2 400 --set march_state=1 --set state_scale=16 --seed 2
        work_row base800 800                    # twice the steps a window, without and with
        work_row state16_800 800 --set march_state=1
        work1000_row state16 400 --set march_state=1 --set state_scale=16
        work1000_row state16_sigma6 400 --set march_state=1 --set fourier_sigma=6
        work1000_row state16_sigma10 400 --set march_state=1 --set fourier_sigma=10
        work_row state16_pool64k 400 --set march_state=1 --set march_pool=65536
        work_row state16_focus05 400 --set march_state=1 --set march_focus=0.5
        work_row state16_focus05_seed2 400 --set march_state=1 --set march_focus=0.5 --seed 2
        work_row focus05 400 --set march_focus=0.5
        work1000_row state16_focus05 400 --set march_state=1 --set march_focus=0.5 ;;
    focus30)                                    # the two 30-minute commands with both (2 threads)
        R=bench/results/long_horizon
        row long30_state_focus05 2000 30 --set march_state=1 --set march_focus=0.5
        row recipe30_state_focus05 500 30 --set march_state=1 --set march_focus=0.5
        R=bench/results/march ;;
    flat)                                       # the recipe's lag without geometry, equal work
        mkdir -p bench/results/long_horizon/flat
        equal_row 300 bench/results/long_horizon/flat/s300_flat_base.txt "100 200 300" flat_base \
            400 bench/results/long_horizon/flat/flat_scene.txt ;;
    flat2)                                      # flat: spread, a smoother basis, no IC noise
        F=bench/results/long_horizon/flat
        equal_row 300 $F/s300_flat_base_seed2.txt "100 200 300" flat_seed2 400 $F/flat_scene.txt \
            --seed 2
        equal_row 300 $F/s300_flat_sigma2.txt "100 200 300" flat_sigma2 400 $F/flat_scene.txt \
            --set fourier_sigma=2
        equal_row 300 $F/s300_flat_noiseless.txt "100 200 300" flat_noiseless 400 \
            $F/flat_noiseless_scene.txt ;;
    soap)                                       # SOAP at equal work: flat square, then cloth
        F=bench/results/long_horizon/flat
        equal_row 300 $F/s300_flat_soap.txt "100 200 300" flat_soap 400 $F/flat_scene.txt \
            --set soap_every=10
        work_row soap10 400 --set soap_every=10 ;;
    pseudo)                                     # the pseudo-time term at equal work (~25 min)
        P=bench/results/long_horizon/pseudo
        F=bench/results/long_horizon/flat/flat_scene.txt
        A="--set soap_every=0"                  # Adam instead of the recipe's SOAP
        for tau in 0 0.01 0.03 0.1 0.3 1; do
            equal_row 300 $P/flat_adam_tau$tau.txt "100 200 300" pa$tau 400 $F $A --set pseudo_tau=$tau
        done
        for tau in 0 0.03 0.1 0.3 1; do
            equal_row 300 $P/flat_soap_tau$tau.txt "100 200 300" ps$tau 400 $F --set pseudo_tau=$tau
        done
        for tau in 0 0.1 0.3; do
            equal_row 300 $P/flat_adam_tau${tau}_seed2.txt "100 200 300" pa2$tau 400 $F --seed 2 $A \
                --set pseudo_tau=$tau
            equal_row 300 $P/flat_soap_tau${tau}_seed2.txt "100 200 300" ps2$tau 400 $F --seed 2 \
                --set pseudo_tau=$tau
        done
        for tau in 0 0.1; do
            equal_row 300 $P/cloth_adam_tau$tau.txt "100 200 300" ca$tau 400 $A --set pseudo_tau=$tau
        done
        for tau in 0 0.1 0.3; do
            equal_row 300 $P/cloth_soap_tau$tau.txt "100 200 300" cs$tau 400 --set pseudo_tau=$tau
        done ;;
    soap30)                                     # the two 30-minute commands with SOAP
        R=bench/results/long_horizon
        row recipe30_soap10 500 30 --set soap_every=10
        row long30_soap10 2000 30 --set soap_every=10
        R=bench/results/march ;;
    pool)                                       # the collocation pool's size at the work of the
        P=bench/results/long_horizon/pool       # 30-minute runs: 3000 iterations a window to
        mkdir -p $P                             # t = 500, one thread (~12 minutes a row)
        for n in 16384 65536 262144; do
            equal_row 500 $P/pool$n.txt "100 250 500" pool$n 3000 --set march_pool=$n
            "$B/march_diagnose" "$W/pool$n/model.ckpt" 100 250 500 | head -n 5 >>$P/pool$n.txt
        done
        equal_row 500 $P/pool16384_tau0.txt "100 250 500" tau0 3000 --set march_pool=16384 \
            --set pseudo_tau=0
        "$B/march_diagnose" "$W/tau0/model.ckpt" 100 250 500 | head -n 5 >>$P/pool16384_tau0.txt ;;
    decay)                                      # the schedule over a window's budget, one
        P=bench/results/long_horizon/decay      # thread: 11,000 iterations a window (the
        mkdir -p $P                             # t <= 500 30-minute run's) to t = 250 (~30
        for d in 500 2000; do                   # min a row), decay_budget 0: as written
            equal_row 250 $P/d$d.txt "25 100 250" d$d 11000 --set decay_budget=0 \
                --set decay_steps=$d
        done                                    # 6,000 a window (make run's) to t = 100:
        equal_row 100 $P/run_budget0.txt "25 100" run_budget0 6000 --set decay_budget=0
        equal_row 100 $P/run_budget3000.txt "25 100" run_budget3000 6000 --set decay_budget=3000
        R=bench/results/long_horizon/avx512     # the 30-minute t <= 500 command (2 threads)
        row recipe30_budget3000 500 30 --set decay_budget=3000
        R=bench/results/march ;;
    origin)                                     # where the t <= 2000 30-minute model's
        mkdir -p bench/results/long_horizon/origin # error is made (run long30 first)
        {
            echo "# build/error_origin DIR/model.ckpt on the model of the long30 row"
            "$B/error_origin" "$W/long30/model.ckpt" | sed "s|$W/long30|DIR|"
        } >bench/results/long_horizon/origin/long30.txt ;;
    rings)                                      # the truth's V at t = 500 on four surfaces
        F=bench/results/long_horizon/flat
        for sc in cloth flat_scene cloth_no_ic_noise cloth_no_grf; do
            file=$F/$sc.txt
            [ "$sc" = cloth ] && file=
            "$B/sfem" $file --n 200 --dt 0.5 --T 500 --scheme sbdf2 --out "$W/rings_$sc" \
                >"$W/rings_$sc.log" 2>&1 || { echo "bench_march: sfem failed ($sc)" >&2; exit 1; }
        done
        cp "$W/rings_cloth/V_t000500.png" bench/results/long_horizon/sfem_V_t500.png
        cp "$W/rings_flat_scene/V_t000500.png" "$F/sfem_flat_V_t500.png"
        cp "$W/rings_cloth_no_ic_noise/V_t000500.png" "$F/sfem_no_ic_noise_V_t500.png"
        cp "$W/rings_cloth_no_grf/V_t000500.png" "$F/sfem_no_grf_V_t500.png" ;;
    relax)                                      # the Neumann relaxation from t = 50 (v0.17):
        P=bench/results/long_horizon/boundary   # a second seed at the 30-minute run's work
        for f in "tb0_from0 0 0" "tb30_from50 30 50"; do # (2,800 iterations a window) to
            set -- $f                           # t = 300, then the t <= 2000 command, seeds 1-3
            equal_row 300 $P/t300_v017_s2_$1.txt "25 100 200 300" relax_s2_$1 2800 --seed 2 \
                --set neumann_relax=$2 --set neumann_relax_from=$3
        done
        R=$P
        for s in 1 2 3; do
            row long30_tb30_from50_seed$s 2000 30 --seed $s --set neumann_relax=30 \
                --set neumann_relax_from=50
        done
        R=bench/results/march ;;
    *) echo "bench_march: unknown row '$r'" >&2; exit 2 ;;
    esac
done
