#include "aam/pca.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <stdexcept>

namespace aam {
namespace {

int modes_to_keep(const Eigen::VectorXd& eigenvalues_desc, double total, const ModeSelection& sel) {
  int available = 0;
  // Directions with no variance (beyond round-off) are not modes.
  const double floor = 1e-12 * std::max(total, 1e-300);
  while (available < eigenvalues_desc.size() && eigenvalues_desc[available] > floor) ++available;
  int keep = available;
  if (sel.variance_fraction > 0 && sel.variance_fraction < 1.0) {
    double acc = 0;
    keep = 0;
    while (keep < available && acc < sel.variance_fraction * total) acc += eigenvalues_desc[keep++];
  }
  if (sel.max_modes > 0) keep = std::min(keep, sel.max_modes);
  return keep;
}

PcaResult pca_centred(const Eigen::MatrixXd& centred, const ModeSelection& selection) {
  const Eigen::Index n = centred.rows(), d = centred.cols();
  if (n < 2) throw std::invalid_argument("PCA needs at least two samples");
  const double norm = 1.0 / static_cast<double>(n - 1);
  PcaResult r;
  Eigen::VectorXd eigenvalues;
  Eigen::MatrixXd directions;
  if (n < d) {
    // Eigenvectors v of the Gram matrix X Xᵀ give the principal directions Xᵀ v.
    const Eigen::MatrixXd gram = (centred * centred.transpose()) * norm;
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(gram);
    eigenvalues = eig.eigenvalues().reverse();
    directions = eig.eigenvectors().rowwise().reverse();
    r.total_variance = gram.trace();
  } else {
    const Eigen::MatrixXd cov = (centred.transpose() * centred) * norm;
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(cov);
    eigenvalues = eig.eigenvalues().reverse();
    directions = eig.eigenvectors().rowwise().reverse();
    r.total_variance = cov.trace();
  }
  const int keep = modes_to_keep(eigenvalues, r.total_variance, selection);
  r.variances = eigenvalues.head(keep);
  if (n < d) {
    r.basis = centred.transpose() * directions.leftCols(keep);
    for (int k = 0; k < keep; ++k) r.basis.col(k).normalize();
  } else {
    r.basis = directions.leftCols(keep);
  }
  return r;
}

}  // namespace

PcaResult pca(const Eigen::MatrixXd& samples, const ModeSelection& selection) {
  const Eigen::VectorXd mean = samples.colwise().mean().transpose();
  PcaResult r = pca_centred(samples.rowwise() - mean.transpose(), selection);
  r.mean = mean;
  return r;
}

PcaResult pca_zero_mean(const Eigen::MatrixXd& samples, const ModeSelection& selection) {
  PcaResult r = pca_centred(samples, selection);
  r.mean = Eigen::VectorXd::Zero(samples.cols());
  return r;
}

}  // namespace aam
