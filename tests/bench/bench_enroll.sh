#!/usr/bin/env bash
# Enrolment time and outcome on one core: `aamtool enroll --threads 1` under
# `taskset` on the first 30 s of the shared webcam clip (400×300), on the
# same 30 s scaled to 640×480 (made here with GStreamer), and on the whole
# clip (53 s). Prints each run's summary: wall and processor time, frames
# read and used, validation error. Fails only on an error, never on speed.
# Skips (77) without the shared data.
set -euo pipefail
: "${AAMTOOL:?}" "${AAM_SOURCE_ROOT:?}"
source "$AAM_SOURCE_ROOT/tests/support/shared_data.sh"
require_shared_data webcam_cap12
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT
clip=$D/webcam_cap12/cap12_edit.mp4
one_core=()
command -v taskset > /dev/null && one_core=(taskset -c 0)

enrol() {  # LABEL INPUT [OPTIONS...]
  local label=$1 input=$2
  shift 2
  echo "== $label"
  "${one_core[@]}" "$AAMTOOL" enroll --video "$input" --threads 1 --quiet --output "$T/model.aam" "$@"
}

enrol "first 30 s, 400x300" "$clip" --range 0:750
# A 640x480 copy: H.264 when x264enc is there (Debian gstreamer1.0-plugins-ugly), else motion JPEG.
if gst-inspect-1.0 x264enc > /dev/null 2>&1; then
  encode=(video/x-raw,width=640,height=480,format=I420 ! x264enc speed-preset=fast bitrate=1500 ! mp4mux)
  scaled=$T/scaled.mp4
else
  encode=(video/x-raw,width=640,height=480 ! jpegenc quality=90 ! avimux)
  scaled=$T/scaled.avi
fi
if gst-launch-1.0 -q filesrc location="$clip" ! decodebin ! videoconvert ! videoscale \
    ! "${encode[@]}" ! filesink location="$scaled" > /dev/null 2>&1; then
  enrol "first 30 s, scaled to 640x480" "$scaled" --range 0:750
else
  echo "== first 30 s, scaled to 640x480: not measured (gst-launch-1.0 could not make the copy)"
fi
enrol "whole clip, 53 s, 400x300" "$clip"
