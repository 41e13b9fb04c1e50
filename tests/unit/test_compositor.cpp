// Placement weights, the feathered mask, colour matching and compositing.
#include <cstring>
#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>

#include <Eigen/Geometry>

#include "aam/compositor.h"
#include "aam/model_builder.h"
#include "aam/warp.h"
#include "test_support.h"

using namespace aam;
using testing_support::TempDir;

namespace {

std::shared_ptr<const Model> target_model() {
  static const auto model = [] {
    TempDir dir;
    TrainingOptions o;
    o.texture_width = 60;
    return std::make_shared<const Model>(
        build_model(scheme_by_name("ibug68"), testing_support::write_synthetic_dataset(dir.path(), 16, 9), o));
  }();
  return model;
}

using testing_support::similarity;

const Eigen::VectorXd& default_weights() {
  static const Eigen::VectorXd w = checked_weights(scheme_by_name("ibug68"), scheme_by_name("ibug68").default_weights);
  return w;
}

}  // namespace

TEST(Weights, AreCheckedAndNormalised) {
  const LandmarkScheme& s = scheme_by_name("ibug68");
  const Eigen::VectorXd w = checked_weights(s, s.default_weights);
  EXPECT_NEAR(w.sum(), 1.0, 1e-12);
  auto refused = [&](std::vector<double> v, const std::string& words) {
    try {
      checked_weights(s, v);
      ADD_FAILURE() << "accepted: " << words;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(words), std::string::npos) << e.what();
    }
  };
  refused(std::vector<double>(67, 1.0), "67 values given, scheme ibug68 has 68");
  std::vector<double> negative(68, 1.0);
  negative[36] = -1;
  refused(negative, "value 36 (right_eye.outer_corner) is negative");
  refused(std::vector<double>(68, 0.0), "all are zero");
  std::vector<double> single(68, 0.0);
  single[30] = 1;
  refused(single, "at least two landmarks");
  std::vector<double> nan(68, 1.0);
  nan[2] = std::nan("");
  refused(nan, "not a number");
}

