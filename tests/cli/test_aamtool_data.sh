#!/usr/bin/env bash
# With the shared data: a new user trains on IMM and looks at the modes; and
# the shipped generic model fits the HELEN stills it never saw (200-249) as
# closely as issue 10 asks, by `aamtool eval` as docs/results.md gives it.
set -u
. "$(dirname "$0")/../support/shared_data.sh"
require_shared_data imm_face_db ibug_300w_helen_testset
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT
out=$("$AAMTOOL" train --scheme imm58 --images "$D/imm_face_db" --output "$T/imm.aam" --shape-modes 12 --samples 6 2>&1) || { echo "FAIL: $out"; exit 1; }
echo "$out"
echo "$out" | grep -q "trained imm58 model on 192 images" || { echo "FAIL: unexpected summary"; exit 1; }
out=$("$AAMTOOL" inspect "$T/imm.aam" --render "$T/render" 2>&1) || { echo "FAIL: $out"; exit 1; }
echo "$out"
for f in mean appearance_mode_01 shape_mode_01 texture_mode_01; do
  [ -s "$T/render/$f.png" ] || { echo "FAIL: $f.png missing"; exit 1; }
done
echo "trained and rendered an imm58 model"
out=$("$AAMTOOL" eval --model "$AAM_SOURCE_ROOT/models/generic-ibug68.aam" --images "$D/ibug_300w_helen_testset" \
  --stills --range 200:250 2>&1) || { echo "FAIL: $out"; exit 1; }
echo "$out"
mean=$(echo "$out" | sed -n 's/^normalised mean error .*: mean \([0-9.]*\),.*/\1/p')
[ -n "$mean" ] || { echo "FAIL: no mean error in the output of aamtool eval"; exit 1; }
awk -v m="$mean" 'BEGIN { exit !(m <= 0.045) }' ||
  { echo "FAIL: the shipped generic model fits the held-back HELEN stills at $mean, over 0.045"; exit 1; }
echo "the shipped generic model fits the held-back HELEN stills at $mean"
