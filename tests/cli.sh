#!/bin/sh
# Command-line tests of the examples: every bad flag, scene, points file and
# checkpoint gets a message naming what and where, a non-zero exit status and no partial
# output; SIGINT / SIGTERM during build/train write a checkpoint atomically and exit 130, and
# resuming it gives the same model as an uninterrupted run. Uses the binaries in build/ (run
# `make` first), or in $IMPINN_BIN when set (the Makefile's $(B), e.g. build_openblas); a
# missing one is reported as "skip" and does not count.
# Prints "ok   name", "FAIL name: why" or "skip name" lines, then "N passed, M failed"; exits
# non-zero on any failure.
cd "$(dirname "$0")/.." || exit 1
B=${IMPINN_BIN:-build}
case $B in /*) ;; *) B=$(pwd)/$B ;; esac
tmp=$(mktemp -d "${TMPDIR:-/tmp}/impinn_cli.XXXXXX") || exit 1
trap 'rm -rf "$tmp"' EXIT
trap 'exit 1' INT TERM
work=$tmp/work # every command runs here, so a stray relative output would show up
mkdir "$work"
passed=0
failed=0

ok() { echo "ok   $1"; passed=$((passed + 1)); }
fail() { echo "FAIL $1: $2"; failed=$((failed + 1)); }
skip() { echo "skip $1"; }
have() { [ -x "$B/$1" ] || { skip "$1 (build/$1 not built)"; return 1; }; }

# expect NAME STATUS PATTERN PROGRAM ARGS...: run build/PROGRAM in $work; the exit status must
# be STATUS and stderr must contain PATTERN (a fixed string). On an error (STATUS != 0) stdout
# must stay empty and $work must stay empty: no partial output anywhere.
expect() {
    e_name=$1 e_rc=$2 e_pat=$3 e_prog=$4
    shift 4
    (cd "$work" && exec "$B/$e_prog" "$@") >"$tmp/stdout" 2>"$tmp/stderr"
    e_got=$?
    if [ "$e_got" -ne "$e_rc" ]; then
        fail "$e_name" "exit $e_got, expected $e_rc; stderr: $(head -c 300 "$tmp/stderr")"
    elif ! grep -qF -e "$e_pat" "$tmp/stderr"; then
        fail "$e_name" "stderr lacks '$e_pat': $(head -c 300 "$tmp/stderr")"
    elif [ "$e_rc" -ne 0 ] && [ -s "$tmp/stdout" ]; then
        fail "$e_name" "output on stdout after an error: $(head -c 200 "$tmp/stdout")"
    elif [ -n "$(ls -A "$work")" ]; then
        fail "$e_name" "left files behind: $(ls -A "$work" | head -5 | tr '\n' ' ')"
        rm -rf "${work:?}"/* "$work"/.[!.]* 2>/dev/null
    else
        ok "$e_name"
    fi
}

# gone NAME PATH: PATH must not exist (an output folder that a failed run must not create).
gone() {
    if [ -e "$2" ]; then fail "$1" "$2 exists after a failed run"; rm -rf "$2"; else ok "$1"; fi
}

# help NAME PROGRAM: --help prints usage on stdout and exits 0.
help() {
    "$B/$2" --help >"$tmp/stdout" 2>"$tmp/stderr"
    h_rc=$?
    if [ "$h_rc" -ne 0 ] || ! grep -q "usage" "$tmp/stdout"; then
        fail "$1" "exit $h_rc; stdout: $(head -c 200 "$tmp/stdout")"
    else
        ok "$1"
    fi
}

# --- inputs ----------------------------------------------------------------------------------
printf 'Du = 2e-5\n# a comment\nDx = 1\n' >"$tmp/bad_key.txt"
printf 'T = 100\nDu = -1\n' >"$tmp/bad_range.txt"
printf 'T = abc\n' >"$tmp/bad_number.txt"
printf 'wrinkle = 0.1 2 3\n' >"$tmp/bad_wrinkle.txt"
printf 'T = 100\nT = 200\n' >"$tmp/bad_duplicate.txt"
printf 'T = 10\nic_count = 2\n' >"$tmp/small.txt"
: >"$tmp/empty.ckpt"
cp "$tmp/small.txt" "$tmp/text.ckpt"

# --- train: flags and scenes -----------------------------------------------------------------
if have train; then
    o=$tmp/train_out
    help train_help train
    if have score; then
        help score_help score
        expect score_bad_time 2 "'abc' is not a time" score "$tmp/nope.ckpt" abc
        expect score_missing_checkpoint 1 "$tmp/nope.ckpt: cannot open" score "$tmp/nope.ckpt"
    fi
    expect train_iters_missing 2 "--iters needs a value" train --out "$o" --iters
    expect train_iters_not_a_number 2 "--iters 'abc': expected an integer" train --out "$o" \
        --iters abc
    expect train_iters_zero 2 "--iters '0'" train --out "$o" --iters 0
    expect train_iters_trailing 2 "--iters '5x'" train --out "$o" --iters 5x
    expect train_batch_too_small 2 "--batch '3'" train --out "$o" --batch 3
    expect train_batch_too_large 2 "--batch '99999999999'" train --out "$o" --batch 99999999999
    expect train_seed_negative 2 "--seed '-1'" train --out "$o" --seed -1
    expect train_unknown_option 2 "unknown option '--bogus'" train --out "$o" --bogus
    expect train_set_unknown_field 2 "pinn.bogus: no such numeric field" train --out "$o" \
        --set bogus=1
    expect train_set_not_a_number 2 "--set 'width=x': expected NAME=NUMBER" train --out "$o" \
        --set width=x
    expect train_set_out_of_range 1 "pinn.width" train --out "$o" --set width=0
    expect train_until_not_positive 2 "--until '-5': expected a positive number" train \
        --out "$o" --until -5
    expect train_out_empty 2 "--out needs a value" train --out ""
    expect train_resume_missing_value 2 "--resume needs a value" train --out "$o" --resume
    expect train_two_scenes 2 "more than one scene given ('$tmp/small.txt')" train --out "$o" \
        "$tmp/small.txt" "$tmp/small.txt"
    expect train_resume_with_scene 2 "--resume takes the checkpoint's scene" train --out "$o" \
        --resume "$tmp/x.ckpt" "$tmp/small.txt"
    expect train_scene_missing 1 "$tmp/nope.txt: cannot open" train --out "$o" "$tmp/nope.txt"
    expect train_scene_unknown_key 1 "$tmp/bad_key.txt:3: key 'Dx': unknown key" train \
        --out "$o" "$tmp/bad_key.txt"
    expect train_scene_out_of_range 1 "$tmp/bad_range.txt:2: key 'Du'" train --out "$o" \
        "$tmp/bad_range.txt"
    expect train_scene_not_a_number 1 "$tmp/bad_number.txt:1: key 'T': 'abc' is not a number" \
        train --out "$o" "$tmp/bad_number.txt"
    expect train_scene_short_wrinkle 1 "$tmp/bad_wrinkle.txt:1: key 'wrinkle': expected 4" \
        train --out "$o" "$tmp/bad_wrinkle.txt"
    expect train_scene_duplicate_key 1 "$tmp/bad_duplicate.txt:2: key 'T': duplicate" \
        train --out "$o" "$tmp/bad_duplicate.txt"
    expect train_resume_missing_file 1 "$tmp/nope.ckpt: cannot open" train --out "$o" \
        --resume "$tmp/nope.ckpt"
    expect train_resume_empty_file 1 "$tmp/empty.ckpt: not an impinn checkpoint" train \
        --out "$o" --resume "$tmp/empty.ckpt"
    expect train_resume_text_file 1 "$tmp/text.ckpt: not an impinn checkpoint" train \
        --out "$o" --resume "$tmp/text.ckpt"
    gone train_errors_create_no_output_folder "$o"
    # --movie: V over time as an APNG of 41 frames
    if (cd "$work" && "$B/train" --batch 8 --iters 2 --until 2 --out "$tmp/movie_out" \
            --movie "$tmp/movie.png" "$tmp/small.txt") >"$tmp/stdout" 2>"$tmp/stderr" &&
        [ "$(head -c 8 "$tmp/movie.png" | od -An -tx1 | tr -d ' \n')" = 89504e470d0a1a0a ] &&
        [ "$(grep -ao acTL "$tmp/movie.png" | wc -l)" -eq 1 ] &&
        [ "$(grep -ao fcTL "$tmp/movie.png" | wc -l)" -eq 41 ]; then
        ok train_movie_writes_an_apng_of_41_frames
    else
        fail train_movie_writes_an_apng_of_41_frames "$(tail -c 300 "$tmp/stderr")"
    fi
    : >"$tmp/a_file"
    expect train_out_under_a_file 1 "$tmp/a_file/sub" train --batch 8 --iters 1 \
        --out "$tmp/a_file/sub" "$tmp/small.txt"
fi

# --- train: SIGINT, SIGTERM, SIGKILL and resume -------------------------------------------------
ckpt=
if have train && have probe; then
    d=$tmp/interrupted
    (cd "$work" && exec "$B/train" --paper --batch 64 --iters 10000000 --seed 3 --out "$d") \
        >"$tmp/int.out" 2>"$tmp/int.err" &
    pid=$!
    sleep 3
    kill -INT "$pid"
    wait "$pid"
    rc=$?
    n=$(sed -n 's/^train: \([0-9]*\) iterations in .*/\1/p' "$tmp/int.out")
    if [ "$rc" -ne 130 ] || [ -z "$n" ] || [ ! -f "$d/model.ckpt" ]; then
        fail train_sigint_saves_and_exits_130 \
            "exit $rc, iterations '$n'; $(tail -c 300 "$tmp/int.err")"
    else
        ok train_sigint_saves_and_exits_130
        ckpt=$d/model.ckpt
    fi
    if [ -n "$(find "$d" "$work" -name '*.tmp')" ] || [ -n "$(ls -A "$work")" ]; then
        fail train_sigint_leaves_no_temporary "$(ls "$d" "$work")"
    else
        ok train_sigint_leaves_no_temporary
    fi
