#include "aam/texture_frame.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <map>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

namespace aam {

std::vector<Triangle> delaunay_triangulation(const Shape& shape) {
  const int n = static_cast<int>(shape.rows());
  if (n < 3) throw std::invalid_argument("triangulation needs at least three points");
  const double x0 = shape.col(0).minCoeff(), x1 = shape.col(0).maxCoeff();
  const double y0 = shape.col(1).minCoeff(), y1 = shape.col(1).maxCoeff();
  if (!(x1 > x0) || !(y1 > y0) || !shape.allFinite())
    throw std::invalid_argument("triangulation needs points that span an area");
  const double pad = 0.1 * std::max(x1 - x0, y1 - y0) + 1.0;
  // Subdiv2D works in float; scale the shape to a comfortable size first.
  const double s = 1000.0 / std::max(x1 - x0, y1 - y0);
  cv::Subdiv2D subdiv(cv::Rect(static_cast<int>(std::floor(-pad * s)), static_cast<int>(std::floor(-pad * s)),
                               static_cast<int>(std::ceil((x1 - x0 + 2 * pad) * s)),
                               static_cast<int>(std::ceil((y1 - y0 + 2 * pad) * s))));
  std::map<std::pair<float, float>, int> index_of;
  for (int i = 0; i < n; ++i) {
    const cv::Point2f p(static_cast<float>((shape(i, 0) - x0) * s), static_cast<float>((shape(i, 1) - y0) * s));
    if (!index_of.emplace(std::make_pair(p.x, p.y), i).second)
      throw std::invalid_argument("triangulation: points " + std::to_string(index_of[{p.x, p.y}]) + " and " +
                                  std::to_string(i) + " coincide");
    subdiv.insert(p);
  }
  std::vector<cv::Vec6f> raw;
  subdiv.getTriangleList(raw);
  std::vector<Triangle> tris;
  for (const auto& t : raw) {
    Triangle tri;
    bool ok = true;
    for (int k = 0; k < 3 && ok; ++k) {
      auto it = index_of.find({t[2 * k], t[2 * k + 1]});
      ok = it != index_of.end();
      if (ok) tri[k] = it->second;
    }
    if (!ok) continue;  // a triangle touching Subdiv2D's outer bounding vertices
    const Eigen::Vector2d a = shape.row(tri[0]), b = shape.row(tri[1]), c = shape.row(tri[2]);
    const double cross = (b - a).x() * (c - a).y() - (b - a).y() * (c - a).x();
    if (std::abs(cross) < 1e-12 * (x1 - x0) * (y1 - y0)) continue;
    if (cross < 0) std::swap(tri[1], tri[2]);
    tris.push_back(tri);
  }
  std::sort(tris.begin(), tris.end());
  return tris;
}

TextureFrame::TextureFrame(const Shape& reference, std::vector<Triangle> triangles, double width_px, int margin)
    : triangles_(std::move(triangles)) {
  if (reference.rows() < 3) throw std::invalid_argument("texture frame: reference shape has fewer than 3 points");
  if (!reference.allFinite()) throw std::invalid_argument("texture frame: reference shape holds NaN or infinite values");
  if (!(width_px >= 8 && width_px <= 2048)) throw std::invalid_argument("texture frame: width out of range");
  if (margin < 0 || margin > 64) throw std::invalid_argument("texture frame: margin out of range");
  const double x0 = reference.col(0).minCoeff(), x1 = reference.col(0).maxCoeff();
  const double y0 = reference.col(1).minCoeff(), y1 = reference.col(1).maxCoeff();
  if (!(x1 > x0) || !(y1 > y0)) throw std::invalid_argument("texture frame: reference shape has no extent");
  if (!std::isfinite(x1 - x0) || !std::isfinite(y1 - y0))
    throw std::invalid_argument("texture frame: reference shape is out of range");
  scale_ = width_px / (x1 - x0);
  // Sized in floating point first: a stretched shape would overflow the
  // integer height, and the frame is allocated in full below.
  const double frame_width = std::ceil(width_px) + 2 * margin + 1;
  const double frame_height = std::ceil((y1 - y0) * scale_) + 2 * margin + 1;
  if (!std::isfinite(frame_height) || frame_width * frame_height > kMaxFramePixels)
    throw std::invalid_argument("texture frame: the reference shape is " + std::to_string((y1 - y0) / (x1 - x0)) +
                                " times as tall as wide, its frame would exceed " +
                                std::to_string(static_cast<long>(kMaxFramePixels)) + " pixels");
  origin_ = Eigen::Vector2d(margin - x0 * scale_, margin - y0 * scale_);
  vertices_ = reference * scale_;
  vertices_.rowwise() += origin_.transpose();
  if (!vertices_.allFinite()) throw std::invalid_argument("texture frame: reference shape is out of range");
  width_ = static_cast<int>(frame_width);
  height_ = static_cast<int>(frame_height);

  std::vector<int> tri_map(static_cast<size_t>(width_) * height_, -1);
  std::vector<std::array<float, 3>> bary(tri_map.size());
  for (size_t t = 0; t < triangles_.size(); ++t) {
    for (int k : triangles_[t])
      if (k < 0 || k >= reference.rows()) throw std::invalid_argument("texture frame: triangle index out of range");
    const Eigen::Vector2d a = vertices_.row(triangles_[t][0]), b = vertices_.row(triangles_[t][1]),
                          c = vertices_.row(triangles_[t][2]);
    const double det = (b - a).x() * (c - a).y() - (b - a).y() * (c - a).x();
    if (std::abs(det) < 1e-9) continue;
    const int bx0 = std::max(0, static_cast<int>(std::floor(std::min({a.x(), b.x(), c.x()}))));
    const int bx1 = std::min(width_ - 1, static_cast<int>(std::ceil(std::max({a.x(), b.x(), c.x()}))));
    const int by0 = std::max(0, static_cast<int>(std::floor(std::min({a.y(), b.y(), c.y()}))));
    const int by1 = std::min(height_ - 1, static_cast<int>(std::ceil(std::max({a.y(), b.y(), c.y()}))));
    for (int y = by0; y <= by1; ++y)
      for (int x = bx0; x <= bx1; ++x) {
        const size_t at = static_cast<size_t>(y) * width_ + x;
        if (tri_map[at] >= 0) continue;
        const Eigen::Vector2d p(x, y);
        const double w1 = ((p - a).x() * (c - a).y() - (p - a).y() * (c - a).x()) / det;
        const double w2 = ((b - a).x() * (p - a).y() - (b - a).y() * (p - a).x()) / det;
        const double w0 = 1.0 - w1 - w2;
        const double eps = -1e-9;
        if (w0 >= eps && w1 >= eps && w2 >= eps) {
          tri_map[at] = static_cast<int>(t);
          bary[at] = {static_cast<float>(w0), static_cast<float>(w1), static_cast<float>(w2)};
        }
      }
  }
  index_map_.assign(tri_map.size(), -1);
  for (int y = 0; y < height_; ++y)
    for (int x = 0; x < width_; ++x) {
      const size_t at = static_cast<size_t>(y) * width_ + x;
      if (tri_map[at] < 0) continue;
      index_map_[at] = static_cast<int>(pixels_.size());
      pixels_.push_back({x, y, tri_map[at], bary[at][0], bary[at][1], bary[at][2]});
    }
  if (pixels_.empty()) throw std::invalid_argument("texture frame: triangulation covers no pixel");

  // Two rings of outside pixels, each copying its nearest inside neighbour.
  std::vector<int> source(index_map_);
  for (int ring = 0; ring < 2; ++ring) {
    std::vector<int> next(source);
    for (int y = 0; y < height_; ++y)
      for (int x = 0; x < width_; ++x) {
        const size_t at = static_cast<size_t>(y) * width_ + x;
        if (source[at] >= 0) continue;
        int best = -1;
        for (int dy = -1; dy <= 1 && best < 0; ++dy)
          for (int dx = -1; dx <= 1; ++dx) {
            const int nx = x + dx, ny = y + dy;
            if ((dx == 0 && dy == 0) || nx < 0 || ny < 0 || nx >= width_ || ny >= height_) continue;
            const int s = source[static_cast<size_t>(ny) * width_ + nx];
            if (s >= 0 && (dx == 0 || dy == 0)) { best = s; break; }
            if (s >= 0 && best < 0) best = s;
          }
        if (best >= 0) {
          next[at] = best;
          border_fill_.push_back({x, y, best});
        }
      }
    source.swap(next);
  }
  std::vector<int> row_x0(static_cast<size_t>(height_), INT32_MAX), row_x1(static_cast<size_t>(height_), -1);
  const auto take = [&](int x, int y) {
    row_x0[static_cast<size_t>(y)] = std::min(row_x0[static_cast<size_t>(y)], x);
    row_x1[static_cast<size_t>(y)] = std::max(row_x1[static_cast<size_t>(y)], x);
  };
  for (const auto& p : pixels_) take(p.x, p.y);
  for (const auto& f : border_fill_) take(f.x, f.y);
  for (int y = 0; y < height_; ++y)
    if (row_x1[static_cast<size_t>(y)] >= 0) sampled_rows_.push_back({y, row_x0[static_cast<size_t>(y)], row_x1[static_cast<size_t>(y)]});
}

cv::Mat TextureFrame::region_mask() const {
  cv::Mat mask(height_, width_, CV_8UC1, cv::Scalar(0));
  for (const auto& p : pixels_) mask.at<uint8_t>(p.y, p.x) = 255;
  return mask;
}

}  // namespace aam
