#include "aam/swap_setup.h"

#include <filesystem>
#include <opencv2/imgcodecs.hpp>

#include "aam/model_io.h"

namespace aam {
namespace {

using Kind = SwapSetupError::Kind;

bool exists(const std::string& path) {
  std::error_code ec;
  return std::filesystem::exists(path, ec);
}

void load_scene(FaceSwapper& swapper, const std::string& path) {
  if (!exists(path)) throw SwapSetupError(Kind::NotFound, "target-scene " + path + ": no such file");
  const cv::Mat scene = cv::imread(path, cv::IMREAD_COLOR);
  if (scene.empty()) throw SwapSetupError(Kind::Unreadable, "target-scene " + path + ": cannot be read as an image");
  try {
    swapper.set_scene(scene);
  } catch (const std::exception& e) {
    throw SwapSetupError(Kind::Unusable, "target-scene " + path + ": " + e.what());
  }
}

}  // namespace

std::shared_ptr<const Model> ModelCache::get(const std::string& setting, const std::string& path) {
  auto it = models_.find(path);
  if (it != models_.end()) return it->second;
  std::shared_ptr<const Model> model;
  try {
    model = std::make_shared<const Model>(load_model(path));
  } catch (const ModelFileError& e) {
    throw SwapSetupError(exists(path) ? Kind::Unreadable : Kind::NotFound, setting + " " + e.what());
  } catch (const std::exception& e) {
    throw SwapSetupError(Kind::Unreadable, setting + " " + path + ": " + e.what());
  }
  models_[path] = model;
  return model;
}

void ModelCache::keep_only(const SwapFiles& files) {
  for (auto it = models_.begin(); it != models_.end();) {
    const bool named = it->first == files.source_model ||
                       std::find(files.target_models.begin(), files.target_models.end(), it->first) !=
                           files.target_models.end();
    it = named ? std::next(it) : models_.erase(it);
  }
}

std::unique_ptr<FaceSwapper> build_face_swapper(const SwapFiles& files, const SwapOptions& options, ModelCache& cache,
                                                std::vector<SwapSetupError>* warnings,
                                                std::unique_ptr<FaceDetector> detector) {
  if (files.target_models.empty()) throw SwapSetupError(Kind::Unusable, "no target-model given");
  const auto source = cache.get("source-model", files.source_model);
  if (!source->fitting)
    throw SwapSetupError(Kind::Unusable, "source-model " + files.source_model +
                                             ": the model has no fitting data, so it cannot track a face "
                                             "(train it with aamtool train)");
  std::vector<std::shared_ptr<const Model>> targets;
  for (const std::string& path : files.target_models) targets.push_back(cache.get("target-model", path));

  std::unique_ptr<FaceSwapper> swapper;
  SwapOptions without_mode = options;
  without_mode.mode = options.mode == SwapMode::ExpressionTransfer ? SwapMode::FaceSwap : options.mode;
  try {
    swapper = std::make_unique<FaceSwapper>(source, targets, without_mode, std::move(detector));
  } catch (const IncompatibleModels& e) {
    // Name the pair that does not fit.
    std::string target = files.target_models.front();
    for (size_t k = 0; k < targets.size(); ++k)
      if (!compatible(*source, *targets[k])) target = files.target_models[k];
    throw SwapSetupError(Kind::Unusable, "source-model " + files.source_model + " and target-model " + target +
                                             " cannot be used together: " + e.what());
  } catch (const std::invalid_argument& e) {
    throw SwapSetupError(Kind::Unusable, e.what());
  } catch (const std::exception& e) {
    throw SwapSetupError(Kind::Unreadable, "cannot track with source-model " + files.source_model + ": " + e.what());
  }

  const bool scene_needed = options.mode == SwapMode::ExpressionTransfer;
  if (!files.target_scene.empty()) {
    try {
      load_scene(*swapper, files.target_scene);
    } catch (const SwapSetupError& e) {
      if (scene_needed) throw;
      if (warnings) warnings->push_back(e);
    }
  } else if (scene_needed) {
    throw SwapSetupError(Kind::Unusable,
                         "mode expression-transfer needs a target-scene (a still image of the target-model's person)");
  }
  swapper->set_mode(options.mode);
  return swapper;
}

std::string weights_problem(const LandmarkScheme& scheme, const std::vector<double>& weights) {
  if (weights.empty()) return "";
  try {
    checked_weights(scheme, weights);
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}

std::string weights_problem(const std::vector<double>& weights) {
  if (weights.empty()) return "";
  std::string counts;
  for (const std::string& name : scheme_names()) {
    const LandmarkScheme& s = scheme_by_name(name);
    if (static_cast<size_t>(s.point_count) == weights.size()) return weights_problem(s, weights);
    counts += (counts.empty() ? "" : ", ") + std::to_string(s.point_count) + " (" + name + ")";
  }
  return "landmark weights: " + std::to_string(weights.size()) + " values given; the landmark schemes have " + counts +
         " landmarks";
}

}  // namespace aam