fi
if [ -n "$ckpt" ]; then
    if "$B/probe" "$ckpt" >"$tmp/probe_int.csv" 2>"$tmp/stderr" &&
        [ "$(wc -l <"$tmp/probe_int.csv")" -eq 76 ]; then
        ok probe_answers_for_the_interrupted_checkpoint
    else
        fail probe_answers_for_the_interrupted_checkpoint "$(head -c 300 "$tmp/stderr")"
    fi
    # resume to n + 25 iterations == an uninterrupted run of n + 25 with the same seed
    total=$((n + 25))
    (cd "$work" && "$B/train" --resume "$ckpt" --iters "$total" --out "$tmp/resumed") \
        >"$tmp/res.out" 2>"$tmp/res.err"
    rc1=$?
    (cd "$work" && "$B/train" --paper --batch 64 --iters "$total" --seed 3 --out "$tmp/straight") \
        >"$tmp/str.out" 2>"$tmp/str.err"
    rc2=$?
    "$B/probe" "$tmp/resumed/model.ckpt" >"$tmp/probe_res.csv" 2>/dev/null
    "$B/probe" "$tmp/straight/model.ckpt" >"$tmp/probe_str.csv" 2>/dev/null
    if [ "$rc1" -ne 0 ] || [ "$rc2" -ne 0 ]; then
        fail train_resume_equals_uninterrupted_run "exit $rc1 / $rc2: $(tail -c 200 "$tmp/res.err")"
    elif [ ! -s "$tmp/probe_res.csv" ] || ! cmp -s "$tmp/probe_res.csv" "$tmp/probe_str.csv"; then
        fail train_resume_equals_uninterrupted_run "probe outputs differ (n = $n)"
    elif cmp -s "$tmp/probe_res.csv" "$tmp/probe_int.csv"; then
        fail train_resume_equals_uninterrupted_run "the resumed run did not train"
    else
        ok train_resume_equals_uninterrupted_run
    fi
    # SIGTERM behaves like SIGINT
    (cd "$work" && exec "$B/train" --paper --batch 64 --iters 10000000 --out "$tmp/term") \
        >"$tmp/term.out" 2>&1 &
    pid=$!
    sleep 2
    kill -TERM "$pid"
    wait "$pid"
    rc=$?
    if [ "$rc" -eq 130 ] && "$B/probe" "$tmp/term/model.ckpt" >/dev/null 2>&1; then
        ok train_sigterm_saves_and_exits_130
    else
        fail train_sigterm_saves_and_exits_130 "exit $rc; $(tail -c 200 "$tmp/term.out")"
    fi
    # SIGKILL mid-run (no chance to save): the checkpoint it resumed from stays intact
    cp "$ckpt" "$tmp/before.ckpt"
    (cd "$work" && exec "$B/train" --resume "$ckpt" --iters 10000000 --out "$(dirname "$ckpt")") \
        >/dev/null 2>&1 &
    pid=$!
    sleep 2
    kill -KILL "$pid"
    wait "$pid" 2>/dev/null
    if cmp -s "$ckpt" "$tmp/before.ckpt" && "$B/probe" "$ckpt" >/dev/null 2>&1; then
        ok train_sigkill_keeps_the_previous_checkpoint
    else
        fail train_sigkill_keeps_the_previous_checkpoint "checkpoint changed or unreadable"
    fi
    # corrupt and truncated copies
    cp "$ckpt" "$tmp/flipped.ckpt"
    printf 'X' | dd of="$tmp/flipped.ckpt" bs=1 seek=5000 conv=notrunc 2>/dev/null
    head -c 10000 "$ckpt" >"$tmp/truncated.ckpt"
    expect train_resume_corrupt_file 1 "$tmp/flipped.ckpt: CRC mismatch" train --out "$tmp/o2" \
        --resume "$tmp/flipped.ckpt"
    expect train_resume_truncated_file 1 "$tmp/truncated.ckpt: CRC mismatch" train \
        --out "$tmp/o2" --resume "$tmp/truncated.ckpt"
    gone train_resume_errors_create_no_output_folder "$tmp/o2"
