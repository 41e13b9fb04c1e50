// Reading and writing model files and reference-frame files
// (docs/model-format.md).
#pragma once

#include <stdexcept>
#include <string>

#include "aam/model.h"

namespace aam {

// A model or frame file that cannot be used. what() is "<path>: <problem>".
class ModelFileError : public std::runtime_error {
 public:
  ModelFileError(const std::string& path, const std::string& problem)
      : std::runtime_error(path + ": " + problem), path_(path), problem_(problem) {}
  const std::string& path() const { return path_; }
  const std::string& problem() const { return problem_; }

 private:
  std::string path_, problem_;
};

// Version 2: the fitting data holds a list of detector calibrations (version
// 1, still read, held one cascade's). Version 3: each fitting stage says what
// its features are (FeatureSpec; grey values before). A model is written in
// the lowest version that holds it: 2 while all its stages use grey values
// (and frame files are 2), so that older builds still read them.
constexpr uint32_t kModelFormatVersion = 3;
constexpr uint32_t kOldestWrittenFormatVersion = 2;


// Writes atomically: the file is written beside `path` and renamed over it,
// so a failed save never leaves a partial file behind.
void save_model(const Model& model, const std::string& path);
// Validates every size and value; throws ModelFileError, never returns a
// partly loaded model.
Model load_model(const std::string& path);

// A frame file holds only a reference frame, for training models that must
// share it. load_frame also accepts a model file and returns its frame.
void save_frame(const ReferenceFrame& reference_frame, const std::string& path);
ReferenceFrame load_frame(const std::string& path);

// The folder of the shipped models that the environment names
// ($AAMFACESWAP_MODEL_DIR: an uninstalled build, a bundle), or empty when it
// names none. The element and aamtool both look there first.
constexpr const char* kModelDirVariable = "AAMFACESWAP_MODEL_DIR";
std::string model_dir_from_environment();

// Model serialisation to and from memory (what the file functions use).
std::vector<uint8_t> serialise_model(const Model& model);
Model parse_model(const uint8_t* data, size_t size, const std::string& name);

}  // namespace aam
