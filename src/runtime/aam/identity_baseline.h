// The identity baseline of a tracked person (docs/method.md, section 2,
// "Identity baseline"): what a generic source model's appearance parameters
// hold of the person rather than of the expression, subtracted before
// transfer.
#pragma once

#include <Eigen/Core>
#include <vector>

namespace aam {

// ρ̄_s, the per-parameter median of a track's first `frames` appearance
// parameter vectors ρ_s.
// A median and not a mean: people do not start a recording neutral on cue
// (the Talking Face man laughs through frames 30 to 90 of his first 100),
// and a mean holds a share of every such expression, which subtraction then
// turns into its opposite (a pursed mouth on every neutral frame). The median
// is the neutral face as long as the person is neutral for more than half of
// the frames learnt from.
class IdentityBaseline {
 public:
  // Samples kept at most: beyond, every k-th frame is kept, so that a long
  // learning window costs bounded memory (this many vectors) and time.
  static constexpr int kMaxSamples = 1000;

  // `frames` > 0: frames of the track learnt from.
  explicit IdentityBaseline(int frames = 1);

  // Learns from one more frame while the window lasts; afterwards a no-op.
  void add(const Eigen::VectorXd& rho);
  // The baseline so far (empty before the first frame).
  const Eigen::VectorXd& value() const { return median_; }
  // Frames learnt from so far (at most `frames`).
  int frames_seen() const { return seen_; }
  bool learning() const { return seen_ < frames_; }

 private:
  int frames_ = 1;
  int stride_ = 1;  // every stride-th frame is kept
  int seen_ = 0;
  int kept_ = 0;
  Eigen::MatrixXd samples_;  // one column per kept frame
  Eigen::VectorXd median_;
  std::vector<double> scratch_;
};

}  // namespace aam
