#!/usr/bin/env bash
# run_fuzz.sh CLANGXX SOURCE_DIR WORK_DIR SECONDS CORPUS "LIBS" SOURCES...
# Builds one libFuzzer target with AddressSanitizer and runs it for SECONDS over a
# copy of the seed corpus (new inputs never land in the repository). Exit status
# is libFuzzer's: non-zero on a crash, leak or sanitizer report; the crashing input
# stays in WORK_DIR as crash-*.
set -euo pipefail
clangxx=$1 src=$2 work=$3 seconds=$4 corpus=$5 libs=$6
shift 6
mkdir -p "$work"
rm -rf "$work/corpus" && cp -r "$corpus" "$work/corpus"
launcher=""
command -v ccache >/dev/null && launcher=ccache
# shellcheck disable=SC2086
$launcher "$clangxx" -std=c++17 -g -O1 -fsanitize=fuzzer,address,undefined \
  -fno-sanitize-recover=undefined -DLM_VERSION='"fuzz"' -I"$src" "$@" $libs -o "$work/fuzzer"
cd "$work"
# -rss_limit_mb: a reader that allocates beyond this on a tiny input is a finding.
./fuzzer -max_total_time="$seconds" -rss_limit_mb=2048 -timeout=20 -print_final_stats=1 \
  -max_len=65536 corpus 2> fuzz.log || { tail -n 60 fuzz.log; exit 1; }
tail -n 12 fuzz.log
