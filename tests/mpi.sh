#!/bin/sh
# MPI tests, run by `make test` after `make mpi`: the equivalence test under
# mpirun -np 2 (float and double), train_mpi (checkpoints from rank 0, resume == uninterrupted,
# resume with another P refused, SIGTERM), and the ensemble (M = 8 with one broken
# realization; 2 ranks give the serial program's numbers). Binaries: $IMPINN_MPI_BIN
# (default build_mpi) and $IMPINN_BIN (default build) for the serial ensemble. Without mpicc
# or mpirun it says so and counts nothing. Ends with "N passed, M failed".
cd "$(dirname "$0")/.." || exit 1
MB=${IMPINN_MPI_BIN:-build_mpi}
B=${IMPINN_BIN:-build}
passed=0
failed=0
ok() { echo "ok   $1"; passed=$((passed + 1)); }
fail() { echo "FAIL $1: $2"; failed=$((failed + 1)); }

if ! command -v mpirun >/dev/null 2>&1 || ! command -v mpicc >/dev/null 2>&1; then
    echo "skip MPI tests: mpicc or mpirun not found (Debian: apt-get install libopenmpi-dev" \
         "openmpi-bin; then make mpi)"
    echo "0 passed, 0 failed"
    exit 0
fi
for f in test_mpi test_mpi_double train_mpi ensemble; do
    [ -x "$MB/$f" ] || { echo "FAIL $MB/$f is not built (make mpi)"; echo "0 passed, 1 failed"; exit 1; }
done
tmp=$(mktemp -d "${TMPDIR:-/tmp}/impinn_mpi.XXXXXX") || exit 1
trap 'rm -rf "$tmp"' EXIT
# OpenMPI refuses root unless told; --oversubscribe lets 2 ranks share fewer cores.
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
# The ranks are the parallelism here: one OpenMP thread each, or 2 ranks fight over the cores.
export OMP_NUM_THREADS=1
# Containers often forbid the cross-process memory copy Open MPI's shared-memory transport
# tries first for large messages; plain copies through shared memory always work.
export OMPI_MCA_btl_vader_single_copy_mechanism=none
run2() { timeout 300 mpirun -np 2 --oversubscribe "$@"; }
# refused NAME PATTERN COMMAND...: COMMAND must exit 2 (every rank stops) with PATTERN (a
# fixed string) on stderr.
refused() {
    r_name=$1 r_pat=$2
    shift 2
    "$@" >/dev/null 2>"$tmp/err"
    r_rc=$?
    if [ "$r_rc" -eq 2 ] && grep -qF -e "$r_pat" "$tmp/err"; then ok "$r_name"
    else fail "$r_name" "exit $r_rc: $(head -c 300 "$tmp/err")"; fi
}

# The C equivalence tests: their own "N passed, M failed" lines count.
for t in test_mpi test_mpi_double; do
    run2 "$MB/$t" >"$tmp/out" 2>&1
    rc=$?
    sed 's/^/    /' "$tmp/out" | grep -v '^    ok '
    line=$(tail -n 1 "$tmp/out")
    p=$(echo "$line" | sed -n 's/^\([0-9]*\) passed, \([0-9]*\) failed$/\1/p')
    f=$(echo "$line" | sed -n 's/^\([0-9]*\) passed, \([0-9]*\) failed$/\2/p')
    if [ -z "$p" ] || [ "$rc" -ne 0 ]; then fail "$t" "exit $rc"; p=0; f=0; fi
    passed=$((passed + p))
    failed=$((failed + f))
done

# resumes NAME "CMD" "FULL" "HALF" ROWS: CMD FULL straight, against CMD HALF and then CMD FULL
# resumed from its checkpoint, must write the same checkpoint bytes, and the straight run's
# loss.csv must hold ROWS lines (the header and one per iteration).
resumes() {
    r_name=$1 r_cmd=$2 r_full=$3 r_half=$4 r_rows=$5
    if run2 $r_cmd $r_full --out "$tmp/$r_name.full" >"$tmp/log" 2>&1 &&
        run2 $r_cmd $r_half --out "$tmp/$r_name.half" >>"$tmp/log" 2>&1 &&
        run2 $r_cmd $r_full --resume "$tmp/$r_name.half/model.ckpt" --out "$tmp/$r_name.half" \
            >>"$tmp/log" 2>&1 &&
        cmp -s "$tmp/$r_name.full/model.ckpt" "$tmp/$r_name.half/model.ckpt" &&
        [ "$(wc -l <"$tmp/$r_name.full/loss.csv")" -eq "$r_rows" ]; then
        ok "$r_name"
    else
        fail "$r_name" "$(tail -n 5 "$tmp/log")"
    fi
}
# train_mpi --paper: 6 iterations straight vs 3 + resume to 6.
T="$MB/train_mpi --paper --batch 64 --save-every 3"
resumes train_mpi_resume_equals_uninterrupted_run "$T" "--iters 6" "--iters 3" 7
# train_mpi marching (the default): windows [0, 2] and [2, 5], 6 iterations each, straight vs
# the first window alone + resume to t = 5.
M="$MB/train_mpi --batch 64 --iters 6 --save-every 0"
resumes train_mpi_marching_resume_across_a_window_edge_equals_uninterrupted_run "$M" \
    "--until 5" "--until 2" 13
