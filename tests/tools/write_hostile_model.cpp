// Writes a crafted model file that a careless or hostile user could hand to
// aamtool or the element: valid checksums and frame id, so that only the
// reader's plausibility checks stand between it and an unbounded allocation.
//
//   write_hostile_model KIND OUT.aam [MODEL]
//
// KIND is
//   stretched  the reference shape a million times taller than wide,
//              renormalised to unit radius: its texture frame's height once
//              overflowed and loading allocated without bound;
//   wide-frame the texture width raised to 2048 pixels over a texture model
//              of the original 80: a frame far larger than the file;
// MODEL defaults to the generic model of AAMFACESWAP_MODEL_DIR.
#include <cstdio>
#include <cstring>
#include <exception>
#include <fstream>
#include <string>

#include "aam/model_io.h"
#include "test_support.h"

int main(int argc, char** argv) {
  if (argc < 3) {
    std::fprintf(stderr, "usage: %s stretched|wide-frame OUT.aam [MODEL]\n", argv[0]);
    return 2;
  }
  try {
    const std::string kind = argv[1];
    aam::Model m = aam::load_model(argc > 3 ? argv[3] : testing_support::shipped_model_path("generic-ibug68.aam"));
    if (kind == "stretched") {
      aam::Shape s = m.reference_frame.reference_shape;
      s.col(1) *= 1e6;
      s.rowwise() -= s.colwise().mean();
      m.reference_frame.reference_shape = s / std::sqrt(s.rowwise().squaredNorm().mean());
    } else if (kind == "wide-frame") {
      m.reference_frame.texture_width = 2048;
    } else {
      std::fprintf(stderr, "unknown kind '%s'\n", kind.c_str());
      return 2;
    }
    // serialise_model writes the frame id of the changed frame and every
    // section's checksum: the file is well formed, only implausible.
    const std::vector<uint8_t> bytes = aam::serialise_model(m);
    std::ofstream out(argv[2], std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
    if (!out) {
      std::fprintf(stderr, "%s: cannot write\n", argv[2]);
      return 1;
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return 1;
  }
  return 0;
}
