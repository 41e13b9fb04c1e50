// Bounds-checked little-endian binary reading and writing for the model file
// format (docs/model-format.md).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <cstring>
#include <stdexcept>
#include <string>
#include <vector>

namespace aam {

// Thrown by ByteReader when a payload ends early or holds an impossible value;
// the model loader turns it into a message naming the file and section.
class FormatError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class ByteWriter {
 public:
  void u8(uint8_t v) { raw(&v, 1); }
  void u32(uint32_t v) { raw(&v, 4); }
  void u64(uint64_t v) { raw(&v, 8); }
  void f64(double v) { raw(&v, 8); }
  void str(const std::string& s) {
    u32(static_cast<uint32_t>(s.size()));
    raw(s.data(), s.size());
  }
  // Matrices are stored as rows, cols, element code (4 = float32, 8 = float64)
  // and the elements in column-major order.
  template <typename Derived>
  void matrix(const Eigen::MatrixBase<Derived>& m) {
    using Scalar = typename Derived::Scalar;
    static_assert(std::is_same<Scalar, float>::value || std::is_same<Scalar, double>::value, "float or double");
    u32(static_cast<uint32_t>(m.rows()));
    u32(static_cast<uint32_t>(m.cols()));
    u8(sizeof(Scalar));
    const Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic> dense = m;
    raw(dense.data(), sizeof(Scalar) * static_cast<size_t>(dense.size()));
  }
  void raw(const void* p, size_t n) {
    if (n == 0) return;
    const auto* b = static_cast<const uint8_t*>(p);
    bytes_.insert(bytes_.end(), b, b + n);
  }
  const std::vector<uint8_t>& bytes() const { return bytes_; }

 private:
  std::vector<uint8_t> bytes_;
};

class ByteReader {
 public:
  ByteReader(const uint8_t* data, size_t size) : p_(data), end_(data + size) {}

  uint8_t u8() { uint8_t v; raw(&v, 1); return v; }
  uint32_t u32() { uint32_t v; raw(&v, 4); return v; }
  uint64_t u64() { uint64_t v; raw(&v, 8); return v; }
  double f64() { double v; raw(&v, 8); return v; }
  std::string str(size_t max_length = 1 << 20) {
    const uint32_t n = u32();
    if (n > max_length) throw FormatError("string length " + std::to_string(n) + " is implausible");
    need(n);
    std::string s(reinterpret_cast<const char*>(p_), n);
    p_ += n;
    return s;
  }
  // Reads a matrix of the given scalar type; checks the declared size against
  // the bytes left before allocating anything.
  template <typename Scalar>
  Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic> matrix() {
    const uint32_t rows = u32(), cols = u32();
    const uint8_t code = u8();
    if (code != sizeof(Scalar))
      throw FormatError("matrix element size " + std::to_string(code) + ", expected " +
                        std::to_string(sizeof(Scalar)));
    const uint64_t count = static_cast<uint64_t>(rows) * cols;
    if (count > remaining() / sizeof(Scalar))
      throw FormatError("matrix of " + std::to_string(rows) + "x" + std::to_string(cols) +
                        " runs past the end of its section");
    Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic> m(rows, cols);
    raw(m.data(), sizeof(Scalar) * count);
    return m;
  }
  template <typename Scalar>
  Eigen::Matrix<Scalar, Eigen::Dynamic, 1> vector() {
    auto m = matrix<Scalar>();
    if (m.cols() != 1 && m.size() != 0) throw FormatError("expected a column vector");
    return Eigen::Map<Eigen::Matrix<Scalar, Eigen::Dynamic, 1>>(m.data(), m.size());
  }
  void raw(void* out, size_t n) {
    need(n);
    if (n == 0) return;  // an empty matrix has no storage: memcpy must not see its null pointer
    std::memcpy(out, p_, n);
    p_ += n;
  }
  size_t remaining() const { return static_cast<size_t>(end_ - p_); }

 private:
  void need(size_t n) const {
    if (n > remaining()) throw FormatError("data ends early");
  }
  const uint8_t* p_;
  const uint8_t* end_;
};

}  // namespace aam
