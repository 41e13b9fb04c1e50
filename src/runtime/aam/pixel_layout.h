// How the bytes of a packed 8-bit colour pixel hold red, green and blue: used
// by everything that reads or writes packed frames (images, warps, views,
// compositing, the element's packed RGB formats).
#pragma once

namespace aam {

// Byte layout of a packed 8-bit colour pixel: channel count (3 or 4) and the
// byte offsets of red, green and blue. Other bytes (alpha, padding) are never
// written.
struct PixelLayout {
  int channels = 3;
  int r = 2, g = 1, b = 0;

  static PixelLayout bgr() { return {3, 2, 1, 0}; }
  static PixelLayout rgb() { return {3, 0, 1, 2}; }
  // One grey byte per pixel, read as r = g = b (training works on grey images).
  static PixelLayout grey() { return {1, 0, 0, 0}; }
  bool operator==(const PixelLayout& o) const {
    return channels == o.channels && r == o.r && g == o.g && b == o.b;
  }
};

}  // namespace aam
