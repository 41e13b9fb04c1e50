// Linear expression transfer between two appearance models (docs/method.md,
// section 2, "Linear transfer"): the source's tracked appearance
// ŷ_s = Y_s ρ_s is mapped onto the target by y* = (Q_t + α(I − Q_t)) ŷ_s,
// computed as y* = M ρ_s with
//   M = α Y_s + (1 − α) Y_t (Y_tᵀ Y_s),
// precomputed once per (source, target, α). The n × n projectors are never
// formed. The synthesised target appearance is ȳ_t + y*.
// Here the subscripts s and t are the source and the target, as in the paper;
// in model.h, Φ_s and Φ_t are a model's shape and texture bases. The code
// spells the models out (`source`, `target`) and keeps `shape`/`texture`.
#pragma once

#include <memory>
#include <stdexcept>

#include "aam/model.h"
#include "aam/quantised_matrix.h"

namespace aam {

// A source and target that cannot exchange appearance vectors.
class IncompatibleModels : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

class TransferMatrix {
 public:
  // Throws IncompatibleModels when the models do not share scheme and frame,
  // std::invalid_argument when α is outside [0, 1].
  TransferMatrix(std::shared_ptr<const Model> source_model, std::shared_ptr<const Model> target_model, double alpha);

  // Recomputes M by mixing the stored Y_s and Y_t (Y_tᵀ Y_s): no products.
  void set_alpha(double alpha);
  double alpha() const { return alpha_; }

  // y* = M ρ_s (dimension 2n + 3m), ρ_s the source's appearance parameters
  // (less its identity baseline, when it has one: FaceSwapper).
  void transfer(const Eigen::VectorXd& rho_s, Eigen::VectorXf& y) const;
  // The synthesised target: ȳ_t + y*, split into the shape (reference frame)
  // and the texture (3m values). The texture comes from M's texture rows held
  // as 16-bit integers (QuantisedMatrix): it differs from transfer()'s by at
  // most texture_error_bound(ρ_s), far below an 8-bit level.
  void synthesise(const Eigen::VectorXd& rho_s, Shape& shape, Eigen::VectorXf& texture) const;

  const Model& source() const { return *source_; }
  const Model& target() const { return *target_; }
  const std::shared_ptr<const Model>& target_model() const { return target_; }
  const Eigen::MatrixXf& matrix() const { return m_; }
  // The largest difference synthesise()'s texture can have from ȳ_t + y*.
  double texture_error_bound(const Eigen::VectorXd& rho_s) const;

 private:
  std::shared_ptr<const Model> source_, target_;
  double alpha_ = 0.6;
  Eigen::MatrixXf ys_;         // Y_s
  Eigen::MatrixXf projected_;  // Y_t (Y_tᵀ Y_s)
  Eigen::MatrixXf m_;          // M
  QuantisedMatrix texture_rows_;  // M's last 3m rows, for synthesise()
  Eigen::VectorXf target_mean_;
  mutable Eigen::VectorXf y_, rho_;
};

}  // namespace aam