elif have probe; then
    skip "probe checkpoint cases (no checkpoint from build/train)"
fi

# --- train: time-marching windows, resume mid-march, the wall budget -------------------------
if have train && have probe; then
    # windows [0, 2] and [2, 5] at 20 iterations each, straight or resumed after the first;
    # a pool of 16384, all of which march_diagnose's table 2 covers
    (cd "$work" && "$B/train" --batch 64 --until 5 --iters 20 --set march_pool=16384 \
        --out "$tmp/m_straight") >"$tmp/m1.out" 2>&1
    rc1=$?
    (cd "$work" && "$B/train" --batch 64 --until 2 --iters 20 --set march_pool=16384 \
        --out "$tmp/m_half") >"$tmp/m2.out" 2>&1
    rc2=$?
    (cd "$work" && "$B/train" --resume "$tmp/m_half/model.ckpt" --until 5 --iters 20 \
        --out "$tmp/m_resumed") >"$tmp/m3.out" 2>&1
    rc3=$?
    "$B/probe" "$tmp/m_straight/model.ckpt" >"$tmp/m_str.csv" 2>"$tmp/m_str.err"
    "$B/probe" "$tmp/m_resumed/model.ckpt" >"$tmp/m_res.csv" 2>/dev/null
    if [ "$rc1$rc2$rc3" != 000 ]; then
        fail train_march_resume_equals_uninterrupted_run "exit $rc1 $rc2 $rc3: $(tail -c 300 "$tmp/m3.out")"
    elif [ "$(wc -l <"$tmp/m_str.csv")" -ne 76 ] || ! cmp -s "$tmp/m_str.csv" "$tmp/m_res.csv"; then
        fail train_march_resume_equals_uninterrupted_run "probe outputs differ: $(head -c 200 "$tmp/m_str.err")"
    else
        ok train_march_resume_equals_uninterrupted_run
    fi
    # score's pattern table: at t = 0 the model is the initial condition exactly (hard IC), so
    # its V statistics match the truth's (the same field on the SFEM mesh) to within 3% (5%
    # for the wavelength, a spectral peak on a 40 x 40 mesh), and no V leaves [0, 1]
    if have score && "$B/score" "$tmp/m_straight/model.ckpt" --n 40 0 5 >"$tmp/score.out" 2>&1 &&
        awk '/^V patterns/ { table = 1 } table && $1 == "0" { rows++
                 for (c = 3; c <= 9; c += 2) { d = $c; sub(/%/, "", d); d = d < 0 ? -d : d
                                               if (d > (c == 9 ? 5 : 3)) bad = 1 }
                 if ($10 != 0) bad = 1 }
             table && $1 == "5" { rows++ }
             END { exit !(rows == 2 && !bad) }' "$tmp/score.out"; then
        ok score_pattern_statistics_of_the_exact_initial_condition_match_the_truth
    else
        fail score_pattern_statistics_of_the_exact_initial_condition_match_the_truth \
            "$(tail -n 4 "$tmp/score.out")"
    fi
    # march_diagnose: at the unmoved pool points at s = 0 the RMS of the PDE rate of the model's
    # state (from predictions) is the window's scale (from the library's pool jets); table 4's
    # misfit at the scene's coefficients is table 1's mean (resid / f)^2, and its least-squares
    # coefficients fit the model's rates no worse than the scene's do
    if have march_diagnose; then
        help march_diagnose_help march_diagnose
        expect march_diagnose_missing_checkpoint 1 "$tmp/nope.ckpt" march_diagnose "$tmp/nope.ckpt"
        if "$B/march_diagnose" "$tmp/m_straight/model.ckpt" --n 40 --grid 32 1 4 \
            >"$tmp/diag.out" 2>&1 &&
            awk 'NR == 1 { for (i = 1; i < NF; ++i) if ($i == "scales") { su = $(i + 1); sv = $(i + 2) } }
                 /^V along the edges/ { table = 3 } /^the coefficients/ { table = 4 }
                 ($1 == "1" || $1 == "4") && !table { rows++
                     m[$1] = (($5 / $4) ^ 2 + ($10 / $9) ^ 2) / 2 }
                 ($1 == "1" || $1 == "4") && table == 4 { fits++; d = $(NF - 1) - m[$1]
                     if (!($(NF - 1) > 0 && $NF >= 0 && $NF <= $(NF - 1) * (1 + 1e-9) &&
                           d < 0.01 * m[$1] + 1e-4 && -d < 0.01 * m[$1] + 1e-4)) bad = 1 }
                 $1 == "0e+00" && $2 == "0.00" { fu = $7; fv = $8 }
                 END { exit !(rows == 2 && fits == 2 && !bad && su > 0 && fu > 0 &&
                              (fu - su) / su < 0.01 && (su - fu) / su < 0.01 &&
                              (fv - sv) / sv < 0.01 && (sv - fv) / sv < 0.01) }' "$tmp/diag.out"; then
            ok march_diagnose_rate_at_the_pool_is_the_window_scale
        else
            fail march_diagnose_rate_at_the_pool_is_the_window_scale "$(head -c 600 "$tmp/diag.out")"
        fi
    fi
    # error_origin: the SFEM restarted from the model at t0 = 0 is the truth itself (the hard
    # initial condition is the scene's, vertex for vertex), and restarted at t0 = t it has the
    # model's own error at t up to the mesh's interpolation of the model (within 10% at n = 120)
    if have error_origin; then
        help error_origin_help error_origin
        expect error_origin_refuses_decreasing_restarts 2 "--from '5,2': expected at most 32 ascending" \
            error_origin "$tmp/m_straight/model.ckpt" --from 5,2
        expect error_origin_refuses_a_trailing_comma_in_restarts 2 "--from '1,': expected" \
            error_origin "$tmp/m_straight/model.ckpt" --from 1,
        expect error_origin_refuses_an_unknown_option 2 "unknown option '--grd'" \
            error_origin "$tmp/m_straight/model.ckpt" --grd 8
        expect error_origin_refuses_a_restart_past_the_horizon 2 "t0 = 7 is past the model's horizon 5" \
            error_origin "$tmp/m_straight/model.ckpt" --from 0,7
        expect error_origin_refuses_times_past_the_scene_end 2 "past the scene's T = 2000" \
            error_origin "$tmp/m_straight/model.ckpt" 2500
        if "$B/error_origin" "$tmp/m_straight/model.ckpt" --n 120 --grid 32 --from 0,2,5 2 5 \
            >"$tmp/origin.out" 2>&1 &&
            awk '$1 == "0" && $2 == "|" { zero = ($3 < 1e-4 && $5 < 1e-4 && $6 < 1e-4 && $8 < 1e-4) }
                 $1 == "2" && $2 == "|" { at2 = $5 }
                 $1 == "5" && $2 == "|" { at5 = $6 }
                 $1 == "model" { m2 = $5; m5 = $8 }
                 function near(a, b) { return a > 0 && b > 0 && a < 1.1 * b && b < 1.1 * a }
                 END { exit !(zero && near(at2, m2) && near(at5, m5)) }' "$tmp/origin.out"; then
            ok error_origin_restart_at_zero_is_the_truth_and_at_t_the_model
        else
            fail error_origin_restart_at_zero_is_the_truth_and_at_t_the_model \
                "$(head -c 600 "$tmp/origin.out")"
        fi
    fi
    # late_window: rewound to the window edge t0 = 2 and retrained, the model starts from the
    # state it had (at t0 the retrained and the as-trained scores agree digit for digit: the
    # exact dynamics start from the model's values at the vertices); a field fixed at create
    # is refused by name
    if have late_window; then
        help late_window_help late_window
        expect late_window_needs_a_start_time 2 "--from T0 is required" \
            late_window "$tmp/m_straight/model.ckpt"
        expect late_window_refuses_a_start_past_the_last_window_edge 2 "no window edge >= T0" \
            late_window "$tmp/m_straight/model.ckpt" --from 4
        expect late_window_refuses_a_field_fixed_at_create 1 "pinn.n_bc is fixed when the model is created" \
            late_window "$tmp/m_straight/model.ckpt" --from 1 --span 3 --n 40 --grid 32 --set n_bc=32
        if "$B/late_window" "$tmp/m_straight/model.ckpt" --from 1 --span 3 --iters 20 --n 40 \
            --grid 32 --set lr=5e-3 >"$tmp/late.out" 2>&1 &&
            awk '$2 == "|" && $1 == "2" { start = ($3 == $9 && $5 == $11 && $5 > 0) }
                 $2 == "|" && $1 == "5" { end = ($9 > 0 && $11 > 0 && $11 < 1) }
                 END { exit !(start && end) }' "$tmp/late.out"; then
            ok late_window_retrained_windows_start_from_the_models_state
        else
            fail late_window_retrained_windows_start_from_the_models_state "$(head -c 600 "$tmp/late.out")"
        fi
    fi
    # inverse_bias: the SFEM at k x 1.01 in the model's place gives back k +1% (log 1.01) and
    # the other coefficients 0 through the central-difference sensitivities, at both snapshot
    # sets; the model's rows are finite
    if have inverse_bias; then
        help inverse_bias_help inverse_bias
        expect inverse_bias_refuses_decreasing_times 2 "bad value '5,2' for --times" \
            inverse_bias --times 5,2
        expect inverse_bias_refuses_a_trailing_comma_in_times 2 "bad value '2,5,' for --times" \
            inverse_bias --times 2,5,
        if "$B/inverse_bias" "$tmp/m_straight/model.ckpt" --n 40 --dt 0.5 --truth-n 40 \
            --truth-dt 0.5 --times 2,5 --points 300 >"$tmp/ib.out" 2>&1 &&
            awk 'function a(x) { sub(/%/, "", x); x += 0; return x < 0 ? -x : x }
                 $1 == "check:" { rows++
                     if (a($12) < 0.97 || a($12) > 1.02 || a($11) > 0.02 || a($13) > 0.02 ||
                         a($14) > 0.02) bad = 1 }
                 $1 ~ /model\.ckpt$/ { models++; if (!($5 >= 0 && $5 < 1e9)) bad = 1 }
                 END { exit !(rows == 2 && models == 2 && !bad) }' "$tmp/ib.out"; then
            ok inverse_bias_recovers_a_known_k_shift_through_the_sensitivities
        else
            fail inverse_bias_recovers_a_known_k_shift_through_the_sensitivities \
                "$(tail -n 8 "$tmp/ib.out")"
        fi
    fi
    # probe refuses times past the trained windows (t = 5 lies in window [2, 5])
    printf 'u,v,t\n0.5,0.5,4.9\n0.5,0.5,5.1\n' >"$tmp/m_pts.csv"
    expect probe_refuses_t_past_the_trained_windows 1 "outside [0,1]^2 x [0,5]" \
        probe "$tmp/m_straight/model.ckpt" "$tmp/m_pts.csv"
    # --minutes: a 3-second budget over two windows stops by itself (the watchdog is only
    # there so a hang fails instead of blocking) with a checkpoint that answers t <= 5
    if (cd "$work" && timeout 120 "$B/train" --batch 64 --until 5 --minutes 0.05 \
        --out "$tmp/m_budget") >"$tmp/m4.out" 2>&1 &&
        grep -q "window 1/2 done" "$tmp/m4.out" &&
        "$B/probe" "$tmp/m_budget/model.ckpt" >"$tmp/m_bud.csv" 2>/dev/null &&
        [ "$(wc -l <"$tmp/m_bud.csv")" -eq 76 ] && grep -q ',5,' "$tmp/m_bud.csv"; then
        ok train_minutes_budget_stops_with_a_checkpoint_for_every_t
    else
        fail train_minutes_budget_stops_with_a_checkpoint_for_every_t "$(tail -c 300 "$tmp/m4.out")"
    fi
