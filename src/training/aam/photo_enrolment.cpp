#include "aam/photo_enrolment.h"

#include <algorithm>
#include <cmath>
#include <random>
#include <stdexcept>
#include <string>

#include "aam/enrolment.h"
#include "aam/tracker.h"
#include "aam/warp.h"

namespace aam {

ExpressionSpace pooled_expression_space(const std::vector<std::shared_ptr<const Model>>& people, double fraction,
                                        int max_modes) {
  if (people.empty()) throw std::invalid_argument("pooled_expression_space: no person models");
  for (const auto& p : people) {
    std::string why;
    if (!p || !compatible(*people.front(), *p, &why))
      throw std::invalid_argument("pooled_expression_space: the person models differ: " + why);
  }
  const Model& first = *people.front();
  // Each person's appearance covariance is Y Λ Yᵀ (Y its appearance basis, Λ
  // the variances of its appearance parameters): the factor F = Y Λ^½ holds
  // it in a few columns. Stacked with 1/√P, FFᵀ is the average covariance,
  // and the small Gram matrix FᵀF gives its principal directions (F v / σ)
  // without forming the (2n+3m)² covariance.
  Eigen::Index columns = 0;
  for (const auto& p : people) columns += p->appearance_modes();
  Eigen::MatrixXd F(first.appearance_dimension(), columns);
  Eigen::Index at = 0;
  const double share = 1 / std::sqrt(static_cast<double>(people.size()));
  for (const auto& p : people) {
    const int k = p->appearance_modes();
    F.middleCols(at, k) = p->appearance_basis() * (share * p->combined.variances.cwiseSqrt()).asDiagonal();
    at += k;
  }
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(F.transpose() * F);
  if (eig.info() != Eigen::Success) throw std::runtime_error("pooled_expression_space: no eigen-decomposition");
  // Eigen sorts ascending; the largest first here.
  const Eigen::VectorXd lambda = eig.eigenvalues().reverse().cwiseMax(0.0);
  const Eigen::MatrixXd V = eig.eigenvectors().rowwise().reverse();
  const double total = lambda.sum();
  if (!(total > 0)) throw std::invalid_argument("pooled_expression_space: the person models have no variation");
  int k = 0;
  for (double sum = 0; k < std::min<int>(max_modes, static_cast<int>(lambda.size())) && sum < fraction * total; ++k)
    sum += lambda[k];
  ExpressionSpace space;
  // F v is the direction at one standard deviation (‖F v‖² = λ).
  const Eigen::MatrixXd modes = F * V.leftCols(k);
  const int n2 = 2 * first.point_count();
  space.shape = modes.topRows(n2) / first.reference_frame.shape_weight;  // y's shape part is w·s
  space.texture = modes.bottomRows(modes.rows() - n2).cast<float>();
  space.variances = lambda.head(k);
  space.total_variance = total;
  return space;
}

PhotoFace fit_photo(std::shared_ptr<const Model> generic, const cv::Mat& photo_bgr) {
  // A still picture, fitted as the scene of an expression transfer is
  // (FaceSwapper::set_scene). Unlike there, the fit must reach the learnt
  // threshold itself: it becomes a person's identity.
  Tracker tracker(generic, still_picture_options());
  const TrackResult& r = tracker.detect_and_fit(photo_bgr, PixelLayout::bgr());
  PhotoFace face;
  face.threshold = tracker.threshold();
  face.quality = r.quality;
  face.found = r.tracked && r.quality >= tracker.threshold();
  if (r.tracked) face.landmarks = r.landmarks;
  return face;
}

std::vector<LabelledImage> expression_renderings(const Model& frame_model, const ExpressionSpace& space,
                                                 const cv::Mat& photo_bgr, const Shape& face,
                                                 const PhotoRenderingOptions& options) {
  const TextureFrame& texture_frame = *frame_model.texture_frame;
  if (space.shape.rows() != 2 * frame_model.point_count() || space.texture.rows() != 3 * texture_frame.pixel_count())
    throw std::invalid_argument("expression_renderings: the expression space is not in the model's frame");
  if (photo_bgr.type() != CV_8UC3) throw std::invalid_argument("expression_renderings: the photo must be 8-bit BGR");
  const Similarity2 to_reference = alignment_to_reference(frame_model.reference_frame, face);
  const Similarity2 to_photo = to_reference.inverse();
  const Eigen::VectorXd shape0 = flat(to_reference.apply(face));
  Eigen::VectorXf texture0(3 * texture_frame.pixel_count());
  sample_rgb(texture_frame, face, photo_bgr, PixelLayout::bgr(), texture0.data());

  std::mt19937 random(options.seed);
  std::normal_distribution<double> normal;
  std::vector<LabelledImage> out;
  Eigen::VectorXd z(space.modes());
  for (int i = 0; i < options.count; ++i) {
    z.setZero();
    if (i > 0)
      for (int k = 0; k < z.size(); ++k) z[k] = std::clamp(normal(random), -options.limit_sd, options.limit_sd);
    const Shape shape = to_photo.apply(shape_from_flat(shape0 + space.shape * z));
    const Eigen::VectorXf texture = (texture0 + space.texture * z.cast<float>()).cwiseMax(0.f).cwiseMin(1.f);
    LabelledImage picture{photo_bgr.clone(), shape};
    // The photo's own face is drawn too (i = 0): every picture has been
    // through the same warps, so that the model does not learn the first
    // picture's sharpness as a mode.
    render_texture(texture_frame, texture.data(), shape, picture.image, PixelLayout::bgr());
    out.push_back(std::move(picture));
  }
  return out;
}

ModelTrainingOptions photo_training_options(const Model& generic) {
  ModelTrainingOptions o = person_training_options(generic);
  o.choose_shape_modes = false;
  o.appearance.shape_modes = ModeSelection::fraction(0.98);
  // The pictures' eyes are the photo's one eye, warped and given the
  // generic model's texture changes: no texture of this person's eye
  // closing to learn (and the IMM photo's eyes read 0.84 with one learnt
  // from them, 0.88 without: docs/results.md, "Enrolled targets").
  o.appearance.eye_textures = false;
  return o;
}

}  // namespace aam
