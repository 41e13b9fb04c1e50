#include "aam/transfer.h"

#include <cmath>

namespace aam {

TransferMatrix::TransferMatrix(std::shared_ptr<const Model> source_model, std::shared_ptr<const Model> target_model,
                               double alpha)
    : source_(std::move(source_model)), target_(std::move(target_model)) {
  if (!source_ || !target_) throw std::invalid_argument("expression transfer needs a source and a target model");
  std::string why;
  if (!compatible(*source_, *target_, &why)) throw IncompatibleModels("cannot transfer between these models: " + why);
  const Model& source = *source_;
  const Model& target = *target_;
  // Y = blockdiag(Φ_shape, Φ_texture) Φ_c; its blocks multiply without the
  // dense Y. The combined basis's rows for the shape and for the texture:
  const Eigen::MatrixXd source_c_shape = source.combined.basis.topRows(source.shape.modes());
  const Eigen::MatrixXd source_c_texture = source.combined.basis.bottomRows(source.texture.modes());
  const Eigen::MatrixXd target_c_shape = target.combined.basis.topRows(target.shape.modes());
  const Eigen::MatrixXd target_c_texture = target.combined.basis.bottomRows(target.texture.modes());
  // Y_tᵀ Y_s = Φ_c,tᵀ blockdiag(Φ_shape,tᵀ Φ_shape,s, Φ_texture,tᵀ Φ_texture,s) Φ_c,s
  const Eigen::MatrixXd shape_cross = target.shape.basis.transpose() * source.shape.basis;
  const Eigen::MatrixXd texture_cross = (target.texture.basis.transpose() * source.texture.basis).cast<double>();
  const Eigen::MatrixXd yt_ys = target_c_shape.transpose() * shape_cross * source_c_shape +
                                target_c_texture.transpose() * texture_cross * source_c_texture;

  const int n2 = 2 * source.point_count(), m3 = 3 * source.pixel_count();
  ys_.resize(n2 + m3, source.appearance_modes());
  ys_.topRows(n2) = (source.shape.basis * source_c_shape).cast<float>();
  ys_.bottomRows(m3) = source.texture.basis * source_c_texture.cast<float>();
  projected_.resize(n2 + m3, source.appearance_modes());
  projected_.topRows(n2) = (target.shape.basis * (target_c_shape * yt_ys)).cast<float>();
  projected_.bottomRows(m3) = target.texture.basis * (target_c_texture * yt_ys).cast<float>();
  target_mean_ = target.appearance_mean().cast<float>();
  set_alpha(alpha);
}

void TransferMatrix::set_alpha(double alpha) {
  if (!(alpha >= 0.0 && alpha <= 1.0)) throw std::invalid_argument("alpha must be between 0 and 1");
  alpha_ = alpha;
  const float a = static_cast<float>(alpha);
  m_ = a * ys_ + (1.0f - a) * projected_;
  const Eigen::Index m3 = 3 * target_->pixel_count();
  texture_rows_ = QuantisedMatrix(m_.bottomRows(m3));
}

void TransferMatrix::transfer(const Eigen::VectorXd& rho_s, Eigen::VectorXf& y) const {
  if (rho_s.size() != m_.cols())
    throw std::invalid_argument("the source parameters do not belong to the source model");
  y.resize(m_.rows());
  y.noalias() = m_ * rho_s.cast<float>();
}

void TransferMatrix::synthesise(const Eigen::VectorXd& rho_s, Shape& shape, Eigen::VectorXf& texture) const {
  if (rho_s.size() != m_.cols())
    throw std::invalid_argument("the source parameters do not belong to the source model");
  const Model& target = *target_;
  const int n2 = 2 * target.point_count(), m3 = 3 * target.pixel_count();
  rho_ = rho_s.cast<float>();
  y_.noalias() = m_.topRows(n2) * rho_;
  shape.resize(target.point_count(), 2);
  flat(shape) = ((target_mean_.head(n2) + y_) / static_cast<float>(target.reference_frame.shape_weight)).cast<double>();
  texture = target_mean_.tail(m3);
  texture_rows_.multiply_add(rho_.data(), texture.data());
}

double TransferMatrix::texture_error_bound(const Eigen::VectorXd& rho_s) const {
  const Eigen::VectorXf rho = rho_s.cast<float>();
  return texture_rows_.product_error_bound(rho.data());
}

}  // namespace aam
