// The shared data sets as the data tests and benchmarks use them.
#pragma once

#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "aam/fitter_training.h"
#include "aam/model_builder.h"
#include "aam/statistics.h"
#include "aam/tracker.h"

namespace testing_support {

// Annotated images of a folder (annotations beside them or in `annotations`),
// in name order, read in `scheme`'s convention.
std::vector<aam::TrainingImage> load_annotated(const std::string& images, const std::string& annotations,
                                               const aam::LandmarkScheme& scheme);

// Trains a model with fitting data the way `aamtool train` does by default
// (shape modes chosen by validation unless `shape_modes` > 0).
aam::Model train_tracking_model(const aam::LandmarkScheme& scheme, const std::vector<aam::TrainingImage>& images,
                                const aam::FitterTrainingOptions& fitting, int shape_modes = 0,
                                bool mirror = false);

struct SequenceResult {
  std::vector<double> errors;   // per annotated frame with a tracked face
  int frames = 0, lost = 0;     // lost: annotated frames without a tracked face
  std::vector<double> fit_ms, detect_ms, step_ms;  // step: the whole track() call while tracking
};

// Tracks the images in order and compares each with its annotation.
SequenceResult track_sequence(aam::Tracker& tracker, const std::vector<aam::TrainingImage>& frames);

// The stills protocol (HELEN 200-249 in the data tests and benchmarks): each
// image is fitted from the tracker's detector box that holds its annotated
// face (box_of_face, Tracker::fit_box), and the fit's shape is compared with
// the annotation; an image with no such box is a miss.
struct StillsResult {
  std::vector<double> errors;     // of the images with a box, in order
  std::vector<double> per_image;  // every image's error, -1 for a miss
  int misses = 0;
};
StillsResult fit_stills(aam::Tracker& tracker, const std::vector<aam::TrainingImage>& stills);

double mean_of(const std::vector<double>& v);

// Head yaw in degrees of an iBUG 68-point face in an image of `image_size`
// (positive when the nose moves towards the image's left): the pose of a
// generic 3D face (nose tip, chin, outer eye corners, mouth corners) that
// projects onto those six landmarks (cv::solvePnP, focal length = image width).
double head_yaw_degrees(const aam::Shape& ibug68, cv::Size image_size);

}  // namespace testing_support
