#include "aam/enrolment.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "aam/fitter_training.h"
#include "aam/statistics.h"

namespace aam {

Eigen::VectorXd frame_summary(const Model& generic, const TrackResult& r, const FrameSummaryOptions& options) {
  const int ks = static_cast<int>(std::min<Eigen::Index>(r.state.params.size(), generic.shape.variances.size()));
  const int kt = static_cast<int>(std::min<Eigen::Index>(
      {static_cast<Eigen::Index>(options.texture_modes), r.texture_params.size(), generic.texture.variances.size()}));
  Eigen::VectorXd s(ks + kt);
  for (int k = 0; k < ks; ++k) s[k] = r.state.params[k] / std::sqrt(generic.shape.variances[k]);
  for (int k = 0; k < kt; ++k)
    s[ks + k] = options.texture_weight * r.texture_params[k] / std::sqrt(generic.texture.variances[k]);
  return s;
}

EnrolmentLabeller::EnrolmentLabeller(std::shared_ptr<const Model> generic, bool stills,
                                     const FrameSummaryOptions& summary, const TrackerOptions& tracking)
    : tracker_(std::move(generic), tracking), stills_(stills), summary_(summary) {
  // The texture parameters of each fit, for the frame summary.
  tracker_.set_compute_appearance(summary_.texture_modes > 0);
}

bool EnrolmentLabeller::add(const cv::Mat& frame) {
  const int index = frames_++;
  const TrackResult& r =
      stills_ ? tracker_.detect_and_fit(frame, PixelLayout::bgr()) : tracker_.track(frame, PixelLayout::bgr());
  if (!r.tracked) return false;
  ++tracked_;
  if (r.quality < tracker_.threshold() || !r.starts_agree) return false;
  kept_.push_back({index, r.landmarks, r.quality, frame_summary(tracker_.model(), r, summary_)});
  return true;
}

std::vector<int> select_diverse(const std::vector<Eigen::VectorXd>& points, int max_count, double min_separation,
                                double* separation) {
  const int n = static_cast<int>(points.size());
  std::vector<int> chosen;
  if (separation) *separation = 0;
  if (n == 0 || max_count <= 0) return chosen;
  for (const auto& p : points)
    if (p.size() != points[0].size()) throw std::invalid_argument("select_diverse: points of different dimensions");
  Eigen::VectorXd mean = Eigen::VectorXd::Zero(points[0].size());
  for (const auto& p : points) mean += p;
  mean /= n;
  int first = 0;
  double best = std::numeric_limits<double>::infinity();
  for (int i = 0; i < n; ++i) {
    const double d = (points[i] - mean).squaredNorm();
    if (d < best) best = d, first = i;
  }
  // nearest[i]: distance from point i to the nearest chosen point.
  std::vector<double> nearest(n, std::numeric_limits<double>::infinity());
  for (int next = first; next >= 0;) {
    if (separation && !chosen.empty()) *separation = nearest[next];
    chosen.push_back(next);
    if (static_cast<int>(chosen.size()) >= max_count) break;
    int farthest = -1;
    double far = -1;
    for (int i = 0; i < n; ++i) {
      nearest[i] = std::min(nearest[i], (points[i] - points[next]).norm());
      if (nearest[i] > far) far = nearest[i], farthest = i;
    }
    next = far >= min_separation && far > 0 ? farthest : -1;
  }
  return chosen;
}

ModelTrainingOptions person_training_options(const Model& generic) {
  ModelTrainingOptions o;
  o.appearance.reference = generic.reference_frame;
  o.appearance.texture_modes = ModeSelection::count(40);
  o.appearance.combined_modes = ModeSelection::fraction(1.0);
  o.fitting = true;
  o.choose_shape_modes = true;
  o.fitter.outline_margin = 0;
  o.fitter.detectors = default_training_detectors();
  return o;
}

std::vector<bool> held_back(int count, int every) {
  std::vector<bool> out(std::max(count, 0), false);
  if (every < 2 || count < 2 * every) return out;
  for (int i = every - 1; i < count; i += every) out[i] = true;
  return out;
}

ValidationResult validate_model(std::shared_ptr<const Model> model, const std::vector<LabelledImage>& pictures) {
  ValidationResult v;
  v.pictures = static_cast<int>(pictures.size());
  if (pictures.empty()) return v;
  Tracker tracker(model);
  std::vector<double> errors;
  for (const auto& p : pictures) {
    const TrackResult& r = tracker.detect_and_fit(p.image, PixelLayout::bgr());
    if (!r.tracked) continue;
    errors.push_back(normalised_error(*model->scheme, r.landmarks, p.shape));
  }
  v.fitted = static_cast<int>(errors.size());
  if (!errors.empty()) {
    double sum = 0;
    for (double e : errors) sum += e;
    v.mean_error = sum / errors.size();
    v.median_error = percentile(errors, 50);
  }
  return v;
}

}  // namespace aam
