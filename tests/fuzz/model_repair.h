// Repairs arbitrary bytes into a well-formed model container, so that a
// fuzzer's mutations reach the section parsers instead of stopping at a
// checksum (fuzz_model_repaired).
#pragma once

#include <cstdint>
#include <vector>

namespace fuzz {

// Sets, from the bytes themselves: the magic (AAMMODEL unless it is already
// a model or frame magic), the section count and total size in the header,
// each section's length (clamped to what is left; bytes too few for another
// section header are dropped), the frame id at the end of section FRAM when
// its fields can be walked, and every section's CRC-32. The layout is that
// of docs/model-format.md.
void repair_model(std::vector<uint8_t>& bytes);

}  // namespace fuzz
