#!/usr/bin/env bash
# Builds aamfaceswap (in ./build) and runs the whole test suite: unit, command
# line, element, pipeline and data tests, and the benchmarks, which print
# figures. Data tests skip with a message when ../shared/data is absent.
set -uo pipefail
cd "$(dirname "$0")/.."
if [ ! -f build/build.ninja ]; then
  meson setup build || exit 1
fi
meson compile -C build || exit 1
meson test -C build --print-errorlogs --num-processes "${AAM_TEST_JOBS:-2}" "$@"
