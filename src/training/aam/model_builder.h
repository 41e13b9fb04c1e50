// Training an appearance model from annotated images (menpofit's "builder").
#pragma once

#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "aam/model.h"
#include "aam/pca.h"

namespace aam {

struct TrainingImage {
  std::string image_path;
  Shape shape;  // landmarks in image coordinates (0-based)
};

// The image in colour (BGR); throws std::runtime_error naming the file if it
// cannot be read. What every training step that reads the images calls.
cv::Mat read_training_image(const TrainingImage& image);

struct TrainingOptions {
  ModeSelection shape_modes = ModeSelection::fraction(0.98);
  ModeSelection texture_modes = ModeSelection::fraction(0.98);
  ModeSelection combined_modes = ModeSelection::fraction(0.99);
  // Width in pixels of the reference shape in the texture frame (new frames).
  double texture_width = 80;
  // Build in this frame instead of a new one (models meant to be used together).
  std::optional<ReferenceFrame> reference;
  // Add left-right mirrored copies of every image.
  bool mirror = false;
  // Add a shape mode for each eyelid whose movement the kept modes do not
  // hold (add_eyelid_modes).
  bool eyelid_modes = false;
  // Learn the eyes' texture at each opening from the training images
  // (learn_eye_textures), so that a drawn blink shows the target's lids.
  bool eye_textures = true;
  // Threads for image loading and sampling (0: one per core).
  int threads = 0;
  // Called as work proceeds: stage name, items done, items in all.
  std::function<void(const std::string&, int, int)> progress;
  std::string command;  // recorded in the model's training info
};

// Generalised Procrustes alignment: the mean of `shapes` after aligning them
// to each other, centred at the origin, scaled to unit RMS radius, and turned
// so that the scheme's normalising points lie on a horizontal line.
Shape procrustes_mean(const std::vector<Shape>& shapes, int normalising_a, int normalising_b, int iterations = 30);

// The shape expressed in the reference frame (similarity removed).
Shape align_to_frame(const ReferenceFrame& reference_frame, const Shape& shape);

// Trains a model. Throws std::runtime_error for unreadable images or too few
// samples, and std::invalid_argument for inconsistent options.
Model build_model(const LandmarkScheme& scheme, const std::vector<TrainingImage>& images,
                  const TrainingOptions& options);

// Eyelid modes: a shape PCA keeps the modes of most variance, and a lid's
// movement, under a pixel to a few, is little of the training shapes'
// variance: the 16 modes validation keeps of the generic model hold 9 % of
// the lids opening (docs/results.md, "Eyelids"), so that the tracked
// shape, and the expression transferred from it, cannot open or close an
// eye. For each eyelid (the upper and the lower of each eye, in a scheme
// with 6-point eyes), its two points moving across the lid together, the
// part of that movement outside the kept modes is added as a mode, with the
// training shapes' variance along it, unless the kept modes hold more than
// nine tenths of it. `aligned_shapes` are the training shapes in the
// reference frame, one per row. Returns the number of modes added.
constexpr double kEyelidModeResidual = 0.3;
int add_eyelid_modes(const LandmarkScheme& scheme, const Eigen::MatrixXd& aligned_shapes, ShapeModel& shape);

// A left-right mirrored copy of `shape` in an image of width `image_width`.
Shape mirror_shape(const LandmarkScheme& scheme, const Shape& shape, int image_width);

}  // namespace aam
