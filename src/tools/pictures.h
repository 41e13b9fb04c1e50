// Pictures of models and grids of pictures, shared by aamtool inspect,
// montage and enroll.
#pragma once

#include <functional>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "aam/model.h"

namespace aamtool {

// A picture of one mode: the instance at −2.5 σ, the mean, and +2.5 σ, with
// `label` above. `at(v)` gives the shape and texture at value v of the mode.
cv::Mat mode_strip(const aam::Model& m, const std::function<std::pair<aam::Shape, Eigen::VectorXf>(double)>& at,
                   double sd, double zoom, const std::string& label);
// The same for appearance mode k (0-based).
cv::Mat appearance_mode_strip(const aam::Model& m, int k, double zoom);

// Cells in rows of `columns` (each row as tall as its tallest cell), on
// white, with an optional title line above.
cv::Mat montage_grid(const std::vector<cv::Mat>& cells, int columns, const std::string& title = "");

// The model at a glance: its first `modes` appearance modes, one strip each
// (the mean in the middle of every strip), in a grid with a title.
cv::Mat model_overview(const aam::Model& m, int modes, const std::string& title, double zoom = 2);

}  // namespace aamtool
