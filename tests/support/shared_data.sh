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
