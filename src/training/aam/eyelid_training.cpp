#include "aam/eyelid_training.h"

#include <Eigen/Cholesky>
#include <algorithm>
#include <atomic>
#include <cmath>
#include <mutex>
#include <opencv2/core.hpp>
#include <random>
#include <stdexcept>

#include "aam/parallel.h"

namespace aam {

namespace {
constexpr double kLeastSamples = 200;
// Openings are counted in bins of this fraction of the mean, the last one
// holding all eyes opened this many times the mean or more.
constexpr double kOpeningBin = 0.1;
constexpr int kOpeningBins = 20;
}  // namespace

std::vector<double> eye_opening_weights(const std::vector<TrainingImage>& images, const EyelidPoints& lids,
                                        double max_weight) {
  std::vector<double> weights(images.size(), 1.0);
  if (images.empty() || max_weight <= 1) return weights;
  std::vector<double> openings;
  double mean = 0;
  for (const TrainingImage& image : images) mean += openings.emplace_back(eyes_opening(image.shape, lids));
  mean /= static_cast<double>(images.size());
  if (!(mean > 0)) return weights;
  std::vector<int> bin_of(images.size()), counts(kOpeningBins, 0);
  for (size_t i = 0; i < images.size(); ++i) {
    const double bin = std::floor(openings[i] / mean / kOpeningBin);
    bin_of[i] = static_cast<int>(std::clamp(std::isfinite(bin) ? bin : 0.0, 0.0, kOpeningBins - 1.0));
    ++counts[static_cast<size_t>(bin_of[i])];
  }
  const int commonest = *std::max_element(counts.begin(), counts.end());
  for (size_t i = 0; i < images.size(); ++i)
    weights[i] = std::min(max_weight, static_cast<double>(commonest) / counts[static_cast<size_t>(bin_of[i])]);
  return weights;
}

EyelidModel train_eyelids(const LandmarkScheme& scheme, const std::vector<TrainingImage>& images,
                          const EyelidTrainingOptions& options) {
  EyelidPoints lids;
  if (!eyelid_points(scheme, lids)) return {};
  if (options.stage_ranges.empty() || options.samples < 1) throw std::invalid_argument("no eyelid samples to learn from");
  for (double r : options.stage_ranges)
    if (!(r > 0)) throw std::invalid_argument("an eyelid stage's range must be positive");
  if (!(options.max_opening_weight >= 1)) throw std::invalid_argument("the eyelids' largest opening weight must be 1 or more");
  const std::vector<double> weights = eye_opening_weights(images, lids, options.max_opening_weight);
  constexpr int n = EyelidLayout::features + 1;  // with the bias
  const size_t stages = options.stage_ranges.size();
  // The normal equations of every stage's and lid point's regression,
  // summed image by image.
  std::vector<Eigen::MatrixXd> gram(stages * kEyelidPoints, Eigen::MatrixXd::Zero(n, n));
  std::vector<Eigen::VectorXd> moment(stages * kEyelidPoints, Eigen::VectorXd::Zero(n));
  std::vector<long> counts(stages * kEyelidPoints, 0);  // samples, unweighted
  std::mutex sums;
  std::atomic<int> done{0};
  const int count = static_cast<int>(images.size());
  parallel_for(
      count,
      [&](int i) {
        const cv::Mat image = read_training_image(images[static_cast<size_t>(i)]);
        // Each image draws its own displacements: the result does not
        // depend on the order the threads take the images in.
        std::mt19937 rng(options.seed * 7919u + static_cast<unsigned>(i));
        std::uniform_real_distribution<double> unit(-1, 1);
        std::vector<Eigen::MatrixXd> g(gram.size(), Eigen::MatrixXd::Zero(n, n));
        std::vector<Eigen::VectorXd> m(moment.size(), Eigen::VectorXd::Zero(n));
        std::vector<long> c(counts.size(), 0);
        const double weight = weights[static_cast<size_t>(i)];
        Eigen::VectorXf f(n);
        EyeRegion region;
        for (int copy = 0; copy < (options.mirror ? 2 : 1); ++copy) {
          cv::Mat picture = image;
          Shape truth = images[static_cast<size_t>(i)].shape;
          if (copy == 1) {
            cv::flip(image, picture, 1);
            truth = mirror_shape(scheme, truth, image.cols);
          }
          if (!region.build(picture, PixelLayout::bgr(), truth, lids)) continue;
          for (size_t s = 0; s < stages; ++s)
            for (int k = 0; k < kEyelidPoints; ++k) {
              const EyelidPoint& lid = lids[static_cast<size_t>(k)];
              const Eigen::Vector2d along = eye_axis(truth, lid);
              for (int r = 0; r < options.samples; ++r) {
                const double turn = 0.08 * unit(rng), spacing = region.spacing() * (1 + 0.05 * unit(rng));
                const double across = options.stage_ranges[s] * unit(rng), sideways = 1.5 * unit(rng);
                const Eigen::Vector2d axis(along.x() * std::cos(turn) - along.y() * std::sin(turn),
                                           along.x() * std::sin(turn) + along.y() * std::cos(turn));
                const Eigen::Vector2d normal = lid_normal(along);
                const Eigen::Vector2d at = truth.row(lid.point).transpose() +
                                           region.spacing() * (across * normal + sideways * along);
                region.features_at(at, axis, spacing, f.data());
                f(n - 1) = 1;
                const Eigen::VectorXd x = f.cast<double>();
                const size_t j = s * kEyelidPoints + static_cast<size_t>(k);
                g[j].selfadjointView<Eigen::Lower>().rankUpdate(x, weight);
                m[j] -= weight * across * x;  // the step back to the lid
                ++c[j];
              }
            }
        }
        {
          std::lock_guard<std::mutex> lock(sums);
          for (size_t j = 0; j < gram.size(); ++j) gram[j] += g[j], moment[j] += m[j], counts[j] += c[j];
        }
        if (options.progress) options.progress(++done, count);
      },
      options.threads);
  EyelidModel model;
  for (size_t s = 0; s < stages; ++s) {
    EyelidModel::Stage stage;
    stage.range = options.stage_ranges[s];
    stage.weights.resize(kEyelidPoints, n);
    for (int k = 0; k < kEyelidPoints; ++k) {
      const size_t j = s * kEyelidPoints + static_cast<size_t>(k);
      Eigen::MatrixXd a = gram[j].selfadjointView<Eigen::Lower>();
      // Too few eyes to learn from (a face or two of an enrolment, eyes
      // out of view): the model keeps the cascade's eyelids.
      if (counts[j] < kLeastSamples) return {};
      // The bias is not regularised.
      const double ridge = options.ridge * a.diagonal().head(n - 1).mean();
      a.diagonal().head(n - 1).array() += ridge;
      stage.weights.row(k) = a.ldlt().solve(moment[j]).cast<float>().transpose();
    }
    model.stages.push_back(std::move(stage));
  }
  return model;
}

}  // namespace aam