fi

# --- probe -----------------------------------------------------------------------------------
if have probe; then
    help probe_help probe
    expect probe_no_arguments 2 "usage: probe" probe
    expect probe_unknown_option 2 "usage: probe" probe -x
    expect probe_too_many_arguments 2 "usage: probe" probe a b c
    expect probe_checkpoint_missing 1 "$tmp/nope.ckpt: cannot open" probe "$tmp/nope.ckpt"
    expect probe_checkpoint_empty 1 "$tmp/empty.ckpt: not an impinn checkpoint" probe \
        "$tmp/empty.ckpt"
    expect probe_checkpoint_text 1 "$tmp/text.ckpt: not an impinn checkpoint" probe \
        "$tmp/text.ckpt"
fi
if have probe && [ -n "$ckpt" ]; then
    expect probe_checkpoint_corrupt 1 "$tmp/flipped.ckpt: CRC mismatch" probe "$tmp/flipped.ckpt"
    expect probe_checkpoint_truncated 1 "$tmp/truncated.ckpt: CRC" probe "$tmp/truncated.ckpt"
    p=$tmp/pts
    printf 'u,v,t\n0.5,0.5,0\n# c\n0.25, 0.75 ,1000\n' >"$p.good.csv"
    printf '0.5,0.5,0\n0.5,abc,1\n' >"$p.nan2.csv"
    printf 'nan,0.5,1\n' >"$p.nan1.csv"
    printf '0.5,0.5\n' >"$p.short.csv"
    printf '0.5,0.5,1,7\n' >"$p.trail.csv"
    printf '0.5,1.5,1\n' >"$p.outside.csv"
    printf '0.5,0.5,1e9\n' >"$p.late.csv"
    awk 'BEGIN { s = "0.5,0.5,1"; for (i = 0; i < 1100; i++) s = s " "; print s }' >"$p.long.csv"
    expect probe_points_missing 1 "$tmp/nope.csv: cannot open" probe "$ckpt" "$tmp/nope.csv"
    expect probe_points_not_a_number 1 "$p.nan2.csv:2: value 2 is not a finite number" probe \
        "$ckpt" "$p.nan2.csv"
    expect probe_points_nan 1 "$p.nan1.csv:1: value 1 is not a finite number" probe "$ckpt" \
        "$p.nan1.csv"
    expect probe_points_missing_value 1 "$p.short.csv:1: expected 'u,v,t'" probe "$ckpt" \
        "$p.short.csv"
    expect probe_points_trailing 1 "$p.trail.csv:1: trailing characters" probe "$ckpt" \
        "$p.trail.csv"
    expect probe_points_outside_the_square 1 "$p.outside.csv:1: point (0.5, 1.5, 1) outside" \
        probe "$ckpt" "$p.outside.csv"
    expect probe_points_after_T 1 "$p.late.csv:1: point (0.5, 0.5, 1e+09) outside" probe \
        "$ckpt" "$p.late.csv"
    expect probe_points_line_too_long 1 "$p.long.csv:1: line longer than 1023" probe "$ckpt" \
        "$p.long.csv"
    if "$B/probe" "$ckpt" "$p.good.csv" >"$tmp/stdout" 2>"$tmp/stderr" &&
        [ "$(wc -l <"$tmp/stdout")" -eq 3 ] && head -n 1 "$tmp/stdout" | grep -q '^u,v,t,U,V'; then
        ok probe_points_good_file
    else
        fail probe_points_good_file "$(head -c 300 "$tmp/stderr")"
    fi
