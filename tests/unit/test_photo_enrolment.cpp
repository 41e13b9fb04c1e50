// Enrolment from one photo: the pooled expression space of the shipped
// person models, the renderings of a face making those expressions, and the
// refusal of a picture without a face.
#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/imgproc.hpp>

#include "aam/photo_enrolment.h"
#include "aam/fitter.h"
#include "aam/warp.h"
#include "synthetic_world.h"
#include "test_support.h"

using namespace aam;
using testing_support::shipped_model;

namespace {

TEST(PhotoEnrolment, OnePersonPooledAloneKeepsItsOwnVariation) {
  // One model's appearance basis is orthonormal, so the pooled space of that
  // model alone has exactly its appearance variances, largest first.
  const auto cap12 = shipped_model("cap12-ibug68.aam");
  const ExpressionSpace one = pooled_expression_space({cap12}, 1.0, 1000);
  ASSERT_EQ(one.modes(), cap12->appearance_modes());
  Eigen::VectorXd expected = cap12->combined.variances;
  std::sort(expected.data(), expected.data() + expected.size(), std::greater<double>());
  for (int k = 0; k < one.modes(); ++k) EXPECT_NEAR(one.variances[k], expected[k], 1e-6 * expected[0]) << k;
  // The same person twice is the same variation.
  const ExpressionSpace twice = pooled_expression_space({cap12, cap12}, 1.0, 1000);
  EXPECT_NEAR(twice.variances[0], one.variances[0], 1e-6 * one.variances[0]);
  EXPECT_EQ((twice.variances.array() > 1e-9 * one.variances[0]).count(), one.modes());
  // A mode at one sd: its appearance vector's squared length is its variance.
  const double w = cap12->reference_frame.shape_weight;
  const double length2 = (w * one.shape.col(0)).squaredNorm() + one.texture.col(0).cast<double>().squaredNorm();
  EXPECT_NEAR(length2, one.variances[0], 1e-6 * one.variances[0]);
}

TEST(PhotoEnrolment, PooledSpaceOfTwoPeopleExplainsMostOfBoth) {
  const auto cap12 = shipped_model("cap12-ibug68.aam"), franck = shipped_model("franck-ibug68.aam");
  const ExpressionSpace space = pooled_expression_space({cap12, franck}, 0.95, 30);
  EXPECT_GT(space.modes(), 3);
  EXPECT_LE(space.modes(), 30);
  EXPECT_EQ(space.shape.rows(), 2 * cap12->point_count());
  EXPECT_EQ(space.texture.rows(), 3 * cap12->pixel_count());
  // The total is the average of the two people's.
  EXPECT_NEAR(space.total_variance, (cap12->combined.variances.sum() + franck->combined.variances.sum()) / 2,
              1e-6 * space.total_variance);
  EXPECT_TRUE(space.modes() == 30 || space.variances.sum() >= 0.95 * space.total_variance);
  for (int k = 1; k < space.modes(); ++k) EXPECT_LE(space.variances[k], space.variances[k - 1]);
  EXPECT_THROW(pooled_expression_space({}), std::invalid_argument);
}

TEST(PhotoEnrolment, PooledSpaceRefusesModelsOfDifferentFrames) {
  const auto synthetic_model = synthetic::synthetic_model();
  EXPECT_THROW(pooled_expression_space({shipped_model("cap12-ibug68.aam"), synthetic_model}), std::invalid_argument);
}

TEST(PhotoEnrolment, RenderingsAreThePhotoFaceMakingTheSpacesExpressions) {
  const auto generic = shipped_model("generic-ibug68.aam");
  const auto cap12 = shipped_model("cap12-ibug68.aam"), franck = shipped_model("franck-ibug68.aam");
  const ExpressionSpace space = pooled_expression_space({cap12, franck});
  // A "photo": the generic mean face drawn over a textured background.
  FitState state;
  state.pose = testing_support::similarity(1.6, 0.1, 200, 170);
  state.params = Eigen::VectorXd::Zero(generic->shape.modes());
  const cv::Mat photo = synthetic::render_frame(*generic, state, cv::Size(400, 340), 3);
  const Shape face = shape_in_image(*generic, state);
  PhotoRenderingOptions options;
  options.count = 8;
  const std::vector<LabelledImage> pictures = expression_renderings(*generic, space, photo, face, options);
  ASSERT_EQ(pictures.size(), 8u);
  // The first is the photo's face itself; the others differ from it.
  EXPECT_LT((pictures[0].shape - face).cwiseAbs().maxCoeff(), 1e-9);
  const Similarity2 to_reference = alignment_to_reference(generic->reference_frame, face);
  const Eigen::MatrixXd basis = space.shape.householderQr().householderQ() * Eigen::MatrixXd::Identity(
                                    space.shape.rows(), space.modes());
  for (size_t i = 1; i < pictures.size(); ++i) {
    const LabelledImage& p = pictures[i];
    ASSERT_EQ(p.image.size(), photo.size());
    ASSERT_EQ(p.image.type(), CV_8UC3);
    // Each change is an expression of the space: at the photo's pose, the
    // shape moved within the space's span.
    const Eigen::VectorXd change = flat(to_reference.apply(p.shape)) - flat(to_reference.apply(face));
    EXPECT_GT(change.norm(), 1e-3) << i;
    EXPECT_LT((change - basis * (basis.transpose() * change)).norm(), 1e-6 * change.norm()) << i;
    // Only the face is drawn: far from it the photo is as it was.
    const Eigen::RowVector2d low = p.shape.colwise().minCoeff(), high = p.shape.colwise().maxCoeff();
    const cv::Rect around(cv::Point(static_cast<int>(std::floor(low.x())) - 1, static_cast<int>(std::floor(low.y())) - 1),
                          cv::Point(static_cast<int>(std::ceil(high.x())) + 2, static_cast<int>(std::ceil(high.y())) + 2));
    cv::Mat outside = cv::Mat::ones(photo.size(), CV_8U);
    outside(around & cv::Rect(cv::Point(), photo.size())) = 0;
    cv::Mat diff;
    cv::absdiff(p.image, photo, diff);
    cv::Mat diff_grey;
    cv::cvtColor(diff, diff_grey, cv::COLOR_BGR2GRAY);
    EXPECT_EQ(cv::countNonZero(diff_grey & outside), 0) << i;
  }
  // A different seed, different expressions; the same seed, the same.
  options.seed = 2;
  const auto other = expression_renderings(*generic, space, photo, face, options);
  EXPECT_GT((other[1].shape - pictures[1].shape).cwiseAbs().maxCoeff(), 1e-3);
  options.seed = 1;
  const auto again = expression_renderings(*generic, space, photo, face, options);
  EXPECT_EQ((again[3].shape - pictures[3].shape).cwiseAbs().maxCoeff(), 0);
}

TEST(PhotoEnrolment, NoFaceInABlankPicture) {
  const auto generic = shipped_model("generic-ibug68.aam");
  const PhotoFace face = fit_photo(generic, cv::Mat(300, 400, CV_8UC3, cv::Scalar(90, 100, 110)));
  EXPECT_FALSE(face.found);
  EXPECT_GT(face.threshold, 0);
}

TEST(PhotoEnrolment, PhotoOptionsFixTheShapeModes) {
  const auto generic = shipped_model("generic-ibug68.aam");
  const ModelTrainingOptions o = photo_training_options(*generic);
  EXPECT_FALSE(o.choose_shape_modes);
  EXPECT_TRUE(o.fitting);
  ASSERT_TRUE(o.appearance.reference.has_value());
  EXPECT_EQ(o.appearance.reference->id(), generic->reference_frame.id());
}

}  // namespace
