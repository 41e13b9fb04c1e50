#!/usr/bin/env bash
# aamtool enroll without the shared data: bad input gets a clear error naming
# the file, a non-zero exit status and no model file.
set -u
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT
M=$AAM_SOURCE_ROOT/models
source "$AAM_SOURCE_ROOT/tests/support/cli_checks.sh"

run 0 "--video CLIP" -- "$AAMTOOL" enroll --help
run 0 "enroll +make a person's model" -- "$AAMTOOL" --help
run 2 "give --video CLIP, --images DIR or --image PHOTO" -- "$AAMTOOL" enroll --output "$T/e.aam"
run 2 "give --video CLIP, --images DIR or --image PHOTO" -- "$AAMTOOL" enroll --video a.mp4 --images b --output "$T/e.aam"
run 2 "give --video CLIP, --images DIR or --image PHOTO" -- "$AAMTOOL" enroll --video a.mp4 --image b.png --output "$T/e.aam"
run 2 "--range is for --video and --images" -- "$AAMTOOL" enroll --image b.png --range 0:5 --output "$T/e.aam"
run 2 "--renderings is for --image" -- "$AAMTOOL" enroll --video a.mp4 --renderings 20 --output "$T/e.aam"
run 1 "missing.mp4: no such file" -- "$AAMTOOL" enroll --video "$T/missing.mp4" --output "$T/e.aam"
echo "not a video" > "$T/text.mp4"
run 1 "text.mp4: cannot open as a video" -- "$AAMTOOL" enroll --video "$T/text.mp4" --output "$T/e.aam"
mkdir "$T/noface"
for i in 0 1 2 3 4 5; do "$RENDER_FACE" "$T/noface/n$i.png" "$M/generic-ibug68.aam" 320 240 0 || fail "render_face"; done
"$AAMTOOL" swap --source-model "$M/generic-ibug68.aam" --target-model "$M/franck-ibug68.aam" --input "$T/noface" \
  --output "$T/noface.avi" > /dev/null 2>&1 || fail "cannot write a clip without a face"
run 1 "noface.avi: no face found that the generic model could vouch for, in 6 frame" -- \
  "$AAMTOOL" enroll --video "$T/noface.avi" --output "$T/e.aam"
run 1 "noface: no face found" -- "$AAMTOOL" enroll --images "$T/noface" --output "$T/e.aam"
run 1 "noface: a folder; use --images" -- "$AAMTOOL" enroll --video "$T/noface" --output "$T/e.aam"
run 1 "nowhere/e.aam: cannot write \(no folder" -- "$AAMTOOL" enroll --video "$T/noface.avi" --output "$T/nowhere/e.aam"
run 1 "noface: cannot write \(it is a folder\)" -- "$AAMTOOL" enroll --video "$T/noface.avi" --output "$T/noface"
run 1 "nowhere/e.png: cannot write" -- "$AAMTOOL" enroll --video "$T/noface.avi" --output "$T/e.aam" \
  --picture "$T/nowhere/e.png"
run 1 "nothing.aam" -- "$AAMTOOL" enroll --video "$T/noface.avi" --output "$T/e.aam" --generic "$T/nothing.aam"
[ -e "$T/e.aam" ] && fail "a failed enrolment left a model file"


# Copies of one picture are near-duplicates of each other: one distinct frame.
mkdir "$T/copies"
"$RENDER_FACE" "$T/copies/c0.png" "$M/generic-ibug68.aam" 400 300 80 || fail "render_face"
for i in 1 2 3 4 5 6 7 8 9; do cp "$T/copies/c0.png" "$T/copies/c$i.png"; done
run 1 "copies: only 1 distinct frame\(s\); enrolment needs at least 8" -- \
  "$AAMTOOL" enroll --images "$T/copies" --output "$T/e.aam"
[ -e "$T/e.aam" ] && fail "a failed enrolment left a model file"

# Rendered faces of several sizes (the generic model's mean face): a model in
# the generic model's frame, and its picture.
mkdir "$T/faces"
for i in 0 1 2 3 4 5 6 7 8 9; do
  "$RENDER_FACE" "$T/faces/f$i.png" "$M/generic-ibug68.aam" 400 300 $((70 + 4 * i)) || fail "render_face"
done
run 0 "frames used: +[0-9]+ for training" -- "$AAMTOOL" enroll --images "$T/faces" --output "$T/faces.aam" \
  --min-separation 0.1 --validation-every 0 --quiet
[ -s "$T/faces.png" ] || fail "no picture of the enrolled model"
frame=$("$AAMTOOL" inspect "$M/generic-ibug68.aam" | sed -nE 's/^  reference frame: ([0-9a-f]+),.*/\1/p')
run 0 "reference frame: $frame," -- "$AAMTOOL" inspect "$T/faces.aam"

# One photo: a rendered face (the generic mean). The model is in the generic
# model's frame, fits its photo, and bad photos are refused naming the file.
"$RENDER_FACE" "$T/face.png" "$M/generic-ibug68.aam" 480 360 120 || fail "render_face"
out=$("$AAMTOOL" enroll --image "$T/face.png" --output "$T/photo.aam" --renderings 30 2>&1) ||
  fail "enroll --image: $out"
echo "$out"
for pattern in "expressions: +[0-9]+ modes pooled from 2 person models" "30 renderings" \
    "validation: +the new model fits the photo with normalised error 0\.0[0-4]"; do
  echo "$out" | grep -Eq -- "$pattern" || fail "enroll --image output lacks /$pattern/"
done
[ -s "$T/photo.png" ] && [ -s "$T/photo.aam" ] || fail "no model or picture from the photo"
run 0 "reference frame: $frame," -- "$AAMTOOL" inspect "$T/photo.aam"
run 1 "noface/n0.png: no usable face \(the detector found no face\)" -- \
  "$AAMTOOL" enroll --image "$T/noface/n0.png" --output "$T/e.aam"
cp "$T/face.png" "$T/me.png"
run 2 "me.png is the photo itself; give another --picture FILE" -- "$AAMTOOL" enroll --image "$T/me.png" --output "$T/me.aam"
cmp -s "$T/face.png" "$T/me.png" || fail "enroll --image wrote over the photo"
run 1 "text.mp4: cannot read the photo" -- "$AAMTOOL" enroll --image "$T/text.mp4" --output "$T/e.aam"
run 1 "nothing.aam" -- "$AAMTOOL" enroll --image "$T/face.png" --output "$T/e.aam" --expression-model "$T/nothing.aam"
[ -e "$T/e.aam" ] && fail "a failed enrolment left a model file"

finish_checks "all aamtool enroll checks passed"
