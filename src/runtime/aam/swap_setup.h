// Building a FaceSwapper from files, as the element and `aamtool swap` both
// do: the models are loaded (or reused from earlier builds), checked against
// each other and the options, and the scene is read and fitted. Whatever
// cannot be used is a SwapSetupError that names the setting and the file, of
// a kind a caller can map onto its own errors.
#pragma once

#include <map>
#include <memory>
#include <string>
#include <vector>

#include "aam/face_swap.h"

namespace aam {

// The files a FaceSwapper is made from.
struct SwapFiles {
  std::string source_model;
  std::vector<std::string> target_models;  // assigned to tracks in turn
  std::string target_scene;                // empty: none
  bool operator==(const SwapFiles& o) const {
    return source_model == o.source_model && target_models == o.target_models && target_scene == o.target_scene;
  }
  bool operator!=(const SwapFiles& o) const { return !(*this == o); }
};

// Models loaded so far, by path: a rebuild that names the same file reuses
// the loaded model instead of reading it again.
class ModelCache {
 public:
  // The model at `path`; `setting` names it in errors ("target-model").
  // Throws SwapSetupError.
  std::shared_ptr<const Model> get(const std::string& setting, const std::string& path);
  // Keeps only the models `files` name.
  void keep_only(const SwapFiles& files);
  const std::map<std::string, std::shared_ptr<const Model>>& models() const { return models_; }

 private:
  std::map<std::string, std::shared_ptr<const Model>> models_;
};

// Loads what `files` names (through `cache`) and builds a FaceSwapper with
// `options`. Throws SwapSetupError for anything that cannot be used; a scene
// that cannot be used outside expression transfer is only added to
// `warnings`.
std::unique_ptr<FaceSwapper> build_face_swapper(const SwapFiles& files, const SwapOptions& options, ModelCache& cache,
                                                std::vector<SwapSetupError>* warnings = nullptr,
                                                std::unique_ptr<FaceDetector> detector = nullptr);

// Why `weights` cannot be placement weights of `scheme`, or "" if they can
// (empty weights are the scheme's defaults).
std::string weights_problem(const LandmarkScheme& scheme, const std::vector<double>& weights);
// The same before any model is loaded: against every known scheme with that
// many landmarks.
std::string weights_problem(const std::vector<double>& weights);

}  // namespace aam