fi

# --- geometry ----------------------------------------------------------------------------------
if have geometry; then
    o=$tmp/geometry_out
    help geometry_help geometry
    expect geometry_n_missing 2 "--n needs a value" geometry --out "$o" --n
    expect geometry_n_too_small 2 "--n '1': need an integer in 2..100000" geometry --out "$o" --n 1
    expect geometry_n_too_large 2 "--n '100001'" geometry --out "$o" --n 100001
    expect geometry_n_overflow 2 "--n '99999999999999999999999'" geometry --out "$o" \
        --n 99999999999999999999999
    expect geometry_n_not_a_number 2 "--n 'abc'" geometry --out "$o" --n abc
    expect geometry_out_missing 2 "--out needs a directory" geometry --out
    expect geometry_out_empty 2 "--out needs a directory" geometry --out ""
    expect geometry_unknown_option 2 "unknown option '--bogus'" geometry --out "$o" --bogus
    expect geometry_two_scenes 2 "more than one scene file" geometry --out "$o" \
        "$tmp/small.txt" "$tmp/small.txt"
    expect geometry_scene_missing 1 "$tmp/nope.txt: cannot open" geometry --out "$o" "$tmp/nope.txt"
    expect geometry_scene_unknown_key 1 "$tmp/bad_key.txt:3: key 'Dx'" geometry --out "$o" \
        "$tmp/bad_key.txt"
    expect geometry_scene_out_of_range 1 "$tmp/bad_range.txt:2: key 'Du'" geometry --out "$o" \
        "$tmp/bad_range.txt"
    gone geometry_errors_create_no_output_folder "$o"
    : >"$tmp/a_file"
    "$B/geometry" --n 8 --out "$tmp/a_file/sub" >/dev/null 2>"$tmp/stderr"
    rc=$?
    if [ "$rc" -ne 0 ] && grep -qF "$tmp/a_file/sub" "$tmp/stderr"; then
        ok geometry_out_under_a_file
    else
        fail geometry_out_under_a_file "exit $rc: $(head -c 200 "$tmp/stderr")"
    fi
fi

# --- ensemble ------------------------------------------------------------------------------------
if have ensemble; then
    o=$tmp/ensemble_out
    help ensemble_help ensemble
    expect ensemble_members_zero 2 "bad argument '--members 0'" ensemble --out "$o" --members 0
    expect ensemble_n_not_a_number 2 "bad argument '--n abc'" ensemble --out "$o" --n abc
    expect ensemble_dt_missing 2 "bad argument '--dt '" ensemble --out "$o" --dt
    expect ensemble_unknown_option 2 "bad argument '--bogus 1'" ensemble --out "$o" --bogus 1
    expect ensemble_scene_missing 1 "$tmp/nope.txt: cannot open" ensemble --out "$o" "$tmp/nope.txt"
    expect ensemble_scene_unknown_key 1 "$tmp/bad_key.txt:3: key 'Dx'" ensemble --out "$o" \
        "$tmp/bad_key.txt"
    gone ensemble_errors_create_no_output_folder "$o"
    # every realization failing is exit 3, with the CSV saying why
    "$B/ensemble" --members 1 --fail 0 --n 8 --T 1 --out "$o" >/dev/null 2>&1
    rc=$?
    if [ "$rc" -eq 3 ] && grep -q '^0,1,0,nan,.*grf_sigma' "$o/ensemble.csv"; then
        ok ensemble_all_failed_is_exit_3_with_reasons
    else
        fail ensemble_all_failed_is_exit_3_with_reasons "exit $rc"
    fi
    rm -rf "$o"
fi

# --- embed: the host frame loop --------------------------------------------------------------
if have embed; then
    help embed_help embed
    # init, frames 0..4, cleanup: a CSV line per marker (3) and frame, the PINN's columns in
    # every line at the newest time it answers (t_pinn: 0 until a window has trained, never
    # past the frame's t), the host's log on stderr, nothing left behind; the SFEM's columns
    # are the same with no PINN at all (training inside the frames leaves the host's solver
    # alone)
    if (cd "$work" && "$B/embed" --frames 4 --iters 5 --budget 10) >"$tmp/emb1" 2>"$tmp/stderr" &&
        (cd "$work" && "$B/embed" --frames 4 --iters 0) >"$tmp/emb0" 2>/dev/null &&
        [ "$(head -n 1 "$tmp/emb1")" = "frame,t,marker,u,v,U_sfem,V_sfem,t_pinn,U_pinn,V_pinn" ] &&
        [ "$(wc -l <"$tmp/emb1")" -eq 16 ] &&
        awk -F, 'NR > 1 && (NF != 10 || $8 == "" || $8 > $2 || $9 == "" || $10 == "") { bad = 1 }
                 NR > 1 && $1 == 0 && $8 == 0 { n++ }
                 END { exit !(n == 3 && !bad) }' "$tmp/emb1" &&
        [ "$(cut -d, -f1-7 "$tmp/emb1")" = "$(cut -d, -f1-7 "$tmp/emb0")" ] &&
        grep -q '^embed \[frame 4\] PINN: [0-9]* steps in 4 frames of 10 ms' "$tmp/stderr" &&
        [ -z "$(ls -A "$work")" ]; then
        ok embed_runs_its_frames_and_logs_through_the_host
    else
        fail embed_runs_its_frames_and_logs_through_the_host "$(tail -c 300 "$tmp/stderr")"
    fi
    # the library's progress lines (impinn_pinn_step, log_every 10) reach the host's logger
    if (cd "$work" && "$B/embed" --frames 4 --iters 20 --budget 100) >/dev/null 2>"$tmp/stderr" &&
        grep -q '^embed \[frame [0-9]*\] impinn: it 10  window 1/[0-9]* .* it/s' "$tmp/stderr"; then
        ok embed_library_progress_lines_reach_the_host_log
    else
        fail embed_library_progress_lines_reach_the_host_log "$(tail -c 300 "$tmp/stderr")"
    fi
    # the frame loop's check moved to tests/test_sfem.c
    # (sfem_advanced_frame_by_frame_equals_one_counted_run)
    expect embed_verify_is_an_unknown_option 2 "unknown option '--verify'" embed --verify
    expect embed_frame_dt_not_a_step_multiple 2 "--frame-dt 0.3: need a multiple of 0.5" embed \
        --frame-dt 0.3
    expect embed_budget_negative 2 "--budget '-1': expected a number" embed --budget -1
    expect embed_past_T 2 "is past T" embed --frames 100000 --iters 0
