# Sourced by the command-line tests: checks that count failures and go on, so
# that one run reports every broken check.
#
#   fail MESSAGE                           counts a failure
#   run EXPECTED_STATUS PATTERN -- CMD...  checks CMD's exit status and that
#                                          its combined output matches PATTERN (grep -E)
#   finish_checks SUCCESS_MESSAGE          exits 1 if any check failed
failures=0
fail() { echo "FAIL: $*"; failures=$((failures + 1)); }
run() {
  local want=$1 pattern=$2
  shift 3
  local out status
  out=$("$@" 2>&1)
  status=$?
  [ "$status" -eq "$want" ] || fail "'$*' exited $status, expected $want: $out"
  echo "$out" | grep -Eq -- "$pattern" || fail "'$*' output lacks /$pattern/: $out"
}
finish_checks() {
  if [ "$failures" -gt 0 ]; then echo "$failures check(s) failed"; exit 1; fi
  echo "$1"
}
