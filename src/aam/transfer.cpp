#include "aam/transfer.h"

#include <cmath>

namespace aam {

TransferMatrix::TransferMatrix(std::shared_ptr<const Model> source, std::shared_ptr<const Model> target, double alpha)
    : source_(std::move(source)), target_(std::move(target)) {
  if (!source_ || !target_) throw std::invalid_argument("expression transfer needs a source and a target model");
  std::string why;
  if (!compatible(*source_, *target_, &why)) throw IncompatibleModels("cannot transfer between these models: " + why);
  const Model& s = *source_;
  const Model& t = *target_;
  // Y = blockdiag(Φ_s, Φ_t) Φ_c; its blocks multiply without the dense Y.
  const int ks = s.shape.modes(), kts = s.texture.modes(), kst = t.shape.modes(), ktt = t.texture.modes();
  const Eigen::MatrixXd cs_shape = s.combined.basis.topRows(ks), cs_tex = s.combined.basis.bottomRows(kts);
  const Eigen::MatrixXd ct_shape = t.combined.basis.topRows(kst), ct_tex = t.combined.basis.bottomRows(ktt);
  // Y_tᵀ Y_s = Φ_c,tᵀ blockdiag(Φ_s,tᵀ Φ_s,s, Φ_t,tᵀ Φ_t,s) Φ_c,s
  const Eigen::MatrixXd shape_cross = t.shape.basis.transpose() * s.shape.basis;
  const Eigen::MatrixXd texture_cross = (t.texture.basis.transpose() * s.texture.basis).cast<double>();
  const Eigen::MatrixXd yt_ys =
      ct_shape.transpose() * shape_cross * cs_shape + ct_tex.transpose() * texture_cross * cs_tex;

  const int n2 = 2 * s.point_count(), m3 = 3 * s.pixel_count();
  ys_.resize(n2 + m3, s.appearance_modes());
  ys_.topRows(n2) = (s.shape.basis * cs_shape).cast<float>();
  ys_.bottomRows(m3) = s.texture.basis * cs_tex.cast<float>();
  projected_.resize(n2 + m3, s.appearance_modes());
  projected_.topRows(n2) = (t.shape.basis * (ct_shape * yt_ys)).cast<float>();
  projected_.bottomRows(m3) = t.texture.basis * (ct_tex * yt_ys).cast<float>();
  target_mean_ = t.appearance_mean().cast<float>();
  set_alpha(alpha);
}

void TransferMatrix::set_alpha(double alpha) {
  if (!(alpha >= 0.0 && alpha <= 1.0)) throw std::invalid_argument("alpha must be between 0 and 1");
  alpha_ = alpha;
  const float a = static_cast<float>(alpha);
  m_ = a * ys_ + (1.0f - a) * projected_;
}

void TransferMatrix::transfer(const Eigen::VectorXd& source_params, Eigen::VectorXf& y) const {
  if (source_params.size() != m_.cols())
    throw std::invalid_argument("the source parameters do not belong to the source model");
  y.resize(m_.rows());
  y.noalias() = m_ * source_params.cast<float>();
}

void TransferMatrix::synthesise(const Eigen::VectorXd& source_params, Shape& shape, Eigen::VectorXf& texture) const {
  transfer(source_params, y_);
  const Model& t = *target_;
  const int n2 = 2 * t.point_count(), m3 = 3 * t.pixel_count();
  shape.resize(t.point_count(), 2);
  flat(shape) = ((target_mean_.head(n2) + y_.head(n2)) / static_cast<float>(t.frame.shape_weight)).cast<double>();
  texture.resize(m3);
  texture.noalias() = target_mean_.tail(m3) + y_.tail(m3);
}

}  // namespace aam
