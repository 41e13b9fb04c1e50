#!/usr/bin/env bash
# Runs an embedding example (examples/embed.c or embed.py) on a rendered face
# and checks what it prints: a tracked face in (nearly) every frame's message,
# alpha changed while playing, and the frames after the change made with it.
#
#   test_embed.sh RENDER_FACE PROGRAM [ARGS...]    (the image is appended)
set -u
render=$1
shift
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
fail() { echo "FAIL: $*"; exit 1; }

"$render" "$tmp/face.png" || fail "cannot render the face image"
"$@" "$tmp/face.png" > "$tmp/out.txt" 2>&1
status=$?
cat "$tmp/out.txt"
[ "$status" -eq 0 ] || fail "the example exited with $status"

frames=$(grep -c '^frame .*: tracked=' "$tmp/out.txt")
tracked=$(grep -c '^frame .*: tracked=yes .*landmarks=68 nose=' "$tmp/out.txt")
[ "$frames" -eq 50 ] || fail "$frames frame messages, not 50"
[ "$tracked" -ge 48 ] || fail "only $tracked of 50 frames tracked"
grep -q '^alpha set to 0.90 while playing$' "$tmp/out.txt" || fail "alpha was not changed"
before=$(sed '/^alpha set/q' "$tmp/out.txt" | grep -c 'alpha=0.60')
after=$(sed '1,/^alpha set/d' "$tmp/out.txt" | grep -c 'alpha=0.90')
# The bus delivers messages after their frames, so a few frames may already
# have been made when the change lands; but once a frame has the new alpha,
# every later one has it.
late=$(sed '1,/alpha=0.90/d' "$tmp/out.txt" | grep -c 'alpha=0.60')
[ "$before" -eq 25 ] || fail "$before frames with alpha 0.60 before the change, not 25"
[ "$late" -eq 0 ] || fail "$late frames went back to alpha 0.60"
[ "$after" -ge 15 ] || fail "only $after frames with alpha 0.90 after the change"
echo "PASS: $frames messages, $tracked tracked, alpha 0.60 -> 0.90 while playing"
