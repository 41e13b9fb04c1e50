#!/usr/bin/env bash
# With the shared data: a new user trains on IMM and looks at the modes.
set -u
. "$(dirname "$0")/../support/shared_data.sh"
require_shared_data imm_face_db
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
