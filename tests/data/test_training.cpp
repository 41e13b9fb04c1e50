// Training on the shared data: IMM (imm58) and HELEN (ibug68), checked by how
// well the models reconstruct images they did not see.
#include <gtest/gtest.h>

#include <chrono>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>

#include "aam/dataset.h"
#include "aam/fitter_training.h"
#include "aam/landmark_io.h"
#include "aam/model_builder.h"
#include "aam/model_io.h"
#include "aam/warp.h"
#include "data_sets.h"
#include "test_support.h"

using namespace aam;
namespace fs = std::filesystem;

namespace {

std::string g_data;


struct HeldOutError {
  double shape_residual = 0;    // mean ‖s − ŝ‖² / ‖s − s̄‖²
  double texture_residual = 0;  // mean ‖g − ĝ‖² / ‖g − ḡ‖²
  double point_error = 0;       // mean point distance of ŝ / normalising distance
};

HeldOutError held_out_error(const Model& m, const std::vector<TrainingImage>& images) {
  HeldOutError e;
  for (const auto& im : images) {
    const cv::Mat img = cv::imread(im.image_path);
    const FaceProjection p = project_face(m, img, PixelLayout::bgr(), im.shape);
    const Shape aligned = p.pose.apply(im.shape);
    Eigen::VectorXf g(3 * m.pixel_count());
    sample_rgb(*m.texture_frame, im.shape, img, PixelLayout::bgr(), g.data());
    const Shape s_hat = m.shape_instance(p.rho);
    const Eigen::VectorXf g_hat = m.texture_instance(p.rho);
    e.shape_residual += (flat(aligned) - flat(s_hat)).squaredNorm() / (flat(aligned) - m.shape.mean).squaredNorm();
    e.texture_residual += (g - g_hat).squaredNorm() / (g - m.texture.mean).squaredNorm();
    e.point_error += normalised_error(*m.scheme, p.pose.inverse().apply(s_hat), im.shape);
  }
  const double n = static_cast<double>(images.size());
  e.shape_residual /= n, e.texture_residual /= n, e.point_error /= n;
  return e;
}

// Trains on `train` and checks (and prints) how well the model reconstructs
// the images of `held`.
void expect_reconstructs(const std::string& what, const LandmarkScheme& scheme, const std::vector<TrainingImage>& train,
                         const std::vector<TrainingImage>& held) {
  const Model m = build_model(scheme, train, TrainingOptions{});
  const HeldOutError e = held_out_error(m, held);
  std::printf("[ figure ] %s: %d shape / %d texture / %d appearance modes; held-out residual shape %.3f, "
              "texture %.3f; reconstructed points %.4f of the normalising distance\n",
              what.c_str(), m.shape.modes(), m.texture.modes(), m.combined.modes(), e.shape_residual,
              e.texture_residual, e.point_error);
  EXPECT_LT(e.shape_residual, 0.25);
  EXPECT_LT(e.texture_residual, 0.6);
  EXPECT_LT(e.point_error, 0.05);
}

}  // namespace

TEST(DataTraining, ImmModelReconstructsUnseenPeople) {
  const LandmarkScheme& scheme = scheme_by_name("imm58");
  const auto all = testing_support::load_annotated(g_data + "/imm_face_db", "", scheme);
  ASSERT_EQ(all.size(), 192u);
  // Images are named PP-Tg: persons 01-26 train, 27-32 are held back.
  std::vector<TrainingImage> train, held;
  for (const auto& im : all) (std::stoi(file_stem(im.image_path).substr(0, 2)) <= 26 ? train : held).push_back(im);
  expect_reconstructs("imm58, 26 people, 6 unseen", scheme, train, held);
}

TEST(DataTraining, HelenModelReconstructsUnseenPeople) {
  const LandmarkScheme& scheme = scheme_by_name("ibug68");
  const auto all = testing_support::load_annotated(g_data + "/ibug_300w_helen_testset", "", scheme);
  ASSERT_EQ(all.size(), 250u);
  const std::vector<TrainingImage> train(all.begin(), all.begin() + 200), held(all.begin() + 200, all.end());
  expect_reconstructs("ibug68, 200 HELEN images, 50 unseen", scheme, train, held);
}

TEST(DataTraining, FullHelenSetTrainingTimeAndSize) {
  const LandmarkScheme& scheme = scheme_by_name("ibug68");
  const auto all = testing_support::load_annotated(g_data + "/ibug_300w_helen_testset", "", scheme);
  testing_support::TempDir tmp;
  const auto t0 = std::chrono::steady_clock::now();
  const Model m = build_model(scheme, all, TrainingOptions{});
  save_model(m, tmp.file("helen.aam"));
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const double mb = static_cast<double>(fs::file_size(tmp.file("helen.aam"))) / (1 << 20);
  std::printf("[ figure ] training on the 250-image HELEN set: %.1f s, model %.1f MB (targets: < 60 s, < 10 MB)\n",
              seconds, mb);
  const auto t1 = std::chrono::steady_clock::now();
  const Model loaded = load_model(tmp.file("helen.aam"));
  std::printf("[ figure ] loading it: %.1f ms\n",
              std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t1).count());
  EXPECT_EQ(loaded.reference_frame.id(), m.reference_frame.id());
}

int main(int argc, char** argv) {
  ::testing::InitGoogleTest(&argc, argv);
  g_data = testing_support::require_shared_data({"imm_face_db", "ibug_300w_helen_testset"});
  return RUN_ALL_TESTS();
}
