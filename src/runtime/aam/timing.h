// Milliseconds between steady-clock instants, for the per-frame timings the
// tracker, compositor and face swapper report.
#pragma once

#include <chrono>

namespace aam {

inline double ms_between(std::chrono::steady_clock::time_point a, std::chrono::steady_clock::time_point b) {
  return std::chrono::duration<double, std::milli>(b - a).count();
}

inline double ms_since(std::chrono::steady_clock::time_point t0) {
  return ms_between(t0, std::chrono::steady_clock::now());
}

}  // namespace aam
