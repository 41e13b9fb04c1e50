// Model building: Procrustes, the three PCAs, synthesis round trips, frames.
#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>

#include "aam/model_builder.h"
#include "aam/warp.h"
#include "test_support.h"

using namespace aam;
using testing_support::TempDir;

namespace {

struct SyntheticModel {
  TempDir dir;
  std::vector<TrainingImage> images;
  Model model;
  SyntheticModel(int count, const TrainingOptions& options, unsigned seed = 11) {
    images = testing_support::write_synthetic_dataset(dir.path(), count, seed);
    model = build_model(scheme_by_name("ibug68"), images, options);
  }
};

TrainingOptions options_with(ModeSelection shape, ModeSelection texture, ModeSelection combined) {
  TrainingOptions o;
  o.shape_modes = shape;
  o.texture_modes = texture;
  o.combined_modes = combined;
  o.texture_width = 60;
  return o;
}

// Mean squared reconstruction error (over N−1, as the variances) of the
// training images' appearance vectors.
double training_reconstruction_error(const SyntheticModel& s) {
  const Model& m = s.model;
  double sum = 0;
  for (const auto& im : s.images) {
    const cv::Mat img = cv::imread(im.image_path);
    const FaceProjection p = project_face(m, img, PixelLayout::bgr(), im.shape);
    Eigen::VectorXf texture(3 * m.pixel_count());
    sample_rgb(*m.texture_frame, im.shape, img, PixelLayout::bgr(), texture.data());
    const Eigen::VectorXd y = m.appearance_vector(p.pose.apply(im.shape), texture);
    const Eigen::VectorXd y_hat = m.appearance_vector(m.shape_instance(p.rho), m.texture_instance(p.rho));
    sum += (y - y_hat).squaredNorm();
  }
  return sum / static_cast<double>(s.images.size() - 1);
}

double dropped_variance(const Model& m) {
  const double w2 = m.reference_frame.shape_weight * m.reference_frame.shape_weight;
  return w2 * (m.shape.total_variance - m.shape.variances.sum()) +
         (m.texture.total_variance - m.texture.variances.sum()) +
         (m.combined.total_variance - m.combined.variances.sum());
}

}  // namespace

TEST(Procrustes, MeanIsCentredUnitSizedAndUpright) {
  TempDir dir;
  const auto images = testing_support::write_synthetic_dataset(dir.path(), 12, 3);
  std::vector<Shape> shapes;
  for (const auto& im : images) shapes.push_back(im.shape);
  const Shape mean = procrustes_mean(shapes, 36, 45);
  EXPECT_LT(mean.colwise().mean().norm(), 1e-12);
  EXPECT_NEAR(std::sqrt(mean.rowwise().squaredNorm().mean()), 1.0, 1e-12);
  EXPECT_NEAR(mean(36, 1), mean(45, 1), 1e-12);
  EXPECT_LT(mean(36, 0), mean(45, 0));
  // Aligning rotated copies of the shapes does not change the mean.
  std::vector<Shape> turned;
  for (const auto& s : shapes) {
    Similarity2 t;
    t.rotation << std::cos(0.7), -std::sin(0.7), std::sin(0.7), std::cos(0.7);
    t.scale = 3;
    turned.push_back(t.apply(s));
  }
  EXPECT_LT((procrustes_mean(turned, 36, 45) - mean).norm(), 1e-9);
}

TEST(ModelBuilder, KeepingEveryModeReconstructsTrainingImagesExactly) {
  SyntheticModel s(24, options_with(ModeSelection::fraction(1.0), ModeSelection::fraction(1.0),
                                    ModeSelection::fraction(1.0)));
  EXPECT_EQ(s.model.texture.modes(), 23);
  const double total = s.model.reference_frame.shape_weight * s.model.reference_frame.shape_weight * s.model.shape.total_variance +
                       s.model.texture.total_variance;
  EXPECT_LT(training_reconstruction_error(s), 1e-6 * total);
}

TEST(ModelBuilder, RoundTripErrorEqualsTheDroppedVariance) {
  SyntheticModel s(30, options_with(ModeSelection::count(6), ModeSelection::count(10), ModeSelection::count(8)));
  const Model& m = s.model;
  EXPECT_EQ(m.shape.modes(), 6);
  EXPECT_EQ(m.texture.modes(), 10);
  EXPECT_EQ(m.combined.modes(), 8);
  const double dropped = dropped_variance(m);
  ASSERT_GT(dropped, 0);
  EXPECT_NEAR(training_reconstruction_error(s), dropped, 1e-3 * dropped);
}

