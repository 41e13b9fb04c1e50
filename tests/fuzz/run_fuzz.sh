#!/usr/bin/env bash
# Runs one libFuzzer target on a fresh seed corpus (make_fuzz_seeds) for a
# number of seconds, under the sanitizers it was built with; exits non-zero
# (and keeps the crashing input in the build folder) on any finding.
#
#   run_fuzz.sh TARGET MAKE_FUZZ_SEEDS KIND SECONDS [libFuzzer options...]
set -uo pipefail
target=$1 seeds=$2 kind=$3 seconds=$4
shift 4
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
"$seeds" "$kind" "$work/seeds" || { echo "cannot make the $kind seeds"; exit 1; }
mkdir -p "$work/corpus"
artifacts=${AAM_FUZZ_ARTIFACTS:-$PWD}/
mkdir -p "$artifacts"
echo "$(basename "$target"): $(ls "$work/seeds" | wc -l) seeds ($(du -sk "$work/seeds" | cut -f1) kB), $seconds s"
# halt_on_error: UBSan findings are fatal, so that libFuzzer reports them.
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-halt_on_error=1:print_stacktrace=1}
export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:allocator_may_return_null=0}
# New inputs go into the first folder (the scratch corpus); the seeds stay.
"$target" -max_total_time="$seconds" -timeout=30 -rss_limit_mb=2048 -malloc_limit_mb=1024 \
  -print_final_stats=1 -artifact_prefix="$artifacts$(basename "$target")-" "$@" "$work/corpus" "$work/seeds" 2>&1 |
  grep -v -E '^#[0-9]+\s+(NEW|REDUCE|pulse)' | tail -n 40
status=${PIPESTATUS[0]}
[ "$status" -eq 0 ] || echo "$(basename "$target") found a problem (exit $status); the input is in $artifacts"
exit "$status"
