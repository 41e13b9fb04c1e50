// The synthetic world of the tracking tests: an appearance model of
// synthetic faces whose fitting is learnt on frames rendered from it, so
// that test frames rendered from it come from the same world; and a
// detector that "finds" a face wherever a test drew one.
#pragma once

#include <memory>
#include <random>
#include <vector>

#include "aam/detector.h"
#include "aam/fitter_training.h"
#include "aam/model.h"
#include "test_support.h"

namespace synthetic {

using namespace aam;

// Fitting options small enough for tests, with a fixed detector calibration.
FitterTrainingOptions small_fitting_options();

// A frame with the model's face drawn at `state` over a textured background
// (and any number of further faces drawn with draw_face).
cv::Mat render_frame(const Model& m, const FitState& state, cv::Size size, unsigned seed,
                     const Eigen::VectorXd& texture_params = Eigen::VectorXd());
void draw_face(const Model& m, const FitState& state, cv::Mat& frame,
               const Eigen::VectorXd& texture_params = Eigen::VectorXd());

// Model parameters drawn at random: shape and texture within ±1.5 sd, pose
// around the middle of a 240 × 220 frame.
FitState random_state(const Model& m, std::mt19937& gen, Eigen::VectorXd& texture_params);

struct SyntheticWorld {
  testing_support::TempDir dir;
  Model appearance;                   // without fitting data
  std::vector<TrainingImage> rendered;
  std::shared_ptr<const Model> model;  // with fitting data
};
const SyntheticWorld& world();
std::shared_ptr<const Model> synthetic_model();

FitState state_at(const Model& m, double scale, double angle, double x, double y, const Eigen::VectorXd& params);
double error_of(const Model& m, const Shape& a, const Shape& b);

// A box wherever the test drew a face (the box the model's calibration maps
// to that face), or nothing. Boxes are given in the coordinates of a frame
// `full_width` wide (0: whatever the frame is) and scaled to the frame the
// detector is given (a shrunk copy, when a DetectionFeed runs it).
class KnownFaceDetector : public FaceDetector {
 public:
  std::vector<cv::Rect> boxes;
  int full_width = 0;
  int calls = 0;
  std::vector<cv::Rect> detect(const cv::Mat& frame, const PixelLayout&) override;
};

cv::Rect box_for(const Model& m, const FitState& face);

}  // namespace synthetic
