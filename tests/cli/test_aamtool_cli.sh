#!/usr/bin/env bash
# aamtool train / inspect on synthetic faces: what a user types and reads.
set -u
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT
source "$AAM_SOURCE_ROOT/tests/support/cli_checks.sh"

"$MAKE_SYNTHETIC_DATASET" "$T/faces" 20 3 || { echo "FAIL: cannot make synthetic data"; exit 1; }

run 0 "train +train a model" -- "$AAMTOOL" --help
run 0 "--texture-size" -- "$AAMTOOL" train --help
run 0 "--render DIR" -- "$AAMTOOL" inspect --help
run 2 "unknown command 'fly'" -- "$AAMTOOL" fly
run 2 "--scheme is required" -- "$AAMTOOL" train --images "$T/faces" --output "$T/m.aam"
run 2 "unknown landmark scheme 'dlib5'" -- "$AAMTOOL" train --scheme dlib5 --images "$T/faces" --output "$T/m.aam"
run 2 "unknown option --colour" -- "$AAMTOOL" train --scheme ibug68 --colour --images "$T/faces" --output "$T/m.aam"
run 2 "not both" -- "$AAMTOOL" train --scheme ibug68 --images "$T/faces" --output "$T/m.aam" --shape-modes 3 --variance 0.9
run 2 "must be a number from" -- "$AAMTOOL" train --scheme ibug68 --images "$T/faces" --output "$T/m.aam" --variance 1.5
run 1 "nowhere: not a folder" -- "$AAMTOOL" train --scheme ibug68 --images "$T/nowhere" --output "$T/m.aam"
mkdir "$T/empty"
run 1 "found 0 annotated image" -- "$AAMTOOL" train --scheme ibug68 --images "$T/empty" --output "$T/m.aam"
[ -e "$T/m.aam" ] && fail "a failed training left a model file"

# An image without annotation is reported and skipped.
cp "$T/faces/face_000.png" "$T/faces/lonely.png"
run 0 "skipping 1 image\(s\) without annotations: lonely.png" -- \
  "$AAMTOOL" train --scheme ibug68 --images "$T/faces" --output "$T/m.aam" --texture-size 48 --no-fitting
run 0 "trained ibug68 model on 20 images" -- "$AAMTOOL" train --scheme ibug68 --images "$T/faces" --output "$T/m.aam" --texture-size 48 --no-fitting
[ -s "$T/m.aam" ] || fail "no model written"
run 0 "shape: +3 modes" -- "$AAMTOOL" train --scheme ibug68 --images "$T/faces" --output "$T/m3.aam" --shape-modes 3 --texture-size 48 --no-fitting
run 0 "on 10 images" -- "$AAMTOOL" train --scheme ibug68 --images "$T/faces" --output "$T/r.aam" --range 0:10 --texture-size 48 --no-fitting
run 2 "selects no image" -- "$AAMTOOL" train --scheme ibug68 --images "$T/faces" --output "$T/r.aam" --range 30:40

# Models trained with --reference share the frame; inspect says so.
frame=$("$AAMTOOL" inspect "$T/m.aam" | sed -n 's/.*reference frame: \([0-9a-f]*\),.*/\1/p')
[ -n "$frame" ] || fail "inspect prints no reference frame"
run 0 "reference frame: $frame \(given\)" -- "$AAMTOOL" train --scheme ibug68 --images "$T/faces" --output "$T/same.aam" --reference "$T/m.aam" --no-fitting
run 0 "wrote the reference frame $frame" -- "$AAMTOOL" inspect "$T/m.aam" --save-frame "$T/m.aamframe"
run 0 "reference frame: $frame \(given\)" -- "$AAMTOOL" train --scheme ibug68 --images "$T/faces" --output "$T/same2.aam" --reference "$T/m.aamframe" --no-fitting
run 2 "comes from the reference frame" -- "$AAMTOOL" train --scheme ibug68 --images "$T/faces" --output "$T/x.aam" --reference "$T/m.aam" --texture-size 64
run 1 "is a frame of scheme ibug68, not imm58" -- "$AAMTOOL" train --scheme imm58 --images "$T/faces" --output "$T/x.aam" --reference "$T/m.aam"

run 0 "scheme: +ibug68" -- "$AAMTOOL" inspect "$T/m.aam"
run 0 "wrote 13 pictures" -- "$AAMTOOL" inspect "$T/m.aam" --render "$T/pictures" --modes 4
for f in mean appearance_mode_01 shape_mode_04 texture_mode_02; do
  head -c 8 "$T/pictures/$f.png" | od -An -tx1 | grep -q "89 50 4e 47" || fail "$f.png is not a PNG"
