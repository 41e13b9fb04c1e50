#include "model_repair.h"

#include <zlib.h>

#include <cstring>
#include <string>

#include "aam/binary_io.h"
#include "aam/model.h"

namespace fuzz {
namespace {

constexpr size_t kHeaderSize = 24, kSectionHeaderSize = 16;

template <typename T>
void put(std::vector<uint8_t>& bytes, size_t at, T value) {
  std::memcpy(bytes.data() + at, &value, sizeof value);
}

// Walks FRAM's fields as read_frame does and writes the id they hash to.
// Leaves the payload alone when it cannot be walked.
void repair_frame_id(uint8_t* payload, size_t length) {
  try {
    aam::ByteReader r(payload, length);
    aam::ReferenceFrame f;
    f.scheme_name = r.str(64);
    const Eigen::MatrixXd shape = r.matrix<double>();
    if (shape.cols() != 2) return;
    f.reference_shape = shape;
    const uint32_t n = r.u32();
    if (n > r.remaining() / 12) return;
    f.triangles.resize(n);
    for (auto& t : f.triangles)
      for (int& k : t) k = static_cast<int>(r.u32());
    f.texture_width = r.f64();
    f.shape_weight = r.f64();
    if (r.remaining() < 8) return;
    const uint64_t id = f.id();
    std::memcpy(payload + (length - r.remaining()), &id, 8);
  } catch (const aam::FormatError&) {
  }
}

}  // namespace

void repair_model(std::vector<uint8_t>& bytes) {
  if (bytes.size() < kHeaderSize) return;
  if (std::memcmp(bytes.data(), "AAMMODEL", 8) != 0 && std::memcmp(bytes.data(), "AAMFRAME", 8) != 0)
    std::memcpy(bytes.data(), "AAMMODEL", 8);
  size_t at = kHeaderSize;
  uint32_t count = 0;
  while (count < 64 && bytes.size() - at >= kSectionHeaderSize) {
    uint64_t length;
    std::memcpy(&length, bytes.data() + at + 8, 8);
    const size_t left = bytes.size() - at - kSectionHeaderSize;
    if (length > left) length = left;
    put(bytes, at + 8, length);
    uint8_t* payload = bytes.data() + at + kSectionHeaderSize;
    if (std::memcmp(bytes.data() + at, "FRAM", 4) == 0) repair_frame_id(payload, length);
    const uint32_t crc = static_cast<uint32_t>(crc32(crc32(0L, Z_NULL, 0), payload, static_cast<uInt>(length)));
    put(bytes, at + 4, crc);
    at += kSectionHeaderSize + length;
    ++count;
  }
  bytes.resize(at);
  put(bytes, 12, count);
  put(bytes, 16, static_cast<uint64_t>(bytes.size()));
}

}  // namespace fuzz
