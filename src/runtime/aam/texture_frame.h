// The shape-free texture frame: a reference shape scaled into a small image,
// triangulated once, with the triangle and barycentric weights of every pixel
// inside the triangulation precomputed. Textures are vectors over these pixels
// in row-major order.
#pragma once

#include <array>
#include <opencv2/core.hpp>
#include <vector>

#include "aam/shape.h"

namespace aam {

using Triangle = std::array<int, 3>;

// Pixels x0..x1 of row y of an image.
struct RowSpan {
  int y, x0, x1;
};

// The largest frame (width x height, margins included) a TextureFrame is built
// for: a square face at the widest texture width (2048), some 250 MB while it
// is being built. A reference shape so stretched that its frame would be
// larger is refused before anything is allocated (docs/model-format.md,
// "Limits").
constexpr double kMaxFramePixels = 4500000;

// Delaunay triangulation of a shape (OpenCV Subdiv2D), as point indices with
// counter-clockwise vertex order in image coordinates (y down).
std::vector<Triangle> delaunay_triangulation(const Shape& shape);

class TextureFrame {
 public:
  struct Pixel {
    int x, y;
    int triangle;
    float w0, w1, w2;  // barycentric weights of the triangle's vertices
  };

  // `reference` is in reference units; the frame scales it so that its width
  // spans `width_px` pixels, with a margin of `margin` pixels on every side.
  // Throws std::invalid_argument for non-finite points, a width outside
  // [8, 2048] or a frame above kMaxFramePixels.
  TextureFrame(const Shape& reference, std::vector<Triangle> triangles, double width_px, int margin = 2);

  int width() const { return width_; }
  int height() const { return height_; }
  int pixel_count() const { return static_cast<int>(pixels_.size()); }
  const std::vector<Pixel>& pixels() const { return pixels_; }
  const std::vector<Triangle>& triangles() const { return triangles_; }
  // Where pixel `p` lands when the reference shape is placed at `shape`: its
  // barycentric weights applied to its triangle's corners there.
  Eigen::Vector2d position_at(const Pixel& p, const Shape& shape) const {
    const Triangle& t = triangles_[p.triangle];
    return {p.w0 * shape(t[0], 0) + p.w1 * shape(t[1], 0) + p.w2 * shape(t[2], 0),
            p.w0 * shape(t[0], 1) + p.w1 * shape(t[1], 1) + p.w2 * shape(t[2], 1)};
  }
  // The reference shape in frame pixel coordinates.
  const Shape& vertices() const { return vertices_; }
  // Frame pixels per reference unit, and where the reference origin lies.
  double scale() const { return scale_; }
  Eigen::Vector2d origin() const { return origin_; }
  // Frame pixel index of (x, y), or -1 outside the triangulation.
  int index_at(int x, int y) const { return index_map_[static_cast<size_t>(y) * width_ + x]; }

  // Pixels outside the triangulation but next to it, each with the inside
  // pixel it copies, so that a frame image can be sampled bilinearly right up
  // to the edge of the region.
  struct BorderFill {
    int x, y, source_pixel;
  };
  const std::vector<BorderFill>& border_fill() const { return border_fill_; }
  // Each row's span from its first to its last pixel that is the texture's or
  // the border's: what a bilinear read of a frame image can reach, and so
  // all of it that needs filling or colour-mapping. Rows with none are left out.
  const std::vector<RowSpan>& sampled_rows() const { return sampled_rows_; }

  // Frame-sized image (CV_8UC1, 255 inside) of the triangulated region.
  cv::Mat region_mask() const;

 private:
  int width_ = 0, height_ = 0;
  double scale_ = 1;
  Eigen::Vector2d origin_ = Eigen::Vector2d::Zero();
  Shape vertices_;
  std::vector<Triangle> triangles_;
  std::vector<Pixel> pixels_;
  std::vector<int> index_map_;
  std::vector<BorderFill> border_fill_;
  std::vector<RowSpan> sampled_rows_;
};

}  // namespace aam
