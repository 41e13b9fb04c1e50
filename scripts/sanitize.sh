#!/usr/bin/env bash
# The sanitizer pass (docs/reliability.md): builds aamfaceswap into its own
# folder with AddressSanitizer and UndefinedBehaviorSanitizer
# (-Db_sanitize=address,undefined) and runs, under both, the unit tests and
# the element tests (tests/gst: the GoogleTest programs driving the element,
# the embedding example in C, and the pipeline over the shared data, which
# skips without it). Any report fails its test: UBSan halts on error, ASan's
# LeakSanitizer reports leaks at exit. System plugins are loaded in the test
# process (GST_REGISTRY_FORK=no, a fresh registry per test), and their
# start-up allocations are suppressed by scripts/lsan.supp: every
# suppression names glib, GStreamer or OpenCV, never this project.
#
#   scripts/sanitize.sh [meson test options]
# Build folder: $AAM_SANITIZE_BUILD (default build-sanitize). The test log is
# <folder>/meson-logs/sanitize.json (one JSON object a line).
set -uo pipefail
cd "$(dirname "$0")/.."
dir=${AAM_SANITIZE_BUILD:-build-sanitize}
# Debug information as line tables only (-g1): reports still name file and
# line of every frame, and the build takes 2.4 GB of disk instead of the 5.1
# GB of full debug information (each test links the static core; the larger
# build once filled CI's disk).
if [ ! -f "$dir/build.ninja" ]; then
  meson setup "$dir" -Db_sanitize=address,undefined -Db_lundef=false \
    -Doptimization=2 -Ddebug=false -Dc_args=-g1 -Dcpp_args=-g1 || exit 1
fi
# Full stacks for leaks (fast unwinding stops at GLib, which has no frame
# pointers), so that the suppressions can match and every report shows where
# it comes from.
export ASAN_OPTIONS=detect_leaks=1:halt_on_error=1:fast_unwind_on_malloc=0
export UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1
export LSAN_OPTIONS=suppressions=$PWD/scripts/lsan.supp:print_suppressions=0
export GST_REGISTRY_FORK=no
# The unit suite, and the element tests that run our own (instrumented)
# programs: the gst-launch and Python tests run uninstrumented interpreters.
unit_tests=$(meson test -C "$dir" --list --no-rebuild --suite unit 2>/dev/null | grep ' / ' | sed 's/.* \/ //')
element_tests="element_formats element_properties element_stream element_start element_faces element_reliability
  element_stress element_citizen embed_c gst_pipeline_data"
[ -n "$unit_tests" ] || { echo "no unit tests listed in $dir"; exit 1; }
# Only what these tests run is built (not the benchmarks, data tests and tools).
targets="gst/gstaamfaceswap tests/render_face tests/gst/embed tests/gst/test_pipeline_data"
for t in $unit_tests; do targets="$targets tests/test_$t"; done
for t in formats properties stream start faces reliability stress citizen; do targets="$targets tests/gst/test_element_$t"; done
meson compile -C "$dir" $targets || exit 1
meson test -C "$dir" --no-rebuild --print-errorlogs --logbase sanitize --timeout-multiplier 4 \
  --num-processes "${AAM_TEST_JOBS:-2}" $unit_tests $element_tests "$@"
