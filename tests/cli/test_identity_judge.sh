#!/usr/bin/env bash
# The identity judge (tests/tools/identity_judge.cpp) on a few IMM pictures:
# one person in two pictures is recognised, two people are not, a face left
# out of the output is not; bad inputs give errors naming what is wrong.
# Needs the shared data and the judge's networks (skips without them).
set -u
. "$(dirname "$0")/../support/shared_data.sh"
require_shared_data imm_face_db
require_judge_networks
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT
fail() { echo "FAIL: $*"; exit 1; }
I=$D/imm_face_db

# Inputs: persons 01 and 05, picture type 1. Outputs under the same names:
# person 01 in another picture (type 2), and person 05's picture replaced by
# person 07's.
mkdir -p "$T/in" "$T/out" "$T/blank"
cp "$I/01-1m.jpg" "$T/in/a.jpg"
cp "$I/05-1m.jpg" "$T/in/b.jpg"
cp "$I/01-2m.jpg" "$T/out/a.jpg"
cp "$I/07-1m.jpg" "$T/out/b.jpg"
out=$("$IDENTITY_JUDGE" compare --input "$T/in" --output "$T/out" --threshold 0.37 --report "$T/r.tsv" --label pair 2>&1) ||
  fail "compare: $out"
echo "$out"
echo "$out" | grep -q "pair: recognisable 1 of 2 faces" || fail "expected one of two faces recognised"
grep -q "^a	0	.*	yes$" "$T/r.tsv" || fail "the same person in another picture was not recognised: $(cat "$T/r.tsv")"
grep -q "^b	0	.*	no$" "$T/r.tsv" || fail "another person was taken for the input's: $(cat "$T/r.tsv")"

# The input against itself: all recognisable, unchanged.
out=$("$IDENTITY_JUDGE" compare --input "$T/in" --output "$T/in" --threshold 0.37 2>&1) || fail "compare: $out"
echo "$out" | grep -q "recognisable 2 of 2 faces (100.0 %) at threshold 0.3700; .*unchanged 2 " || fail "self: $out"

# A face the judge cannot find in the output is not recognisable; a missing output neither.
rm "$T/out/b.jpg"
cp "$I/01-1m.jpg" "$T/blank/a.jpg"
out=$("$IDENTITY_JUDGE" compare --input "$T/in" --output "$T/out" --threshold 0.37 2>&1) || fail "compare: $out"
echo "$out" | grep -q "recognisable 1 of 2 faces" || fail "missing output: $out"
echo "$out" | grep -q "1 output pictures missing" || fail "the missing output is not reported: $out"

# identify: pictures of person 01 against a gallery of person 01, and of other people.
mkdir -p "$T/gallery01" "$T/people"
cp "$I"/01-[2-4]m.jpg "$T/gallery01/"
cp "$I/01-1m.jpg" "$T/people/a.jpg"
cp "$I/05-1m.jpg" "$T/people/b.jpg"
cp "$I/07-1m.jpg" "$T/people/c.jpg"
out=$("$IDENTITY_JUDGE" identify --gallery "$T/gallery01" --pictures "$T/people" --threshold 0.37 \
  --report "$T/id.tsv" --label person01 2>&1) || fail "identify: $out"
echo "$out"
echo "$out" | grep -q "person01: recognised as the gallery's person in 1 of 3 pictures .* (3 gallery faces)" ||
  fail "identify: expected person 01 alone recognised: $out"
grep -q "^a	yes	.*	yes$" "$T/id.tsv" || fail "identify did not recognise person 01: $(cat "$T/id.tsv")"

# Compositions: the faces and their points are written, and each is found where its points say.
out=$("$IDENTITY_JUDGE" compose --data "$D" --output "$T/grid" --grid 2x2 --count 2 2>&1) || fail "compose: $out"
[ "$(ls "$T/grid"/*.png | wc -l)" = 2 ] && [ "$(ls "$T/grid"/*.pts | wc -l)" = 8 ] || fail "compose wrote $(ls "$T/grid")"
out=$("$IDENTITY_JUDGE" compare --input "$T/grid" --output "$T/grid" --annotations "$T/grid" --threshold 0.37 2>&1) ||
  fail "compare: $out"
