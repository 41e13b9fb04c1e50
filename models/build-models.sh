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
# happy, turned, side-lit, free expression; labelled with iBUG points by dlib),
# and every 6th Talking Face frame (with its dlib-made iBUG landmarks) for the
# expressions and mouth openings of speech; and their mirror images.
# Links an image and its landmark file into a training folder, as NAME.
link_annotated() {  # IMAGE LANDMARKS FOLDER [NAME]
  local image=$1 name=${4:-$(basename "${1%.*}")}
  ln -s "$(realpath "$image")" "$3/$name.${image##*.}"
  ln -s "$(realpath "$2")" "$3/$name.pts"
}
mkdir "$work/generic" "$work/imm"
"$labeller" imm58 "$data/imm_face_db" "$work/imm"
for p in "$work"/imm/*.pts; do
  n=$(basename "$p" .pts)
  link_annotated "$data/imm_face_db/$n.jpg" "$p" "$work/generic" "imm_$n"
done
# HELEN photos 200-249 (in byte order of their names, as the tests list them)
# are held back: the tests report alignment and identity removal on them as
# faces the shipped models never saw.
mapfile -t helen < <(LC_ALL=C ls "$data"/ibug_300w_helen_testset/*.jpg | LC_ALL=C sort)
for f in "${helen[@]:0:200}"; do
  link_annotated "$f" "${f%.jpg}.pts" "$work/generic"
done
for i in $(seq 0 6 599); do
  n=$(printf "franck_%05d" "$i")
  link_annotated "$data/fgnet_talking_face/images/$n.jpg" "$data/fgnet_talking_face/points_ibug68_dlib/$n.pts" "$work/generic"
done
start=$SECONDS
# Its fitting (--preset generic, aam::generic_model_fitting) sees orientation
# histograms of the grey gradient (3-pixel cells, 8 bins), up to 64-pixel
# feature frames, and also learns from the images at half size
# (docs/results.md, "Fitting features").
"$aamtool" train --scheme ibug68 --images "$work/generic" --mirror \
  --texture-size 80 --texture-modes 50 --appearance-variance 1.0 "${extra[@]}" \
  --preset generic \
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
