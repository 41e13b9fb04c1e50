#include "aam/identity_baseline.h"

#include <algorithm>
#include <stdexcept>

namespace aam {

IdentityBaseline::IdentityBaseline(int frames) : frames_(frames) {
  if (frames < 1) throw std::invalid_argument("an identity baseline learns from at least one frame");
  stride_ = (frames + kMaxSamples - 1) / kMaxSamples;
}

void IdentityBaseline::add(const Eigen::VectorXd& rho) {
  if (!learning()) return;
  if (seen_ > 0 && rho.size() != median_.size())
    throw std::invalid_argument("identity baseline: appearance parameter vectors ρ of different sizes");
  const bool kept = seen_ % stride_ == 0;
  ++seen_;
  if (!kept) return;
  if (samples_.cols() == 0) samples_.resize(rho.size(), std::min(frames_, kMaxSamples));
  samples_.col(kept_++) = rho;
  median_.resize(rho.size());
  scratch_.resize(kept_);
  const size_t half = kept_ / 2;
  for (Eigen::Index i = 0; i < samples_.rows(); ++i) {
    for (int j = 0; j < kept_; ++j) scratch_[j] = samples_(i, j);
    std::nth_element(scratch_.begin(), scratch_.begin() + half, scratch_.end());
    double m = scratch_[half];
    if (kept_ % 2 == 0)  // the mean of the two middle values
      m = (m + *std::max_element(scratch_.begin(), scratch_.begin() + half)) / 2;
    median_[i] = m;
  }
}

}  // namespace aam
