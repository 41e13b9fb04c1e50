// libFuzzer target of the model reader, aam::parse_model, on arbitrary bytes.
// Built twice (tests/fuzz/meson.build): fuzz_model reads the bytes as they
// are, so most mutations stop at the container's checks; fuzz_model_repaired
// (AAM_FUZZ_REPAIR) first repairs sizes, frame id and checksums
// (model_repair.h), so that they reach the section parsers. The contract
// checked: a bad file throws ModelFileError and nothing else (no crash, no
// other exception, no allocation beyond the fuzzer's limit), and a model
// that loads serialises and loads again to the same model.
#include <cstddef>
#include <cstdint>
#include <vector>

#include "aam/model_io.h"
#include "model_repair.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
#ifdef AAM_FUZZ_REPAIR
  std::vector<uint8_t> repaired(data, data + size);
  fuzz::repair_model(repaired);
  data = repaired.data();
  size = repaired.size();
#endif
  aam::Model model;
  try {
    model = aam::parse_model(data, size, "fuzz.aam");
  } catch (const aam::ModelFileError&) {
    return 0;
  }
  // Outside the try: any exception here is a finding.
  const std::vector<uint8_t> again = aam::serialise_model(model);
  const aam::Model reread = aam::parse_model(again.data(), again.size(), "again.aam");
  if (reread.reference_frame.id() != model.reference_frame.id() || reread.pixel_count() != model.pixel_count() ||
      reread.appearance_modes() != model.appearance_modes() || reread.fitting.has_value() != model.fitting.has_value())
    __builtin_trap();
  return 0;
}
