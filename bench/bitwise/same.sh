#!/bin/sh
# Does a change keep the PINN's arithmetic bit for bit? Builds bench/bitwise/driver.c and
# examples/train.c against impinn.h of commit REF and of the working tree, runs 8 marching
# cases (hard and soft IC, state inputs, front sampling, learned coefficients with
# observations) and a paper run with each, and compares checkpoints and printed predictions.
#   sh bench/bitwise/same.sh REF        (about 3 minutes on one core)
set -eu
ref=${1:?usage: same.sh REF}
W=${TMPDIR:-/tmp}/impinn_bitwise
rm -rf "$W" && mkdir -p "$W/ref/examples" "$W/new"
git show "$ref:impinn.h" >"$W/ref/impinn.h"
for f in examples/train.c examples/common.h examples/train_common.h; do git show "$ref:$f" >"$W/ref/$f"; done
CFLAGS="-std=c99 -D_POSIX_C_SOURCE=200809L -O2 -march=native"
cc $CFLAGS -I. -o "$W/new/observe" examples/observe.c -lm
"$W/new/observe" "$W/obs.csv" --times 4,8,12 --points 200 --n 40 --dt 0.5 --noise 0.01 >/dev/null
for side in ref new; do
    inc=$([ $side = ref ] && echo "$W/ref" || echo .)
    ex=$([ $side = ref ] && echo "$W/ref/examples" || echo examples)
    cc $CFLAGS -I"$inc" -o "$W/$side/driver" bench/bitwise/driver.c -lm
    cc $CFLAGS -I"$inc" -o "$W/$side/train" "$ex/train.c" -lm
    (cd "$W/$side"
     for c in "hard - 0 1 0" "state - 1 1 0" "soft - 0 0 0" "softstate - 1 0 0" \
              "focus - 1 1 0.5" "learn $W/obs.csv 0 1 0" "learnstate $W/obs.csv 1 1 0" \
              "learnsoft $W/obs.csv 1 0 0.5"; do
         set -- $c
         OMP_NUM_THREADS=1 ./driver "$1.ckpt" "$2" "$3" "$4" "$5" >"$1.txt"
     done
     OMP_NUM_THREADS=1 ./train --paper --iters 40 --batch 256 --out paper >/dev/null 2>&1
     cut -d, -f1-6 paper/loss.csv >paper.csv # without the seconds column
     md5sum ./*.ckpt ./*.txt paper/model.ckpt paper.csv >sums)
done
if cmp -s "$W/ref/sums" "$W/new/sums"; then
    echo "same: 9 runs bit for bit ($ref against the working tree)"
else
    diff "$W/ref/sums" "$W/new/sums"; echo "DIFFERENT"; exit 1
fi