fi

# --- sfem ----------------------------------------------------------------------------------------
if have sfem; then
    o=$tmp/sfem_out
    help sfem_help sfem
    expect sfem_n_missing 2 "--n needs a value" sfem --out "$o" --n
    expect sfem_n_too_small 2 "--n '1': sfem.n = 1 (need 2..4096" sfem --out "$o" --n 1
    expect sfem_n_fraction 2 "--n '20.5'" sfem --out "$o" --n 20.5
    expect sfem_dt_zero 2 "--dt '0'" sfem --out "$o" --dt 0
    expect sfem_dt_not_a_number 2 "--dt 'nan'" sfem --out "$o" --dt nan
    expect sfem_T_negative 2 "--T '-5'" sfem --out "$o" --T -5
    expect sfem_delaunay_out_of_range 2 "--delaunay '3'" sfem --out "$o" --delaunay 3
    expect sfem_scheme_unknown 2 "--scheme 'rk4': need imex" sfem --out "$o" --scheme rk4
    expect sfem_tol_out_of_range 2 "--tol '2': sfem.tol = 2 (need 0 <= tol < 1" sfem --out "$o" --tol 2
    expect sfem_threads_not_integral 2 "--threads '1.5'" sfem --out "$o" --threads 1.5
    expect sfem_out_empty 2 "bad option or value at '--out'" sfem --out ""
    # --movie: V over time as an APNG of 41 frames; adaptive steps land on T
    if (cd "$work" && "$B/sfem" --n 20 --T 40 --scheme cnab2 --tol 1e-3 --out "$tmp/sfem_mv" \
            --movie "$tmp/sfem_movie.png") >"$tmp/stdout" 2>"$tmp/stderr" &&
        [ "$(head -c 8 "$tmp/sfem_movie.png" | od -An -tx1 | tr -d ' \n')" = 89504e470d0a1a0a ] &&
        [ "$(grep -ao acTL "$tmp/sfem_movie.png" | wc -l)" -eq 1 ] &&
        [ "$(grep -ao fcTL "$tmp/sfem_movie.png" | wc -l)" -eq 41 ] &&
        grep -q "^t    40.00" "$tmp/stdout"; then
        ok sfem_movie_writes_an_apng_of_41_frames
    else
        fail sfem_movie_writes_an_apng_of_41_frames "$(tail -c 300 "$tmp/stderr")"
    fi
    # the n = 200 movie: at most 4 MB, every chunk's CRC and every frame read by Python's zlib
    if ! command -v python3 >/dev/null 2>&1; then
        skip sfem_movie_n200_is_small_and_decodes_with_zlib
    elif (cd "$work" && "$B/sfem" --n 200 --T 500 --out "$tmp/sfem_big" \
            --movie "$tmp/sfem_big.png") >"$tmp/stdout" 2>"$tmp/stderr" &&
        [ "$(wc -c <"$tmp/sfem_big.png")" -le 4000000 ] &&
        python3 - "$tmp/sfem_big.png" >"$tmp/zlib.txt" 2>&1 <<'PY'
import struct, sys, zlib
d = open(sys.argv[1], 'rb').read()
p, frames, w, h = 8, 0, 0, 0
while p < len(d):
    n, = struct.unpack('>I', d[p:p + 4])
    kind, body = d[p + 4:p + 8], d[p + 8:p + 8 + n]
    assert zlib.crc32(kind + body) == struct.unpack('>I', d[p + 8 + n:p + 12 + n])[0]
    if kind == b'IHDR': w, h = struct.unpack('>II', body[:8])
    if kind in (b'IDAT', b'fdAT'):
        raw = zlib.decompress(body if kind == b'IDAT' else body[4:])
        assert len(raw) == h * (1 + 3 * w) and all(raw[y * (1 + 3 * w)] == 0 for y in range(h))
        frames += 1
    p += 12 + n
assert frames == 41, frames
PY
    then
        ok sfem_movie_n200_is_small_and_decodes_with_zlib
    else
        fail sfem_movie_n200_is_small_and_decodes_with_zlib "$(ls -l "$tmp/sfem_big.png"; tail -c 300 "$tmp/zlib.txt")"
    fi
    expect sfem_unknown_option 2 "bad option or value at '--bogus'" sfem --out "$o" --bogus
    expect sfem_too_many_steps 2 "steps is too many" sfem --out "$o" --dt 1e-9
    expect sfem_two_scenes 2 "more than one scene" sfem --out "$o" "$tmp/small.txt" "$tmp/small.txt"
    expect sfem_scene_missing 1 "$tmp/nope.txt: cannot open" sfem --out "$o" "$tmp/nope.txt"
    expect sfem_scene_unknown_key 1 "$tmp/bad_key.txt:3: key 'Dx'" sfem --out "$o" \
        "$tmp/bad_key.txt"
    gone sfem_errors_create_no_output_folder "$o"
    if true; then # sfem_unstable_dt_leaves_no_partial_file (fixed)
        # IMEX past its limit: the run stops with a message; mass.csv must not stay half written
        "$B/sfem" --n 12 --dt 1000 --T 10000 --out "$o" >/dev/null 2>"$tmp/stderr"
        rc=$?
        if [ "$rc" -ne 0 ] && grep -q "NaN" "$tmp/stderr" && [ ! -e "$o/mass.csv" ]; then
            ok sfem_unstable_dt_leaves_no_partial_file
        else
            fail sfem_unstable_dt_leaves_no_partial_file \
                "exit $rc, files: $(ls "$o" 2>&1 | tr '\n' ' ')"
        fi
        rm -rf "$o"
    fi
fi

# --- hello: the quickstart runs, and the header's quickstart is its code ----------------------
if have hello; then
    if (cd "$work" && "$B/hello" "$tmp/hello.png") >"$tmp/stdout" 2>"$tmp/stderr" &&
        grep -q "relative L2 of PINN vs SFEM: U [0-9.e-]*, V [0-9.e-]*" "$tmp/stdout" &&
        [ -s "$tmp/hello.png" ] && [ -z "$(ls -A "$work")" ]; then
        ok hello_runs_and_writes_its_picture
    else
        fail hello_runs_and_writes_its_picture "$(tail -c 300 "$tmp/stderr")"
    fi
