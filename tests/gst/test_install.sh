#!/usr/bin/env bash
# The installed plugin, as gst-plugins-* show theirs (issue 11): gst-inspect
# gives its package name, an origin that is a URL and a release date; and a
# tree installed with --destdir and then moved elsewhere still finds its
# default models beside the plugin, with AAMFACESWAP_MODEL_DIR unset.
#
#   test_install.sh MESON BUILD_ROOT PREFIX PLUGIN_DIR MODELS_DIR PACKAGE ORIGIN RELEASE_DATE
# PLUGIN_DIR and MODELS_DIR are relative to PREFIX.
set -u
meson=$1 build=$2 prefix=$3 plugin_dir=$4 models_dir=$5 package=$6 origin=$7 release=$8
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
failures=0
fail() { echo "FAIL: $*"; failures=$((failures + 1)); }
pass() { echo "ok: $*"; }

if ! "$meson" install -C "$build" --no-rebuild --quiet --destdir "$tmp/staged" > "$tmp/install.log" 2>&1; then
  cat "$tmp/install.log"
  echo "FAIL: meson install --destdir"
  exit 1
fi
# The installed prefix, moved to where it was never meant to be.
mv "$tmp/staged$prefix" "$tmp/moved"
moved=$tmp/moved
[ -f "$moved/$models_dir/generic-ibug68.aam" ] || fail "the models are not installed in $models_dir"
[ -d "$prefix/$models_dir" ] && echo "note: $prefix/$models_dir exists too; the defaults must still name the moved tree"

unset AAMFACESWAP_MODEL_DIR
export GST_PLUGIN_PATH=$moved/$plugin_dir GST_PLUGIN_PATH_1_0=$moved/$plugin_dir GST_REGISTRY=$tmp/registry.bin

if gst-inspect-1.0 aamfaceswap > "$tmp/inspect" 2>&1; then
  grep -q "Filename *$moved/$plugin_dir/" "$tmp/inspect" || fail "gst-inspect does not load the moved plugin"
  grep -q "Default: \"$moved/$models_dir/generic-ibug68.aam\"" "$tmp/inspect" ||
    fail "source-model's default is not the generic model of the moved tree"
  grep -q "Default: \"$moved/$models_dir/franck-ibug68.aam\"" "$tmp/inspect" ||
    fail "target-model's default is not the franck model of the moved tree"
  grep -q "Binary package *$package\$" "$tmp/inspect" || fail "no binary package '$package'"
  grep -q "Origin URL *$origin\$" "$tmp/inspect" || fail "no origin URL '$origin'"
  grep -Eq "Origin URL *https?://" "$tmp/inspect" || fail "the origin is not a URL"
  grep -q "Source release date *$release" "$tmp/inspect" || fail "no release date '$release'"
  pass "gst-inspect-1.0 of the moved tree"
else
  cat "$tmp/inspect"; fail "gst-inspect-1.0 aamfaceswap from the moved tree"
fi

# The element starts (loads its default models) and runs to EOS.
if gst-launch-1.0 videotestsrc num-buffers=3 ! videoconvert ! aamfaceswap ! fakesink > "$tmp/log" 2>&1 &&
    grep -q 'Got EOS' "$tmp/log"; then
  pass "the moved tree's element finds its default models"
else
  cat "$tmp/log"; fail "gst-launch from the moved tree"
fi

[ "$failures" -eq 0 ] || { echo "$failures failure(s)"; exit 1; }
