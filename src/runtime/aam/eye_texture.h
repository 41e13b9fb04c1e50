// The target's eyes as open as they are drawn (docs/method.md, "Eyelids"):
// a transferred blink closes the drawn lids, but the texture the transfer
// gives the eye is mostly the target's open eye, which the warp only
// squashes: dlib read the squashed eye of franck-ibug68 at 0.61 of the drawn
// opening, the webcam man's own model's eye at 0.89 (docs/results.md). So
// each eye's texture is the target's own texture at the drawn opening: a
// linear regression of its training textures around the eye on the eye's
// opening, learnt with the model (training/aam/eye_texture_training.h) and
// blended in over a feathered region.
#pragma once

#include <Eigen/Core>
#include <vector>

#include "aam/scheme.h"
#include "aam/shape.h"

namespace aam {

// One eye's texture regression.
struct EyeTexture {
  // The eye's lids: the upper-lid points and, in the same order, the
  // lower-lid points facing them; and the corners whose axis the opening
  // is measured across.
  std::vector<int> upper, lower;
  int corner_a = 0, corner_b = 0;
  // Texture-frame pixels (indices into TextureFrame::pixels()) and the
  // share of the regression's texture each takes (0 to 1).
  std::vector<int> pixels;
  Eigen::VectorXf weights;
  // The texture there (3 values a pixel, the texture's own RGB order) at the
  // training mean opening, and its change per unit of opening.
  Eigen::VectorXf at_mean, per_opening;
  // The training mean opening and the range the drawn opening is held to
  // (the training's 1st and 99th percentile: no extrapolation).
  double mean_opening = 0, min_opening = 0, max_opening = 0;
};

struct EyeTextures {
  std::vector<EyeTexture> eyes;
  bool empty() const { return eyes.empty(); }
};

// The opening of `eye` in `shape`: lid_gap (eyelids.h) of its lid points
// and corners, in the shape's own units (0 for lids of unequal length).
double eye_opening(const EyeTexture& eye, const Shape& shape);

// Replaces, over each eye's region, `texture` (3 values a pixel of the
// model's texture frame) by the eye's regression at the opening of
// `shape` (the synthesised shape, reference frame), blended by the region's
// weights.
void apply_eye_textures(const EyeTextures& eyes, const Shape& shape, float* texture);

// Why `eyes` cannot belong to a model of `points` landmarks and `pixels`
// texture pixels, or "" if they can.
std::string eye_textures_problem(const EyeTextures& eyes, int points, int pixels);

}  // namespace aam
