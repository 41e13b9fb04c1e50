#include "aam/quantised_matrix.h"

#include <cmath>
#include <stdexcept>

#include "aam/simd_clones.h"

// The two products are also compiled for AVX2 (AAM_WITH_AVX2_CLONE): eight
// 16-bit values widened and converted a step instead of four, which makes
// them faster than the float products even when the matrix is in the cache.

namespace aam {

QuantisedMatrix::QuantisedMatrix(const Eigen::Ref<const Eigen::MatrixXf>& m)
    : rows_(m.rows()), cols_(m.cols()), values_(static_cast<size_t>(m.size())), step_(static_cast<size_t>(m.cols())) {
  if (!m.allFinite()) throw std::invalid_argument("quantised matrix: a value is not finite");
  for (Eigen::Index j = 0; j < cols_; ++j) {
    const float largest = m.col(j).cwiseAbs().maxCoeff();
    // A zero column keeps step 0 and stores zeros.
    const float step = largest > 0 ? largest / 32767.0f : 0.0f;
    step_[static_cast<size_t>(j)] = step;
    // Rounded half away from zero by hand rather than by std::lround, a
    // library call per entry: set_alpha() quantises the transfer's 1.2
    // million entries again at every change of alpha, which a controlled
    // property may make on every frame. |m / step| <= 32767 by the choice
    // of step, so the sum cannot leave int16's range.
    const float inverse = step > 0 ? 1.0f / step : 0.0f;
    const float* in = m.col(j).data();
    int16_t* out = values_.data() + j * rows_;
#pragma omp simd
    for (Eigen::Index i = 0; i < rows_; ++i) {
      const float v = in[i] * inverse;
      out[i] = static_cast<int16_t>(v + (v >= 0.0f ? 0.5f : -0.5f));
    }
  }
}

AAM_WITH_AVX2_CLONE void QuantisedMatrix::multiply_add(const float* x, float* y) const {
  // Four columns a pass, so that y (in the cache) is read and written a
  // quarter as often as the matrix columns stream by.
  const Eigen::Index n = rows_;
  Eigen::Index j = 0;
  for (; j + 4 <= cols_; j += 4) {
    const float c0 = x[j] * step_[j], c1 = x[j + 1] * step_[j + 1], c2 = x[j + 2] * step_[j + 2],
                c3 = x[j + 3] * step_[j + 3];
    const int16_t* q0 = values_.data() + j * n;
    const int16_t* q1 = q0 + n;
    const int16_t* q2 = q1 + n;
    const int16_t* q3 = q2 + n;
#pragma omp simd
    for (Eigen::Index i = 0; i < n; ++i)
      y[i] += c0 * static_cast<float>(q0[i]) + c1 * static_cast<float>(q1[i]) + c2 * static_cast<float>(q2[i]) +
              c3 * static_cast<float>(q3[i]);
  }
  for (; j < cols_; ++j) {
    const float c = x[j] * step_[j];
    const int16_t* q = values_.data() + j * n;
#pragma omp simd
    for (Eigen::Index i = 0; i < n; ++i) y[i] += c * static_cast<float>(q[i]);
  }
}

AAM_WITH_AVX2_CLONE void QuantisedMatrix::transpose_multiply(const float* x, float* y) const {
  const Eigen::Index n = rows_;
  for (Eigen::Index j = 0; j < cols_; ++j) {
    const int16_t* q = values_.data() + j * n;
    float sum = 0;
#pragma omp simd reduction(+ : sum)
    for (Eigen::Index i = 0; i < n; ++i) sum += static_cast<float>(q[i]) * x[i];
    y[j] = sum * step_[j];
  }
}

double QuantisedMatrix::product_error_bound(const float* x) const {
  double bound = 0;
  for (Eigen::Index j = 0; j < cols_; ++j) bound += 0.5 * std::abs(static_cast<double>(x[j])) * step_[j];
  return bound;
}

}  // namespace aam
