// Summary statistics of per-frame figures (errors, milliseconds) and of
// training measurements, shared by the training library, aamtool's reports,
// the data tests and the benchmarks.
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

// The median of `values`: for an even count, the upper of the two middle
// values (what the fitting training's calibrations were learnt with); 0 for
// none.
inline double median(std::vector<double> values) {
  if (values.empty()) return 0;
  const auto middle = values.begin() + static_cast<long>(values.size() / 2);
  std::nth_element(values.begin(), middle, values.end());
  return *middle;
}

}  // namespace aam
