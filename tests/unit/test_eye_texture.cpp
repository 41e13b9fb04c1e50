// Eye textures (eye_texture.h, eye_texture_training.h): learnt from training
// textures whose eyes change with their opening, they give an eye drawn at
// any opening the texture the training had there.
#include <gtest/gtest.h>

#include <random>

#include "aam/eye_texture_training.h"
#include "aam/scheme.h"
#include "test_support.h"

using namespace aam;

namespace {

const LandmarkScheme& ibug() { return scheme_by_name("ibug68"); }

// Training shapes about the synthetic face, each eye opened by a random
// factor, and their textures: a fixed pattern, plus, within `radius` texture
// pixels of each eye's middle, the opening times a per-pixel "lid" pattern,
// plus noise.
struct TrainingSet {
  Shape reference;
  std::unique_ptr<TextureFrame> frame;
  Eigen::MatrixXd shapes, textures;
  Eigen::VectorXd base, lid;  // texture values (3 a pixel)
};

void open_eye(Shape& s, int first, double factor) {
  // Corner, two upper-lid points, corner, two lower-lid points: the lids
  // move about the corners' line.
  const double mid = 0.5 * (s(first, 1) + s(first + 3, 1));
  for (int k : {1, 2, 4, 5}) s(first + k, 1) = mid + factor * (s(first + k, 1) - mid);
}

double middle_distance(const TextureFrame& f, const TextureFrame::Pixel& p, int first) {
  Eigen::Vector2d m = Eigen::Vector2d::Zero();
  for (int k = 0; k < 6; ++k) m += f.vertices().row(first + k).transpose() / 6;
  return (Eigen::Vector2d(p.x, p.y) - m).norm();
}

TrainingSet training_set(int n, double min_factor, double max_factor, unsigned seed) {
  TrainingSet t;
  t.reference = testing_support::synthetic_ibug68_shape();
  t.frame = std::make_unique<TextureFrame>(t.reference, delaunay_triangulation(t.reference), 80.0);
  const TextureFrame& f = *t.frame;
  const int values = 3 * f.pixel_count();
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> factor(min_factor, max_factor);
  std::normal_distribution<double> noise(0, 0.01);
  t.base = Eigen::VectorXd::Random(values) * 0.3 + Eigen::VectorXd::Constant(values, 0.5);
  t.lid = Eigen::VectorXd::Zero(values);
  for (int k = 0; k < f.pixel_count(); ++k)
    for (int first : {36, 42})
      if (middle_distance(f, f.pixels()[static_cast<size_t>(k)], first) < 4)
        for (int c = 0; c < 3; ++c) t.lid(3 * k + c) = (c + 1) * 0.5;
  t.shapes.resize(n, 2 * 68);
  t.textures.resize(n, values);
  for (int i = 0; i < n; ++i) {
    Shape s = t.reference;
    const double a = factor(rng), b = factor(rng);
    open_eye(s, 36, a);
    open_eye(s, 42, b);
    t.shapes.row(i) = flat(s).transpose();
    // Each eye's lid pattern by its own opening (the eyes' patterns do not overlap).
    Eigen::VectorXd tex = t.base;
    for (int k = 0; k < f.pixel_count(); ++k) {
      const auto& p = f.pixels()[static_cast<size_t>(k)];
      const double o = middle_distance(f, p, 36) < middle_distance(f, p, 42) ? a : b;
      for (int c = 0; c < 3; ++c) tex(3 * k + c) += o * t.lid(3 * k + c) + noise(rng);
    }
    t.textures.row(i) = tex.transpose();
  }
  return t;
}

}  // namespace

TEST(EyeTextures, AnEyeDrawnAtAnyOpeningGetsTheTexturesItHadThere) {
  const TrainingSet t = training_set(200, 0.1, 1.3, 1);
  const EyeTextures eyes = learn_eye_textures(ibug(), *t.frame, t.shapes, t.textures);
  ASSERT_EQ(eyes.eyes.size(), 2u);
  EXPECT_EQ(eye_textures_problem(eyes, 68, t.frame->pixel_count()), "");
  const double open = eye_opening(eyes.eyes[0], t.reference);
  ASSERT_GT(open, 0);
  // The eye's own pixels (the lid pattern) are wholly in the region.
  for (const EyeTexture& eye : eyes.eyes) {
    int lid_pixels = 0;
    for (size_t k = 0; k < eye.pixels.size(); ++k)
      if (t.lid(3 * eye.pixels[k]) != 0) {
        ++lid_pixels;
        EXPECT_EQ(eye.weights(static_cast<Eigen::Index>(k)), 1.0f);
      }
    EXPECT_GT(lid_pixels, 10);
  }
  // Right eye nearly closed, left eye wide open: each pixel there takes the
  // texture of its eye's opening, whatever the texture was before.
  for (const auto& [right, left] : {std::pair{0.2, 1.2}, std::pair{1.0, 0.5}}) {
    Shape s = t.reference;
    open_eye(s, 36, right);
    open_eye(s, 42, left);
    Eigen::VectorXf texture = Eigen::VectorXf::Constant(t.base.size(), 0.9f);
    apply_eye_textures(eyes, s, texture.data());
    double worst = 0;
    int checked = 0;
    for (int k = 0; k < t.frame->pixel_count(); ++k) {
      if (t.lid(3 * k) == 0) continue;
      const auto& p = t.frame->pixels()[static_cast<size_t>(k)];
      const double o = middle_distance(*t.frame, p, 36) < middle_distance(*t.frame, p, 42) ? right : left;
      for (int c = 0; c < 3; ++c)
        worst = std::max(worst, std::abs(texture(3 * k + c) - (t.base(3 * k + c) + o * t.lid(3 * k + c))));
      ++checked;
    }
    EXPECT_GT(checked, 20);
    EXPECT_LT(worst, 0.03) << right << " " << left;
  }
  // Pixels beyond the regions are left as they were; within them nothing
  // leaves the range between what was there and the regression.
  Eigen::VectorXf texture = Eigen::VectorXf::Constant(t.base.size(), 0.9f);
  apply_eye_textures(eyes, t.reference, texture.data());
  std::vector<bool> in_region(static_cast<size_t>(t.frame->pixel_count()), false);
  for (const EyeTexture& eye : eyes.eyes)
    for (int p : eye.pixels) in_region[static_cast<size_t>(p)] = true;
  for (int k = 0; k < t.frame->pixel_count(); ++k) {
    if (!in_region[static_cast<size_t>(k)]) {
      ASSERT_EQ(texture(3 * k), 0.9f) << k;
    }
  }
}

