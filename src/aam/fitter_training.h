// Learning the fitting cascade through simulation (Saragih & Goecke 2009):
// perturb the ground-truth pose and shape of every training image, sample
// features at the perturbed state, and learn the correction by ridge
// regression; each stage learns from where the stages before it left the
// samples. Also learns the fit-quality threshold and the calibration of each
// face detector asked for.
#pragma once

#include <functional>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "aam/detector.h"
#include "aam/fitter.h"
#include "aam/model_builder.h"

namespace aam {

struct FitterTrainingOptions {
  // Feature frame width of each stage, coarse to fine.
  std::vector<double> stage_widths = {24, 32, 40, 48, 48, 48};
  int samples_per_image = 20;
  // Also learn from left-right mirrored copies of the images.
  bool mirror = false;
  // Also learn from the images shrunk by these factors (each < 1), so that a
  // model trained on large faces also fits small, blurrier ones.
  std::vector<double> extra_resolutions;
  double working_face_width = 64;
  double outline_margin = 0.2;  // see FittingData::outline_margin
  double ridge = 0.01;         // regularisation, relative to the mean feature variance
  double quality_width = 40;   // frame width of the fit-quality features
  int quality_modes = 20;
  // How much more losing a good fit costs than keeping a wrong one, when the
  // quality threshold is chosen.
  double quality_miss_weight = 3.0;
  // The face detectors to calibrate, by name (make_detector), each run with
  // its default settings; empty: default_training_detectors().
  std::vector<std::string> detectors;
  // Calibrations to use instead of learning them by running detectors on
  // the training images (for faces no detector finds, such as test renderings).
  std::vector<DetectorCalibration> calibrations;
  std::string cascade_dir;     // empty: default_cascade_dir()
  // How far fitted shape parameters may go, in standard deviations. 3 keeps
  // a generic model's shapes plausible; a person-specific model whose minor
  // modes saw little variance in training may need much more (the Talking
  // Face frames reach 20).
  double shape_limit = 3.0;
  unsigned seed = 1;
  int threads = 0;
  // Learn the fit-quality model (not needed when only measuring errors).
  bool learn_quality = true;
  std::function<void(const std::string&, int, int)> progress;
};

struct FitterTrainingReport {
  std::vector<double> stage_errors;  // mean normalised point error of the training samples after each stage
  double start_error = 0;
  double validation_error = -1;      // the same on held-out images (if any), after the last stage
  int bad_samples = 0;               // wrong fits used to learn the quality threshold
  double quality_error_rate = 0;     // share of good/bad fits the threshold misjudges (balanced)
};

// The training images, loaded once: the grey region around every face, its
// landmarks, and what the detector found. Shared by trainings with different
// numbers of shape modes.
class FittingTrainingSet {
 public:
  FittingTrainingSet(const Model& model, const std::vector<TrainingImage>& images,
                     const FitterTrainingOptions& options);

  int image_count() const { return image_count_; }
  // One per detector, in the order asked for.
  const std::vector<DetectorCalibration>& calibrations() const { return calibrations_; }

  struct Crop {
    cv::Mat grey;
    Shape shape;      // landmarks in crop coordinates
    int origin = 0;   // training image it comes from (mirrored copies share it)
  };
  const std::vector<Crop>& crops() const { return crops_; }

 private:
  int image_count_ = 0;
  std::vector<Crop> crops_;
  std::vector<DetectorCalibration> calibrations_;
};

// The detectors a model is calibrated for unless told otherwise: the Haar
// cascade, and the CNN when its network file is found (find_detector_file).
std::vector<std::string> default_training_detectors();

// The widest spread of the truth about the prediction among `calibrations`
// (each of scale, offset and rotation): detection-like training starts are
// drawn with it, so that the fitting copes with whichever detector starts it.
DetectorCalibration widest_spread(const std::vector<DetectorCalibration>& calibrations);

// A start near the truth: like a detection (mean shape, the detector's spread
// of pose) or like the previous frame of a track (small pose and shape error).
FitState perturbed_start(const Model& model, const FitState& truth, const DetectorCalibration& calibration,
                         bool detection_like, std::mt19937& gen);

// Learns fitting data for `model` from the images of `set` whose index is in
// `train` (all when empty); measures the error on those in `validation`.
FittingData train_fitting(const Model& model, const FittingTrainingSet& set, const FitterTrainingOptions& options,
                          const std::vector<int>& train = {}, const std::vector<int>& validation = {},
                          FitterTrainingReport* report = nullptr);

// Loads the images and learns from all of them.
FittingData train_fitting(const Model& model, const std::vector<TrainingImage>& images,
                          const FitterTrainingOptions& options, FitterTrainingReport* report = nullptr);

// Choosing the number of shape modes by validation: for each candidate count,
// the cascade is learnt on most images and its fitting error measured on every
// `validation_every`-th image; the smallest count within 3% of the best error
// wins. `model` must hold at least the largest candidate's modes.
struct ShapeModeChoice {
  int modes = 0;
  std::vector<std::pair<int, double>> errors;  // (modes, validation error)
};
ShapeModeChoice choose_shape_modes(const Model& model, const FittingTrainingSet& set,
                                   const FitterTrainingOptions& options, const std::vector<int>& candidates,
                                   int validation_every = 5);

// The model with only its first `modes` shape modes (for fitting only: the
// texture and combined parts are left out).
Model with_shape_modes(const Model& model, int modes);

// Mean point-to-point error of `shape` against `truth`, divided by the
// truth's normalising distance (the scheme's pair).
double normalised_error(const LandmarkScheme& scheme, const Shape& shape, const Shape& truth);

}  // namespace aam
