// Principal component analysis of a set of sample vectors.
#pragma once

#include <Eigen/Core>

namespace aam {

// How many modes to keep: at most `max_modes` (when > 0), and no more than
// needed to explain `variance_fraction` of the total variance (when in (0, 1]).
struct ModeSelection {
  int max_modes = 0;
  double variance_fraction = 0.98;

  static ModeSelection count(int n) { return {n, 1.0}; }
  static ModeSelection fraction(double f) { return {0, f}; }
};

struct PcaResult {
  Eigen::VectorXd mean;
  Eigen::MatrixXd basis;      // dimension × modes, orthonormal columns
  Eigen::VectorXd variances;  // per mode, decreasing
  double total_variance = 0;  // of the samples, over all directions

  double explained_fraction() const {
    return total_variance > 0 ? variances.sum() / total_variance : 1.0;
  }
};

// Samples are the rows of `samples`. Works through the Gram matrix when there
// are fewer samples than dimensions (the usual case for textures).
PcaResult pca(const Eigen::MatrixXd& samples, const ModeSelection& selection);

// PCA of samples whose mean is known to be zero (e.g. parameter vectors).
PcaResult pca_zero_mean(const Eigen::MatrixXd& samples, const ModeSelection& selection);

}  // namespace aam
