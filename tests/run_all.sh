#!/bin/sh
# Runs each test binary (a build variant), then prints the total "N passed, M failed".
passed=0; failed=0; status=0
# Arguments are test binaries or shell scripts (*.sh); each ends with "N passed, M failed".
for bin in "$@"; do
    echo "== $bin"
    case "$bin" in
        *.sh) out=$(sh "$bin" 2>&1); rc=$? ;;
        *) out=$("$bin" 2>&1); rc=$? ;;
    esac
    printf '%s\n' "$out" | grep -v '^ok ' 
    line=$(printf '%s\n' "$out" | tail -n 1)
    p=$(printf '%s\n' "$line" | sed -n 's/^\([0-9]*\) passed, \([0-9]*\) failed$/\1/p')
    f=$(printf '%s\n' "$line" | sed -n 's/^\([0-9]*\) passed, \([0-9]*\) failed$/\2/p')
    if [ -z "$p" ]; then echo "   $bin did not finish (exit $rc)"; p=0; f=1; fi
    [ "$rc" -ne 0 ] && status=1
    passed=$((passed + p)); failed=$((failed + f))
done
[ "$failed" -ne 0 ] && status=1
echo "$passed passed, $failed failed"
exit $status
