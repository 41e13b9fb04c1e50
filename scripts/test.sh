#!/usr/bin/env bash
# Builds aamfaceswap (in ./build) and runs the whole test suite: unit, command
# line, element, pipeline and data tests; then the quick benchmarks, which
# print figures and are not counted as tests. With arguments, runs only
# `meson test` with them. Data tests skip with a message when ../shared/data
# is absent; it fetches the CNN face detector (scripts/fetch-asset.sh) first
# when it can.
set -uo pipefail
cd "$(dirname "$0")/.."
if [ ! -f build/build.ninja ]; then
  meson setup build || exit 1
fi
meson compile -C build || exit 1
# The CNN face detector: the tests that need it skip when it cannot be fetched.
bash scripts/fetch-asset.sh fr_detect.onnx > /dev/null ||
  echo "test.sh: no fr_detect.onnx; the tests that need it will skip" >&2
jobs=${AAM_TEST_JOBS:-2}
if [ $# -gt 0 ]; then
  meson test -C build --print-errorlogs --num-processes "$jobs" "$@"
  exit
fi
# The tests (counted by CI from build/meson-logs/testlog.json), then the
# quick benchmarks (suite bench) on their own, which print figures and fail
# only on a tool's error; their log is benchlog.json, not counted as tests.
meson test -C build --print-errorlogs --num-processes "$jobs" --no-suite bench
tests=$?
echo "== benchmarks (suite bench): figures, not counted as tests"
meson test -C build --print-errorlogs --num-processes "$jobs" --suite bench --verbose --logbase benchlog
benchmarks=$?
[ "$benchmarks" -eq 0 ] || echo "test.sh: a benchmark failed (exit $benchmarks): see build/meson-logs/benchlog.txt" >&2
[ "$tests" -ne 0 ] && exit "$tests"
exit "$benchmarks"
