#!/usr/bin/env bash
# Rebuilds the shipped models from the shared face data, with aamtool train.
#
#   models/build-models.sh [--output-dir DIR] [--no-fitting] [DATA_DIR] [AAMTOOL]
#
# DATA_DIR defaults to ../shared/data beside the source tree, AAMTOOL to
# build/src/aamtool, DIR to models/. The generic model also learns from the
# IMM faces, labelled with iBUG points by dlib's shape predictor: that needs
# Debian's libdlib-dev and libdlib-data when the tree is configured
# (build/models/dlib-label is then built). All three models share the reference frame
# of the generic model, so any of them can be a source or a target of the
# others. Each model's fitting data holds a calibration for the Haar cascade
# and for the CNN face detector fr_detect.onnx, which this script fetches
# (scripts/fetch-asset.sh) and fails without. --no-fitting builds the
# appearance models only (seconds, not minutes, and no network file): the test
# that the shipped models reproduce uses it.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
here=models
extra=()
while [ $# -gt 0 ]; do
  case "$1" in
    --output-dir) here=$(realpath -m "$2"); shift 2 ;;
    --no-fitting) extra+=(--no-fitting); shift ;;
    *) break ;;
  esac
done
# Paths are relative to the source tree, so that the training commands the
# models record do not name this machine's folders.
cd "$root"
mkdir -p "$here"
data=${1:-../shared/data}
aamtool=${2:-build/src/aamtool}
[ -d "$data/ibug_300w_helen_testset" ] || { echo "no shared data at $data" >&2; exit 1; }
[ -x "$aamtool" ] || { echo "no aamtool at $aamtool (build first: meson setup build && meson compile -C build)" >&2; exit 1; }
labeller=$(dirname "$(dirname "$aamtool")")/models/dlib-label
[ -x "$labeller" ] || { echo "no $labeller: install libdlib-dev and libdlib-data, then meson setup --reconfigure build && meson compile -C build" >&2; exit 1; }
if [ ${#extra[@]} -eq 0 ]; then
  # The detectors every shipped model is calibrated for (the tracker prefers the CNN).
  bash scripts/fetch-asset.sh fr_detect.onnx > /dev/null ||
    { echo "cannot fetch fr_detect.onnx, the face detector the shipped models are calibrated for" >&2; exit 1; }
  extra=(--detector haarcascade_frontalface_alt2.xml --detector fr_detect.onnx)
fi
work=$(mktemp -d build/model-training.XXXXXX)
trap 'rm -rf "$work"' EXIT

# Generic: 200 of the 250 HELEN people, the 32 IMM people (6 pictures each: neutral,
# happy, turned, side-lit, free expression), and every 6th Talking Face frame
# for the expressions and mouth openings of speech; and their mirror images.
# Every training face carries the points of dlib's shape predictor, so that
# one consistent mark-up is learnt (HELEN's own 300-W points are placed by
# hand, one annotator's jaw and eyelids unlike another's): on HELEN 200-249,
# against their 300-W points, 0.0442 mean error against 0.0503 with the 300-W
# points learnt (docs/results.md, "Fitting features").
# Links an image and its landmark file into a training folder, as NAME.
link_annotated() {  # IMAGE LANDMARKS FOLDER [NAME]
  local image=$1 name=${4:-$(basename "${1%.*}")}
  ln -s "$(realpath "$image")" "$3/$name.${image##*.}"
  ln -s "$(realpath "$2")" "$3/$name.pts"
}
mkdir "$work/generic" "$work/frame" "$work/imm" "$work/helen" "$work/helen-dlib"
"$labeller" imm58 "$data/imm_face_db" "$work/imm"
for p in "$work"/imm/*.pts; do
  n=$(basename "$p" .pts)
  link_annotated "$data/imm_face_db/$n.jpg" "$p" "$work/generic" "imm_$n"
  link_annotated "$data/imm_face_db/$n.jpg" "$p" "$work/frame" "imm_$n"
done
# HELEN photos 200-249 (in byte order of their names, as the tests list them)
# are held back: the tests report alignment and identity removal on them as
# faces the shipped models never saw. dlib labels the face that holds the
# centre of the 300-W points; where it finds none (4 photos), the 300-W points
# are learnt.
mapfile -t helen < <(LC_ALL=C ls "$data"/ibug_300w_helen_testset/*.jpg | LC_ALL=C sort)
for f in "${helen[@]:0:200}"; do
  link_annotated "$f" "${f%.jpg}.pts" "$work/helen"
  link_annotated "$f" "${f%.jpg}.pts" "$work/frame"
done
"$labeller" ibug68 "$work/helen" "$work/helen-dlib"
for f in "${helen[@]:0:200}"; do
  n=$(basename "$f" .jpg)
  if [ -f "$work/helen-dlib/$n.pts" ]; then
    link_annotated "$f" "$work/helen-dlib/$n.pts" "$work/generic"
  else
    link_annotated "$f" "${f%.jpg}.pts" "$work/generic"
  fi
done
for i in $(seq 0 6 599); do
  n=$(printf "franck_%05d" "$i")
  link_annotated "$data/fgnet_talking_face/images/$n.jpg" "$data/fgnet_talking_face/points_ibug68_dlib/$n.pts" "$work/generic"
  link_annotated "$data/fgnet_talking_face/images/$n.jpg" "$data/fgnet_talking_face/points_ibug68_dlib/$n.pts" "$work/frame"
done
# The reference frame of all three models is the shape mean of the same
# faces with HELEN's 300-W points, as it was before the generic model learnt
# dlib's: the models' frames, and so the person models and every figure of
# them, stay as they were. It is built first, without fitting (seconds).
"$aamtool" train --scheme ibug68 --images "$work/frame" --mirror \
  --texture-size 80 --texture-modes 50 --appearance-variance 1.0 --no-fitting \
  --output "$work/frame.aam" > /dev/null
start=$SECONDS
# Its fitting (--preset generic, aam::generic_model_fitting) sees orientation
# histograms of the grey gradient (3-pixel cells, 8 bins), learns from the
# images at half size too, and has a seventh stage of 72-pixel feature frames
# (docs/results.md, "Fitting features").
"$aamtool" train --scheme ibug68 --reference "$work/frame.aam" --images "$work/generic" --mirror \
  --texture-modes 50 --appearance-variance 1.0 "${extra[@]}" \
  --preset generic --stages 24,32,40,48,56,64,72 --eyelid-modes \
  --output "$here/generic-ibug68.aam"
echo "generic-ibug68.aam built in $((SECONDS - start)) s"

# Person-specific models, in the generic model's frame.
# Features inside the face only (the ring around it changes when the face is
# pasted on another head), and learnt at smaller sizes too: the Talking Face
# is filmed large, but the model must also find its face small.
# As the default target, franck keeps 40 shape modes (99.9 % of the
# variance) instead of the 20 that validation picks for tracking: what a
# target's shape space cannot hold of a source's expression is lost at
# alpha < 1 (docs/results.md, "Expression fidelity": judged by dlib, the
# eyes' correlation is 0.42 with 20 modes, 0.49 with 30, 0.51 with 40).
start=$SECONDS
"$aamtool" train --scheme ibug68 --reference "$here/generic-ibug68.aam" \
  --images "$data/fgnet_talking_face/images" --annotations "$data/fgnet_talking_face/points_ibug68_dlib" \
  --texture-modes 40 --shape-modes 40 --appearance-variance 1.0 --outline-margin 0 --resolutions 0.6,0.4 --samples 10 "${extra[@]}" \
  --output "$here/franck-ibug68.aam"
echo "franck-ibug68.aam built in $((SECONDS - start)) s"

mkdir "$work/cap12"
for i in $(seq 0 2 1336); do
  n=$(printf "cap12_%06d" "$i")
  link_annotated "$data/webcam_cap12/frames/$n.jpg" "$data/webcam_cap12/points_ibug68_dlib/$n.pts" "$work/cap12"
done
start=$SECONDS
"$aamtool" train --scheme ibug68 --reference "$here/generic-ibug68.aam" \
  --images "$work/cap12" --texture-modes 40 --appearance-variance 1.0 --outline-margin 0 "${extra[@]}" \
  --output "$here/cap12-ibug68.aam"
echo "cap12-ibug68.aam built in $((SECONDS - start)) s"
