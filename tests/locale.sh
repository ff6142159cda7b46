#!/bin/sh
# Runs tests/locale_check.c in a decimal-comma locale (de_DE.UTF-8), compiled into
# build/locale/ from glibc's locale sources with localedef when the system lacks it
# (Debian: the locales package). Without localedef or the sources it says so and counts
# nothing. Uses $IMPINN_BIN/tests/locale_check (default build). Ends with "N passed, M failed".
cd "$(dirname "$0")/.." || exit 1
B=${IMPINN_BIN:-build}
loc=build/locale
if [ ! -d "$loc/de_DE.UTF-8" ]; then
    mkdir -p "$loc"
    if ! localedef -i de_DE -f UTF-8 "$loc/de_DE.UTF-8" >/dev/null 2>&1; then
        rm -rf "$loc/de_DE.UTF-8"
        echo "skip locale tests: localedef cannot build de_DE.UTF-8 (Debian: apt-get install locales)"
        echo "0 passed, 0 failed"
        exit 0
    fi
fi
LOCPATH=$(pwd)/$loc LC_ALL=de_DE.UTF-8 "$B/tests/locale_check"