fi
# infer / observe: every kind of bad observation file is refused with file, line and column,
# a non-zero exit and no output folder; observe then infer --method sfem recovers k; Ctrl-C
# during the PINN fit writes the estimates so far and exits 130
if have infer && have observe; then
    help infer_help infer
    help observe_help observe
    printf 'u,v,t,V\n0.5,0.5,10,nan\n' >"$tmp/obs_nan.csv"
    expect infer_refuses_nan 1 "obs_nan.csv:2: column 4 (V): 'nan' is not finite" infer "$tmp/obs_nan.csv"
    printf 'u,v,t,V\n1.5,0.5,10,0.1\n' >"$tmp/obs_u.csv"
    expect infer_refuses_u_outside 1 "obs_u.csv:2: column 1 (u): 1.5 is outside [0, 1]" infer "$tmp/obs_u.csv"
    printf 'u,v,t,V\n0.5,0.5,-1,0.1\n' >"$tmp/obs_t.csv"
    expect infer_refuses_negative_time 1 "obs_t.csv:2: column 3 (t): -1 is negative" infer "$tmp/obs_t.csv"
    printf 'u,v,t,V\n0.5,0.5,5000,0.1\n' >"$tmp/obs_late.csv"
    expect infer_refuses_time_beyond_the_horizon 1 "beyond the horizon" infer "$tmp/obs_late.csv"
    : >"$tmp/obs_empty.csv"
    expect infer_refuses_an_empty_file 1 "obs_empty.csv: no observations (empty)" infer "$tmp/obs_empty.csv"
    printf 'x,y,t,V\n' >"$tmp/obs_head.csv"
    expect infer_refuses_a_wrong_header 1 "obs_head.csv:1: the header must be" infer "$tmp/obs_head.csv"
    expect infer_refuses_a_missing_file 1 "no_such.csv: cannot open" infer "$tmp/no_such.csv"
    expect infer_refuses_an_unknown_method 2 "--method 'fem': expected pinn or sfem" infer "$tmp/obs_nan.csv" --method fem
    printf 'u,v,t,V\n0.5,0.5,10,0.1\n' >"$tmp/obs_ok.csv"
    expect infer_refuses_an_unknown_coefficient 2 "--learn 'F0,kk': 'kk' is not a coefficient" infer "$tmp/obs_ok.csv" --learn F0,kk
    expect infer_set_reaches_the_training_configuration 1 "key 'pinn.soap_every': -1 is out of range" infer "$tmp/obs_ok.csv" --set soap_every=-1
    expect infer_refuses_an_unknown_training_field 2 "--set: pinn.widht: no such numeric field" infer "$tmp/obs_ok.csv" --set widht=64
    expect observe_refuses_an_unknown_coefficient 2 "--set 'Q=1': 'Q' is not a coefficient" observe "$tmp/o.csv" --set Q=1
    expect observe_refuses_a_trailing_comma_in_times 2 "--times '5,10,': expected" observe "$tmp/o.csv" --times 5,10,
    gone infer_bad_file_makes_no_folder "$work/out"
    if "$B/observe" "$tmp/o.csv" --set k=0.062 --times 5,10 --points 300 --n 24 --dt 0.5 \
        >"$tmp/stdout" 2>"$tmp/stderr" &&
        "$B/infer" "$tmp/o.csv" --method sfem --learn k --n 24 --dt 0.5 --out "$tmp/inf" \
            >"$tmp/stdout" 2>"$tmp/stderr" &&
        [ "$(head -n 1 "$tmp/inf/params.csv")" = "name,estimate,spread" ] &&
        awk -F, 'NR == 2 && $1 == "k" { e = $2 / 0.062 - 1; if (e < 0) e = -e; ok = e < 0.01 && e < 3 * $3 / 0.062 }
                 END { exit !(ok && NR == 2) }' "$tmp/inf/params.csv" &&
        [ -s "$tmp/inf/estimates.svg" ] && [ -s "$tmp/inf/V_t5.png" ] && [ -s "$tmp/inf/V_t10.png" ]
    then
        ok observe_then_infer_sfem_recovers_k
    else
        fail observe_then_infer_sfem_recovers_k "$(tail -c 300 "$tmp/stderr") $(cat "$tmp/inf/params.csv" 2>/dev/null)"
    fi
    if "$B/observe" "$tmp/o2.csv" --times 1,2 --points 50 --n 16 --dt 0.5 >"$tmp/stdout" 2>"$tmp/stderr" &&
        "$B/infer" "$tmp/o2.csv" --learn k,Dv --minutes 0.05 --set march_pool=4096 --out "$tmp/inf2" \
            >"$tmp/stdout" 2>"$tmp/stderr" &&
        [ "$(wc -l <"$tmp/inf2/params.csv")" -eq 3 ] && [ -s "$tmp/inf2/model.ckpt" ] &&
        grep -q '^Dv,' "$tmp/inf2/params.csv" && [ -s "$tmp/inf2/V_t2.png" ]
    then
        ok infer_pinn_writes_estimates_checkpoint_and_pictures
    else
        fail infer_pinn_writes_estimates_checkpoint_and_pictures "$(tail -c 300 "$tmp/stderr")"
    fi
    # Ctrl-C stops the PINN fit: the estimates so far are written, exit 130. A background job
    # starts with SIGINT ignored until infer installs its handler, so the signal is repeated
    # (an exited infer stays a zombie until the wait: a bounded loop).
    (cd "$work" && exec "$B/infer" "$tmp/o2.csv" --learn k,Dv --minutes 2 --set march_pool=4096 \
        --out "$tmp/inf3") >"$tmp/stdout" 2>"$tmp/stderr" &
    pid=$!
    sleep 2
    for i in 1 2 3 4 5; do kill -INT "$pid" 2>/dev/null || break; sleep 1; done
    wait "$pid"
    rc=$?
    if [ "$rc" -eq 130 ] && have probe && grep -q "stopped by the callback" "$tmp/stderr" &&
        [ "$(wc -l <"$tmp/inf3/params.csv")" -eq 3 ] && grep -q '^k,' "$tmp/inf3/params.csv" &&
        "$B/probe" "$tmp/inf3/model.ckpt" >/dev/null 2>&1 && [ -s "$tmp/inf3/estimates.svg" ] &&
        [ -z "$(find "$tmp/inf3" -name '*.tmp')" ]
    then
        ok infer_sigint_writes_the_estimates_so_far_and_exits_130
    else
        fail infer_sigint_writes_the_estimates_so_far_and_exits_130 "exit $rc; $(tail -c 300 "$tmp/stderr")"
    fi
