#!/usr/bin/env bash
# step.sh STEP TARGET COMMAND... — one step of a pipeline (common.mk's rules):
# runs COMMAND with its messages in DIR/NAME.STEP.log, where DIR is TARGET's
# folder (made first) and NAME its file name up to the first dot. On failure
# DIR/failed.txt says which step failed, with its exit status and last message
# (the study's summary prints it), the same line goes to stderr, and the exit
# status is passed on; on success failed.txt is removed and nothing is printed.
set -uo pipefail
if [ $# -lt 3 ]; then echo "usage: step.sh STEP TARGET COMMAND..." >&2; exit 2; fi
step=$1 target=$2
shift 2
dir=$(dirname "$target") name=$(basename "$target")
mkdir -p "$dir"
rm -f "$dir/failed.txt"
log="$dir/${name%%.*}.$step.log"
"$@" > "$log" 2>&1
rc=$?
if [ "$rc" -ne 0 ]; then
  msg=$(grep -v '^[[:space:]]*$' "$log" | tail -n 1)
  echo "$step (exit $rc): $msg" > "$dir/failed.txt"
  echo "$dir: $step failed (exit $rc): $msg" >&2
fi
exit "$rc"
