#!/usr/bin/env bash
# The main job (scripts/run.sh) on a local file and on a stand-in camera,
# without installing packages or fetching the demo clip.
set -u
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT
fail() { echo "FAIL: $*"; exit 1; }
"$RENDER_FACE" "$T/face.png" || fail "render_face"
gst-launch-1.0 -q filesrc location="$T/face.png" ! pngdec ! imagefreeze num-buffers=50 ! videoconvert \
  ! video/x-raw,format=I420,framerate=25/1 ! x264enc ! mp4mux ! filesink location="$T/clip.mp4" || fail "cannot make the input clip"
export AAMFACESWAP_BUILD_DIR=$AAM_BUILD_ROOT
out=$(bash "$AAM_SOURCE_ROOT/scripts/run.sh" --no-setup --input "$T/clip.mp4" --output "$T/swapped.mp4" 2>&1) ||
  fail "run.sh failed: $out"
echo "$out" | grep -q "output video:   $T/swapped.mp4" || fail "run.sh does not say where the video is: $out"
[ -s "$T/swapped.mp4" ] || fail "no output video"
[ -s "$T/swapped-preview.png" ] || fail "no preview image"
head -c 8 "$T/swapped-preview.png" | od -An -tx1 | grep -q "89 50 4e 47" || fail "the preview is not a PNG"
out=$(AAMFACESWAP_CAMERA_SOURCE="videotestsrc pattern=ball" bash "$AAM_SOURCE_ROOT/scripts/run.sh" --no-setup --camera \
  --seconds 2 --output "$T/camera.mp4" 2>&1) || fail "run.sh --camera failed: $out"
[ -s "$T/camera.mp4" ] && [ -s "$T/camera-camera.mp4" ] && [ -s "$T/camera-preview.png" ] ||
  fail "the camera run did not write its video, the camera's and the preview: $out"
bash "$AAM_SOURCE_ROOT/scripts/run.sh" --no-setup --input "$T/nothing.mp4" > "$T/log" 2>&1 && fail "a missing input was accepted"
grep -q "no such input: $T/nothing.mp4" "$T/log" || fail "a missing input is not named: $(cat "$T/log")"
echo "run.sh works on a file and on a camera"