# --minutes: rank 0's clock ends every window for all ranks (a 2-window march in 3 s).
if run2 "$MB/train_mpi" --batch 64 --save-every 0 --until 5 --minutes 0.05 \
    --out "$tmp/mwall" >"$tmp/log" 2>&1 &&
    grep -q "marching to t = 5 in 0.05 minutes" "$tmp/log" &&
    "$B/score" "$tmp/mwall/model.ckpt" --n 30 5 >>"$tmp/log" 2>&1; then
    ok train_mpi_wall_budget_moves_every_rank_through_the_windows
else
    fail train_mpi_wall_budget_moves_every_rank_through_the_windows "$(tail -n 5 "$tmp/log")"
fi
refused train_mpi_resume_with_another_rank_count_is_refused \
    "trained on 2 ranks; resume with mpirun -np 2" timeout 300 mpirun -np 1 "$MB/train_mpi" \
    --iters 8 --resume "$tmp/train_mpi_resume_equals_uninterrupted_run.half/model.ckpt" \
    --out "$tmp/one"
refused train_mpi_bad_argument_stops_every_rank "--batch '0': expected an integer" \
    run2 "$MB/train_mpi" --batch 0
if run2 "$MB/train_mpi" --help | grep -q "^usage: mpirun"; then ok train_mpi_help
else fail train_mpi_help "no usage line"; fi
# SIGTERM to mpirun reaches every rank: they stop together and rank 0 saves a loadable
# checkpoint that resumes.
mpirun -np 2 --oversubscribe "$MB/train_mpi" --batch 64 --iters 100000000 --save-every 0 \
    --out "$tmp/sig" >"$tmp/sig.log" 2>&1 &
pid=$!
i=0
while [ $i -lt 600 ] && ! grep -q "train_mpi: it 50 " "$tmp/sig.log"; do sleep 0.1; i=$((i + 1)); done
kill -TERM $pid
(sleep 60 && kill -KILL $pid) >/dev/null 2>&1 & # never hang CI if the stop goes wrong
watchdog=$!
wait $pid
kill $watchdog 2>/dev/null
if [ -s "$tmp/sig/model.ckpt" ] &&
    run2 $M --until 2 --resume "$tmp/sig/model.ckpt" --out "$tmp/sig2" >/dev/null 2>&1; then
    ok train_mpi_sigterm_saves_a_checkpoint_that_resumes
else
    fail train_mpi_sigterm_saves_a_checkpoint_that_resumes "$(tail -n 3 "$tmp/sig.log")"
fi

refused ensemble_bad_argument_stops_every_rank "bad argument '--members 0'" \
    run2 "$MB/ensemble" --members 0

# Ensemble: 8 realizations on 2 ranks, realization 3 broken on purpose.
E="--members 8 --n 32 --T 100 --fail 3"
if run2 "$MB/ensemble" $E --out "$tmp/ens" >"$tmp/log" 2>&1; then
    csv=$tmp/ens/ensemble.csv
    if [ "$(wc -l <"$csv")" -eq 9 ] && [ "$(grep -c ',1,[0-9]' "$csv")" -eq 7 ] &&
        grep -q '^3,4,0,nan,.*grf_sigma' "$csv" && grep -q "7 of 8 realizations ok, 2 ranks" "$tmp/log" &&
        [ "$(grep -c '<circle' "$tmp/ens/ensemble.svg")" -ge 21 ]; then # 3 series x 7
        ok ensemble_8_realizations_on_2_ranks_skip_the_broken_one
    else
        fail ensemble_8_realizations_on_2_ranks_skip_the_broken_one "$(head -c 400 "$csv")"
    fi
    if [ -x "$B/ensemble" ] && "$B/ensemble" $E --out "$tmp/ens1" >/dev/null 2>&1 &&
        cut -d, -f1-16 "$csv" >"$tmp/a" && cut -d, -f1-16 "$tmp/ens1/ensemble.csv" >"$tmp/b" &&
        cmp -s "$tmp/a" "$tmp/b"; then
        ok ensemble_ranks_give_the_serial_numbers
    else
        fail ensemble_ranks_give_the_serial_numbers "serial $B/ensemble differs or is missing"
    fi
else
    fail ensemble_8_realizations_on_2_ranks_skip_the_broken_one "$(tail -n 3 "$tmp/log")"
fi

echo "$passed passed, $failed failed"
[ "$failed" -eq 0 ]
