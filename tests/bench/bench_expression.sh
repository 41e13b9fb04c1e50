#!/usr/bin/env bash
# Expression fidelity as a user sees it (issue 14): the shared webcam clip,
# every frame, swapped by `aamtool swap` onto franck-ibug68 at alpha 0, 0.6
# and 1, with the webcam man's own model (cap12-ibug68) and with the generic
# default as the source; dlib's 68 landmarks on every 3rd output frame
# against dlib's landmarks of the input (tests/support/expression_judge.sh):
# correlation and slope of the mouth opening and of the eye opening. First,
# the judge's ceiling: dlib on the input moved by one pixel against dlib on
# the input (GStreamer's videobox, gst-plugins-good).
# Prints figures; fails only on a tool's error. Skips (77) without the shared
# data or without dlib-label (a build with Debian's libdlib-dev).
# Keep the outputs: AAM_EXPRESSION_KEEP=DIR.
#
#   bench_expression.sh [ALPHA...]   (default 0 0.6 1)
set -euo pipefail
: "${AAMTOOL:?}" "${AAM_SOURCE_ROOT:?}"
source "$AAM_SOURCE_ROOT/tests/support/shared_data.sh"
source "$AAM_SOURCE_ROOT/tests/support/expression_judge.sh"
require_shared_data webcam_cap12
labeller=$(expression_labeller) ||
  { echo "SKIP: no dlib-label in this build (it needs Debian libdlib-dev and libdlib-data)"; exit 77; }
work_folder AAM_EXPRESSION_KEEP
M=$AAM_SOURCE_ROOT/models
webcam=$D/webcam_cap12
step=3  # every 3rd frame judged: consecutive frames add little
alphas=("$@")
[ ${#alphas[@]} -gt 0 ] || alphas=(0 0.6 1)

expression_openings "$webcam/points_ibug68_dlib" > "$work/input-openings.txt"
echo "Expression fidelity: webcam clip (1337 frames) onto franck-ibug68, judged by dlib on every ${step}rd frame"

# The judge's own ceiling: dlib on the input itself, moved by one pixel
# (left and up, a black column and row added at the far edges), against dlib
# on the input. An output that gave back the input's mouth and eyes exactly
# could score no better.
frames=$(ls "$webcam/frames" | wc -l)
mkdir -p "$work/moved/frames" "$work/moved/judged" "$work/moved/dlib"
if gst-launch-1.0 -q multifilesrc location="$webcam/frames/cap12_%06d.jpg" index=0 stop-index=$((frames - 1)) \
    caps=image/jpeg,framerate=25/1 ! jpegdec ! videoconvert ! videobox left=1 top=1 right=-1 bottom=-1 \
    ! videoconvert ! pngenc compression-level=1 \
    ! multifilesink location="$work/moved/frames/cap12_%06d.png" > "$work/moved.log" 2>&1; then
  ls "$work/moved/frames" | awk -v s=$step 'NR % s == 1' | while read -r f; do ln -sf "$work/moved/frames/$f" "$work/moved/judged/$f"; done
  "$labeller" ibug68 "$work/moved/judged" "$work/moved/dlib" > "$work/moved/dlib.log" 2>&1 ||
    { echo "dlib-label failed: $(tail -3 "$work/moved/dlib.log")" >&2; exit 1; }
  expression_openings "$work/moved/dlib" > "$work/moved/openings.txt"
  expression_fidelity "$work/input-openings.txt" "$work/moved/openings.txt" "the judge's ceiling: the input moved by one pixel"
else
  echo "  the judge's ceiling: not measured (gst-launch-1.0 could not move the frames: $(tail -1 "$work/moved.log"))"
fi
for source in cap12-ibug68 generic-ibug68; do
  for alpha in "${alphas[@]}"; do
    out=$work/$source-$alpha
    mkdir -p "$out/frames" "$out/judged" "$out/dlib"
    summary=$("$AAMTOOL" swap --source-model "$M/$source.aam" --target-model "$M/franck-ibug68.aam" \
      --alpha "$alpha" --input "$webcam/frames" --output "$out/frames" 2>&1) ||
      { echo "aamtool swap failed: $summary" >&2; exit 1; }
    ls "$out/frames" | awk -v s=$step 'NR % s == 1' | while read -r f; do ln -sf "$out/frames/$f" "$out/judged/$f"; done
    "$labeller" ibug68 "$out/judged" "$out/dlib" > "$out/dlib.log" 2>&1 ||
      { echo "dlib-label failed: $(tail -3 "$out/dlib.log")" >&2; exit 1; }
    expression_openings "$out/dlib" > "$out/output-openings.txt"
    expression_fidelity "$work/input-openings.txt" "$out/output-openings.txt" "source $source, alpha $alpha"
    echo "    aamtool swap: $(echo "$summary" | tail -1 | sed 's/; median ms.*//')"
  done
done
echo
echo "Targets (issue 14), default models (generic source) at alpha 0.6: mouth corr. >= 0.95,"
echo "mouth slope 0.9 to 1.1, eye corr. >= 0.9."