done
run 2 "exactly one model file" -- "$AAMTOOL" inspect
run 1 "no such file" -- "$AAMTOOL" inspect "$T/none.aam"
cp "$T/m.aam" "$T/bad.aam"
printf '\xff\xff\xff\xff' | dd of="$T/bad.aam" bs=1 seek=2000 conv=notrunc status=none
run 1 "is corrupt \(checksum mismatch\)" -- "$AAMTOOL" inspect "$T/bad.aam"
head -c 1000 "$T/m.aam" > "$T/short.aam"
run 1 "truncated" -- "$AAMTOOL" inspect "$T/short.aam"
run 1 "wrong magic" -- "$AAMTOOL" inspect "$T/faces/face_000.pts"

# Hostile files (docs/reliability.md): refused at once, in bounded memory.
# `timeout` turns a hang into a failure; ulimit -v caps the memory.
"$WRITE_HOSTILE_MODEL" stretched "$T/stretched.aam" || fail "write_hostile_model stretched"
run 1 "stretched.aam: section FRAM: implausible reference shape: its height is" -- \
  bash -c 'ulimit -v 2000000; exec timeout 20 "$@"' - "$AAMTOOL" inspect "$T/stretched.aam"
"$WRITE_HOSTILE_MODEL" wide-frame "$T/wide.aam" || fail "write_hostile_model wide-frame"
run 1 "wide.aam: section FRAM: texture frame of about [0-9]+ pixels, more than section TEXT holds" -- \
  bash -c 'ulimit -v 2000000; exec timeout 20 "$@"' - "$AAMTOOL" inspect "$T/wide.aam"
truncate -s 2G "$T/sparse.aam"
run 1 "sparse.aam: file is too large to be a model \(2147483648 bytes" -- \
  bash -c 'ulimit -v 2000000; exec timeout 20 "$@"' - "$AAMTOOL" inspect "$T/sparse.aam"
truncate -s 1G "$T/sparse1g.aam"
run 1 "sparse1g.aam: not an aamfaceswap model file \(wrong magic\)" -- \
  bash -c 'ulimit -v 2000000; exec timeout 20 "$@"' - "$AAMTOOL" inspect "$T/sparse1g.aam"

# track and eval: help, refusals, and a run that writes landmark files.
run 0 "--output-dir DIR" -- "$AAMTOOL" track --help
run 0 "--annotations DIR" -- "$AAMTOOL" eval --help
run 2 "--model is required" -- "$AAMTOOL" track --input "$T/faces" --output-dir "$T/out"
run 1 "has no fitting data" -- "$AAMTOOL" track --model "$T/m.aam" --input "$T/faces" --output-dir "$T/out"
run 0 "fitting: +2 stages" -- "$AAMTOOL" train --scheme ibug68 --images "$T/faces" --output "$T/fit.aam" \
  --texture-size 48 --shape-modes 4 --samples 4 --stages 24,32
# The defaults train --help states are those a training without the options
# uses: the model records its stages, working width, outline margin, shape
# limit and starts per image.
train_help=$("$AAMTOOL" train --help)
help_default() { echo "$train_help" | grep -E -- "^  --$1 " | sed -nE 's/.*\(default ([^)]*)\).*/\1/p'; }
stages=$(help_default stages) samples=$(help_default samples) working=$(help_default working-width)
margin=$(help_default outline-margin) limit=$(help_default shape-limit)
for d in stages samples working margin limit; do [ -n "${!d}" ] || fail "train --help states no default for $d"; done
if "$AAMTOOL" train --quiet --scheme ibug68 --images "$T/faces" --output "$T/defaults.aam" --texture-size 48 \
  --shape-modes 4 > "$T/defaults.txt" 2>&1; then
  run 0 "regression stages \(frames ${stages//,/ } px\), working face $working px, outline margin $margin, shape limit $limit sd, $samples starts per image" -- \
    "$AAMTOOL" inspect "$T/defaults.aam"
else
  fail "training with the default fitting options failed: $(cat "$T/defaults.txt")"
fi
# --preset generic is the fitting flags its help states (the shipped generic
# model adds a seventh stage): a model trained with it is the one trained
# with those flags; a fitting option given with it overrides the preset's.
run 0 " --features gradient --stages 24,32,40,48,56,64 --resolutions 0.5 \(the shipped generic" -- "$AAMTOOL" train --help
run 2 "--preset is generic, not fast" -- \
  "$AAMTOOL" train --scheme ibug68 --images "$T/faces" --output "$T/x.aam" --preset fast
