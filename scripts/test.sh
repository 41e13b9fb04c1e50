#!/usr/bin/env bash
# Builds aamfaceswap (in ./build) and runs the whole test suite: unit, command
# line, element, pipeline and data tests, and the benchmarks, which print
# figures. Data tests skip with a message when ../shared/data is absent; it
# fetches the CNN face detector (scripts/fetch-asset.sh) first when it can.
set -uo pipefail
cd "$(dirname "$0")/.."
if [ ! -f build/build.ninja ]; then
  meson setup build || exit 1
fi
meson compile -C build || exit 1
# The CNN face detector: the tests that need it skip when it cannot be fetched.
bash scripts/fetch-asset.sh fr_detect.onnx > /dev/null ||
  echo "test.sh: no fr_detect.onnx; the tests that need it will skip" >&2
meson test -C build --print-errorlogs --num-processes "${AAM_TEST_JOBS:-2}" "$@"
