#!/usr/bin/env bash
# With the shared data (issue 14, blinks carried over): the webcam man's
# eyes through the whole clip (two blinks, and looking down and wide-eyed
# between) swapped onto franck-ibug68 by the shipped default models, judged
# by dlib on every 3rd output frame (a judge the project did not write)
# against dlib on the input, as bench_expression.sh judges them. With the target's eye textures
# the output's eyes close as the input's do; drawn with the transferred
# texture only (`--no-eye-textures`), the squashed open eye reads far less
# closed. Skips without the shared data or without dlib-label.
set -u
. "$(dirname "$0")/../support/shared_data.sh"
. "$(dirname "$0")/../support/expression_judge.sh"
require_shared_data webcam_cap12
labeller=$(expression_labeller) ||
  { echo "SKIP: no dlib-label in this build (it needs Debian libdlib-dev and libdlib-data)"; exit 77; }
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT
M=$AAM_SOURCE_ROOT/models
expression_openings "$D/webcam_cap12/points_ibug68_dlib" > "$T/input.openings"
for way in textures squashed; do
  flag=()
  [ $way = squashed ] && flag=(--no-eye-textures)
  mkdir -p "$T/$way/frames" "$T/$way/judged" "$T/$way/dlib"
  out=$("$AAMTOOL" swap "${flag[@]}" --source-model "$M/generic-ibug68.aam" --target-model "$M/franck-ibug68.aam" \
    --input "$D/webcam_cap12/frames" --output "$T/$way/frames" 2>&1) || { echo "FAIL: $out"; exit 1; }
  ls "$T/$way/frames" | awk 'NR % 3 == 1' | while read -r f; do ln -s "$T/$way/frames/$f" "$T/$way/judged/$f"; done
  "$labeller" ibug68 "$T/$way/judged" "$T/$way/dlib" > "$T/$way/dlib.log" 2>&1 ||
    { echo "FAIL: dlib-label: $(tail -3 "$T/$way/dlib.log")"; exit 1; }
  expression_openings "$T/$way/dlib" > "$T/$way/openings"
  line=$(expression_fidelity "$T/input.openings" "$T/$way/openings" "webcam clip onto franck, $way eyes")
  echo "$line"
  corr=$(echo "$line" | sed -n 's/.*eye corr\. \([-0-9.]*\), slope \([-0-9.]*\).*/\1/p')
  slope=$(echo "$line" | sed -n 's/.*eye corr\. [-0-9.]*, slope \([-0-9.]*\).*/\1/p')
  [ -n "$corr" ] && [ -n "$slope" ] || { echo "FAIL: no eye figures for $way eyes"; exit 1; }
  declare "corr_$way=$corr" "slope_$way=$slope"
done
awk -v c="$corr_textures" -v s="$slope_textures" -v cs="$corr_squashed" -v ss="$slope_squashed" \
  'BEGIN { exit !(c >= 0.6 && s >= 0.6 && c >= cs + 0.1 && s >= ss + 0.15) }' ||
  { echo "FAIL: with eye textures the output's eyes follow at $corr_textures, slope $slope_textures (squashed: $corr_squashed, $slope_squashed)"; exit 1; }
echo "blinks carried over: eye corr. $corr_textures, slope $slope_textures (squashed eyes $corr_squashed, $slope_squashed)"
