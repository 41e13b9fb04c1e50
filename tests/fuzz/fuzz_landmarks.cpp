// libFuzzer targets of the landmark readers on arbitrary text: fuzz_pts
// (aam::parse_pts) and fuzz_asf (aam::parse_asf, AAM_FUZZ_ASF), built from
// this file by tests/fuzz/meson.build. A bad file throws LandmarkFileError
// and nothing else; what is read is finite.
#include <cstddef>
#include <cstdint>
#include <string>

#include "aam/landmark_io.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
#ifdef AAM_FUZZ_ASF
    const aam::Shape shape = aam::parse_asf(text, "fuzz.asf", 640, 480);
#else
    const aam::Shape shape = aam::parse_pts(text, "fuzz.pts", 1.0);
#endif
    if (shape.rows() < 1 || !shape.allFinite()) __builtin_trap();
  } catch (const aam::LandmarkFileError&) {
  }
  return 0;
}