echo "$out" | grep -q "recognisable 8 of 8 faces" || fail "compositions: $out"
echo "$out" | grep -q "detector missed" && fail "the judge missed a composed face: $out"

# tints: an output whose hue is turned half way round (videobalance) is all of
# the opposite hue; one made brighter keeps the skin's hue.
mkdir -p "$T/tint_in" "$T/tint_turned" "$T/tint_brighter"
cp "$I/01-1m.jpg" "$T/tint_in/a.jpg"
printf 'version: 1\nn_points: 4\n{\n250 150\n390 150\n250 330\n390 330\n}\n' > "$T/tint_in/a.pts"
for variant in "turned hue=1.0" "brighter brightness=0.25"; do
  gst-launch-1.0 -q filesrc location="$T/tint_in/a.jpg" ! jpegdec ! videoconvert ! videobalance ${variant#* } ! \
    videoconvert ! pngenc ! filesink location="$T/tint_${variant%% *}/a.png" || fail "videobalance ${variant#* }"
done
out=$("$IDENTITY_JUDGE" tints --input "$T/tint_in" --output "$T/tint_turned" --annotations "$T/tint_in" 2>&1) ||
  fail "tints: $out"
echo "$out"
echo "$out" | grep -q "faces with colour skin and changed: 1 " || fail "tints: the face was not judged: $out"
echo "$out" | grep -Eq "max (9[0-9]|100)\.[0-9]+ %; faces over 5 %: 1" || fail "tints: a turned hue is not opposite: $out"
out=$("$IDENTITY_JUDGE" tints --input "$T/tint_in" --output "$T/tint_brighter" --annotations "$T/tint_in" 2>&1) ||
  fail "tints: $out"
echo "$out" | grep -q "max 0\.[0-9]* %; faces over 5 %: 0" || fail "tints: a brighter face is not of its own hue: $out"

# Errors name what is wrong.
expect_error() {  # STATUS PATTERN COMMAND...
  local status=$1 pattern=$2 got
  shift 2
  got=$("$@" 2>&1)
  local rc=$?
  [ "$rc" = "$status" ] || fail "'$*' exited $rc, not $status: $got"
  echo "$got" | grep -q -- "$pattern" || fail "'$*' said '$got', not '$pattern'"
}
expect_error 2 "give one of --threshold and --calibration" "$IDENTITY_JUDGE" compare --input "$T/in" --output "$T/in"
expect_error 2 "unknown option --bogus" "$IDENTITY_JUDGE" compare --bogus 1
expect_error 2 "unknown command" "$IDENTITY_JUDGE" judge
expect_error 2 "give one of --threshold and --calibration" "$IDENTITY_JUDGE" identify --gallery "$T/in" --pictures "$T/in"
mkdir -p "$T/empty"
expect_error 1 "finds no face in any gallery picture" "$IDENTITY_JUDGE" identify --gallery "$T/empty" --pictures "$T/in" \
  --threshold 0.3
expect_error 1 "$T/none: not a folder" "$IDENTITY_JUDGE" identify --gallery "$T/in" --pictures "$T/none" --threshold 0.3
expect_error 1 "$T/none: not a folder" "$IDENTITY_JUDGE" compare --input "$T/none" --output "$T/in" --threshold 0.3
expect_error 1 "fetch-asset.sh fr_detect.onnx" "$IDENTITY_JUDGE" compare --input "$T/in" --output "$T/in" --threshold 0.3 \
  --networks "$T/blank"
expect_error 1 "no 'threshold T' line" "$IDENTITY_JUDGE" compare --input "$T/in" --output "$T/in" --calibration "$T/r.tsv"
cp "$I/01-1m.jpg" "$T/out/b.jpg"
"$AAMTOOL" montage --output "$T/out/a.png" --height 100 "$I/01-1m.jpg" > /dev/null || fail "montage"
rm "$T/out/a.jpg"
expect_error 1 "a.png: 133x100, but its input" "$IDENTITY_JUDGE" compare --input "$T/in" --output "$T/out" --threshold 0.3
expect_error 1 "no a.pts" "$IDENTITY_JUDGE" compare --input "$T/in" --output "$T/in" --threshold 0.3 --annotations "$T/blank"
echo "the judge recognises one person in two pictures, tells two people apart, and names bad inputs"