small=(--quiet --scheme ibug68 --images "$T/faces" --texture-size 48 --shape-modes 4 --samples 4)
# (inspect but for the file's name and size, the command and the times)
fitting_of() { "$AAMTOOL" inspect "$1" | tail -n +2 | grep -vE "^ *(trained|command):" | sed -E 's/, [0-9.]+ s$//'; }
if "$AAMTOOL" train "${small[@]}" --preset generic --output "$T/preset.aam" > "$T/preset.txt" 2>&1 &&
  "$AAMTOOL" train "${small[@]}" --features gradient --stages 24,32,40,48,56,64 --resolutions 0.5 \
    --output "$T/flags.aam" > "$T/flags.txt" 2>&1; then
  run 0 "regression stages \(frames 24 32 40 48 56 64 px\)" -- "$AAMTOOL" inspect "$T/preset.aam"
  [ "$(fitting_of "$T/preset.aam")" = "$(fitting_of "$T/flags.aam")" ] ||
    fail "--preset generic and its flags train different models: $(diff <(fitting_of "$T/preset.aam") <(fitting_of "$T/flags.aam"))"
  # The training errors of the stages also see what the model does not
  # record, such as the half-size images.
  [ "$(grep "fitting: " "$T/preset.txt")" = "$(grep "fitting: " "$T/flags.txt")" ] ||
    fail "--preset generic and its flags learn differently: $(grep -h "fitting: " "$T/preset.txt" "$T/flags.txt")"
else
  fail "training with --preset generic or its flags failed: $(cat "$T/preset.txt" "$T/flags.txt")"
fi
run 0 "fitting: +2 stages" -- "$AAMTOOL" train "${small[@]}" --stages 24,32 --preset generic --output "$T/preset2.aam"
run 0 "features: +gradient" -- "$AAMTOOL" inspect "$T/preset2.aam"
# Augmented copies (turned, side-lit, covered) are learnt with the rest; angles out of range are refused.
run 0 "fitting: +2 stages" -- "$AAMTOOL" train "${small[@]}" --stages 24,32 --rotations 10,-10 --side-light --occlusion \
  --output "$T/augmented.aam"
run 2 "--rotations must be a comma-separated list of numbers from -90 to 90" -- \
  "$AAMTOOL" train "${small[@]}" --rotations 120 --output "$T/x.aam"
# The ridge is not kept in the model: its default is read from the options struct.
ridge=$(sed -nE 's/^ *double ridge = ([0-9.e-]+);.*/\1/p' "$AAM_SOURCE_ROOT/src/training/aam/fitter_training.h")
[ -n "$ridge" ] || fail "no ridge default found in src/training/aam/fitter_training.h"
[ "$(help_default ridge)" = "$ridge" ] || fail "train --help states ridge $(help_default ridge), the code uses $ridge"
# Face detectors: each one asked for gets a calibration; track can insist on one.
run 0 "detector: +lbpcascade_frontalface_improved.xml found the face in [0-9]+ of 20" -- \
  "$AAMTOOL" train --scheme ibug68 --images "$T/faces" --output "$T/two.aam" --texture-size 48 --shape-modes 4 \
  --samples 4 --stages 24 --detector haarcascade_frontalface_alt2.xml --detector lbpcascade_frontalface_improved.xml
run 0 "detector: +haarcascade_frontalface_alt2.xml, found" -- "$AAMTOOL" inspect "$T/two.aam"
run 0 "detector: +lbpcascade_frontalface_improved.xml, found" -- "$AAMTOOL" inspect "$T/two.aam"
run 0 "^frames 21" -- "$AAMTOOL" track --model "$T/two.aam" --input "$T/faces" --output-dir "$T/out2" --stills \
  --detector lbpcascade_frontalface_improved.xml
run 1 "no calibration for the face detector dlib-hog" -- \
  "$AAMTOOL" track --model "$T/two.aam" --input "$T/faces" --output-dir "$T/out2" --detector dlib-hog
run 2 "unknown face detector 'yolo'" -- "$AAMTOOL" train --scheme ibug68 --images "$T/faces" --output "$T/x.aam" --detector yolo
run 1 "no face detector network fr_detect.onnx in .*fetch-asset.sh fr_detect.onnx" -- \
  env AAM_DETECTOR_DIR="$T/empty" XDG_CACHE_HOME="$T/empty" "$AAMTOOL" train --scheme ibug68 --images "$T/faces" \
  --output "$T/x.aam" --texture-size 48 --detector fr_detect.onnx
