// Learning the fitting cascade through simulation (Saragih & Goecke 2009;
// docs/method.md, section 4, "Fitting"): perturb the ground-truth pose and shape of
// every training image, sample features at the perturbed state, and learn the
// correction by ridge regression; each stage learns from where the stages
// before it left the samples. Also learns the fit-quality model and its
// threshold, and (calibrate_detectors) how each face detector asked for
// frames the faces.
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
  // What every stage's features are (fitting_data.h, FeatureSpec). The
  // fit-quality model always uses grey values.
  FeatureSpec features;
  // Also learn from left-right mirrored copies of the images.
  bool mirror = false;
  // Also learn from the images shrunk by these factors (each < 1), so that a
  // model trained on large faces also fits small, blurrier ones.
  std::vector<double> extra_resolutions;
  // Also learn from copies of the images turned by these angles (degrees,
  // about the face's centre), lit from one side (brightness falling from
  // 1.25 to 0.45 across the face, the side alternating from image to image),
  // and with part of the face covered (a band of noise over a third of it,
  // from below, the left, the right or the top in turn): the heads, light
  // and hands of photos the training faces do not show.
  std::vector<double> extra_rotations;
  bool extra_side_light = false;
  bool extra_occlusion = false;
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

// The fitting settings of generic models (docs/results.md, "Fitting
// features"): gradient-histogram features (3-pixel cells, 8 bins), stages
// widening to 64-pixel feature frames, and the images at half size too;
// everything else as FitterTrainingOptions has it. The shipped generic model
// (models/build-models.sh) adds a seventh stage of 72 pixels; the tests and
// benchmarks that train generic models keep these six.
FitterTrainingOptions generic_model_fitting();

// The named fitting presets (`aamtool train --preset NAME`): "generic",
// generic_model_fitting(). False for any other name, `options` untouched.
bool fitting_preset(const std::string& name, FitterTrainingOptions& options);

struct FitterTrainingReport {
  std::vector<double> stage_errors;  // mean normalised point error of the training samples after each stage
  double start_error = 0;
  double validation_error = -1;      // the same on held-out images (if any), after the last stage
  int bad_samples = 0;               // wrong fits used to learn the quality threshold
  double quality_error_rate = 0;     // share of good/bad fits the threshold misjudges (balanced)
};

// The training images, loaded once: the grey region around every face and
// its landmarks (with the mirrored and shrunk copies the options ask for).
// Shared by trainings with different numbers of shape modes. Throws
// std::runtime_error for fewer than two images or one that cannot be read.
class FittingTrainingSet {
 public:
  FittingTrainingSet(const Model& model, const std::vector<TrainingImage>& images,
                     const FitterTrainingOptions& options);

  int image_count() const { return image_count_; }

  struct Crop {
    cv::Mat grey;
    Shape shape;      // landmarks in crop coordinates
    int image_index = 0;  // training image it comes from (mirrored copies share it)
  };
  const std::vector<Crop>& crops() const { return crops_; }

 private:
  int image_count_ = 0;
  std::vector<Crop> crops_;
};

// How each face detector frames the training faces, one calibration per
// detector in the order asked for: options.calibrations as given, or, when
// there are none, learnt by running each of options.detectors
// (default_training_detectors() when empty) on the images: the medians and
// robust spreads of the truth's pose relative to the detector's boxes (to
// the landmarks' bounding squares for a detector that finds too few faces).
// Throws std::invalid_argument for a detector asked for twice or unknown,
// DetectorUnavailable for one that cannot be made here (before reading any
// image), std::runtime_error for an image that cannot be read.
std::vector<DetectorCalibration> calibrate_detectors(const Model& model, const std::vector<TrainingImage>& images,
                                                     const FitterTrainingOptions& options);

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

// The fit-quality threshold, chosen from the qualities of good fits and of
// wrong ones (docs/method.md, section 4, "Fit quality"). With at least 10 wrong fits:
// among the midpoints between neighbouring qualities, those that misjudge the
// fewest fits, a lost good fit (quality under the threshold) counting
// `miss_weight` times a kept wrong one (at or over it); of the span they
// cover, the point a quarter of the way up from its low end. With fewer wrong
// fits, 0.9 of the good fits' 1st percentile; with no good fit, 0.5. Always
// in [0, 1].
struct QualityThreshold {
  double threshold = 0;
  // Half the chosen threshold's cost (weighted share of good fits lost plus
  // share of wrong fits kept); 0 when there were too few wrong fits to weigh.
  double error_rate = 0;
};
QualityThreshold choose_quality_threshold(std::vector<double> good, std::vector<double> wrong, double miss_weight);

// Learns fitting data for `model` from the images of `set` whose index is in
// `train` (all when empty); measures the error on those in `validation`.
// Starts are drawn like detections of the widest of `calibrations`, which
// the fitting data keeps (calibrate_detectors).
FittingData train_fitting(const Model& model, const FittingTrainingSet& set,
                          const std::vector<DetectorCalibration>& calibrations, const FitterTrainingOptions& options,
                          const std::vector<int>& train = {}, const std::vector<int>& validation = {},
                          FitterTrainingReport* report = nullptr);

// Calibrates the detectors, loads the images and learns from all of them.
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
                                   const std::vector<DetectorCalibration>& calibrations,
                                   const FitterTrainingOptions& options, const std::vector<int>& candidates,
                                   int validation_every = 5);

// The model with only its first `modes` shape modes (for fitting only: the
// texture and combined parts are left out).
Model with_shape_modes(const Model& model, int modes);

// Mean point-to-point error of `shape` against `truth`, divided by the
// truth's normalising distance (the scheme's pair).
double normalised_error(const LandmarkScheme& scheme, const Shape& shape, const Shape& truth);

}  // namespace aam
