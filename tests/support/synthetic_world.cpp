#include "synthetic_world.h"

#include <opencv2/imgcodecs.hpp>

#include "aam/model_builder.h"
#include "aam/warp.h"

namespace synthetic {


FitterTrainingOptions small_fitting_options() {
  FitterTrainingOptions o;
  // A fixed calibration: boxes as wide as the reference shape's scale,
  // centred on the face, with the spread of a typical detector.
  DetectorCalibration c = default_detector_settings(kHaarCascade);
  c.scale_ratio = 0.4;
  c.scale_sd = 0.06;
  c.offset_sd = 0.06;
  c.rotation_sd = 0.08;
  o.calibrations = {c};
  o.stage_widths = {24, 32, 40, 40};
  o.samples_per_image = 16;
  o.quality_width = 32;
  o.shape_limit = 3;
  return o;
}

void draw_face(const Model& m, const FitState& state, cv::Mat& frame, const Eigen::VectorXd& texture_params) {
  const Eigen::VectorXf texture =
      texture_params.size() ? m.texture.instance(texture_params) : Eigen::VectorXf(m.texture.mean);
  render_texture(*m.texture_frame, texture.data(), shape_in_image(m, state), frame, PixelLayout::bgr());
}

cv::Mat render_frame(const Model& m, const FitState& state, cv::Size size, unsigned seed,
                     const Eigen::VectorXd& texture_params) {
  cv::Mat frame = testing_support::synthetic_texture_image(size.width, size.height, seed);
  draw_face(m, state, frame, texture_params);
  return frame;
}

FitState random_state(const Model& m, std::mt19937& gen, Eigen::VectorXd& texture_params) {
  std::normal_distribution<double> z(0, 1);
  FitState s;
  const double angle = 0.1 * z(gen);
  s.pose.scale = 62 * std::exp(0.1 * z(gen));
  s.pose.rotation << std::cos(angle), -std::sin(angle), std::sin(angle), std::cos(angle);
  s.pose.translation << 120 + 6 * z(gen), 110 + 6 * z(gen);
  s.params.resize(m.shape.modes());
  for (int k = 0; k < s.params.size(); ++k)
    s.params[k] = std::clamp(z(gen), -1.5, 1.5) * std::sqrt(m.shape.variances[k]);
  texture_params.resize(m.texture.modes());
  for (int k = 0; k < texture_params.size(); ++k)
    texture_params[k] = std::clamp(z(gen), -1.5, 1.5) * std::sqrt(m.texture.variances[k]);
  return s;
}

const SyntheticWorld& world() {
  static SyntheticWorld instance;  // its folder is removed when the tests end
  static const SyntheticWorld* w = [] {
    SyntheticWorld* world = &instance;
    const auto faces = testing_support::write_synthetic_dataset(world->dir.path() / "faces", 40, 31);
    TrainingOptions o;
    o.texture_width = 60;
    o.shape_modes = ModeSelection::count(6);
    o.texture_modes = ModeSelection::count(8);
    world->appearance = build_model(scheme_by_name("ibug68"), faces, o);
    const Model& m = world->appearance;
    std::mt19937 gen(32);
    std::filesystem::create_directories(world->dir.path() / "rendered");
    for (int i = 0; i < 120; ++i) {
      Eigen::VectorXd texture_params;
      const FitState s = random_state(m, gen, texture_params);
      const std::string path = (world->dir.path() / "rendered" / ("r" + std::to_string(i) + ".png")).string();
      cv::imwrite(path, render_frame(m, s, {240, 220}, 2000 + i, texture_params));
      world->rendered.push_back({path, shape_in_image(m, s)});
    }
    Model with_fitting = m;
    with_fitting.fitting = train_fitting(m, world->rendered, small_fitting_options());
    world->model = std::make_shared<const Model>(std::move(with_fitting));
    return world;
  }();
  return *w;
}

std::shared_ptr<const Model> synthetic_model() { return world().model; }

FitState state_at(const Model& m, double scale, double angle, double x, double y, const Eigen::VectorXd& params) {
  FitState s;
  s.pose.scale = scale;
  s.pose.rotation << std::cos(angle), -std::sin(angle), std::sin(angle), std::cos(angle);
  s.pose.translation << x, y;
  s.params = params.size() ? params : Eigen::VectorXd::Zero(m.shape.modes());
  return s;
}

double error_of(const Model& m, const Shape& a, const Shape& b) { return normalised_error(*m.scheme, a, b); }

std::vector<cv::Rect> KnownFaceDetector::detect(const cv::Mat& frame, const PixelLayout&) {
  ++calls;
  if (full_width <= 0 || frame.cols == full_width) return boxes;
  const double s = static_cast<double>(frame.cols) / full_width;
  std::vector<cv::Rect> scaled;
  for (const cv::Rect& b : boxes)
    scaled.emplace_back(static_cast<int>(std::lround(b.x * s)), static_cast<int>(std::lround(b.y * s)),
                        static_cast<int>(std::lround(b.width * s)), static_cast<int>(std::lround(b.height * s)));
  return scaled;
}

cv::Rect box_for(const Model& m, const FitState& face) {
  const DetectorCalibration& c = m.fitting->calibrations.front();
  const double w = face.pose.scale / c.scale_ratio;
  const double cx = face.pose.translation.x() - w * c.offset_x, cy = face.pose.translation.y() - w * c.offset_y;
  return {static_cast<int>(std::lround(cx - 0.5 * w)), static_cast<int>(std::lround(cy - 0.5 * w)),
          static_cast<int>(std::lround(w)), static_cast<int>(std::lround(w))};
}


}  // namespace synthetic