TEST(ModelBuilder, ShapeAndTextureCarryEqualVarianceAfterWeighting) {
  SyntheticModel s(20, TrainingOptions{});
  const Model& m = s.model;
  const double w = m.reference_frame.shape_weight;
  EXPECT_NEAR(w * w * m.shape.total_variance, m.texture.total_variance, 1e-9 * m.texture.total_variance);
}

TEST(ModelBuilder, AppearanceBasisIsOrthonormalAndSynthesisIsConsistent) {
  SyntheticModel s(20, TrainingOptions{});
  const Model& m = s.model;
  const Eigen::MatrixXd Y = m.appearance_basis();
  EXPECT_LT((Y.transpose() * Y - Eigen::MatrixXd::Identity(Y.cols(), Y.cols())).norm(), 1e-4);
  // ȳ + Y c is the appearance vector of the synthesised shape and texture.
  Eigen::VectorXd c = Eigen::VectorXd::Zero(m.appearance_modes());
  for (int k = 0; k < c.size(); ++k) c[k] = std::sqrt(m.combined.variances[k]) * ((k % 3) - 1);
  const Eigen::VectorXd y = m.appearance_mean() + Y * c;
  const Eigen::VectorXd y2 = m.appearance_vector(m.shape_instance(c), m.texture_instance(c));
  EXPECT_LT((y - y2).norm(), 1e-4 * y.norm());
  // Zero parameters give the mean.
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(m.appearance_modes());
  EXPECT_LT((flat(m.shape_instance(zero)) - m.shape.mean).norm(), 1e-12);
  EXPECT_LT((m.texture_instance(zero) - m.texture.mean).norm(), 1e-6);
}

TEST(ModelBuilder, ModelsTrainedInAGivenFrameShareIt) {
  SyntheticModel first(16, TrainingOptions{}, 5);
  TrainingOptions in_frame;
  in_frame.reference = first.model.reference_frame;
  SyntheticModel second(16, in_frame, 6);
  SyntheticModel stranger(16, TrainingOptions{}, 7);
  EXPECT_EQ(second.model.reference_frame.id(), first.model.reference_frame.id());
  std::string why;
  EXPECT_TRUE(compatible(first.model, second.model, &why));
  EXPECT_FALSE(compatible(first.model, stranger.model, &why));
  EXPECT_NE(why.find("different reference frames"), std::string::npos) << why;
  // A frame of another scheme is refused.
  TrainingOptions wrong;
  wrong.reference = first.model.reference_frame;
  wrong.reference->scheme_name = "fgnet68";
  EXPECT_THROW(build_model(scheme_by_name("ibug68"), first.images, wrong), std::invalid_argument);
}

TEST(ModelBuilder, MirroringAddsFlippedCopies) {
  TrainingOptions o;
  o.mirror = true;
  o.shape_modes = ModeSelection::fraction(1.0);
  SyntheticModel s(10, o);
  EXPECT_TRUE(s.model.info.mirrored);
  EXPECT_EQ(s.model.info.image_count, 10);
  EXPECT_EQ(s.model.shape.modes(), 19) << "20 samples give up to 19 modes";
  // Mirroring a shape twice gives it back.
  const Shape& a = s.images[0].shape;
  EXPECT_LT((mirror_shape(scheme_by_name("ibug68"), mirror_shape(scheme_by_name("ibug68"), a, 200), 200) - a).norm(),
            1e-12);
}

TEST(ModelBuilder, RefusesTooFewOrUnreadableImages) {
  TempDir dir;
  auto images = testing_support::write_synthetic_dataset(dir.path(), 3, 1);
  EXPECT_THROW(build_model(scheme_by_name("ibug68"), {images[0]}, TrainingOptions{}), std::runtime_error);
  images[1].image_path = dir.file("missing.png");
  try {
    build_model(scheme_by_name("ibug68"), images, TrainingOptions{});
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("missing.png"), std::string::npos);
  }
  images[1].shape = Shape::Zero(58, 2);
  EXPECT_THROW(build_model(scheme_by_name("ibug68"), images, TrainingOptions{}), std::invalid_argument);
}
