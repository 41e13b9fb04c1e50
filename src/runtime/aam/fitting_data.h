// Learnt fitting and detection data stored in a model (section FITD):
// a cascade of linear regressors learnt through simulation (Saragih & Goecke
// 2009), a fit-quality model with its learnt threshold, and the calibrations
// that turn face detectors' boxes into a starting pose.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "aam/eyelids.h"

namespace aam {

// What a stage's features are made of (docs/method.md, "Fitting features").
// Every kind starts from the grey values sampled in the stage's feature frame
// (fitter.h, make_feature_frame) at the current shape.
enum class FeatureKind : uint32_t {
  // The grey values themselves, normalised to zero mean and unit variance
  // (the only kind of format version 2 and earlier).
  Grey = 0,
  // Orientation histograms of the grey gradient: the frame is cut into square
  // cells `cell` pixels wide; each pixel's gradient adds its magnitude to
  // `bins` orientation bins over the full turn (signed: dark-to-light differs
  // from light-to-dark) of the four cells nearest it, both split linearly
  // (as SIFT and HOG do). The histograms of the cells the face covers at
  // least half, normalised to zero mean and unit variance.
  Gradient = 1,
  // Both, the grey values first, each part normalised on its own.
  GreyGradient = 2,
};

// The cell sizes and bin counts gradient features may have (and a model file
// may hold).
constexpr int kMinFeatureCell = 1, kMaxFeatureCell = 16;
constexpr int kMinFeatureBins = 2, kMaxFeatureBins = 36;

struct FeatureSpec {
  FeatureKind kind = FeatureKind::Grey;
  int cell = 3;  // frame pixels (gradient kinds)
  int bins = 8;  // orientation bins over 360° (gradient kinds)

  bool has_gradient() const { return kind != FeatureKind::Grey; }
  bool operator==(const FeatureSpec& o) const {
    return kind == o.kind && (!has_gradient() || (cell == o.cell && bins == o.bins));
  }
  bool operator!=(const FeatureSpec& o) const { return !(*this == o); }
};

// "grey", "gradient", "grey+gradient"; parse_feature_kind reads them back
// (false for any other name).
std::string feature_kind_name(FeatureKind kind);
bool parse_feature_kind(const std::string& name, FeatureKind& kind);
// For people: "grey values", "gradient histograms (3 px cells, 8 bins)", ...
std::string feature_spec_text(const FeatureSpec& spec);

// One stage of the cascade: features (FeatureSpec) of a feature frame
// `feature_width` pixels wide at the current shape; the update is
// Δ = W [f; 1], with Δ = [a, b, tx, ty, δp]: a similarity (linear parameters,
// reference-frame units) composed onto the current pose, and a shape-parameter
// step.
struct RegressionStage {
  double feature_width = 0;
  FeatureSpec features;
  Eigen::MatrixXf weights;  // (4 + k_s) × (features + 1); the last column is the bias
};

// Fit quality: how well the PCA of correctly fitted features reconstructs the
// features at a fit, 1 − ‖residual‖² / ‖f‖², in [0, 1]. A fit is trusted when
// its quality is at least `threshold`, learnt from good and bad fits.
struct QualityModel {
  double feature_width = 0;
  Eigen::VectorXf mean;
  Eigen::MatrixXf basis;  // orthonormal
  double threshold = 0;
  double good_median = 0;  // median quality of correct fits at training
  double bad_median = 0;   // median quality of wrong fits at training
};

// A face detector, how it runs, and how its box relates to the model's pose,
// learnt by running the same detector on the training images: pose scale =
// box width × scale_ratio, pose centre = box centre + box width × (offset_x,
// offset_y). A model holds one for each detector it was trained with.
struct DetectorCalibration {
  std::string detector;  // detector name, as make_detector() takes it
  // How the detector runs (set before training; not learnt). Each detector
  // reads only the settings that concern it.
  double detection_width = 200;     // cascades, dlib-hog: frames are shrunk by a whole factor to at most this width
  double scale_factor = 1.2;        // cascades
  int min_neighbours = 3;           // cascades
  double min_face_fraction = 0.08;  // cascades: smallest face, as a fraction of the shrunk width
  double score_threshold = 0.65;    // fr_detect.onnx: face probability; dlib-hog: SVM score
  double overlap_threshold = 0.4;   // fr_detect.onnx: boxes overlapping more (IoU) are one face
  int tiles = 1;                    // fr_detect.onnx: n > 1 also searches n × n overlapping tiles (small faces)
  // Learnt.
  double scale_ratio = 0;
  double offset_x = 0, offset_y = 0;
  double scale_sd = 0, offset_sd = 0, rotation_sd = 0;  // spread of the truth about the prediction
  int calibration_images = 0;  // images whose face the detector found at training
  int training_images = 0;
};

struct FittingData {
  // The face is shrunk by a whole factor so that it is this wide (pixels) or
  // up to twice as wide in the working image all stages sample.
  double working_face_width = 80;
  // Features also cover a ring outside the face outline, this far out (a
  // fraction of each outline point's distance from the shape's centre).
  double outline_margin = 0.2;
  // Each stage's frame width picks the pyramid level of the working image
  // where the face is closest to it.
  std::vector<RegressionStage> stages;
  QualityModel quality;
  // One calibration per detector the model was trained with (at least one);
  // the tracker picks among them (detector.h, make_detector_for).
  std::vector<DetectorCalibration> calibrations;
  // How far (in shape standard deviations) fitted shape parameters may go.
  double shape_limit = 3.0;
  // The eyelid regressions run after the cascade (eyelids.h); empty in
  // models without them (section "lids" of the file, optional).
  EyelidModel eyelids;
  // Training facts, for `aamtool inspect`.
  int samples_per_image = 0;
  double training_seconds = 0;
  double validation_error = 0;  // mean normalised point error on held-out starts

  // The calibration of the detector of this name, or null.
  const DetectorCalibration* calibration_for(const std::string& detector) const {
    for (const auto& c : calibrations)
      if (c.detector == detector) return &c;
    return nullptr;
  }
};

}  // namespace aam
