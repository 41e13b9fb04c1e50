#!/usr/bin/env bash
# The layers of docs/architecture.md: the runtime library (src/runtime/aam)
# includes only itself; the training library (src/training/aam) includes
# itself and the runtime; the plugin (gst/) includes only the runtime and
# links only the runtime library; neither library includes GStreamer, GLib or
# aamtool's own headers (src/tools).
set -u
S=$AAM_SOURCE_ROOT/src
B=$AAM_BUILD_ROOT
failures=0
fail() { echo "FAIL: $*"; failures=$((failures + 1)); }

# Every `#include "aam/NAME"` in the files given must name a file of one of
# the allowed folders (version.h is generated from version.h.in in runtime).
check_includes() {
  local layer=$1 allowed=$2; shift 2
  local file name found dir
  for file in "$@"; do
    while read -r name; do
      found=0
      for dir in $allowed; do
        if [ -f "$S/$dir/aam/$name" ] || { [ "$name" = version.h ] && [ -f "$S/$dir/aam/version.h.in" ]; }; then
          found=1
        fi
      done
      [ $found = 1 ] || fail "${file#$AAM_SOURCE_ROOT/} ($layer) includes aam/$name, which is not in: $allowed"
      includes=$((includes + 1))
    done < <(sed -nE 's|^#include "aam/([^"]+)".*|\1|p' "$file")
  done
}

includes=0
runtime_files=("$S"/runtime/aam/*.h "$S"/runtime/aam/*.cpp)
training_files=("$S"/training/aam/*.h "$S"/training/aam/*.cpp)
[ ${#runtime_files[@]} -ge 20 ] || fail "only ${#runtime_files[@]} files found in src/runtime/aam"
[ ${#training_files[@]} -ge 8 ] || fail "only ${#training_files[@]} files found in src/training/aam"
check_includes runtime "runtime" "${runtime_files[@]}"
check_includes training "runtime training" "${training_files[@]}"
check_includes plugin "runtime" "$AAM_SOURCE_ROOT"/gst/*.cpp "$AAM_SOURCE_ROOT"/gst/*.h
# A check that found no include at all would check nothing.
[ $includes -ge 100 ] || fail "only $includes aam/ includes checked"

for file in "${runtime_files[@]}" "${training_files[@]}"; do
  if grep -nE '^#include [<"](gst/|glib)' "$file" > /dev/null; then
    fail "${file#$AAM_SOURCE_ROOT/} includes GStreamer or GLib: the core libraries have neither"
  fi
  for tool in "$S"/tools/*.h; do
    if grep -qE "^#include \"$(basename "$tool")\"" "$file"; then
      fail "${file#$AAM_SOURCE_ROOT/} includes src/tools/$(basename "$tool"), aamtool's own header"
    fi
  done
done

# The plugin's link, as ninja runs it: the runtime library, not the training one.
# $1 is the plugin's full path (none when the plugin is not built).
if [ $# -ge 1 ]; then
  plugin=${1#$B/}
  link=$(grep -F "build $plugin: " "$B/build.ninja")
  [ -n "$link" ] || fail "no link of $plugin in $B/build.ninja"
  case $link in *libaamruntime.a*) ;; *) fail "the plugin does not link libaamruntime.a: $link" ;; esac
  case $link in *libaamtraining.a*) fail "the plugin links the training library: $link" ;; esac
fi

[ $failures = 0 ] || exit 1
echo "layers: $includes includes in ${#runtime_files[@]} runtime, ${#training_files[@]} training and the plugin's files, all in their layers"
