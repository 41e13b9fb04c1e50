#include "aam/eyelid_training.h"

#include <Eigen/Cholesky>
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
}  // namespace

EyelidModel train_eyelids(const LandmarkScheme& scheme, const std::vector<TrainingImage>& images,
                          const EyelidTrainingOptions& options) {
  EyelidPoints lids;
  if (!eyelid_points(scheme, lids)) return {};
  if (options.stage_ranges.empty() || options.samples < 1) throw std::invalid_argument("no eyelid samples to learn from");
  for (double r : options.stage_ranges)
    if (!(r > 0)) throw std::invalid_argument("an eyelid stage's range must be positive");
  constexpr int n = EyelidLayout::features + 1;  // with the bias
  const size_t stages = options.stage_ranges.size();
  // The normal equations of every stage's and lid point's regression,
  // summed image by image.
  std::vector<Eigen::MatrixXd> gram(stages * kEyelidPoints, Eigen::MatrixXd::Zero(n, n));
  std::vector<Eigen::VectorXd> moment(stages * kEyelidPoints, Eigen::VectorXd::Zero(n));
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
              Eigen::Vector2d along = (truth.row(lid.corner_b) - truth.row(lid.corner_a)).transpose().normalized();
              for (int r = 0; r < options.samples; ++r) {
                const double turn = 0.08 * unit(rng), spacing = region.spacing() * (1 + 0.05 * unit(rng));
                const double across = options.stage_ranges[s] * unit(rng), sideways = 1.5 * unit(rng);
                const Eigen::Vector2d axis(along.x() * std::cos(turn) - along.y() * std::sin(turn),
                                           along.x() * std::sin(turn) + along.y() * std::cos(turn));
                Eigen::Vector2d normal(-along.y(), along.x());
                if (normal.y() < 0) normal = -normal;
                const Eigen::Vector2d at = truth.row(lid.point).transpose() +
                                           region.spacing() * (across * normal + sideways * along);
                region.features_at(at, axis, spacing, f.data());
                f(n - 1) = 1;
                const Eigen::VectorXd x = f.cast<double>();
                const size_t j = s * kEyelidPoints + static_cast<size_t>(k);
                g[j].selfadjointView<Eigen::Lower>().rankUpdate(x);
                m[j] -= across * x;  // the step back to the lid
              }
            }
        }
        {
          std::lock_guard<std::mutex> lock(sums);
          for (size_t j = 0; j < gram.size(); ++j) gram[j] += g[j], moment[j] += m[j];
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
      if (a(n - 1, n - 1) < kLeastSamples) return {};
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
