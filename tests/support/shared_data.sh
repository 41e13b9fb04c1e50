# Sourced by the shell tests that need ../shared/data: require_shared_data
# SUBFOLDER... sets D to the data folder, or skips the test (exit 77) naming
# what is missing, as tests/support/test_support.cpp does for the C++ tests.
require_shared_data() {
  D=${AAM_SHARED_DATA:-}
  if [ -z "$D" ] || [ ! -d "$D" ]; then
    echo "SKIP: the shared face data is not here (${D:-AAM_SHARED_DATA unset}); these tests need ../shared/data beside the source tree"
    exit 77
  fi
  local sub
  for sub in "$@"; do
    if [ ! -d "$D/$sub" ]; then
      echo "SKIP: $D/$sub is missing from the shared data"
      exit 77
    fi
  done
}

# require_judge_networks: the three networks of the identity judge
# (tests/tools/identity_judge.cpp), fetched into the asset cache by
# scripts/fetch-asset.sh; exports IDENTITY_JUDGE_NETWORKS, or skips the test
# (exit 77) naming the network that cannot be had.
require_judge_networks() {
  local net cached
  for net in fr_detect.onnx fr_landmark.onnx fr_feature.onnx; do
    if ! cached=$(bash "$AAM_SOURCE_ROOT/scripts/fetch-asset.sh" "$net"); then
      echo "SKIP: the judge's network $net cannot be had (scripts/fetch-asset.sh fetches it from the npm registry)"
      exit 77
    fi
  done
  export IDENTITY_JUDGE_NETWORKS=$(dirname "$cached")
}

# work_folder VAR: sets `work` to the folder named by the environment
# variable VAR (made if need be, and kept: a benchmark's outputs and reports
# to look at), or to a temporary folder removed when the script exits.
work_folder() {
  local keep=${!1:-}
  if [ -n "$keep" ]; then
    work=$keep
    mkdir -p "$work"
  else
    work=$(mktemp -d)
    trap 'rm -rf "$work"' EXIT
  fi
}
