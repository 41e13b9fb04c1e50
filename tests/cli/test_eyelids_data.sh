#!/usr/bin/env bash
# With the shared data (issue 14, blinks): the shipped generic model tracks
# the webcam man's eyelids, a stranger to it, as dlib (a judge the project
# did not write) sees them, with its eyelid regressions and modes; without
# the regressions (`--no-eyelids`) the cascade's lids barely move. Also the
# Talking Face, where the man blinks, on the frames the model never learnt
# from (it learns every 6th).
set -u
. "$(dirname "$0")/../support/shared_data.sh"
. "$(dirname "$0")/../support/expression_judge.sh"
require_shared_data webcam_cap12 fgnet_talking_face
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT
M=$AAM_SOURCE_ROOT/models/generic-ibug68.aam

# eye_correlation POINTS_DIR TRUTH_OPENINGS LABEL: prints the line, sets $eye
# and $slope.
eye_correlation() {
  expression_openings "$1" > "$1.openings"
  local line
  line=$(expression_fidelity "$2" "$1.openings" "$3")
  echo "$line"
  eye=$(echo "$line" | sed -n 's/.*eye corr\. \([-0-9.]*\),.*/\1/p')
  slope=$(echo "$line" | sed -n 's/.*eye corr\. [-0-9.]*, slope \([-0-9.]*\).*/\1/p')
  [ -n "$eye" ] && [ -n "$slope" ] || { echo "FAIL: no eye correlation for $3"; exit 1; }
}

expression_openings "$D/webcam_cap12/points_ibug68_dlib" > "$T/webcam.openings"
for way in refined cascade; do
  flag=()
  [ $way = cascade ] && flag=(--no-eyelids)
  out=$("$AAMTOOL" track "${flag[@]}" --model "$M" --input "$D/webcam_cap12/frames" --output-dir "$T/$way" 2>&1) ||
    { echo "FAIL: $out"; exit 1; }
  eye_correlation "$T/$way" "$T/webcam.openings" "webcam clip, $way eyelids"
  declare "eye_$way=$eye" "slope_$way=$slope"
done
awk -v r="$eye_refined" -v c="$eye_cascade" 'BEGIN { exit !(r >= 0.8 && r >= c + 0.2) }' ||
  { echo "FAIL: the webcam man's eyelids follow dlib's at $eye_refined (the cascade's at $eye_cascade): want 0.8 and 0.2 more"; exit 1; }
# As far as dlib's: with blinks weighted in the regressions' training the
# slope is 1.12 (0.84 with every training face alike).
awk -v s="$slope_refined" 'BEGIN { exit !(s >= 0.95 && s <= 1.3) }' ||
  { echo "FAIL: the webcam man's eyelids move $slope_refined times as far as dlib's: want 0.95 to 1.3"; exit 1; }

# The Talking Face frames the generic model never learnt from.
mkdir -p "$T/tf-frames" "$T/tf-truth"
for f in "$D"/fgnet_talking_face/images/franck_*.jpg; do
  n=$(basename "$f" .jpg)
  i=$((10#${n#franck_}))
  if [ $((i % 6)) -ne 0 ]; then
    ln -s "$f" "$T/tf-frames/$n.jpg"
    ln -s "$D/fgnet_talking_face/points_ibug68_dlib/$n.pts" "$T/tf-truth/$n.pts"
  fi
done
expression_openings "$T/tf-truth" > "$T/tf-truth.openings"
out=$("$AAMTOOL" track --model "$M" --input "$T/tf-frames" --output-dir "$T/tf" 2>&1) || { echo "FAIL: $out"; exit 1; }
eye_correlation "$T/tf" "$T/tf-truth.openings" "Talking Face (500 frames not learnt), refined eyelids"
awk -v r="$eye" 'BEGIN { exit !(r >= 0.9) }' ||
  { echo "FAIL: the Talking Face man's blinks are followed at $eye, under 0.9"; exit 1; }
# Weighted blinks: 0.89 (0.76 with every training face alike).
awk -v s="$slope" 'BEGIN { exit !(s >= 0.82) }' ||
  { echo "FAIL: the Talking Face man's blinks are followed only $slope of the way, under 0.82"; exit 1; }
echo "eyelids followed: webcam $eye_refined, slope $slope_refined (cascade alone $eye_cascade), Talking Face $eye, slope $slope"
