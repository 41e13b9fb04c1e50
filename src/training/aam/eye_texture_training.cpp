#include "aam/eye_texture_training.h"

#include <cmath>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

#include "aam/eyelids.h"
#include "aam/statistics.h"

namespace aam {

namespace {

// The region's pixels and weights: 1 within `inner` of the eye's contour
// (inside it included), falling by a half cosine to 0 at `outer`.
void eye_region(const TextureFrame& frame, const std::vector<int>& contour_points, double width,
                const EyeTextureOptions& options, EyeTexture& eye) {
  std::vector<cv::Point2f> contour;
  for (int i : contour_points)
    contour.emplace_back(static_cast<float>(frame.vertices()(i, 0)), static_cast<float>(frame.vertices()(i, 1)));
  const double inner = options.inner * width, outer = options.outer * width;
  std::vector<float> weights;
  for (int k = 0; k < frame.pixel_count(); ++k) {
    const auto& p = frame.pixels()[static_cast<size_t>(k)];
    const double inside = cv::pointPolygonTest(contour, cv::Point2f(static_cast<float>(p.x), static_cast<float>(p.y)), true);
    const double out = std::max(0.0, -inside);
    if (out >= outer) continue;
    const double w = out <= inner ? 1.0 : 0.5 * (1.0 + std::cos(M_PI * (out - inner) / (outer - inner)));
    eye.pixels.push_back(k);
    weights.push_back(static_cast<float>(w));
  }
  eye.weights = Eigen::Map<const Eigen::VectorXf>(weights.data(), static_cast<Eigen::Index>(weights.size()));
}

}  // namespace

EyeTextures learn_eye_textures(const LandmarkScheme& scheme, const TextureFrame& frame,
                               const Eigen::MatrixXd& aligned_shapes, const Eigen::MatrixXd& textures,
                               const EyeTextureOptions& options) {
  if (aligned_shapes.rows() != textures.rows())
    throw std::invalid_argument("eye textures: as many training shapes as textures are needed");
  if (aligned_shapes.cols() != 2 * scheme.point_count || textures.cols() != 3 * frame.pixel_count())
    throw std::invalid_argument("eye textures: shapes or textures do not fit the scheme and texture frame");
  EyeTextures result;
  EyelidPoints lids;
  const Eigen::Index n = aligned_shapes.rows();
  if (!eyelid_points(scheme, lids) || n < options.min_samples) return result;
  for (const char* name : {"right_eye", "left_eye"}) {
    const LandmarkGroup& group = *scheme.group(name);
    const std::vector<int>& p = group.points;
    // Corner, upper lid (two), corner, lower lid (two): p[1] faces p[5], p[2] faces p[4].
    EyeTexture eye;
    eye.upper = {p[1], p[2]};
    eye.lower = {p[5], p[4]};
    eye.corner_a = p[0];
    eye.corner_b = p[3];
    std::vector<double> openings(static_cast<size_t>(n));
    for (Eigen::Index i = 0; i < n; ++i)
      openings[static_cast<size_t>(i)] = eye_opening(eye, shape_from_flat(aligned_shapes.row(i).transpose()));
    double mean = 0;
    for (double o : openings) mean += o;
    mean /= static_cast<double>(n);
    const double least = percentile(openings, 1);
    if (!(mean > 0) || least > options.max_least_opening * mean) return {};
    const double width = (frame.vertices().row(p[3]) - frame.vertices().row(p[0])).norm();
    eye_region(frame, p, width, options, eye);
    if (eye.pixels.empty()) return {};
    // Least squares of each value on the opening, centred on the means.
    const Eigen::Index values = 3 * static_cast<Eigen::Index>(eye.pixels.size());
    Eigen::VectorXd mean_texture = Eigen::VectorXd::Zero(values), covariance = Eigen::VectorXd::Zero(values);
    double variance = 0;
    Eigen::VectorXd region(values);
    for (Eigen::Index i = 0; i < n; ++i) {
      for (size_t k = 0; k < eye.pixels.size(); ++k)
        region.segment<3>(3 * static_cast<Eigen::Index>(k)) = textures.row(i).segment<3>(3 * eye.pixels[k]).transpose();
      const double d = openings[static_cast<size_t>(i)] - mean;
      mean_texture += region;
      covariance += d * region;
      variance += d * d;
    }
    mean_texture /= static_cast<double>(n);
    eye.at_mean = mean_texture.cast<float>();
    eye.per_opening = (covariance / variance).cast<float>();
    eye.mean_opening = mean;
    eye.min_opening = least;
    eye.max_opening = percentile(openings, 99);
    result.eyes.push_back(std::move(eye));
  }
  return result;
}

}  // namespace aam