// Weights up to the largest double are allowed; their sum overflowed once
// and every weight became 0 (docs/reliability.md).
TEST(Weights, HugeWeightsNormaliseWithoutOverflow) {
  const LandmarkScheme& s = scheme_by_name("ibug68");
  const Eigen::VectorXd ones = checked_weights(s, std::vector<double>(68, 1.0));
  const Eigen::VectorXd huge = checked_weights(s, std::vector<double>(68, 1e308));
  const Eigen::VectorXd largest = checked_weights(s, std::vector<double>(68, std::numeric_limits<double>::max()));
  EXPECT_TRUE(huge.allFinite());
  EXPECT_NEAR(huge.sum(), 1.0, 1e-12);
  EXPECT_LT((huge - ones).cwiseAbs().maxCoeff(), 1e-15);
  EXPECT_LT((largest - ones).cwiseAbs().maxCoeff(), 1e-15);
  // The same placement as weights of 1.
  const Model& m = *target_model();
  const Shape face = shape_from_flat(m.shape.mean);
  Shape head = similarity(80, 0.2, 200, 150).apply(face);
  for (int i = 48; i < 68; ++i) head(i, 1) += 9;  // so that the weights matter
  const Similarity2 a = place_face(face, head, ones), b = place_face(face, head, huge);
  EXPECT_NEAR(a.scale, b.scale, 1e-9);
  EXPECT_LT((a.rotation - b.rotation).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LT((a.translation - b.translation).norm(), 1e-9);
  // Mixed magnitudes keep their ratios.
  std::vector<double> mixed(68, 1e300);
  mixed[0] = 1e308;
  const Eigen::VectorXd w = checked_weights(s, mixed);
  EXPECT_NEAR(w[0] / w[1], 1e8, 1e-4);
  // A weight so small beside the largest that it vanishes does not count.
  std::vector<double> vanishing(68, 0.0);
  vanishing[0] = 1e308;
  vanishing[1] = 1e-300;
  EXPECT_THROW(checked_weights(s, vanishing), std::invalid_argument);
}

TEST(Placement, PutsTheFaceWhereTheHeadIsFromItsRigidPoints) {
  const Model& m = *target_model();
  const Shape face = shape_from_flat(m.shape.mean);
  const Similarity2 truth = similarity(80, 0.2, 200, 150);
  Shape head = truth.apply(face);
  // An open mouth and a dropped jaw on the head must not move the placement:
  // lips and jaw carry no weight by default.
  for (int i = 5; i <= 11; ++i) head(i, 1) += 12;
  for (int i = 55; i <= 59; ++i) head(i, 1) += 15;
  const Similarity2 placed = place_face(face, head, default_weights());
  EXPECT_NEAR(placed.scale, 80, 1e-6);
  EXPECT_LT((placed.translation - truth.translation).norm(), 1e-6);
  // With uniform weights the same mouth does move it.
  const Similarity2 uniform = place_face(face, head, Eigen::VectorXd::Constant(68, 1.0 / 68));
  EXPECT_GT((uniform.translation - truth.translation).norm(), 1.0);
}

TEST(FeatheredMask, FallsToZeroAtTheOutlineAndScalesWithTheFeather) {
  const Model& m = *target_model();
  const TextureFrame& tf = *m.texture_frame;
  const cv::Mat sharp = feathered_mask(tf, *m.scheme, 0.0), soft = feathered_mask(tf, *m.scheme, 0.05),
                softer = feathered_mask(tf, *m.scheme, 0.1);
  // The middle of the face (the nose tip) is opaque.
  const int cx = static_cast<int>(std::lround(tf.vertices()(30, 0))), cy = static_cast<int>(std::lround(tf.vertices()(30, 1)));
  EXPECT_NEAR(soft.at<float>(cy, cx), 1.0f, 1e-2f);
  EXPECT_NEAR(sharp.at<float>(cy, cx), 1.0f, 1e-3f);
  // At the chin (an outline point) the feathered masks are nearly transparent.
  const int jx = static_cast<int>(std::lround(tf.vertices()(8, 0))), jy = static_cast<int>(std::lround(tf.vertices()(8, 1)));
  EXPECT_LT(soft.at<float>(jy, jx), 0.1f);
  // More feather, less total opacity; nothing outside the triangulation.
  EXPECT_GT(cv::sum(sharp)[0], cv::sum(soft)[0]);
  EXPECT_GT(cv::sum(soft)[0], cv::sum(softer)[0]);
  const cv::Mat outside = tf.region_mask() == 0;
  double max_outside;
  cv::minMaxLoc(soft, nullptr, &max_outside, nullptr, nullptr, outside);
  EXPECT_EQ(max_outside, 0.0);
  double lo, hi;
  cv::minMaxLoc(soft, &lo, &hi);
  EXPECT_GE(lo, 0.0);
  EXPECT_LE(hi, 1.0 + 1e-6);
}

TEST(Compositor, TouchesOnlyTheFaceAndNeverTheAlphaBytes) {
  const auto model = target_model();
  const Model& m = *model;
  Compositor compositor(model);
  const Shape face = shape_from_flat(m.shape.mean);
  const Shape head = similarity(70, -0.1, 160, 130).apply(face);
  cv::Mat bgr = testing_support::synthetic_texture_image(320, 260, 4), frame;
  cv::cvtColor(bgr, frame, cv::COLOR_BGR2BGRA);
  for (int y = 0; y < frame.rows; ++y)
    for (int x = 0; x < frame.cols; ++x) frame.at<cv::Vec4b>(y, x)[3] = static_cast<uint8_t>((x * 7 + y) % 256);
  const cv::Mat before = frame.clone();
  const PixelLayout bgra{4, 2, 1, 0};
  const cv::Rect touched = compositor.draw(face, m.texture.mean, head, default_weights(), frame, bgra);
  ASSERT_GT(touched.area(), 0);
  const cv::Rect head_box = cv::boundingRect(std::vector<cv::Point2f>{
      cv::Point2f(head.col(0).minCoeff(), head.col(1).minCoeff()), cv::Point2f(head.col(0).maxCoeff(), head.col(1).maxCoeff())});
  int changed = 0;
  for (int y = 0; y < frame.rows; ++y)
    for (int x = 0; x < frame.cols; ++x) {
      const cv::Vec4b a = frame.at<cv::Vec4b>(y, x), b = before.at<cv::Vec4b>(y, x);
      ASSERT_EQ(a[3], b[3]) << "alpha changed at " << x << "," << y;
      if (a == b) continue;
      ++changed;
      ASSERT_TRUE(touched.contains({x, y}));
      ASSERT_TRUE((head_box + cv::Size(2, 2) - cv::Point(1, 1)).contains({x, y})) << "outside the face at " << x << "," << y;
    }
  EXPECT_GT(changed, 1000);
}

TEST(Compositor, ColourMatchingRecoversAColourShiftOfTheSkinUnderneath) {
  const auto model = target_model();
  const Model& m = *model;
  const Shape face = shape_from_flat(m.shape.mean);
  const Shape head = similarity(70, 0.0, 160, 130).apply(face);
  // Underneath: the same face, darker and bluer.
  Eigen::VectorXf under = m.texture.mean;
  for (Eigen::Index k = 0; k < under.size(); k += 3) {
    under[k] = 0.7f * under[k];
    under[k + 1] = 0.7f * under[k + 1];
    under[k + 2] = 0.7f * under[k + 2] + 0.15f;
  }
  cv::Mat frame(260, 320, CV_8UC3, cv::Scalar(128, 128, 128));
  render_texture(*m.texture_frame, under.data(), head, frame, PixelLayout::rgb());
  CompositorOptions o;
  o.colour_smoothing = 0;
  Compositor compositor(model, o);
  compositor.draw(face, m.texture.mean, head, default_weights(), frame, PixelLayout::rgb());
  const Eigen::Vector3d probe(0.6, 0.5, 0.4);
  const Eigen::Vector3d mapped = compositor.colour().apply(probe);
  EXPECT_NEAR(mapped[0], 0.7 * 0.6, 0.05);
  EXPECT_NEAR(mapped[2], 0.7 * 0.4 + 0.15, 0.05);
  // Without colour matching, the pasted face keeps its own colours.
  o.colour_transfer = false;
  Compositor plain(model, o);
  cv::Mat frame2(260, 320, CV_8UC3, cv::Scalar(128, 128, 128));
  plain.draw(face, m.texture.mean, head, default_weights(), frame2, PixelLayout::rgb());
  const cv::Point nose(static_cast<int>(head(28, 0)), static_cast<int>(head(28, 1)));
  const cv::Vec3b px = frame2.at<cv::Vec3b>(nose);
  const TextureFrame& tf = *m.texture_frame;
  // The nose-bridge pixel of the mean texture.
  const Eigen::Vector2d uv = tf.vertices().row(28);
  const int k = tf.index_at(static_cast<int>(std::lround(uv.x())), static_cast<int>(std::lround(uv.y())));
  ASSERT_GE(k, 0);
  EXPECT_NEAR(px[0], 255 * m.texture.mean[3 * k], 12);
}

TEST(Compositor, ImpossiblePlacementLeavesTheFrameAlone) {
  const auto model = target_model();
  const Model& m = *model;
  Compositor compositor(model);
  const Shape face = shape_from_flat(m.shape.mean);
  Shape head = Shape::Zero(68, 2);  // every point at one place
  cv::Mat frame = testing_support::synthetic_texture_image(100, 100, 1);
  const cv::Mat before = frame.clone();
  EXPECT_EQ(compositor.draw(face, m.texture.mean, head, default_weights(), frame, PixelLayout::bgr()).area(), 0);
  EXPECT_EQ(cv::norm(frame, before, cv::NORM_INF), 0.0);
  Shape nan_head = similarity(50, 0, 50, 50).apply(face);
  nan_head(3, 0) = std::nan("");
  EXPECT_NO_THROW(compositor.draw(face, m.texture.mean, nan_head, default_weights(), frame, PixelLayout::bgr()));
  EXPECT_THROW(compositor.draw(face, Eigen::VectorXf(3), head, default_weights(), frame, PixelLayout::bgr()),
               std::invalid_argument);
}

TEST(Compositor, FeatherAndSmoothingOptionsAreChecked) {
  Compositor compositor(target_model());
  CompositorOptions o;
  o.feather = 0.8;
  EXPECT_THROW(compositor.set_options(o), std::invalid_argument);
  o.feather = 0.04;
  o.placement_smoothing = 1.0;
  EXPECT_THROW(compositor.set_options(o), std::invalid_argument);
}

// A colour transform is brought within the bounds of what skin under any
// light can need: a turn of the colours beyond about 10°, an extreme gain,
// or a large shift of the face's mean colour is a mismatch, not a skin tone.
TEST(ColourBounds, ClampRotationScaleAndShiftOfTheMean) {
  const ColourBounds bounds;
  const Eigen::Vector3d mean(0.6, 0.45, 0.35);
  ColourTransform c;
  c.rotation = Eigen::AngleAxisd(0.8, Eigen::Vector3d(1, 1, 0).normalized()).toRotationMatrix();
  c.scale = 5;
  c.translation << 0.9, -0.9, 0.0;
  const ColourTransform b = bounded_colour(c, mean, bounds);
  const Eigen::AngleAxisd turn(b.rotation);
  EXPECT_NEAR(turn.angle(), bounds.max_rotation, 1e-9);
  EXPECT_NEAR((turn.axis() - Eigen::Vector3d(1, 1, 0).normalized()).norm(), 0, 1e-9) << "about the same axis";
  EXPECT_DOUBLE_EQ(b.scale, bounds.max_scale);
  const Eigen::Vector3d moved = b.apply(mean) - mean;
  const Eigen::Vector3d tint = moved - Eigen::Vector3d::Constant(moved.mean());
  EXPECT_LE(tint.cwiseAbs().maxCoeff(), bounds.max_tint_shift + 1e-12);
  EXPECT_LE(std::abs(moved.mean()), bounds.max_brightness_shift + 1e-12);
  // Darkening is allowed much further than tinting: a pale face onto dark skin.
  ColourTransform darker;
  darker.translation = Eigen::Vector3d::Constant(-0.45);
  EXPECT_NEAR((bounded_colour(darker, mean, bounds).apply(mean) - (mean + darker.translation)).norm(), 0, 1e-12);
  ColourTransform bluer;
  bluer.translation << -0.3, -0.3, 0.6;  // brightness 0, tint (-0.3, -0.3, 0.6)
  const Eigen::Vector3d bluer_moved = bounded_colour(bluer, mean, bounds).apply(mean) - mean;
  EXPECT_NEAR(bluer_moved[2], bounds.max_tint_shift, 1e-12);
  EXPECT_NEAR(bluer_moved.mean(), 0, 1e-12);
  // A large turn whose shift puts the mean colour in the right place: once
  // the turn is clamped the mean still goes there (not to a tint of its own).
  ColourTransform turned;
  turned.rotation = Eigen::AngleAxisd(1.0, Eigen::Vector3d(1, -1, 0.5).normalized()).toRotationMatrix();
  const Eigen::Vector3d skin_under(0.74, 0.41, 0.29);
  turned.translation = skin_under - turned.rotation * mean;
  const ColourTransform kept = bounded_colour(turned, mean, bounds);
  EXPECT_NEAR((kept.apply(mean) - skin_under).norm(), 0, 1e-12);
  // Within the bounds nothing changes.
  ColourTransform mild;
  mild.rotation = Eigen::AngleAxisd(0.05, Eigen::Vector3d(0, 0, 1)).toRotationMatrix();
  mild.scale = 0.9;
  mild.translation << 0.05, 0.02, -0.03;
  const ColourTransform same = bounded_colour(mild, mean, bounds);
  EXPECT_NEAR((same.rotation - mild.rotation).norm(), 0, 1e-12);
  EXPECT_DOUBLE_EQ(same.scale, mild.scale);
  EXPECT_NEAR((same.translation - mild.translation).norm(), 0, 1e-12);
  // Garbage in (NaN) gives the identity, never a NaN colour.
  ColourTransform nan;
  nan.scale = std::nan("");
  const ColourTransform id = bounded_colour(nan, mean, bounds);
  EXPECT_DOUBLE_EQ(id.scale, 1.0);
  EXPECT_TRUE(id.translation.isZero());
}

namespace {

// Colour pairs of a face-like set of colours: skin of varied shading, some
// darker (brows) and redder (lips) pixels.
ColourPairs skin_like_colours(int n, std::mt19937& gen) {
  std::uniform_real_distribution<double> shade(0.7, 1.1), kind(0, 1);
  ColourPairs c(n, 3);
  for (int i = 0; i < n; ++i) {
    Eigen::Vector3d rgb(0.75, 0.55, 0.45);
    const double k = kind(gen);
    if (k < 0.1) rgb << 0.3, 0.22, 0.18;
    else if (k < 0.2) rgb << 0.7, 0.35, 0.35;
    c.row(i) = (shade(gen) * rgb).transpose();
  }
  return c;
}

ColourPairs greys_of(const ColourPairs& c) {
  ColourPairs g(c.rows(), 3);
  for (Eigen::Index i = 0; i < c.rows(); ++i) g.row(i).setConstant(c.row(i).mean());
  return g;
}

double max_chroma(const ColourPairs& c) {
  return (c.colwise() - c.rowwise().mean()).rowwise().norm().maxCoeff();
}

}  // namespace

// A coloured face pasted onto a greyscale photo is turned grey: a similarity
// alone keeps its colourfulness, the saturation gain removes it; in full and
// cautious matching alike.
TEST(ColourMatching, AGreyPhotoGetsAGreyFace) {
  std::mt19937 gen(3);
  const ColourPairs face = skin_like_colours(400, gen);
  ColourPairs under = greys_of(skin_like_colours(400, gen));
  under.array() *= 0.8;
  ASSERT_GT(max_chroma(face), 0.1);
  for (ColourMatch how : {ColourMatch::Full, ColourMatch::Cautious}) {
    const ColourMap m = matched_colour(face, under, ColourBounds(), how);
    ColourPairs mapped = (face * m.linear.transpose()).rowwise() + m.translation.transpose();
    EXPECT_LT(max_chroma(mapped), 0.01) << "matching " << static_cast<int>(how);
    EXPECT_NEAR(mapped.mean(), under.mean(), 0.02) << "brightness matched";
  }
  // A toned (sepia) greyscale photo: a tint shared by every pixel, no
  // variation across the grey axis. In full the face takes the tint (within
  // its bound) and one hue: none of its own reds and browns are left to turn
  // blue or green against the tint.
  ColourPairs toned = under;
  toned.rowwise() += Eigen::RowVector3d(0.03, 0.01, -0.04);
  {
    const ColourMap m = matched_colour(face, toned, ColourBounds(), ColourMatch::Full);
    const ColourPairs mapped = (face * m.linear.transpose()).rowwise() + m.translation.transpose();
    const ColourPairs strays = mapped.rowwise() - mapped.colwise().mean();
    EXPECT_LT(max_chroma(strays), 0.01) << "one hue on a toned photo";
    EXPECT_NEAR(chroma_variation_ratio(face, toned), 0.0, 1e-9);
    EXPECT_GT(saturation_ratio(face, toned), 0.1) << "the tint alone has saturation";
  }
  // On a colour photo of the same colourfulness the saturation stays.
  const ColourMap same = matched_colour(face, face, ColourBounds(), ColourMatch::Full);
  EXPECT_NEAR((same.linear - Eigen::Matrix3d::Identity()).norm(), 0, 1e-6);
  EXPECT_NEAR(same.translation.norm(), 0, 1e-6);
}

// Cautious matching (a fit in doubt) takes brightness, contrast and no more
// than the face's own saturation from what lies under it, never a tint: a
// blue wall under the face leaves it skin-coloured, darker skin darkens it.
TEST(ColourMatching, CautiousMatchingNeverTints) {
  std::mt19937 gen(4);
  const ColourPairs face = skin_like_colours(400, gen);
  ColourPairs wall(400, 3);
  std::uniform_real_distribution<double> noise(-0.03, 0.03);
  for (int i = 0; i < 400; ++i) wall.row(i) << 0.2 + noise(gen), 0.35 + noise(gen), 0.8 + noise(gen);
  const ColourMap m = matched_colour(face, wall, ColourBounds(), ColourMatch::Cautious);
  const Eigen::Vector3d skin(0.75, 0.55, 0.45);
  const Eigen::Vector3d painted = m.apply(skin);
  EXPECT_GT(painted[0], painted[2]) << "still redder than blue: no tint taken from the wall";
  // In full, the same wall would turn it, within the bounds.
  const Eigen::Vector3d full = matched_colour(face, wall, ColourBounds(), ColourMatch::Full).apply(skin);
  EXPECT_GT(full[2] - full[0], painted[2] - painted[0]);
  // Dark skin under the face: the face darkens by as much.
  ColourPairs dark = face;
  dark.array() *= 0.4;
  const ColourMap d = matched_colour(face, dark, ColourBounds(), ColourMatch::Cautious);
  EXPECT_NEAR(d.apply(skin).mean(), 0.4 * skin.mean(), 0.02);
  // Garbage in gives the identity.
  ColourPairs nan = face;
  nan(3, 1) = std::nan("");
  EXPECT_TRUE(matched_colour(face, nan, ColourBounds(), ColourMatch::Full).linear.isIdentity());
}

// The compositor passes a scratch buffer it keeps from frame to frame: what
// the buffer held before (another frame's colours, another size) changes
// nothing.
TEST(ColourMatching, AReusedScratchBufferGivesTheSameMap) {
  std::mt19937 gen(5);
  const ColourPairs face = skin_like_colours(400, gen);
  ColourPairs under = skin_like_colours(400, gen);
  under.col(2).array() += 0.1;
  const ColourMap fresh = matched_colour(face, under, ColourBounds(), ColourMatch::Full);
  ColourPairs scratch = ColourPairs::Constant(7, 3, 0.9);
  for (int round = 0; round < 2; ++round) {
    const ColourMap reused = matched_colour(face, under, ColourBounds(), ColourMatch::Full, scratch);
    EXPECT_EQ(reused.linear, fresh.linear) << "round " << round;
    EXPECT_EQ(reused.translation, fresh.translation) << "round " << round;
    EXPECT_EQ(scratch.rows(), face.rows());
    scratch.setConstant(0.1);
  }
}

// What the target's texture holds at its outline may be its backdrop: a
// colour of a hue foreign to the skin fades out, its mix with skin (purple)
// too; skin, shadow, a dark brow and the greyish white of an eye stay, and a
// grey skin fades nothing.
TEST(ColourMatching, ForeignTintsAtTheEdgeFadeOut) {
  cv::Mat image(1, 6, CV_32FC4);
  const float colours[6][3] = {{0.75f, 0.55f, 0.45f}, {0.4f, 0.3f, 0.25f}, {0.25f, 0.18f, 0.15f},
                               {0.8f, 0.8f, 0.83f},   {0.35f, 0.5f, 0.9f}, {0.55f, 0.55f, 0.6f}};
  for (int x = 0; x < 6; ++x) {
    float* px = image.ptr<float>(0) + 4 * x;
    px[0] = colours[x][0], px[1] = colours[x][1], px[2] = colours[x][2], px[3] = 1.0f;
  }
  const std::vector<cv::Point> band = {{0, 0}, {1, 0}, {2, 0}, {3, 0}, {4, 0}, {5, 0}};
  cv::Mat faded = image.clone();
  fade_foreign_tints(faded, band, Eigen::Vector3d(0.75, 0.55, 0.45));
  const auto alpha = [&](int x) { return faded.ptr<float>(0)[4 * x + 3]; };
  for (int x = 0; x < 4; ++x) EXPECT_FLOAT_EQ(alpha(x), 1.0f) << "pixel " << x;
  EXPECT_FLOAT_EQ(alpha(4), 0.0f) << "the blue backdrop";
  cv::Mat purple(1, 1, CV_32FC4, cv::Scalar(0.61, 0.54, 0.66, 1.0));
  fade_foreign_tints(purple, {{0, 0}}, Eigen::Vector3d(0.75, 0.55, 0.45));
  EXPECT_LT(purple.at<cv::Vec4f>(0, 0)[3], 0.5f) << "skin mixed with blue";
  EXPECT_GT(alpha(5), 0.0f) << "a faint blue only fades";
  EXPECT_LT(alpha(5), 1.0f);
  cv::Mat kept = image.clone();
  fade_foreign_tints(kept, band, Eigen::Vector3d(0.5, 0.5, 0.5));
  EXPECT_EQ(cv::norm(kept, image, cv::NORM_INF), 0.0);
  // Only the band is looked at.
  cv::Mat outside = image.clone();
  fade_foreign_tints(outside, {{0, 0}}, Eigen::Vector3d(0.75, 0.55, 0.45));
  EXPECT_EQ(cv::norm(outside, image, cv::NORM_INF), 0.0);
}

// A triangle turned over is where the warp would fold the texture onto
// itself: the share of the way from the reference to the shape that keeps
// every listed triangle at least min_area of its area is found exactly.
TEST(Unfolding, ShareOfTheWayBeforeATriangleTurnsOver) {
  Shape reference(4, 2), shape(4, 2);
  reference << 0, 0, 1, 0, 0, 1, 5, 5;
  const std::vector<Triangle> triangles = {{0, 1, 2}, {1, 3, 2}};
  shape = reference;
  EXPECT_DOUBLE_EQ(unfolded_share(shape, reference, triangles, {0, 1}), 1.0) << "nothing moves";
  shape(2, 1) = -1;  // the corner crosses the opposite side: y = 1 − 2τ
  // Twice the area goes as 1 − 2τ; it reaches 0.02 of its start at τ = 0.49.
  EXPECT_NEAR(unfolded_share(shape, reference, triangles, {0}), 0.49, 1e-12);
  EXPECT_DOUBLE_EQ(unfolded_share(shape, reference, triangles, {}), 1.0) << "only the triangles asked about";
  EXPECT_NEAR(unfolded_share(shape, reference, triangles, {0}, 0.0), 0.5, 1e-12);
  // A triangle that grows or only shrinks a little keeps the whole way.
  shape = reference;
  shape(2, 1) = 3;
  EXPECT_DOUBLE_EQ(unfolded_share(shape, reference, triangles, {0}), 1.0);
  // Two corners moving at once (the area then changes quadratically).
  shape = reference;
  shape.row(2) << 0.0, -0.2;
  shape.row(1) << 1.0, 0.5;
  EXPECT_LT(unfolded_share(shape, reference, triangles, {0}), 1.0);
}

// Compositing a synthesised shape the target's mesh cannot take (the lower
// lip dragged above the upper one, as a transferred laugh can) draws it only
// as far as it goes without folding; a mild expression is drawn whole.
TEST(Unfolding, TheCompositorDrawsAFoldingExpressionOnlyAsFarAsItGoes) {
  const auto model = target_model();
  const Model& m = *model;
  const Shape mean = shape_from_flat(m.shape.mean);
  const Shape head = similarity(70, 0.0, 160, 130).apply(mean);
  cv::Mat frame(260, 320, CV_8UC3, cv::Scalar(128, 128, 128));
  Compositor compositor(model);
  Shape mild = mean;
  mild.row(57) += 0.02 * (mean.row(8) - mean.row(57));  // the lower lip a little down
  compositor.draw(mild, m.texture.mean, head, default_weights(), frame, PixelLayout::rgb());
  EXPECT_DOUBLE_EQ(compositor.expression_share(), 1.0);
  Shape folded = mean;
  // The lower lip's middle (outer 57, inner 66) pulled up past the nose.
  const Eigen::RowVector2d up = 1.5 * (mean.row(33) - mean.row(57));
  folded.row(57) += up;
  folded.row(66) += up;
  const cv::Rect drawn = compositor.draw(folded, m.texture.mean, head, default_weights(), frame, PixelLayout::rgb());
  EXPECT_FALSE(drawn.empty());
  EXPECT_GT(compositor.expression_share(), 0.0);
  EXPECT_LT(compositor.expression_share(), 1.0);
  // What was drawn turns no triangle over.
  const Shape drawn_shape = compositor.placement().inverse().apply(compositor.placed_shape());
  int turned = 0;
  for (const Triangle& t : m.texture_frame->triangles()) {
    const auto area = [&](const Shape& s) {
      const Eigen::RowVector2d a = s.row(t[1]) - s.row(t[0]), b = s.row(t[2]) - s.row(t[0]);
      return a.x() * b.y() - a.y() * b.x();
    };
    const Eigen::RowVector2d c = (mean.row(t[0]) + mean.row(t[1]) + mean.row(t[2])) / 3.0;
    const bool near_mouth = (c - mean.row(62)).norm() < 0.5 * (mean.row(36) - mean.row(45)).norm();
    if (near_mouth && area(drawn_shape) * area(mean) <= 0) ++turned;
  }
  EXPECT_EQ(turned, 0);
}

// A dark feature (a brow, an eyelid) under a colour map whose shift takes
// darker colours below black in red first: it keeps the skin's hue, red
// over green and blue, at the luma the map gives it; the mouth (kept) and
// colours as bright as the skin take the map as it is.
TEST(DarkHues, ADarkFeatureKeepsTheSkinsHueAtTheMapsLuma) {
  const Eigen::Vector3d skin(0.74, 0.49, 0.43);
  ColourMap map;  // the face's mean moved onto darker, browner skin by a shift
  map.linear = Eigen::Matrix3d::Identity();
  map.translation = Eigen::Vector3d(0.49 - 0.74, 0.31 - 0.49, 0.23 - 0.43);
  cv::Mat image(1, 3, CV_32FC4);
  const cv::Vec4f skin_px(0.74f, 0.49f, 0.43f, 1.0f), dark(0.25f, 0.22f, 0.22f, 1.0f);
  image.at<cv::Vec4f>(0, 0) = skin_px;
  image.at<cv::Vec4f>(0, 1) = dark;
  image.at<cv::Vec4f>(0, 2) = dark;
  cv::Mat keep(1, 3, CV_8U, cv::Scalar(0));
  keep.at<uint8_t>(0, 2) = 255;
  cv::Mat plain = image.clone();
  map_colours(plain, map);
  const cv::Vec4f by_map = plain.at<cv::Vec4f>(0, 1);
  ASSERT_GT(by_map[1], by_map[0]) << "the map alone turns the dark grey green";
  map_colours_keeping_dark_hues(image, map, skin, keep);
  const cv::Vec4f out = image.at<cv::Vec4f>(0, 1);
  EXPECT_GT(out[0], out[1]);
  EXPECT_GT(out[0], out[2]);
  const auto luma = [](const cv::Vec4f& c) { return 0.299f * c[0] + 0.587f * c[1] + 0.114f * c[2]; };
  EXPECT_NEAR(luma(out), std::max(0.0f, luma(by_map)), 1e-5);
  EXPECT_EQ(out[3], 1.0f);
  for (int x : {0, 2})
    for (int k = 0; k < 4; ++k) EXPECT_FLOAT_EQ(image.at<cv::Vec4f>(0, x)[k], plain.at<cv::Vec4f>(0, x)[k]) << x;
}

// The colour map measured on a pale woman's photo (HELEN 3035796193_1) for
// franck-ibug68's face: it makes the skin paler by its shift, and alone it
// takes grey, and colours half as colourful as the skin, past grey to
// grey-green. Kept pale, they stay on the skin's side of grey, at the map's
// luma; the skin itself goes where the map takes it.
TEST(PaleHues, ColoursPalerThanTheSkinDoNotTurnPastGrey) {
  const Eigen::Vector3d skin(0.749, 0.492, 0.436);
  ColourMap map;
  map.linear << 1.17454, 0.302442, 0.134696, 0.187154, 1.1576, 0.337769, 0.356052, 0.135812, 1.15928;
  map.translation = Eigen::Vector3d(-0.351982, -0.21771, -0.245651);
  cv::Mat image(1, 3, CV_32FC4);
  image.at<cv::Vec4f>(0, 0) = cv::Vec4f(0.749f, 0.492f, 0.436f, 1.0f);
  image.at<cv::Vec4f>(0, 1) = cv::Vec4f(0.56f, 0.56f, 0.56f, 1.0f);
  image.at<cv::Vec4f>(0, 2) = cv::Vec4f(0.60f, 0.50f, 0.47f, 0.8f);
  cv::Mat plain = image.clone();
  map_colours(plain, map);
  for (int x : {1, 2}) ASSERT_GT(plain.at<cv::Vec4f>(0, x)[1], plain.at<cv::Vec4f>(0, x)[0]) << "the map alone, " << x;
  map_colours_keeping_dark_hues(image, map, skin, cv::Mat());
  const auto luma = [](const cv::Vec4f& c) { return 0.299f * c[0] + 0.587f * c[1] + 0.114f * c[2]; };
  const cv::Vec4f grey = image.at<cv::Vec4f>(0, 1), half = image.at<cv::Vec4f>(0, 2);
  EXPECT_NEAR(grey[0], grey[1], 1e-5);
  EXPECT_NEAR(grey[1], grey[2], 1e-5);
  EXPECT_GT(half[0], half[1]);
  EXPECT_GT(half[1], half[2]);
  for (int x : {1, 2}) EXPECT_NEAR(luma(image.at<cv::Vec4f>(0, x)), luma(plain.at<cv::Vec4f>(0, x)), 1e-5) << x;
  EXPECT_EQ(half[3], 0.8f);
  for (int k = 0; k < 4; ++k) EXPECT_NEAR(image.at<cv::Vec4f>(0, 0)[k], plain.at<cv::Vec4f>(0, 0)[k], 1e-5);
  // Given the spans a render reads, only those pixels are mapped, alike.
  cv::Mat two_rows(2, 3, CV_32FC4, cv::Scalar(0.60, 0.50, 0.47, 0.8));
  const cv::Mat before = two_rows.clone();
  map_colours_keeping_dark_hues(two_rows, map, skin, cv::Mat(), {{1, 1, 2}});
  for (int x = 0; x < 3; ++x)
    for (int k = 0; k < 4; ++k) {
      EXPECT_EQ(two_rows.at<cv::Vec4f>(0, x)[k], before.at<cv::Vec4f>(0, x)[k]) << "row 0 is not in the spans";
      if (x > 0) {
        EXPECT_EQ(two_rows.at<cv::Vec4f>(1, x)[k], half[k]) << x;
      }
    }
  for (int k = 0; k < 4; ++k) EXPECT_EQ(two_rows.at<cv::Vec4f>(1, 0)[k], before.at<cv::Vec4f>(1, 0)[k]);
  EXPECT_THROW(map_colours_keeping_dark_hues(two_rows, map, skin, cv::Mat(), {{2, 0, 1}}), std::invalid_argument);
  // A bad span after a good one: refused before anything is mapped.
  const cv::Mat mapped_once = two_rows.clone();
  EXPECT_THROW(map_colours_keeping_dark_hues(two_rows, map, skin, cv::Mat(), {{0, 0, 2}, {1, 0, 3}}),
               std::invalid_argument);
  EXPECT_EQ(cv::norm(two_rows, mapped_once, cv::NORM_INF), 0.0) << "pixels were mapped before the bad span was found";
}

// What lies under a pasted face that reaches past the head (a green backdrop)
// is left out of colour matching, its face colours with it; where most of
// what lies under the face is not skin-like, nothing is.
TEST(ColourMatching, ColoursUnderTheFaceUnlikeItsSkinAreLeftOut) {
  ColourPairs face(10, 3), under(10, 3);
  for (int i = 0; i < 10; ++i) {
    face.row(i) << 0.7 + 0.01 * i, 0.5, 0.45;
    if (i % 3 == 1)
      under.row(i) << 0.30, 0.42, 0.28;  // green backdrop
    else
      under.row(i) << 0.85 - 0.02 * i, 0.72 - 0.02 * i, 0.65 - 0.02 * i;  // skin, some in shadow
  }
  const Eigen::Vector3d face_skin(0.75, 0.5, 0.45);
  ColourPairs kept_face = face, kept_under = under;
  const Eigen::Index kept = keep_skin_pairs(kept_face, kept_under, face_skin);
  ASSERT_EQ(kept, 7);
  for (Eigen::Index i = 0; i < kept; ++i) {
    EXPECT_GT(kept_under(i, 0), kept_under(i, 1)) << "row " << i << " is skin";
    const int from = static_cast<int>(std::lround((kept_face(i, 0) - 0.7) / 0.01));
    EXPECT_NE(from % 3, 1);
    EXPECT_TRUE(kept_under.row(i).isApprox(under.row(from))) << "the pairs stay pairs";
  }
  // Mostly backdrop: every pair stays.
  ColourPairs mostly = under;
  for (int i = 0; i < 6; ++i) mostly.row(i) << 0.30, 0.42, 0.28;
  ColourPairs face_copy = face;
  EXPECT_EQ(keep_skin_pairs(face_copy, mostly, face_skin), 10);
  // A median under the face of a hue the face's skin is far from (a green
  // backdrop behind most of a loose fit) is no skin to keep pairs by.
  face_copy = face;
  ColourPairs green_skin = under;
  EXPECT_EQ(keep_skin_pairs(face_copy, green_skin, Eigen::Vector3d(0.3, 0.42, 0.28)), 10);
  // A greyscale photo says nothing about skin.
  ColourPairs greys = ColourPairs::Constant(10, 3, 0.5);
  greys.row(3) << 0.3, 0.42, 0.28;
  face_copy = face;
  EXPECT_EQ(keep_skin_pairs(face_copy, greys, face_skin), 10);
}

// Beside a target's jaw: skin mixed with its backdrop (pale and greyish) and
// the faded backdrop itself take the skin's hue at their own brightness, with
// their alpha; skin, dark stubble and pixels outside the band stay; a grey
// skin recolours nothing.
TEST(ColourMatching, SkinMixedWithTheBackdropBesideTheJawTakesTheSkinsHue) {
  const Eigen::Vector3d skin(0.749, 0.492, 0.436);
  const float colours[5][4] = {{0.749f, 0.492f, 0.436f, 1.0f},
                               {0.65f, 0.55f, 0.59f, 0.76f},
                               {0.25f, 0.48f, 0.92f, 0.05f},
                               {0.25f, 0.24f, 0.24f, 1.0f},
                               {0.65f, 0.55f, 0.59f, 1.0f}};
  cv::Mat image(1, 5, CV_32FC4);
  for (int x = 0; x < 5; ++x) image.at<cv::Vec4f>(0, x) = cv::Vec4f(colours[x]);
  const std::vector<cv::Point> band = {{0, 0}, {1, 0}, {2, 0}, {3, 0}};
  cv::Mat out = image.clone();
  recolour_backdrop_mix(out, band, skin);
  const Eigen::Vector3d skin_chroma = skin - Eigen::Vector3d::Constant(skin.mean());
  for (int x : {1, 2}) {
    const cv::Vec4f c = out.at<cv::Vec4f>(0, x), had = image.at<cv::Vec4f>(0, x);
    const Eigen::Vector3d rgb(c[0], c[1], c[2]);
    const Eigen::Vector3d chroma = rgb - Eigen::Vector3d::Constant(rgb.mean());
    EXPECT_GT(chroma.normalized().dot(skin_chroma.normalized()), 0.999) << x;
    EXPECT_NEAR(rgb.mean(), (had[0] + had[1] + had[2]) / 3.0, 1e-5) << x;
    EXPECT_EQ(c[3], had[3]) << x;
  }
  for (int x : {0, 3, 4})
    for (int k = 0; k < 4; ++k) EXPECT_FLOAT_EQ(out.at<cv::Vec4f>(0, x)[k], image.at<cv::Vec4f>(0, x)[k]) << x;
  cv::Mat grey_skin = image.clone();
  recolour_backdrop_mix(grey_skin, band, Eigen::Vector3d(0.5, 0.5, 0.5));
  EXPECT_EQ(cv::norm(grey_skin, image, cv::NORM_INF), 0.0);
}

// Mapped in rows (four pixels at a time where the build has SSE2) or one
// span of a pixel each (the one-pixel loop), every pixel comes out with the
// same bits: skin-like, pale, dark and grey colours, some in the kept region,
// under the pale woman's map above and under a map of browner skin.
TEST(DarkHues, FourAtATimeMapsAsOneAtATime) {
  const Eigen::Vector3d skin(0.749, 0.492, 0.436);
  ColourMap pale;
  pale.linear << 1.17454, 0.302442, 0.134696, 0.187154, 1.1576, 0.337769, 0.356052, 0.135812, 1.15928;
  pale.translation = Eigen::Vector3d(-0.351982, -0.21771, -0.245651);
  ColourMap browner;
  browner.linear << 0.9, 0.05, 0.02, 0.03, 0.85, 0.04, 0.01, 0.06, 0.8;
  browner.translation = Eigen::Vector3d(-0.2, -0.15, -0.18);
  cv::RNG rng(7);
  cv::Mat image(16, 37, CV_32FC4);
  for (int y = 0; y < image.rows; ++y)
    for (int x = 0; x < image.cols; ++x) {
      // Colours about the skin's, scaled from black to past it, some grey.
      const float scale = rng.uniform(0.0f, 1.3f), grey_share = rng.uniform(0.0f, 1.0f) < 0.2f ? 1.0f : 0.0f;
      cv::Vec4f& px = image.at<cv::Vec4f>(y, x);
      for (int k = 0; k < 3; ++k) {
        const float tint = static_cast<float>(skin[k]) + rng.uniform(-0.15f, 0.15f);
        px[k] = scale * (grey_share * 0.55f + (1 - grey_share) * tint);
      }
      px[3] = rng.uniform(0.0f, 1.0f);
    }
  cv::Mat keep(image.size(), CV_8U, cv::Scalar(0));
  keep(cv::Rect(5, 3, 9, 6)).setTo(255);
  std::vector<RowSpan> wide, single;
  for (int y = 0; y < image.rows; ++y) {
    wide.push_back({y, y % 3, image.cols - 1 - y % 2});
    for (int x = wide.back().x0; x <= wide.back().x1; ++x) single.push_back({y, x, x});
  }
  for (const ColourMap* map : {&pale, &browner})
    for (const bool with_keep : {false, true}) {
      cv::Mat by_rows = image.clone(), by_pixels = image.clone();
      map_colours_keeping_dark_hues(by_rows, *map, skin, with_keep ? keep : cv::Mat(), wide);
      map_colours_keeping_dark_hues(by_pixels, *map, skin, with_keep ? keep : cv::Mat(), single);
      ASSERT_NE(cv::norm(by_rows, image, cv::NORM_INF), 0.0);
      EXPECT_EQ(std::memcmp(by_rows.data, by_pixels.data, by_rows.total() * by_rows.elemSize()), 0)
          << "map " << (map == &pale ? "pale" : "browner") << ", kept region " << with_keep;
    }
}
