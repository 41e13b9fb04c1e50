// The whole training of a tracking model, as `aamtool train` and
// `aamtool enroll` run it: the appearance model (model_builder.h), the number
// of shape modes chosen by fitting validation, and the fitting cascade, the
// quality model and the detector calibrations (fitter_training.h).
#pragma once

#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "aam/eyelid_training.h"
#include "aam/fitter_training.h"
#include "aam/model_builder.h"

namespace aam {

struct ModelTrainingOptions {
  // The appearance model. With choose_shape_modes its shape_modes are ignored.
  TrainingOptions appearance;
  // Learn fitting data (a model that can track); false: the appearance model only.
  bool fitting = true;
  FitterTrainingOptions fitter;
  // Choose the number of shape modes by fitting validation among
  // shape_mode_candidates (those the data has), validating on every
  // validation_every-th image (choose_shape_modes). Needs fitting.
  bool choose_shape_modes = true;
  std::vector<int> shape_mode_candidates = {4, 6, 8, 10, 12, 14, 16, 20, 24};
  int validation_every = 5;
  // Also learn eyelid regressions (eyelid_training.h; schemes with 6-point
  // eyes), with the fitter's mirroring, seed and threads. Needs fitting.
  bool eyelids = true;
  EyelidTrainingOptions eyelid_training;
};

struct TrainedModel {
  Model model;
  FitterTrainingReport fitting_report;  // when fitting was learnt
  ShapeModeChoice shape_mode_choice;    // when the shape modes were chosen by validation
};

// Trains a model from annotated image files. Throws as build_model,
// calibrate_detectors and FittingTrainingSet do (std::runtime_error for
// unreadable images or too few of them, std::invalid_argument for
// inconsistent options, DetectorUnavailable for a detector asked for that
// cannot be made).
TrainedModel train_model(const LandmarkScheme& scheme, const std::vector<TrainingImage>& images,
                         const ModelTrainingOptions& options);

// A picture in memory (BGR) with its landmarks (image coordinates, 0-based).
struct LabelledImage {
  cv::Mat image;
  Shape shape;
};

// The same from pictures in memory. The fitting training reads its images
// from files, so they are written (losslessly, as PNG) into `scratch_dir`,
// which must exist and is left for the caller to remove. Throws
// std::runtime_error naming the folder when it cannot be written.
TrainedModel train_model(const LandmarkScheme& scheme, const std::vector<LabelledImage>& images,
                         const ModelTrainingOptions& options, const std::string& scratch_dir);

}  // namespace aam
