# lib.sh — helpers for tool tests (sourced by run_tool_test.sh).
# Each check prints one line; the script fails at the end if any check failed.
failures=0
checks=0

ok()   { checks=$((checks + 1)); echo "ok $checks - $*"; }
fail() { checks=$((checks + 1)); failures=$((failures + 1)); echo "FAIL $checks - $*"; }

# expect_exit CODE DESCRIPTION -- COMMAND...: runs COMMAND, checks its exit code,
# keeps its stderr in last.err and stdout in last.out.
expect_exit() {
  local want=$1 what=$2
  shift 3
  local got=0
  "$@" >last.out 2>last.err || got=$?
  if [ "$got" -eq "$want" ]; then ok "$what (exit $got)"; else
    fail "$what: exit $got, wanted $want; stderr: $(head -c 400 last.err)"; fi
}

# expect_one_line_error: the last command's stderr is a single line naming the tool.
expect_one_line_error() {
  local lines
  lines=$(grep -c . last.err || true)
  if [ "$lines" -eq 1 ] && grep -q "error: " last.err; then ok "one-line error: $(cat last.err)"; else
    fail "wanted one error line on stderr, got $lines: $(head -c 400 last.err)"; fi
}

# expect_no_file PATH: nothing (not even a temporary beside it) was left behind.
expect_no_file() {
  local dir base
  dir=$(dirname "$1") base=$(basename "$1")
  if [ -e "$1" ] || ls -a "$dir" | grep -q "^\.$base\.tmp"; then fail "$1 or a temporary was left behind"; else
    ok "no output left at $1"; fi
}

# json FILE EXPR: evaluates a Python expression on the parsed JSON in FILE (as j).
json() { python3 -c "import json,sys; j=json.load(open(sys.argv[1])); print($2)" "$1"; }

# expect_true DESCRIPTION PYTHON-BOOL-EXPRESSION-OUTPUT
expect_true() {
  if [ "$2" = "True" ]; then ok "$1"; else fail "$1 (got $2)"; fi
}

finish() {
  echo "$((checks - failures)) passed, $failures failed"
  [ "$checks" -gt 0 ] || { echo "no checks ran"; exit 1; }
  [ "$failures" -eq 0 ]
}

# foam_check MSH DIR: OpenFOAM's fluent3DMeshToFoam and checkMesh on MSH in a
# fresh case DIR (pipelines/foam_check.sh); logs DIR/convert.log, DIR/check.log.
# Returns the converter's success (the verdict is in check.log).
foam_check() {
  local rc=0
  "$LM_SOURCE/pipelines/foam_check.sh" "$1" "$2" > /dev/null 2>&1 || rc=$?
  [ "$rc" -ne 2 ]
}

# foam_number DIR NAME: the number checkMesh printed after "NAME:" or "NAME =".
foam_number() {
  local x
  x=$(sed -n "s/.*$2 *[:=] *\([-0-9.eE+]*\).*/\1/p" "$1/check.log" | head -1)
  echo "${x%.}"  # checkMesh ends sentences with a full stop right after the number
}
