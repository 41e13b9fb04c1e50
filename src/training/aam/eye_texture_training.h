// Learning a model's eye textures (runtime/aam/eye_texture.h) from its
// training shapes and textures, as the model is built.
#pragma once

#include <Eigen/Core>

#include "aam/eye_texture.h"
#include "aam/texture_frame.h"

namespace aam {

// Each eye's region in the texture frame: its contour and, fading out, the
// skin around it out to `outer` of the eye's width (the lid's skin and its
// crease, which a closing lid stretches down over the eye), fully the
// regression's within `inner`.
struct EyeTextureOptions {
  double inner = 0.1, outer = 0.35;
  // Learnt only from this many training shapes or more, whose eyes close
  // to `max_least_opening` of their mean opening or less (the 1st
  // percentile): a target that never closed its eyes in training cannot
  // show how it looks when they close. The webcam man's model (two blinks
  // in his clip: 0.83) teaches none; the regression it learnt from his
  // looking down drew the Talking Face man's blinks onto him less closed
  // than the squashed open eye does (docs/results.md, "Enrolled targets").
  // Franck's 600 frames: 0.34 and 0.39.
  int min_samples = 50;
  double max_least_opening = 0.6;
};

// The eye textures of a model of `scheme` in texture frame `frame`, from its
// training shapes aligned to the reference frame (`aligned_shapes`, one flat
// shape a row) and their textures (`textures`, one a row). Empty for a
// scheme without 6-point eyes (eyelid_points) or training shapes that
// cannot teach them (EyeTextureOptions). Throws std::invalid_argument when
// the rows of shapes and textures differ or do not fit the scheme and frame.
EyeTextures learn_eye_textures(const LandmarkScheme& scheme, const TextureFrame& frame,
                               const Eigen::MatrixXd& aligned_shapes, const Eigen::MatrixXd& textures,
                               const EyeTextureOptions& options = {});

}  // namespace aam
