#!/usr/bin/env bash
# aamfaceswap from the command line, as docs/usage.md shows it: gst-inspect
# documents every property, the webcam caps path and file recipes run to
# EOS, expression transfer works, and a bad model makes gst-launch fail
# with a message naming the file.
#
#   test_launch.sh RENDER_FACE
set -u
render=$1
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
failures=0
fail() { echo "FAIL: $*"; failures=$((failures + 1)); }
pass() { echo "ok: $*"; }

# Runs gst-launch-1.0 with the given pipeline; output in $tmp/log.
launch() {
  gst-launch-1.0 "$@" > "$tmp/log" 2>&1
}

# How many bytes two files differ in (a recipe's output against the same
# pipeline with identity in the element's place: 0 would be a pass-through).
bytes_changed() {
  cmp -l "$1" "$2" 2> /dev/null | wc -l
}
# The first frame of a picture or video (decoded, 320x240 RGB) as raw bytes
# in $2; empty if it cannot be decoded.
first_frame() {
  gst-launch-1.0 filesrc location="$1" ! decodebin ! videoconvert ! videoscale \
    ! video/x-raw,format=RGB,width=320,height=240 ! filesink location="$2.all" > /dev/null 2>&1
  head -c $((320 * 240 * 3)) "$2.all" > "$2"
}

# gst-inspect documents the element and every property with its default.
if gst-inspect-1.0 aamfaceswap > "$tmp/inspect" 2>&1; then
  grep -q 'Klass *Filter/Effect/Video' "$tmp/inspect" || fail "klass is not Filter/Effect/Video"
  for p in alpha source-model target-model landmark-weights mode target-scene color-transfer feather \
           smoothing identity-frames quality-threshold post-messages; do
    block=$(sed -n "/^  $p  *:/,/^  [a-z]/p" "$tmp/inspect")
    [ -n "$block" ] || { fail "gst-inspect does not list $p"; continue; }
    grep -q 'Default' <<< "$block" || fail "gst-inspect gives no default for $p"
  done
  grep -A3 '^  alpha  *:' "$tmp/inspect" | grep -q 'Range: *0 - *1 Default: *0.6' || fail "alpha range/default"
  grep -A3 '^  alpha  *:' "$tmp/inspect" | grep -q 'controllable' || fail "alpha is not controllable"
  grep -q "Default: \"$AAMFACESWAP_MODEL_DIR/generic-ibug68.aam\"" "$tmp/inspect" ||
    fail "source-model's default is not the generic model of AAMFACESWAP_MODEL_DIR"
  pass "gst-inspect-1.0 aamfaceswap"
else
  cat "$tmp/inspect"
  fail "gst-inspect-1.0 aamfaceswap failed (is GST_PLUGIN_PATH the plugin's folder?)"
fi

# The webcam caps path (v4l2src's YUY2 640x480 at 30 fps) straight into the
# element, to EOS.
if launch videotestsrc num-buffers=60 ! video/x-raw,format=YUY2,width=640,height=480,framerate=30/1 \
    ! aamfaceswap ! video/x-raw,format=YUY2 ! fakesink && grep -q 'Got EOS' "$tmp/log"; then
  pass "webcam caps path reaches EOS"
else
  cat "$tmp/log"; fail "webcam caps path"
fi

# Webcam to file, with the test source in place of v4l2src.
if launch -e videotestsrc num-buffers=30 ! video/x-raw,format=YUY2,width=640,height=480,framerate=30/1 \
    ! aamfaceswap ! videoconvert ! x264enc tune=zerolatency \
    ! mp4mux ! filesink location="$tmp/webcam.mp4" && [ -s "$tmp/webcam.mp4" ]; then
  pass "webcam recipe to an mp4 file"
else
  cat "$tmp/log"; fail "webcam recipe to an mp4 file"
fi

# A bad model: non-zero exit and a message naming the file.
launch videotestsrc num-buffers=1 ! videoconvert ! aamfaceswap source-model=/nonexistent.aam ! fakesink
status=$?
if [ "$status" -ne 0 ] && grep -q 'ERROR: .*aamfaceswap.*/nonexistent.aam: no such file' "$tmp/log"; then
  pass "a missing model fails gst-launch-1.0 (exit $status) naming the file"
else
  cat "$tmp/log"; fail "missing model: exit $status"
fi

