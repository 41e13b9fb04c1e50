// Learning a model's eyelid regressions (runtime/aam/eyelids.h) from its
// annotated training images.
#pragma once

#include <functional>
#include <vector>

#include "aam/eyelids.h"
#include "aam/model_builder.h"

namespace aam {

struct EyelidTrainingOptions {
  // Also learn from left-right mirrored copies of the images.
  bool mirror = false;
  // Each stage learns from this many displaced samples of every lid point of
  // every image, displaced across the lid by up to the stage's range (in
  // samples), along it by up to 1.5 samples, the eye's axis turned by up to
  // 0.08 rad and the spacing off by up to 5 %, as a fit's eyes are.
  int samples = 10;
  std::vector<double> stage_ranges = {4, 2, 1};
  // Ridge regularisation, as a fraction of the features' mean square.
  double ridge = 0.1;
  // Eyes whose opening is rare among the images count more: each image's
  // samples are weighted by how much more common the commonest opening is
  // than its own (openings in bins of a tenth of the mean), up to this
  // weight. Faces with their eyes open outnumber blinks in any set of
  // photos, and regressions learnt from them alone push the lower lids off a
  // closed eye (docs/results.md, "Blinks weighted in the eyelid
  // regressions"). 1: every image alike.
  double max_opening_weight = 10;
  unsigned seed = 1;
  int threads = 0;
  // progress(done, total) after each image.
  std::function<void(int, int)> progress;
};

// The regressions for `scheme`'s eyelid points (eyelid_points); an empty
// model for a scheme without 6-point eyes, or with fewer than 200 samples
// of a lid point to learn from (20 eyes at the default). Throws std::runtime_error naming
// an image that cannot be read, std::invalid_argument for options that
// cannot train (no stages, a range or sample count of 0, a weight below 1).
EyelidModel train_eyelids(const LandmarkScheme& scheme, const std::vector<TrainingImage>& images,
                          const EyelidTrainingOptions& options);

// Each image's weight in the regressions (EyelidTrainingOptions::
// max_opening_weight): from 1 for the commonest eye opening among
// `images`' shapes (of the scheme `lids` are of) to `max_weight` for the
// rarest; all 1 for a `max_weight` of 1 or less.
std::vector<double> eye_opening_weights(const std::vector<TrainingImage>& images, const EyelidPoints& lids,
                                        double max_weight);

}  // namespace aam
