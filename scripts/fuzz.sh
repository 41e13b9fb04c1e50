#!/usr/bin/env bash
# Builds the libFuzzer targets of tests/fuzz with clang under AddressSanitizer
# and UndefinedBehaviorSanitizer, into their own folder, and runs each of
# them on a fresh seed corpus as a test of suite 'fuzz' (docs/reliability.md).
# A finding fails its test and leaves the input in
# <folder>/tests/fuzz/artifacts/.
#
#   scripts/fuzz.sh [SECONDS]   (per target, default 60)
# Build folder: $AAM_FUZZ_BUILD (default build-fuzz). The test log is
# <folder>/meson-logs/fuzz.json.
set -uo pipefail
cd "$(dirname "$0")/.."
dir=${AAM_FUZZ_BUILD:-build-fuzz}
seconds=${1:-60}
if [ ! -f "$dir/build.ninja" ]; then
  CC=clang CXX=clang++ meson setup "$dir" -Dfuzzing=true -Db_sanitize=address,undefined -Db_lundef=false \
    -Dplugin=disabled -Dbuildtype=debugoptimized || exit 1
fi
meson configure "$dir" -Dfuzz_seconds="$seconds" || exit 1
targets=(fuzz_model fuzz_model_repaired fuzz_pts fuzz_asf)
meson compile -C "$dir" "${targets[@]/#/tests/fuzz/}" tests/fuzz/make_fuzz_seeds || exit 1
meson test -C "$dir" --no-rebuild --print-errorlogs --logbase fuzz --suite fuzz \
  --num-processes "${AAM_TEST_JOBS:-2}"
