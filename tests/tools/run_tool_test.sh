#!/usr/bin/env bash
# run_tool_test.sh SCRIPT SCRATCH — runs one tool test in a fresh scratch folder
# (git's habit: each test script gets its own trash directory) with the built
# tools first on PATH and the helpers of tests/tools/lib.sh loaded.
set -euo pipefail
script=$1 scratch=$2
rm -rf "$scratch" && mkdir -p "$scratch"
cd "$scratch"
export PATH="$LM_BIN:$PATH"
exec bash -euo pipefail -c 'source "$LM_SOURCE/tests/tools/lib.sh"; source "$1"; finish' _ "$script"
