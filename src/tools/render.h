// Pictures of model instances, for `aamtool inspect --render` and figures.
#pragma once

#include <opencv2/core.hpp>

#include "aam/model.h"

namespace aam {

// Draws a texture at a reference-frame shape into a new BGR image, `zoom`
// times the texture frame's size, on a flat background.
cv::Mat render_instance(const Model& model, const Shape& reference_shape, const Eigen::VectorXf& texture,
                        double zoom, const cv::Scalar& background = cv::Scalar(40, 40, 40));

// Puts images side by side (same height; narrower ones are padded).
cv::Mat hconcat_images(const std::vector<cv::Mat>& images, int gap = 4);

// Writes a caption in the top-left corner, legible on any background.
void put_caption(cv::Mat& image, const std::string& text);

}  // namespace aam