[ -e "$T/x.aam" ] && fail "a training without its detector left a model file"
run 1 "nowhere: no such file or folder" -- "$AAMTOOL" track --model "$T/fit.aam" --input "$T/nowhere" --output-dir "$T/out"
run 1 "empty: no images" -- "$AAMTOOL" track --model "$T/fit.aam" --input "$T/empty" --output-dir "$T/out"
echo "not a video" > "$T/fake.mp4"
run 1 "fake.mp4: cannot open as a video" -- "$AAMTOOL" track --model "$T/fit.aam" --input "$T/fake.mp4" --output-dir "$T/out"
run 2 "--range must look like A:B" -- "$AAMTOOL" track --model "$T/fit.aam" --input "$T/faces" --output-dir "$T/out" --range 5
run 0 "^frames 21, tracked [1-9][0-9]*, lost [0-9]+; fitting median" -- \
  "$AAMTOOL" track --model "$T/fit.aam" --input "$T/faces" --output-dir "$T/out" --stills
tracked=$(ls "$T/out"/*.pts 2>/dev/null | wc -l)
lost=$(wc -l < "$T/out/lost.txt")
[ $((tracked + lost)) -eq 21 ] || fail "track wrote $tracked landmark files and $lost lost frames for 21 images"
run 0 "evaluated 20 of 21 frames \(stills\)" -- "$AAMTOOL" eval --model "$T/fit.aam" --images "$T/faces" --stills
run 1 "no image has a ground-truth annotation" -- "$AAMTOOL" eval --model "$T/fit.aam" --images "$T/empty"

# swap: faces rendered from a shipped model, frames without one, refusals.
M=$AAM_SOURCE_ROOT/models
mkdir "$T/clip"
for i in 0 1 2; do "$RENDER_FACE" "$T/clip/f$i.png" "$M/generic-ibug68.aam" 640 480 $((85 + 5 * i)) || fail "render_face"; done
for i in 3 4; do "$RENDER_FACE" "$T/clip/f$i.png" "$M/generic-ibug68.aam" 640 480 0 || fail "render_face"; done
run 0 "--weights FILE" -- "$AAMTOOL" swap --help
run 0 "^frames 5, with a face swapped 3, passed unchanged 2; faces swapped 3, concealed 0" -- "$AAMTOOL" swap --source-model "$M/generic-ibug68.aam" \
  --target-model "$M/franck-ibug68.aam" --input "$T/clip" --output "$T/swapped"
[ "$(ls "$T/swapped" | wc -l)" -eq 5 ] || fail "swap did not write one picture per frame"
cmp -s "$T/clip/f0.png" "$T/swapped/f0.png" && fail "the face in f0 was not swapped"
cmp -s "$T/clip/f3.png" "$T/swapped/f3.png" || fail "a frame without a face changed"
run 0 "^frames 5, with a face swapped 3" -- "$AAMTOOL" swap --source-model "$M/generic-ibug68.aam" \
  --target-model "$M/cap12-ibug68.aam" --input "$T/clip" --output "$T/swapped.avi" --alpha 1 --no-color --feather 0.1
[ -s "$T/swapped.avi" ] || fail "no video written"
for i in $(seq 68); do echo 1; done > "$T/w68.txt"
run 0 "with a face swapped 3" -- "$AAMTOOL" swap --source-model "$M/generic-ibug68.aam" --target-model "$M/franck-ibug68.aam" \
  --input "$T/clip" --output "$T/weighted" --weights "$T/w68.txt"
# Weights near the largest double place the face as weights of 1 do.
for i in $(seq 68); do echo 1e308; done > "$T/w1e308.txt"
run 0 "with a face swapped 3" -- "$AAMTOOL" swap --source-model "$M/generic-ibug68.aam" --target-model "$M/franck-ibug68.aam" \
  --input "$T/clip" --output "$T/weighted1e308" --weights "$T/w1e308.txt"
for i in 0 1 2; do
  cmp -s "$T/weighted/f$i.png" "$T/weighted1e308/f$i.png" || fail "weights of 1e308 placed f$i.png differently from weights of 1"
done
head -n 60 "$T/w68.txt" > "$T/w60.txt"
run 1 "60 values given, scheme ibug68 has 68" -- "$AAMTOOL" swap --source-model "$M/generic-ibug68.aam" \
  --target-model "$M/franck-ibug68.aam" --input "$T/clip" --output "$T/x" --weights "$T/w60.txt"
run 2 "alpha must be a number from 0 to 1" -- "$AAMTOOL" swap --source-model "$M/generic-ibug68.aam" \
  --target-model "$M/franck-ibug68.aam" --input "$T/clip" --output "$T/x" --alpha 2
run 2 "expression-transfer needs --scene" -- "$AAMTOOL" swap --source-model "$M/generic-ibug68.aam" \
  --target-model "$M/franck-ibug68.aam" --input "$T/clip" --output "$T/x" --mode expression-transfer
run 1 "target-scene .*nothing.png: no such file" -- "$AAMTOOL" swap --source-model "$M/generic-ibug68.aam" \
  --target-model "$M/franck-ibug68.aam" --input "$T/clip" --output "$T/x" --scene "$T/nothing.png"
run 1 "f3.png: no face of the target model was found in the scene" -- "$AAMTOOL" swap \
  --source-model "$M/generic-ibug68.aam" --target-model "$M/franck-ibug68.aam" --input "$T/clip" --output "$T/x" \
  --scene "$T/clip/f3.png"
run 1 "different reference frames" -- "$AAMTOOL" swap --source-model "$M/generic-ibug68.aam" \
  --target-model "$T/fit.aam" --input "$T/clip" --output "$T/x"
# Several faces: two people in one picture get the targets in turn, one
# line each in the report; with room for one, the other is hidden.
mkdir "$T/people" "$T/photos"
"$AAMTOOL" montage --output "$T/people/two.png" --height 480 "$T/clip/f0.png" "$T/clip/f2.png" > /dev/null ||
  fail "cannot make a picture of two faces"
run 0 "faces swapped 2, concealed 0" -- "$AAMTOOL" swap --source-model "$M/generic-ibug68.aam" \
  --target-model "$M/franck-ibug68.aam" --target-model "$M/cap12-ibug68.aam" --input "$T/people" \
  --output "$T/people-out" --report "$T/report.csv"
[ "$(grep -c ',swapped,' "$T/report.csv")" -eq 2 ] || fail "the report does not list two swapped faces"
[ "$(grep ',swapped,' "$T/report.csv" | cut -d, -f11 | sort | tr '\n' ' ')" = "0 1 " ] ||
  fail "the two faces did not get one target each: $(cat "$T/report.csv")"
run 0 "faces swapped 1, concealed 1" -- "$AAMTOOL" swap --source-model "$M/generic-ibug68.aam" \
  --target-model "$M/franck-ibug68.aam" --input "$T/people" --output "$T/people-hidden" --max-faces 1 --conceal blur
run 2 "conceal must be none, blur or pixelate" -- "$AAMTOOL" swap --source-model "$M/generic-ibug68.aam" \
  --target-model "$M/franck-ibug68.aam" --input "$T/people" --output "$T/x" --conceal smudge
# A folder of unrelated photos of several sizes.
"$RENDER_FACE" "$T/photos/a.png" "$M/generic-ibug68.aam" 640 480 90 || fail "render_face"
"$RENDER_FACE" "$T/photos/b.png" "$M/generic-ibug68.aam" 360 300 60 || fail "render_face"
cp "$T/people/two.png" "$T/photos/c.png"
run 0 "^frames 3, with a face swapped 3.*faces swapped 4" -- "$AAMTOOL" swap --source-model "$M/generic-ibug68.aam" \
  --target-model "$M/franck-ibug68.aam" --input "$T/photos" --output "$T/photos-out" --stills
run 2 "--output must be a video" -- "$AAMTOOL" swap --source-model "$M/generic-ibug68.aam" \
  --target-model "$M/franck-ibug68.aam" --input "$T/clip" --output "$T/x.txt"

# The shipped models share one reference frame, and models/README.md names it.
named=$(sed -n 's/.*one reference frame (`\([0-9a-f]*\)`).*/\1/p' "$AAM_SOURCE_ROOT/models/README.md")
[ -n "$named" ] || fail "models/README.md names no reference frame"
for model in "$M"/*.aam; do
  frame=$("$AAMTOOL" inspect "$model" | sed -n 's/.*reference frame: \([0-9a-f]*\),.*/\1/p')
  [ "$frame" = "$named" ] || fail "$(basename "$model") is in frame '$frame'; models/README.md says '$named'"
done

finish_checks "all aamtool checks passed"