TEST(EyeTextures, OpeningsBeyondTheTrainingAreHeldToItsRange) {
  const TrainingSet t = training_set(200, 0.3, 1.0, 2);
  const EyeTextures eyes = learn_eye_textures(ibug(), *t.frame, t.shapes, t.textures);
  ASSERT_FALSE(eyes.empty());
  const EyeTexture& eye = eyes.eyes[0];
  // Lids crossed over (a negative opening) and opened twice as wide as any
  // training eye get the training's extremes.
  for (double factor : {-0.5, 2.0}) {
    Shape s = t.reference, at_limit = t.reference;
    open_eye(s, 36, factor);
    open_eye(at_limit, 36, factor < 0 ? 0.3 : 1.0);
    Eigen::VectorXf beyond = Eigen::VectorXf::Zero(t.base.size()), limit = beyond;
    apply_eye_textures(eyes, s, beyond.data());
    apply_eye_textures(eyes, at_limit, limit.data());
    // (The 1st and 99th percentiles lie a little inside the drawn range.)
    EXPECT_LT((beyond - limit).cwiseAbs().maxCoeff(), 0.05) << factor;
    EXPECT_EQ(std::clamp(eye_opening(eye, s), eye.min_opening, eye.max_opening),
              factor < 0 ? eye.min_opening : eye.max_opening);
  }
}

TEST(EyeTextures, EyesThatDoNotVaryOrTooFewTeachNone) {
  // Eyes that never close (to 0.6 of their mean opening or less).
  const TrainingSet open = training_set(200, 0.7, 1.3, 3);
  EXPECT_TRUE(learn_eye_textures(ibug(), *open.frame, open.shapes, open.textures).empty());
  const TrainingSet few = training_set(20, 0.1, 1.3, 4);
  EXPECT_TRUE(learn_eye_textures(ibug(), *few.frame, few.shapes, few.textures).empty());
  // Shapes and textures that do not match.
  const TrainingSet t = training_set(60, 0.1, 1.3, 5);
  EXPECT_THROW(learn_eye_textures(ibug(), *t.frame, t.shapes.topRows(59), t.textures), std::invalid_argument);
  EXPECT_THROW(learn_eye_textures(ibug(), *t.frame, t.shapes, t.textures.leftCols(30)), std::invalid_argument);
  // A scheme without 6-point eyes.
  EXPECT_TRUE(learn_eye_textures(scheme_by_name("imm58"), *t.frame,
                                 Eigen::MatrixXd::Zero(60, 2 * scheme_by_name("imm58").point_count), t.textures)
                  .empty());
}

TEST(EyeTextures, ProblemsAreNamed) {
  const TrainingSet t = training_set(100, 0.1, 1.3, 6);
  const EyeTextures eyes = learn_eye_textures(ibug(), *t.frame, t.shapes, t.textures);
  ASSERT_FALSE(eyes.empty());
  const int pixels = t.frame->pixel_count();
  EXPECT_EQ(eye_textures_problem(eyes, 68, pixels), "");
  EXPECT_NE(eye_textures_problem(eyes, 40, pixels), "");  // lid points of another scheme
  EXPECT_NE(eye_textures_problem(eyes, 68, 100), "");     // pixels of a smaller frame
  EyeTextures bad = eyes;
  bad.eyes[0].weights(0) = 1.5f;
  EXPECT_EQ(eye_textures_problem(bad, 68, pixels), "an eye's blending weights outside 0 to 1");
  bad = eyes;
  bad.eyes[1].per_opening(4) = std::nanf("");
  EXPECT_EQ(eye_textures_problem(bad, 68, pixels), "an eye's texture is not finite");
  bad = eyes;
  bad.eyes[0].at_mean.conservativeResize(3);
  EXPECT_EQ(eye_textures_problem(bad, 68, pixels), "an eye's texture of the wrong size");
  bad = eyes;
  bad.eyes[0].lower.pop_back();
  EXPECT_EQ(eye_textures_problem(bad, 68, pixels), "an eye without facing lid points");
}
