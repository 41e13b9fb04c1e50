#!/usr/bin/env bash
# The element's own per-stage cost while it tracks one face: runs the shared
# Talking Face frames (720x576) through aamfaceswap in one video format and
# prints the median and 95th percentile of each stage of the element's LOG
# line (track, transfer, composite and its parts, conceal, total) over the
# frames where a face was swapped. Detection runs in the background once
# (detection-interval=10000) so that the figures are the per-frame work of
# a tracked face, not the detector's.
#
#   scripts/element-timings.sh [FORMAT] [FRAMES] [EXTRA ELEMENT PROPERTIES...]
#   e.g. scripts/element-timings.sh I420 600 conceal=blur
#
# Needs a build in build/ (or $AAM_BUILD_ROOT) and ../shared/data (or
# $AAM_SHARED_DATA). A benchmark, not a test: run it on an idle machine.
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
build="${AAM_BUILD_ROOT:-$here/build}"
data="${AAM_SHARED_DATA:-$here/../shared/data}"
format="${1:-I420}"
frames="${2:-600}"
shift $(( $# > 2 ? 2 : $# ))
frames_dir="$data/fgnet_talking_face/images"
if [ ! -d "$frames_dir" ]; then
  echo "element-timings: no Talking Face frames at $frames_dir (set AAM_SHARED_DATA)" >&2
  exit 2
fi
export AAMFACESWAP_MODEL_DIR="${AAMFACESWAP_MODEL_DIR:-$here/models}"
log="$(mktemp)"
trap 'rm -f "$log"' EXIT
GST_PLUGIN_PATH="$build/gst" GST_DEBUG="aamfaceswap:6" GST_DEBUG_NO_COLOR=1 GST_DEBUG_FILE="$log" \
  gst-launch-1.0 -q multifilesrc location="$frames_dir/franck_%05d.jpg" index=0 stop-index=$((frames - 1)) \
    caps=image/jpeg,framerate=25/1 ! jpegdec ! videoconvert ! video/x-raw,format="$format" ! queue ! \
    aamfaceswap detection=background detection-interval=10000 "$@" ! fakesink sync=false
python3 - "$log" "$format" <<'EOF'
import re, sys
fields = ["track", "transfer", "composite", "placement", "colour", "render", "conceal", "total"]
values = {f: [] for f in fields}
for line in open(sys.argv[1], errors="replace"):
    if " swapped, frame written" not in line or " 0 swapped" in line:
        continue
    for f in fields:
        m = re.search(r"\b%s ([0-9.]+)" % f, line)
        if m:
            values[f].append(float(m.group(1)))
n = len(values["total"])
if n == 0:
    sys.exit("element-timings: no frame with a swapped face in the log")
def pct(v, q):
    v = sorted(v)
    return v[min(len(v) - 1, int(q * (len(v) - 1) + 0.5))]
print("%s, %d frames with a swapped face: median (p95) ms" % (sys.argv[2], n))
for f in fields:
    if values[f]:
        print("  %-10s %.3f (%.3f)" % (f, pct(values[f], 0.5), pct(values[f], 0.95)))
EOF