# A face, frozen into a short video, swapped, file to file.
"$render" "$tmp/face.png" || fail "cannot render the face"
"$render" "$tmp/franck.png" "$AAMFACESWAP_MODEL_DIR/franck-ibug68.aam" || fail "cannot render the scene"
if launch -m filesrc location="$tmp/face.png" ! decodebin ! imagefreeze num-buffers=10 ! videoconvert \
    ! aamfaceswap ! videoconvert ! pngenc ! multifilesink location="$tmp/swapped%02d.png"; then
  n=$(grep -c 'aamfaceswap, timestamp=.*tracked=(boolean)true' "$tmp/log")
  [ "$n" -eq 10 ] || fail "$n of 10 frames tracked"
  [ -s "$tmp/swapped09.png" ] || fail "no tenth frame written"
  launch filesrc location="$tmp/face.png" ! decodebin ! imagefreeze num-buffers=1 ! videoconvert \
    ! identity ! videoconvert ! pngenc ! filesink location="$tmp/unswapped.png" || fail "identity pipeline"
  first_frame "$tmp/swapped09.png" "$tmp/swapped.rgb"
  first_frame "$tmp/unswapped.png" "$tmp/unswapped.rgb"
  changed=$(bytes_changed "$tmp/swapped.rgb" "$tmp/unswapped.rgb")
  # The rendered face covers about a fifth of the picture.
  [ "$changed" -ge 5000 ] || fail "the swapped frame differs from the input in only $changed bytes"
  pass "face swap of 10 frames, messages printed with -m ($changed bytes changed)"
else
  cat "$tmp/log"; fail "face swap pipeline"
fi

launch -e filesrc location="$tmp/face.png" ! decodebin ! imagefreeze num-buffers=25 ! videoconvert \
  ! video/x-raw,format=I420 ! x264enc ! mp4mux ! filesink location="$tmp/in.mp4" || fail "cannot make in.mp4"
# The decoder's I420 through the element into the encoder, no conversion.
if launch filesrc location="$tmp/in.mp4" ! decodebin ! aamfaceswap \
    ! x264enc ! mp4mux ! filesink location="$tmp/out.mp4" &&
   launch -m filesrc location="$tmp/out.mp4" ! decodebin ! aamfaceswap mode=track ! fakesink; then
  n=$(grep -c 'aamfaceswap, timestamp=.*tracked=(boolean)true' "$tmp/log")
  [ "$n" -ge 24 ] || fail "the swapped file has $n tracked frames, not 25"
  # The same transcode with identity in the element's place (x264 encodes
  # the same frames to the same bytes): the swap must have changed the face.
  launch filesrc location="$tmp/in.mp4" ! decodebin ! identity \
    ! x264enc ! mp4mux ! filesink location="$tmp/out-identity.mp4" || fail "identity transcode"
  first_frame "$tmp/out.mp4" "$tmp/out.rgb"
  first_frame "$tmp/out-identity.mp4" "$tmp/out-identity.rgb"
  changed=$(bytes_changed "$tmp/out.rgb" "$tmp/out-identity.rgb")
  [ "$changed" -ge 5000 ] || fail "the swapped file differs from the identity transcode in only $changed bytes"
  pass "file to file recipe ($n tracked frames in the output, $changed bytes changed)"
else
  cat "$tmp/log"; fail "file to file recipe"
fi

# Expression transfer onto a photo of the target.
if launch -m filesrc location="$tmp/face.png" ! decodebin ! imagefreeze num-buffers=5 ! videoconvert \
    ! aamfaceswap mode=expression-transfer target-scene="$tmp/franck.png" ! videoconvert ! pngenc \
    ! multifilesink location="$tmp/transfer%d.png"; then
  n=$(grep -c 'aamfaceswap, timestamp=.*tracked=(boolean)true' "$tmp/log")
  [ "$n" -eq 5 ] || fail "expression transfer: $n of 5 frames tracked"
  # The output is the scene (franck), not the input face.
  first_frame "$tmp/transfer4.png" "$tmp/transfer.rgb"
  first_frame "$tmp/franck.png" "$tmp/scene.rgb"
  first_frame "$tmp/face.png" "$tmp/face.rgb"
  from_input=$(bytes_changed "$tmp/transfer.rgb" "$tmp/face.rgb")
  from_scene=$(bytes_changed "$tmp/transfer.rgb" "$tmp/scene.rgb")
  [ "$from_input" -gt "$from_scene" ] ||
    fail "expression transfer: the output is nearer the input ($from_input bytes) than the scene ($from_scene)"
  pass "expression transfer onto a photo"
else
  cat "$tmp/log"; fail "expression transfer"
fi
launch videotestsrc num-buffers=1 ! videoconvert ! aamfaceswap mode=expression-transfer \
  target-scene=/nonexistent/photo.jpg ! fakesink
status=$?
if [ "$status" -ne 0 ] && grep -q '/nonexistent/photo.jpg' "$tmp/log"; then
  pass "a missing scene fails gst-launch-1.0 naming the file"
else
  cat "$tmp/log"; fail "missing scene: exit $status"
fi

# Weights on the command line.
w=$(printf '1.0,%.0s' $(seq 67))1.0
if launch -m filesrc location="$tmp/face.png" ! decodebin ! imagefreeze num-buffers=2 ! videoconvert \
    ! aamfaceswap landmark-weights="<$w>" ! fakesink && ! grep -q WARNING "$tmp/log"; then
  pass "landmark-weights from the command line"
else
  cat "$tmp/log"; fail "landmark-weights from the command line"
fi

if [ "$failures" -ne 0 ]; then
  echo "$failures check(s) failed"
  exit 1
fi
echo "all checks passed"
