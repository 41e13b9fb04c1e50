// Summary statistics of per-frame figures (errors, milliseconds), shared by
// aamtool's reports, the data tests and the benchmarks.
#pragma once

#include <algorithm>
#include <cmath>
#include <vector>

namespace aam {

// The p-th percentile (0..100) of `values`, nearest rank; 0 for none.
inline double percentile(std::vector<double> values, double p) {
  if (values.empty()) return 0;
  std::sort(values.begin(), values.end());
  const size_t rank = static_cast<size_t>(std::ceil(p / 100.0 * values.size()));
  return values[std::min(values.size() - 1, rank == 0 ? 0 : rank - 1)];
}

}  // namespace aam
