#!/usr/bin/env bash
# The ThreadSanitizer pass (docs/reliability.md): builds the element and its
# live-change stress test into their own folder with -Db_sanitize=thread and
# runs the test under TSan. GLib and GStreamer are not built for TSan: their
# own memory accesses are ignored (ignore_noninstrumented_modules), and the
# element announces its object lock, a GMutex TSan cannot see, as an acquire
# and a release (SETTINGS_LOCK in gst/gstaamfaceswap.cpp). Any report left
# fails the test (exitcode 66).
#
#   scripts/tsan.sh [meson test options]
# Build folder: $AAM_TSAN_BUILD (default build-tsan).
set -uo pipefail
cd "$(dirname "$0")/.."
dir=${AAM_TSAN_BUILD:-build-tsan}
if [ ! -f "$dir/build.ninja" ]; then
  meson setup "$dir" -Db_sanitize=thread -Db_lundef=false -Dbuildtype=debugoptimized || exit 1
fi
export TSAN_OPTIONS="ignore_noninstrumented_modules=1:halt_on_error=0:exitcode=66:second_deadlock_stack=1:suppressions=$PWD/scripts/tsan.supp"
export GST_REGISTRY_FORK=no
meson compile -C "$dir" gst/gstaamfaceswap tests/gst/test_element_stress || exit 1
meson test -C "$dir" --no-rebuild --print-errorlogs --logbase tsan --timeout-multiplier 10 element_stress "$@"
