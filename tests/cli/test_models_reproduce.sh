#!/usr/bin/env bash
# The shipped models come from the shared data by models/build-models.sh:
# rebuilding their appearance models gives the same reference frame (a hash of
# the Procrustes mean, the triangulation and the shape weight, which depends on
# every training shape and texture) and the same texture models.
set -u
. "$(dirname "$0")/../support/shared_data.sh"
require_shared_data ibug_300w_helen_testset imm_face_db fgnet_talking_face webcam_cap12
labeller=$(dirname "$(dirname "$AAMTOOL")")/models/dlib-label
if [ ! -x "$labeller" ]; then
  echo "SKIP: $labeller was not built (needs Debian's libdlib-dev and libdlib-data at configure time)"
  exit 77
fi
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT
bash "$AAM_SOURCE_ROOT/models/build-models.sh" --no-fitting --output-dir "$T" "$D" "$AAMTOOL" > "$T/log" 2>&1 ||
  { cat "$T/log"; echo "FAIL: build-models.sh failed"; exit 1; }
failures=0
for m in generic-ibug68 franck-ibug68 cap12-ibug68; do
  for field in "reference frame" "texture model" "texture frame" "trained:"; do
    shipped=$("$AAMTOOL" inspect "$AAM_SOURCE_ROOT/models/$m.aam" | grep "$field" | sed 's/, [0-9.]* s, .*//')
    rebuilt=$("$AAMTOOL" inspect "$T/$m.aam" | grep "$field" | sed 's/, [0-9.]* s, .*//')
    if [ "$shipped" != "$rebuilt" ]; then
      echo "FAIL: $m differs in '$field': shipped '$shipped', rebuilt '$rebuilt'"
      failures=$((failures + 1))
    fi
  done
done
[ "$failures" -eq 0 ] || exit 1
echo "the shipped models' frames and texture models reproduce from the shared data"
