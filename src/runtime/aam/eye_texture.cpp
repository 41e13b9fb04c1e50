#include "aam/eye_texture.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "aam/eyelids.h"

namespace aam {

double eye_opening(const EyeTexture& eye, const Shape& shape) {
  if (eye.upper.size() != eye.lower.size()) return 0;
  return lid_gap(shape, eye.upper.data(), eye.lower.data(), eye.upper.size(), eye.corner_a, eye.corner_b);
}

void apply_eye_textures(const EyeTextures& eyes, const Shape& shape, float* texture) {
  for (const EyeTexture& eye : eyes.eyes) {
    const double opening = eye_opening(eye, shape);
    if (!std::isfinite(opening)) continue;
    const float change = static_cast<float>(std::clamp(opening, eye.min_opening, eye.max_opening) - eye.mean_opening);
    for (size_t k = 0; k < eye.pixels.size(); ++k) {
      const float w = eye.weights[static_cast<Eigen::Index>(k)];
      float* px = texture + 3 * static_cast<size_t>(eye.pixels[k]);
      for (int c = 0; c < 3; ++c) {
        const Eigen::Index i = static_cast<Eigen::Index>(3 * k + static_cast<size_t>(c));
        px[c] += w * (eye.at_mean[i] + change * eye.per_opening[i] - px[c]);
      }
    }
  }
}

std::string eye_textures_problem(const EyeTextures& eyes, int points, int pixels) {
  for (const EyeTexture& eye : eyes.eyes) {
    if (eye.upper.empty() || eye.upper.size() != eye.lower.size()) return "an eye without facing lid points";
    const auto out_of_range = [points](int p) { return p < 0 || p >= points; };
    if (std::any_of(eye.upper.begin(), eye.upper.end(), out_of_range) ||
        std::any_of(eye.lower.begin(), eye.lower.end(), out_of_range))
      return "an eye's lid point out of range";
    if (out_of_range(eye.corner_a) || out_of_range(eye.corner_b) || eye.corner_a == eye.corner_b)
      return "an eye's corners out of range";
    const Eigen::Index n = static_cast<Eigen::Index>(eye.pixels.size());
    if (n == 0) return "an eye without texture pixels";
    if (eye.weights.size() != n || eye.at_mean.size() != 3 * n || eye.per_opening.size() != 3 * n)
      return "an eye's texture of the wrong size";
    if (std::any_of(eye.pixels.begin(), eye.pixels.end(), [pixels](int p) { return p < 0 || p >= pixels; }))
      return "an eye's texture pixel out of range";
    if (!eye.weights.allFinite() || eye.weights.minCoeff() < 0 || eye.weights.maxCoeff() > 1)
      return "an eye's blending weights outside 0 to 1";
    if (!eye.at_mean.allFinite() || !eye.per_opening.allFinite()) return "an eye's texture is not finite";
    if (!std::isfinite(eye.mean_opening) || !std::isfinite(eye.min_opening) || !std::isfinite(eye.max_opening) ||
        eye.min_opening > eye.max_opening)
      return "an eye's opening range is not a range";
  }
  return "";
}

}  // namespace aam