fi
# fd_truth: the independent finite-volume solver refuses an unstable step and a bad --set, agrees
# with the SFEM to 0.033 in V at t = 30 (n 97 against 96; without the metric's cross terms 0.055,
# without sqrt(g) in the u-fluxes 0.064), and its observations give infer --method sfem back k
if have fd_truth; then
    help fd_truth_help fd_truth
    expect fd_truth_refuses_a_step_above_the_diffusion_limit 2 "above RK4's diffusion limit" \
        fd_truth --n 257 --dt 5
    expect fd_truth_refuses_an_unknown_coefficient 2 "--set 'Q=1': 'Q' is not a coefficient" \
        fd_truth --set Q=1
    if "$B/fd_truth" --n 97 --dt 0.5 --times 10,30 --compare 96 >"$tmp/fd.out" 2>&1 &&
        awk '/SFEM n 96 vs this/ { rows++; for (i = 1; i < NF; ++i) if ($i == "V") v = $(i + 1) }
             END { exit !(rows == 2 && v > 0 && v < 0.045) }' "$tmp/fd.out"; then
        ok fd_truth_and_the_sfem_agree_to_t_30
    else
        fail fd_truth_and_the_sfem_agree_to_t_30 "$(tail -c 300 "$tmp/fd.out")"
    fi
    if have infer &&
        "$B/fd_truth" --set k=0.062 --n 49 --dt 0.5 --times 5,10 --points 300 --obs "$tmp/fd.csv" \
            >"$tmp/stdout" 2>"$tmp/stderr" &&
        [ "$(head -n 1 "$tmp/fd.csv")" = "u,v,t,V" ] && [ "$(wc -l <"$tmp/fd.csv")" -eq 601 ] &&
        "$B/infer" "$tmp/fd.csv" --method sfem --learn k --n 48 --dt 0.5 --out "$tmp/fdinf" \
            >"$tmp/stdout" 2>"$tmp/stderr" &&
        awk -F, 'NR == 2 && $1 == "k" { e = $2 / 0.062 - 1; if (e < 0) e = -e; ok = e < 0.01 }
                 END { exit !(ok && NR == 2) }' "$tmp/fdinf/params.csv"; then
        ok fd_truth_observations_give_infer_sfem_back_k
    else
        fail fd_truth_observations_give_infer_sfem_back_k "$(tail -c 300 "$tmp/stderr") $(cat "$tmp/fdinf/params.csv" 2>/dev/null)"
    fi
fi
# every line of the quickstart block in impinn.h's top comment is a line of examples/hello.c
sed 's/^ *//' examples/hello.c >"$tmp/hello_lines"
awk '/^     The quickstart, examples\/hello.c/ { on = 1; next }
     on == 1 && /^$/ { on = 2; next }
     on == 2 && /^$/ { exit }
     on == 2 { sub(/^ */, ""); print }' impinn.h >"$tmp/quick_lines"
missing=$(grep -vxF -f "$tmp/hello_lines" "$tmp/quick_lines" | head -n 3)
if [ "$(wc -l <"$tmp/quick_lines")" -ge 20 ] && [ -z "$missing" ]; then
    ok header_quickstart_is_the_code_of_hello_c
else
    fail header_quickstart_is_the_code_of_hello_c "not in examples/hello.c: $missing"
fi
# and so is README's (its lines after the marker, comment lines aside)
awk '/^<!-- quickstart: examples\/hello.c -->/ { on = 1; next }
     on == 1 && /^```c/ { on = 2; next }
     on == 2 && /^```/ { exit }
     on == 2 && !/^\/\*/ { sub(/^ */, ""); print }' README.md >"$tmp/readme_lines"
missing=$(grep -vxF -f "$tmp/hello_lines" "$tmp/readme_lines" | head -n 3)
if [ "$(wc -l <"$tmp/readme_lines")" -ge 20 ] && [ -z "$missing" ]; then
    ok readme_quickstart_is_the_code_of_hello_c
else
    fail readme_quickstart_is_the_code_of_hello_c "not in examples/hello.c: $missing"
fi

# --- the one-concept examples: each runs in a second or two and says what it shows ------------
if have scene_string; then
    help scene_string_help scene_string
    if (cd "$work" && "$B/scene_string") >"$tmp/stdout" 2>"$tmp/stderr" &&
        grep -q '^scene_string: parsed <built-in>: effects wrinkles+sag' "$tmp/stdout" &&
        grep -qF "a bad line is refused: <typo>:3: key 'kill': unknown key" "$tmp/stdout"; then
        ok scene_string_parses_its_text_and_shows_the_error_of_a_typo
    else
        fail scene_string_parses_its_text_and_shows_the_error_of_a_typo \
            "$(tail -c 300 "$tmp/stdout")"
    fi
    expect scene_string_refuses_a_bad_argument 1 "<argument>:1: key 'Dx': unknown key" \
        scene_string 'Dx = 1'
fi
if have own_surface; then
    help own_surface_help own_surface
    # the bump's top against the closed forms K = a^2/s^4 = 100, H = -a/s^2 = -10; and
    # Gauss-Bonnet: int K dM over the square is 0 to quadrature accuracy
    if (cd "$work" && "$B/own_surface") >"$tmp/stdout" 2>"$tmp/stderr" &&
        grep -qF "at the top K = 100 (a^2/s^4 = 100), H = -10 (-a/s^2 = -10)" "$tmp/stdout" &&
        awk '/total curvature/ { v = $0; sub(/.*int K dM = /, "", v); sub(/ .*/, "", v)
                                 v += 0; found = 1; if (v < 0) v = -v; bad = v > 1e-6 }
             END { exit !(found && !bad) }' "$tmp/stdout"; then
        ok own_surface_curvature_matches_the_closed_form_and_gauss_bonnet
    else
        fail own_surface_curvature_matches_the_closed_form_and_gauss_bonnet \
            "$(tail -c 300 "$tmp/stdout")"
    fi
    expect own_surface_width_out_of_range 2 "--width '0.5': expected a number" own_surface \
        --width 0.5
fi
if have resume; then
    help resume_help resume
    if (cd "$work" && "$B/resume" "$tmp/resume.ckpt") >"$tmp/stdout" 2>"$tmp/stderr" &&
        grep -q 'continue exactly (largest loss difference 0)' "$tmp/stdout" &&
        [ "$(grep -c '^  2[1-5] ' "$tmp/stdout")" -eq 5 ] && [ -s "$tmp/resume.ckpt" ] &&
        [ -z "$(ls -A "$work")" ]; then
        ok resume_loaded_and_restored_models_continue_exactly
    else
        fail resume_loaded_and_restored_models_continue_exactly \
            "$(tail -c 300 "$tmp/stdout") $(tail -c 200 "$tmp/stderr")"
    fi
    expect resume_unwritable_checkpoint 1 "$tmp/nope/r.ckpt" resume "$tmp/nope/r.ckpt"
fi
if have user_gemm; then
    help user_gemm_help user_gemm
    # every product went through the user's GEMM: its flop count is impinn.h's cost model
    if (cd "$work" && "$B/user_gemm" 3) >"$tmp/stdout" 2>"$tmp/stderr" &&
        grep -q '^user_gemm: backend user, forwarding to ' "$tmp/stdout" &&
        awk '/GFLOP an iteration/ { a = $0; b = $0; sub(/.*calls \([0-9]* an iteration\), /, "", a)
                                    sub(/ GFLOP.*/, "", a); sub(/.*cost model: /, "", b)
                                    sub(/\).*/, "", b); found = a > 0 && a == b }
             END { exit !found }' "$tmp/stdout"; then
        ok user_gemm_counts_the_flops_of_the_cost_model
    else
        fail user_gemm_counts_the_flops_of_the_cost_model "$(tail -c 300 "$tmp/stdout")"
    fi
    expect user_gemm_bad_iterations 2 "ITERATIONS '3x': expected an integer" user_gemm 3x
fi

echo "$passed passed, $failed failed"
[ "$failed" -eq 0 ]
