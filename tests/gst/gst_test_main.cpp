// main() of the element test programs: GStreamer and GoogleTest set up, and
// GLib's warnings and criticals counted (see ElementTest).
#include <gst/gst.h>
#include <gtest/gtest.h>

#include "gst_test_support.h"

int main(int argc, char** argv) {
  gsttest::install_log_counter();
  gst_init(&argc, &argv);
  ::testing::InitGoogleTest(&argc, argv);
  const int status = RUN_ALL_TESTS();
  gst_deinit();
  return status;
}
