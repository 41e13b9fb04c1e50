# Sourced by the benchmarks that judge expression with dlib's landmarks, a
# judge the project did not write (models/tools/dlib-label on the output,
# the shared data's points_ibug68_dlib on the input).
#
# expression_openings PTS_DIR: prints "stem mouth eye" per iBUG 68 file
# (1-based .pts): the inner-lip gap (points 63-67) and the mean eyelid gap
# (38-42, 39-41, 44-48, 45-47), each over the distance between the outer eye
# corners (37-46), so that the face's size does not count.
expression_openings() {
  local f
  for f in "$1"/*.pts; do
    awk -v stem="$(basename "$f" .pts)" '
      /^[ \t]*[-0-9.]+[ \t]+[-0-9.]+[ \t]*$/ { n++; x[n] = $1; y[n] = $2 }
      function d(a, b) { return sqrt((x[a] - x[b]) ^ 2 + (y[a] - y[b]) ^ 2) }
      END { if (n == 68) { w = d(37, 46); printf "%s %.5f %.5f\n", stem, d(63, 67) / w,
            (d(38, 42) + d(39, 41) + d(44, 48) + d(45, 47)) / 4 / w } }' "$f"
  done
}

# expression_fidelity INPUT_OPENINGS OUTPUT_OPENINGS LABEL: over the frames
# both name, the correlation of output with input and the slope of output on
# input (least squares), for the mouth and for the eyes.
expression_fidelity() {
  join <(sort "$1") <(sort "$2") | awk -v label="$3" '
    { n++; for (k = 0; k < 2; k++) { a = $(2 + k); b = $(4 + k); sa[k] += a; sb[k] += b; saa[k] += a * a; sbb[k] += b * b; sab[k] += a * b } }
    END {
      if (n < 10) { printf "  %s: only %d frames labelled by dlib on both sides\n", label, n; exit }
      for (k = 0; k < 2; k++) {
        va = saa[k] - sa[k] ^ 2 / n; vb = sbb[k] - sb[k] ^ 2 / n; c = sab[k] - sa[k] * sb[k] / n
        corr[k] = (va > 0 && vb > 0) ? c / sqrt(va * vb) : 0; slope[k] = va > 0 ? c / va : 0
      }
      printf "  %s: mouth corr. %.3f, slope %.2f; eye corr. %.3f, slope %.2f (%d frames labelled on both sides)\n",
             label, corr[0], slope[0], corr[1], slope[1], n }'
}

# The dlib labeller of this build, or empty when the build has none (it needs
# Debian's libdlib-dev): $DLIB_LABEL, else models/dlib-label beside aamtool's
# folder.
expression_labeller() {
  local l=${DLIB_LABEL:-$(dirname "$(dirname "$AAMTOOL")")/models/dlib-label}
  [ -x "$l" ] && echo "$l"
}
