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
  // Learnt only from this many training shapes or more, whose eye openings
  // span (5th to 95th percentile) at least `min_spread` of their mean: a
  // person photographed once, or a set whose eyes are all alike, teaches no
  // texture of an eye's opening.
  int min_samples = 50;
  double min_spread = 0.2;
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
